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


def _doubles_around(x: float, count: int) -> np.ndarray:
    """The `count` doubles below x, x, and the `count` above it."""
    below = [x]
    above = [x]
    for _ in range(count):
        below.append(np.nextafter(below[-1], -np.inf))
        above.append(np.nextafter(above[-1], np.inf))
    return np.array(below[:0:-1] + above)


def test_the_tanh_shortcut_gives_exactly_what_the_formula_gives():
    """fast_tanh's +-1.0 beyond TANH_SATURATES is bitwise the expm1 formula's value there, and
    the threshold is the first double where the formula reaches it (so the shortcut loses no
    value the formula would give below 1)."""
    threshold = fast_model.TANH_SATURATES
    rng = np.random.default_rng(7)
    xs = np.concatenate([
        _doubles_around(threshold, 20000),
        threshold + rng.uniform(-0.5, 0.5, 20000),
        rng.uniform(0.0, 60.0, 20000),
        10.0 ** rng.uniform(-310, 300, 5000),
        [0.0, np.inf, np.finfo(float).max],
    ])
    xs = np.concatenate([xs, -xs])
    fast = np.array([fast_model.fast_tanh(x) for x in xs])
    formula = np.array([fast_model.fast_tanh_formula(x) for x in xs])
    assert np.array_equal(fast.view(np.int64), formula.view(np.int64))
    assert fast_model.fast_tanh_formula(threshold) == 1.0
    assert fast_model.fast_tanh_formula(np.nextafter(threshold, 0.0)) < 1.0
    assert np.isnan(fast_model.fast_tanh(np.nan))


def test_the_vectorized_sine_and_cosine_are_the_librarys_to_an_ulp():
    """sincos_into (polynomials, for the fast path) against numpy's sin and cos: over the angles
    a run sees, around every multiple of pi/4 (the reduction's quadrant edges and zeros), out to
    SINCOS_MAX and beyond it (the library's own)."""
    rng = np.random.default_rng(3)
    edges = np.arange(-400, 401) * (np.pi / 4)
    x = np.concatenate([
        rng.uniform(-10.0, 10.0, 200000),
        (edges[:, None] + np.linspace(-1e-9, 1e-9, 21)[None, :]).ravel(),
        rng.uniform(-fast_model.SINCOS_MAX, fast_model.SINCOS_MAX, 50000),
        rng.uniform(fast_model.SINCOS_MAX, 1e9, 100) * rng.choice([-1.0, 1.0], 100),
        [0.0, -0.0, np.pi / 2, np.pi],
    ])
    cs, sn = np.empty_like(x), np.empty_like(x)
    fast_model.sincos_into(x, cs, sn)
    ulp = np.finfo(float).eps  # the spacing of doubles just below 1: the values are in [-1, 1]
    np.testing.assert_allclose(sn, np.sin(x), rtol=ulp, atol=ulp / 2)
    np.testing.assert_allclose(cs, np.cos(x), rtol=ulp, atol=ulp / 2)
    big = np.abs(x) > fast_model.SINCOS_MAX
    assert np.array_equal(sn[big], np.sin(x[big])) and np.array_equal(cs[big], np.cos(x[big]))
    nan_cs, nan_sn = np.empty(2), np.empty(2)
    fast_model.sincos_into(np.array([np.nan, np.inf]), nan_cs, nan_sn)
    assert np.isnan(nan_cs).all() and np.isnan(nan_sn).all()
