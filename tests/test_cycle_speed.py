"""The faster cycle machinery of issue 14 computes the same numbers as the straightforward one:

* the shooting Jacobian split by columns (orbit columns at a fixed parameter vector, the
  parameter column apart) equals ``jax.jacfwd`` of the residual, with and without switching
  surfaces;
* the dense shooting corrector converges to the point, tangent and Jacobian of the engine's
  generic corrector (:func:`contin.continuation.make_corrector`) and its extras (``f(x0)``, the
  orbit's extent) equal separate evaluations;
* Runge–Kutta stages in a loop (``rk_step(looped=True)``) equal the unrolled stages;
* the compiled derivative of the Jacobian along the equilibrium branch at a Hopf start equals
  central differences.
(Speed itself is measured in ``benchmarks/bench_cycles.py`` and ``benchmarks/bench_bogie.py``.)
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import contin
from contin import continuation as cont
from contin.integrate import rk_step
from contin.orbits import shooting as sh
from contin.problem import load_problem


@pytest.fixture(scope="module")
def wheel():
    return load_problem("aki_wheelset").with_params(v=230.0)


def _args(problem, u, k):
    pv = jnp.asarray(problem.param_vector())
    x0 = u[: problem.n]
    return {"p": pv, "k": jnp.asarray(k, dtype=jnp.int32), "xr": x0 + 1e-4,
            "fr": problem.f(x0, pv.at[k].set(u[-1]))}


def test_split_jacobian_equals_jacfwd(wheel):
    n, k = wheel.n, wheel.param_names.index("v")
    u = jnp.array([2e-3, -1e-2, 3e-4, 2e-2, 0.21, 231.0])
    args = _args(wheel, u, k)
    for m in (1, 2):
        res = sh.make_residual(wheel.f, n, m, 120, "rk4")
        um = jnp.concatenate([jnp.tile(u[:n], m), u[n:]])
        args_m = dict(args)
        F, J = sh.make_value_and_jacobian(wheel.f, n, m, 120, "rk4")(um, args_m)
        np.testing.assert_allclose(F, res(um, args_m), rtol=0, atol=1e-15)
        Jref = jax.jacfwd(res)(um, args_m)
        np.testing.assert_allclose(J, Jref, rtol=1e-12, atol=1e-12 * float(jnp.abs(Jref).max()))


def test_jacobian_with_surfaces_equals_jacfwd():
    p = load_problem("hopf_deadband").with_params(mu=0.5)
    n, k = p.n, 0
    # an orbit of radius ~0.7 through the walls |x| = 0.5: the flow map crosses them four times
    u = jnp.array([0.7, 0.05, 6.0, 0.5])
    args = _args(p, u, k)
    res = sh.make_residual(p.f, n, 1, 100, "rk4", p.g_or_none)
    F, J = sh.make_value_and_jacobian(p.f, n, 1, 100, "rk4", p.g_or_none)(u, args)
    np.testing.assert_allclose(F, res(u, args), rtol=0, atol=1e-14)
    np.testing.assert_allclose(J, jax.jacfwd(res)(u, args), rtol=1e-11, atol=1e-12)
    from contin.integrate import trajectory
    _, rec = trajectory(p.f, u[:n], u[n], args["p"].at[k].set(u[-1]), 100, "rk4", p.g_or_none,
                        crossings=True)
    assert int(np.sum(np.asarray(rec.surface) >= 0)) >= 2


def test_dense_corrector_matches_the_engine_corrector(wheel):
    eq = contin.equilibria("aki_wheelset", "v", stop=400.0)
    br = contin.cycles(eq.special("H", 1), stop=200.0, settings=contin.Settings(max_steps=12))
    i = len(br) - 1
    n, k = wheel.n, wheel.param_names.index("v")
    u = np.asarray(br.u[i], float)
    t = np.asarray(br.tangent[i], float)
    args = {"p": jnp.asarray(br.problem.param_vector()), "k": jnp.asarray(k, dtype=jnp.int32),
            "xr": jnp.asarray(br.x[i - 1]),
            "fr": br.problem.f(jnp.asarray(br.x[i - 1]),
                               jnp.asarray(br.problem.param_vector()).at[k].set(br.values[i - 1]))}
    res = sh.make_residual(br.problem.f, n, 1, 400, "rk4")
    fast = sh.make_dense_corrector(br.problem.f, n, 1, 400, "rk4", None, "test-fast",
                                   lambda x0, T, pv: jnp.stack([x0, x0]))
    ref = cont.make_corrector(res, "test-ref", "dense")
    pred = u + 0.05 * t
    tol, mi = jnp.asarray(1e-10), jnp.asarray(10)
    a = np.asarray(fast(pred, t, args, tol, mi))
    b = np.asarray(ref(pred, t, args, tol, mi))
    m = u.size
    e = 2 * m + (m - 1) * m
    assert a[-3] == 1.0 and b[-3] == 1.0 and a[-4] == b[-4]   # converged, same iterations
    np.testing.assert_allclose(a[:2 * m], b[:2 * m], rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(a[2 * m:e], b[2 * m:e], rtol=1e-10, atol=1e-11)
    # extras: f(x0) and the (stand-in) extent, at the converged point
    y = a[: m - 1]
    pv = np.asarray(br.problem.param_vector(), float)
    pv[k] = a[m - 1]
    got = fast.extras(y, pv)
    np.testing.assert_allclose(got[0], br.problem.f(jnp.asarray(y[:n]), jnp.asarray(pv)),
                               rtol=1e-14, atol=1e-14)
    np.testing.assert_array_equal(got[1], y[:n])
    assert fast.extras(y, pv + 1.0) is None


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_looped_stages_equal_unrolled(wheel, method):
    pv = jnp.asarray(wheel.param_vector())
    x = jnp.array([3e-3, 1e-2, -2e-4, 5e-3])
    a = rk_step(wheel.f, x, 1e-3, pv, method)
    b = rk_step(wheel.f, x, 1e-3, pv, method, looped=True)
    np.testing.assert_allclose(b, a, rtol=1e-14, atol=1e-18)
    k1 = wheel.f(x, pv)
    np.testing.assert_allclose(rk_step(wheel.f, x, 1e-3, pv, method, k1=k1, looped=True), a,
                               rtol=1e-14, atol=1e-18)
    # and the derivatives
    ja = jax.jacfwd(lambda z: rk_step(wheel.f, z, 1e-3, pv, method))(x)
    jb = jax.jacfwd(lambda z: rk_step(wheel.f, z, 1e-3, pv, method, looped=True))(x)
    np.testing.assert_allclose(jb, ja, rtol=1e-13, atol=1e-16)


def test_hopf_start_derivative_equals_differences(wheel):
    from contin.curves.cycle_start import _dJ_along_branch

    k = wheel.param_names.index("v")
    x = jnp.zeros(wheel.n)
    pv = np.asarray(wheel.param_vector(), float)
    e = np.zeros_like(pv)
    e[k] = 1.0
    jac = jax.jacfwd(wheel.f)
    A = jac(x, jnp.asarray(pv))
    V = np.array([[1.0, 0.5, -0.2, 0.1], [0.0, 1.0, 0.3, -0.4]])
    got = np.asarray(_dJ_along_branch(wheel)(x, jnp.asarray(pv), jnp.asarray(e), A,
                                             jnp.asarray(V)))
    # x = 0 is an equilibrium at every v, so x_p = 0 and dJ/dp = ∂J/∂v: central differences
    hstep = 1e-3 * pv[k]
    dJ = (np.asarray(jac(x, jnp.asarray(pv + hstep * e)))
          - np.asarray(jac(x, jnp.asarray(pv - hstep * e)))) / (2 * hstep)
    np.testing.assert_allclose(got, V @ dJ.T, rtol=1e-6, atol=1e-9)
