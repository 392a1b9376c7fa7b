"""rocketjax.configure_cpu, and batch_jacobian sharded over several host devices."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import rocketjax as rj
from rocketjax.analysis.sensitivity import batch_jacobian

CFG = rj.SolverConfig(powered_steps=100, coast_step_s=4.0)
AZ = [89.0, 90.0, 91.5, 90.2, 90.7]
EL = [59.9, 60.0, 60.05, 59.7, 60.3]

CHILD = """
import json, sys
import rocketjax as rj
asked = rj.configure_cpu(3)["devices"]
import jax
from rocketjax.sensitivity import batch_jacobian
base = rj.default_scenario().params()
cfg = rj.SolverConfig(powered_steps=100, coast_step_s=4.0)
j = batch_jacobian(base, {"azimuth_deg": AZ, "elevation_deg": EL}, cfg=cfg)
print(json.dumps({"asked": asked, "devices": len(jax.devices()),
                  "again": rj.configure_cpu(2)["devices"], "jac": j.tolist()}))
"""


def _child(code, env_extra):
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "ROCKETJAX_CPU_DEVICES")}
    env.update(env_extra)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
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
    code = ("import rocketjax as rj, json, os; c = rj.configure_cpu(**ARGS); "
            "print(json.dumps([c, os.environ.get('XLA_FLAGS')]))")

    def run(env, **kw):
        return _child(code.replace("ARGS", repr(kw)), env)

    dev, vec = "--xla_force_host_platform_device_count", "--xla_cpu_prefer_vector_width"
    assert run({"XLA_FLAGS": f"{dev}=2 {vec}=256"}, devices=5, vector_width=512) == [
        {"devices": 2, "vector_width": 256}, f"{dev}=2 {vec}=256"]
    assert run({"ROCKETJAX_CPU_DEVICES": "1", "ROCKETJAX_VECTOR_WIDTH": "256"}) == [
        {"devices": 1, "vector_width": None}, None]
    assert run({"ROCKETJAX_CPU_DEVICES": "4", "ROCKETJAX_VECTOR_WIDTH": "512"}) == [
        {"devices": 4, "vector_width": 512}, f"{dev}=4 {vec}=512"]
    assert run({}, devices=1, vector_width=0) == [{"devices": 1, "vector_width": None}, None]


def test_too_late_is_an_error():
    code = ("import rocketjax as rj, jax, json\n"
            "jax.devices()\n"
            "assert rj.configure_cpu(1)['devices'] == 1\n"
            "try:\n    rj.configure_cpu(2); msg = 'no error'\n"
            "except RuntimeError as e:\n    msg = str(e)\n"
            "lenient = rj.configure_cpu(2, strict=False)['devices']\n"
            "print(json.dumps([msg, lenient]))")
    msg, lenient = _child(code, {})
    assert msg.startswith("configure_cpu: JAX has already started with 1 CPU device(s)")
    assert lenient == 1  # the command line's in-process call keeps the running setup
