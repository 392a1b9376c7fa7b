"""The memory a footprint announces before a long run is an upper bound of what it takes."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rocketjax.analysis.footprint import run_estimate

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux's /proc")
def test_the_estimate_bounds_the_measured_peak_of_a_run(tmp_path):
    # A fresh process as the command line runs it (one XLA device per core), compiling
    # everything (no compilation cache: the largest peak); its peak resident memory must stay
    # below the estimate announced for a run of that size with --out. The peak is the process's
    # own high-water mark (VmHWM, KiB): ru_maxrss of a child would start from its parent's
    # resident size at the fork (Linux carries it over exec), i.e. from the test process's.
    n = 20000
    env = dict(os.environ, PYTHONPATH=str(REPO), ROCKETJAX_CACHE="0")  # compiling: the worst
    wrapper = ("import atexit, re, runpy, sys\n"
               "atexit.register(lambda: print('maxrss_kb', re.search(r'VmHWM:\\s*(\\d+)', "
               "open('/proc/self/status').read()).group(1), file=sys.stderr))\n"
               "sys.argv = ['rocketjax'] + sys.argv[1:]\n"
               "runpy.run_module('rocketjax', run_name='__main__')\n")
    done = subprocess.run([sys.executable, "-c", wrapper, "footprint", "--samples", str(n),
                           "--out", str(tmp_path / "run")], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    line = [x for x in done.stderr.splitlines() if x.startswith("maxrss_kb")][-1]
    peak = int(line.split()[1]) * 1024
    est = run_estimate(n, 3, store=True)["memory_bytes"]
    assert peak <= est, (peak, est)
    # and the bound grows with the samples kept: 1,000,000 with --out measured 549 MB with a
    # warm compilation cache and 724 MB compiling (625 MB without --out, warm); the estimate is
    # above them
    assert run_estimate(1_000_000, 3, store=True)["memory_bytes"] >= 724e6
    assert run_estimate(1_000_000, 3, store=False)["memory_bytes"] >= 625e6
