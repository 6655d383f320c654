"""Collocation's structured linear algebra (contin/orbits/collocation_linear.py): the Jacobian in
blocks against ``jax.jacfwd`` of the residual, the condensed Newton solve against a dense solve,
and the Floquet multipliers of the periodic QR reduction against closed forms, Liouville's
formula, published values and fine shooting, where they span many decades."""

import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import contin
from contin.orbits import collocation_linear as lin

# Rössler a = b = 0.2, c = 5.7: ChaosBook's cycle "1" (problems/rossler.py)
T1_57, MU1_57 = 5.88108845586, -2.403953527


def _surfaces(x, p):
    """Two smooth surface functions (the Jacobian test needs no real switching)."""
    return jnp.array([x[0] - 1e-3 * jnp.cos(x[2]), x[1] ** 2 + x[3] - 1e-4])


def _random_system(ntst=5, ncol=3, crossings=()):
    prob = contin.load_problem("aki_wheelset")
    n, N = prob.n, ntst * ncol
    rng = np.random.default_rng(1)
    mesh = tuple(np.sort(np.r_[0.0, rng.uniform(0.05, 0.95, ntst - 1), 1.0]))
    method = contin.Collocation(ntst=ntst, ncol=ncol, mesh=mesh)
    system = lin.System(prob.f, n, ntst, ncol, g=_surfaces, crossings=crossings)
    c = len(crossings)
    sig = np.sort(rng.uniform(0.1, 0.9, max(c - 1, 0)))
    u = jnp.asarray(np.r_[0.01 * rng.normal(size=N * n), 0.05, sig, 150.0])
    pvec = prob.param_vector()
    ref = method.reference_args(None, np.asarray(u[:N * n + 1])
                                + 0.01 * rng.normal(size=N * n + 1), pvec, n)
    args = {"p": jnp.asarray(pvec), "k": jnp.asarray(prob.param_names.index("v")), **ref}
    return system, u, args, rng


@pytest.mark.parametrize("crossings", [(), ((0, 0),), ((0, 0), (2, 1), (3, 0))])
def test_blocks_are_the_jacobian_and_condensation_solves_the_bordered_system(crossings):
    """Also with switching-surface crossings: the pieces' ends are unknowns (dense columns) and
    the crossing rows replace the phase condition."""
    system, u, args, rng = _random_system(crossings=crossings)
    J_ref = np.asarray(jax.jacfwd(system.residual)(u, args))
    F, K, G, phase, grad = system.blocks(u, args)
    J = np.asarray(system.dense_jacobian(K, G, grad))
    assert np.max(np.abs(J - J_ref)) <= 1e-12 * np.max(np.abs(J_ref))
    R = np.asarray(system.residual(u, args))
    np.testing.assert_allclose(R, np.append(np.asarray(F).ravel(), np.asarray(phase)), rtol=0,
                               atol=1e-12 * np.max(np.abs(R)))
    t = rng.normal(size=u.size)
    g = rng.normal(size=u.size)
    d = system.d
    assert J.shape == (u.size - 1, u.size) and grad.shape == (d - 1, u.size)
    x = np.asarray(system.solve(K, G, jnp.vstack([grad, jnp.asarray(t)]),
                                jnp.asarray(g[:-d]).reshape(F.shape), jnp.asarray(g[-d:])))
    x_ref = np.linalg.solve(np.vstack([J_ref, t]), g)
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-9 * np.max(np.abs(x_ref)))


def test_bad_options_are_input_errors():
    for kw in ({"ntst": 1}, {"ncol": 1}, {"ncol": 8}, {"linear": "lu"},
               {"ntst": 3, "mesh": (0.0, 0.5, 1.0)}, {"ntst": 2, "mesh": (0.0, 0.7, 0.6)},
               {"ntst": 2, "mesh": (0.1, 0.5, 1.0)}):
        with pytest.raises(contin.InputError):
            contin.Collocation(**kw)
    assert contin.Collocation(ntst=2, mesh=[0, 0.25, 1]).mesh == (0.0, 0.25, 1.0)


