"""The integrator's fast path (chain recursions) is the readable, term-by-term model."""

import numpy as np
import pytest

from snake_sim import fast_model, model
from snake_sim.params import RobotParams


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("friction", [True, False])
def test_the_integrators_fast_path_is_the_same_model(seed, friction):
    """fast_model.mass_and_forces (chain recursions) equals the term-by-term model functions."""
    rng = np.random.default_rng(seed)
    q = np.concatenate([rng.normal(0, 0.1, 2), rng.normal(0.3, 0.8, 9)])
    v = rng.normal(0, 10.0 ** rng.uniform(-3.5, -0.5), 11)  # across the smooth sign's v_s
    drive = rng.normal(0, 10, 6)
    params = RobotParams(mu_tf=0.4, mu_tb=0.2, v_s=2e-3, c_k=(0.1, 0.2, 0.3, 0.1, 0.2, 0.3))
    par = model.pack_params(params)
    coef = model.lever_arms(params.a, params.b)
    H = model.link_jacobians(q, par, coef)
    Q, Dmp = model.generalized_forces(q, v, drive, par, coef, H, friction, True)
    M_fast, Q_fast, Dmp_fast = fast_model.mass_and_forces(q, v, drive, par, coef, friction, True)
    np.testing.assert_allclose(M_fast, model.mass_matrix(par, H), rtol=0, atol=1e-14)
    np.testing.assert_allclose(Q_fast, Q, rtol=1e-12, atol=1e-12 * np.abs(Q).max())
    np.testing.assert_allclose(Dmp_fast, Dmp, rtol=1e-12, atol=1e-12 * np.abs(Dmp).max())
