"""The axial model's fast evaluation (snake_sim.axial_fast) against its term-by-term form
(snake_sim.axial_model, itself checked against finite differences and the prb model)."""

import numpy as np
import pytest

from snake_sim import axial_fast, axial_model
from snake_sim.params import RobotParams


@pytest.mark.parametrize(("segments", "seed"), [(1, 1), (2, 2), (3, 3), (3, 4), (5, 5)])
@pytest.mark.parametrize("friction", [True, False])
def test_fast_evaluation_is_the_term_by_term_one(segments, seed, friction):
    rng = np.random.default_rng(seed)
    params = RobotParams().with_segments(segments).replace(c=0.02, a=0.017, b=0.019)
    par = axial_model.pack_params(params)
    n = 3 * segments
    q = axial_model.straight_state(segments, (0.02, -0.01), 0.4)
    q[2:2 + n] += rng.normal(0.0, 0.4, n)
    q[2 + n:] = rng.uniform(-3e-3, 3e-3, 2 * segments)
    v = rng.normal(0.0, 0.05, q.size)
    drive = rng.normal(0.0, 10.0, 2 * segments)
    expected = axial_model.mass_and_forces(q, v, drive, par, friction, True)
    got = axial_fast.mass_and_forces(q, v, drive, par, friction, True)
    for name, x, y in zip(("M", "Q", "Dmp"), got, expected, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-12 * np.abs(y).max(), err_msg=name)