@pytest.mark.parametrize("linear", ["dense", "condensed"])
def test_hopf_normal_form_with_the_default_steps(linear):
    """Hopf normal form (a = -0.5, b = 0.3, ω = 2): r² = 2 mu, T = 2π/(2 + 0.6 mu), multipliers
    1 and exp(-2 mu T). The engine's default step sizes (no ds_max): the unknowns are weighted
    so that their norm is the orbit's integral norm."""
    eq = contin.equilibria("hopf_normal_form", "mu", stop=1.0)
    po = contin.cycles(eq.special("H", 1), stop=0.3,
                       method=contin.Collocation(ntst=20, linear=linear))
    assert po.status == "completed" and 10 < len(po) < 80
    mu = po.values
    assert mu[-1] == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(po.period, 2 * math.pi / (2 + 0.6 * mu), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.sum(po.x**2, axis=1), 2 * mu, rtol=0, atol=1e-9)
    m = po.multipliers
    rows = np.arange(len(m))
    triv = m[rows, np.argmin(np.abs(m - 1), axis=1)]
    other = m[rows, np.argmax(np.abs(m - 1), axis=1)]
    assert np.max(np.abs(triv - 1)) < 1e-8
    np.testing.assert_allclose(other, np.exp(-2 * mu * po.period), rtol=0, atol=1e-9)


def test_strongly_damped_multiplier_of_the_hopf_normal_form():
    """At mu = 30 the radial multiplier exp(-2 mu T) = exp(-18.85) ≈ 6.5e-9, nine decades below
    the trivial one: the periodic QR reduction gets it to 1e-7 relative."""
    prob = contin.load_problem("hopf_normal_form")
    mu = 30.0
    T = 2 * math.pi / (2 + 0.6 * mu)
    method = contin.Collocation(ntst=40)
    x0 = np.array([math.sqrt(2 * mu), 0.0])
    y = method.corrected(prob, x0, T, {"mu": mu})
    assert method.period(y, 2) == pytest.approx(T, rel=1e-10)
    fns = method.compiled(prob, "gmres")
    m = method.multipliers(fns, None, y, prob.param_vector({**prob.params, "mu": mu}), 2)
    assert abs(m[0] - 1) < 1e-8
    assert m[1].real == pytest.approx(math.exp(-2 * mu * T), rel=1e-7)
    assert abs(m[1].imag) < 1e-20


def _rossler_rhs(t, v, c):
    x, y, z = v[:3]
    return [-y - z, x + 0.2 * y, 0.2 + z * (x - c), 0.2 + x - c]   # last: the trace of f_x


@pytest.fixture(scope="module")
def rossler_orbit():
    """Rössler's period-1 orbit at c = 5.7 by collocation (started from shooting's)."""
    warnings.simplefilter("ignore", RuntimeWarning)
    eq = contin.equilibria("rossler", "c", stop=0.3)
    po = contin.cycles(eq.special("H", 1), stop=5.7, method=contin.Shooting(steps=1600))
    prob = contin.load_problem("rossler")
    method = contin.Collocation(ntst=40)
    y = method.corrected(prob, po.x[-1], po.period[-1], {"c": 5.7})
    pvec = prob.param_vector({**prob.params, "c": 5.7})
    mu = method.multipliers(method.compiled(prob, "gmres"), None, y, pvec, 3)
    return po, method, y, mu


def test_rossler_multipliers_spanning_fourteen_decades(rossler_orbit):
    """Rössler at c = 5.7: multipliers 1, -2.404 (ChaosBook) and ≈ -1e-14. The tiny one is
    checked by Liouville's formula, det M = exp(∫ tr f_x dt), integrated by scipy along the
    orbit; shooting's dense eigenvalues cannot resolve it (absolute error ~1e-16 |M|)."""
    po, method, y, mu = rossler_orbit
    T = method.period(y, 3)
    assert T == pytest.approx(T1_57, rel=1e-9)
    triv = mu[np.argmin(np.abs(mu - 1))]
    assert abs(triv - 1) < 1e-8
    big = mu[np.argmax(np.abs(mu))]
    assert big.real == pytest.approx(MU1_57, rel=1e-8)
    # against fine shooting on the same orbit
    ref = po.multipliers[-1]
    assert big.real == pytest.approx(ref[np.argmax(np.abs(ref))].real, rel=1e-7)
    x0 = method.start_point(y, 3)
    s = solve_ivp(_rossler_rhs, (0, T), np.r_[x0, 0.0], args=(5.7,), method="DOP853",
                  rtol=1e-12, atol=1e-12)
    det = math.exp(s.y[3, -1])
    small = mu[np.argmin(np.abs(mu))]
    assert 1e-16 < abs(small) < 1e-12
    assert small.real == pytest.approx(det / (triv.real * big.real), rel=1e-6)
