import jax

jax.config.update("jax_enable_x64", True)

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def nominal_reference():
    """The reference path's seed nominal flight (DOP853, rtol 1e-13), computed once."""
    from rocketjax.reference import reference_flight
    from rocketjax.scenario import default_scenario

    return reference_flight(default_scenario().params())
