"""One linear-covariance path: `sensitivity` and `footprint --method linear` agree, and both use
the covariance of the inputs as the Monte Carlo sampler draws them (correlated uniforms too)."""

import contextlib
import io
import json

import numpy as np
import pytest

from rocketjax.analysis import dispersion, linear
from rocketjax.cli import main
from rocketjax.scenario.loader import load_scenario

# Correlated uniform inputs whose midpoints are the nominal values, so that the Jacobian at the
# nominal (sensitivity) and at the mean inputs (footprint --method linear) is the same flight's.
UNIFORM = """[solver]
powered_steps = 100
coast_step_s = 4.0

[dispersion]
azimuth_deg = 0.05
elevation_deg = { uniform = [59.98, 60.02] }
cd = { uniform = [0.29, 0.31] }
speed_mps = 0.5
[dispersion.correlation]
"elevation_deg,cd" = 0.6
"azimuth_deg,elevation_deg" = 0.3
"cd,speed_mps" = -0.4
"""


@pytest.fixture(scope="module")
def uniform_toml(tmp_path_factory):
    p = tmp_path_factory.mktemp("linear") / "uniform.toml"
    p.write_text(UNIFORM)
    return p


def _json(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        code = main(argv)
    doc = json.loads(buf.getvalue())
    # this coarse [solver]'s nominal flight may miss the accuracy goals: sensitivity says so by
    # its exit status (6), a footprint exits 0
    untrusted = argv[0] == "sensitivity" and doc["status"] in ("inaccurate", "nonfinite",
                                                               "step_limit")
    assert code == (6 if untrusted else 0)
    return doc


@pytest.fixture(scope="module")
def both(uniform_toml):
    sens = _json(["sensitivity", str(uniform_toml), "--json"])
    lin = _json(["footprint", str(uniform_toml), "--method", "linear", "--json"])
    return sens, lin


def test_sensitivity_and_linear_footprint_give_one_covariance(both):
    sens, fp = both
    cov_s = np.array(sens["variance_budget"]["cov_en_km2"])
    cov_f = np.array(fp["linear"]["cov_en_km2"])
    np.testing.assert_allclose(cov_s, cov_f, rtol=1e-9)
    shares_s = {r["name"]: r["share"] for r in sens["variance_budget"]["inputs"]}
    shares_f = {r["input"]: r["share"] for r in fp["variance_budget"]}
    assert shares_s.keys() == shares_f.keys()
    for k in shares_s:
        assert shares_s[k] == pytest.approx(shares_f[k], rel=1e-9, abs=1e-12)


def test_input_covariance_is_that_of_the_draws(uniform_toml, both):
    """The linear input covariance is the Pearson covariance of the sampled inputs, not the
    copula's latent correlation scaled by the standard deviations."""
    sc = load_scenario(uniform_toml)
    spec = sc.dispersion
    x = dispersion.sample_inputs(spec, sc.params(), 7, 0, 200_000)
    drawn = np.cov(np.stack([x[k] for k in spec.names()]))
    sig = dispersion.input_covariance(spec)
    std = dispersion.input_std(spec)
    np.testing.assert_allclose(np.sqrt(np.diag(drawn)), std, rtol=0.01)
    corr_drawn = drawn / np.outer(np.sqrt(np.diag(drawn)), np.sqrt(np.diag(drawn)))
    corr_lin = sig / np.outer(std, std)
    np.testing.assert_allclose(corr_drawn, corr_lin, atol=0.01)
    # the latent correlation is measurably different (the old sensitivity covariance): the
    # elevation-cd pair of two uniforms, 0.6 latent, is 0.58 as drawn
    latent = spec.correlation_matrix()
    i, j = spec.names().index("elevation_deg"), spec.names().index("cd")
    assert abs(corr_lin[i, j] - latent[i, j]) > 0.015
    assert abs(corr_drawn[i, j] - corr_lin[i, j]) < 0.005
    # and the command's covariance is J Sigma J^T with that Sigma
    sens, _ = both
    inputs, outputs = sens["inputs"], sens["outputs"]
    jen = linear.east_north_jacobian_km(np.array(sens["jacobian"]), outputs,
                                        sens["nominal"]["landing_lat_deg"])
    jen = jen[:, [inputs.index(n) for n in spec.names()]]
    np.testing.assert_allclose(np.array(sens["variance_budget"]["cov_en_km2"]),
                               jen @ sig @ jen.T, rtol=1e-12)
    latent_cov = jen @ (np.outer(std, std) * latent) @ jen.T
    assert not np.allclose(latent_cov, jen @ sig @ jen.T, rtol=1e-3)
