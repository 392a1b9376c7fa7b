"""rocketjax.use_all_cpu_cores, and batch_jacobian sharded over several host devices."""

import json
import os
import subprocess
import sys

import numpy as np

import rocketjax as rj
from rocketjax.sensitivity import batch_jacobian

CFG = rj.SolverConfig(powered_steps=100, coast_step_s=4.0)
AZ = [89.0, 90.0, 91.5, 90.2, 90.7]
EL = [59.9, 60.0, 60.05, 59.7, 60.3]

CHILD = """
import json, sys
import rocketjax as rj
asked = rj.use_all_cpu_cores(3)
import jax
from rocketjax.sensitivity import batch_jacobian
base = rj.default_scenario().params()
cfg = rj.SolverConfig(powered_steps=100, coast_step_s=4.0)
j = batch_jacobian(base, {"azimuth_deg": AZ, "elevation_deg": EL}, cfg=cfg)
print(json.dumps({"asked": asked, "devices": len(jax.devices()), "again": rj.use_all_cpu_cores(2),
                  "jac": j.tolist()}))
"""


def _child(code, env_extra):
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "ROCKETJAX_CPU_DEVICES")}
    env.update(env_extra)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_three_devices_and_the_same_jacobians():
    code = CHILD.replace("AZ", repr(AZ)).replace("EL", repr(EL))
    out = _child(code, {})
    # a second call finds the count in XLA_FLAGS: it wins, and is what is returned
    assert out["asked"] == 3 and out["devices"] == 3 and out["again"] == 3
    # 5 flights -> one block of 64 lanes per device over 3 devices (192 lanes, 187 padding)
    j1 = batch_jacobian(rj.default_scenario().params(), {"azimuth_deg": AZ, "elevation_deg": EL},
                        cfg=CFG)
    np.testing.assert_allclose(np.array(out["jac"]), j1, rtol=1e-10, atol=1e-13)


def test_explicit_flag_and_environment_win():
    code = ("import rocketjax as rj, json; print(json.dumps(rj.use_all_cpu_cores(5)))")
    assert _child(code, {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}) == 2
    code = ("import rocketjax as rj, json, os; n = rj.use_all_cpu_cores(); "
            "print(json.dumps([n, os.environ.get('XLA_FLAGS')]))")
    assert _child(code, {"ROCKETJAX_CPU_DEVICES": "1"}) == [1, None]
    assert _child(code, {"ROCKETJAX_CPU_DEVICES": "4"}) == [
        4, "--xla_force_host_platform_device_count=4"]


def test_too_late_is_an_error():
    code = ("import rocketjax as rj, jax, json\n"
            "jax.devices()\n"
            "assert rj.use_all_cpu_cores(1) == 1\n"
            "try:\n    rj.use_all_cpu_cores(2); msg = 'no error'\n"
            "except RuntimeError as e:\n    msg = str(e)\n"
            "print(json.dumps(msg))")
    msg = _child(code, {})
    assert msg.startswith("use_all_cpu_cores: JAX has already started with 1 CPU device(s)")
