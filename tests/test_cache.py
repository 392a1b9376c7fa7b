"""The persistent compilation cache: on by default for library users, in a user cache folder, with
an environment variable to move it and one to turn it off."""

import json
import os
import subprocess
import sys
from pathlib import Path

from rocketjax.solver.cache import cache_enabled, default_cache_dir

PROBE = """
import json, jax, rocketjax
f = jax.jit(lambda x: x * 2.0 + 1.0)
f(jax.numpy.arange(3.0)).block_until_ready()
print(json.dumps({"dir": jax.config.jax_compilation_cache_dir}))
"""


def _probe(env_update, tmp_path):
    env = {k: v for k, v in os.environ.items()
           if k not in ("ROCKETJAX_CACHE", "ROCKETJAX_CACHE_DIR", "JAX_COMPILATION_CACHE_DIR",
                        "XDG_CACHE_HOME")}
    env.update(env_update)
    r = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env,
                       cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])["dir"]


def test_on_by_default_in_the_user_cache_folder(tmp_path):
    got = _probe({"XDG_CACHE_HOME": str(tmp_path / "xdg")}, tmp_path)
    assert Path(got) == tmp_path / "xdg" / "rocketjax" / "jax"
    assert any(Path(got).iterdir())  # the compiled function was written there


def test_moved_and_turned_off(tmp_path):
    assert Path(_probe({"ROCKETJAX_CACHE_DIR": str(tmp_path / "c")}, tmp_path)) == tmp_path / "c"
    assert _probe({"ROCKETJAX_CACHE": "0", "XDG_CACHE_HOME": str(tmp_path / "x")}, tmp_path) \
        is None
    assert not (tmp_path / "x").exists()
    # a folder the user gave JAX itself is kept
    mine = tmp_path / "mine"
    assert Path(_probe({"JAX_COMPILATION_CACHE_DIR": str(mine)}, tmp_path)) == mine


def test_default_folders_per_platform():
    home = {"HOME": "/home/u"}
    assert default_cache_dir(home, "linux") == Path("/home/u/.cache/rocketjax/jax")
    assert default_cache_dir({**home, "XDG_CACHE_HOME": "/x"}, "linux") == Path("/x/rocketjax/jax")
    assert default_cache_dir({**home, "XDG_CACHE_HOME": "rel"}, "linux") == \
        Path("/home/u/.cache/rocketjax/jax")  # a relative XDG path is ignored, as the spec says
    assert default_cache_dir(home, "darwin") == Path("/home/u/Library/Caches/rocketjax/jax")
    assert default_cache_dir({**home, "LOCALAPPDATA": "C:/L"}, "win32") == \
        Path("C:/L/rocketjax/cache/jax")
    assert default_cache_dir({**home, "ROCKETJAX_CACHE_DIR": "/c"}, "linux") == Path("/c")
    assert cache_enabled({}) and cache_enabled({"ROCKETJAX_CACHE": "1"})
    assert not any(cache_enabled({"ROCKETJAX_CACHE": v}) for v in ("0", "off", "False", "no"))


def test_documented():
    repo = Path(__file__).resolve().parents[1]
    readme = (repo / "README.md").read_text()
    python = readme[readme.index("## Python"):]
    assert "ROCKETJAX_CACHE=0" in python and "ROCKETJAX_CACHE_DIR" in python
    assert "`ROCKETJAX_CACHE`" in (repo / "docs" / "commands.md").read_text()
