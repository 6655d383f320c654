"""Integration through switching surfaces and grazing, against independent references.

* the dead-band oscillator (``problems/hopf_deadband.py``) integrated through its walls keeps
  RK4's fourth order (ignoring the walls drops it to about one), against scipy's DOP853 at 1e-12;
* the adaptive solver's crossing times against scipy's event location;
* the monodromy matrix of an orbit that crosses the walls: JVPs of the flow against central finite
  differences of the same flow, and against finite differences of scipy's solution;
* the grazing point of the Hopf normal form with a dead-band spring lies exactly where the cycle's
  radius √μ equals the dead band η: μ = η².
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import contin
from contin.integrate import flow, order_estimate, solve, trajectory
from contin.problem import load_problem

ETA, K = 0.5, 1.0
ARGS = jnp.array([0.5, 1.0, K, ETA])  # mu, omega, k, eta (the problem's parameter order)
X0 = jnp.array([0.7, 0.0])
T_END = 6.0


@pytest.fixture(scope="module")
def deadband():
    return load_problem("hopf_deadband").with_params(k=K, eta=ETA)


def _numpy_field(x, mu=0.5, omega=1.0, k=K, eta=ETA):
    """The same field written with numpy: the independent reference for scipy."""
    r2 = x[0] ** 2 + x[1] ** 2
    dz = x[0] - eta if x[0] > eta else (x[0] + eta if x[0] < -eta else 0.0)
    return np.array([mu * x[0] - omega * x[1] - x[0] * r2,
                     omega * x[0] + mu * x[1] - x[1] * r2 - k * dz])


def _walls():
    return [lambda t, x: x[0] - ETA, lambda t, x: x[0] + ETA]


def _reference(x0, t_end=T_END, events=None):
    return solve_ivp(lambda t, x: _numpy_field(x), (0, t_end), np.asarray(x0, float),
                     method="DOP853", rtol=1e-13, atol=1e-14, events=events)


def test_problem_declares_the_walls(deadband):
    assert deadband.surface_names == ("wall",)
    g = np.asarray(deadband.g(jnp.array([0.8, 0.0]), jnp.asarray(deadband.param_vector())))
    assert g == pytest.approx([0.3])


def test_fixed_step_through_walls_keeps_fourth_order(deadband):
    ref = _reference(X0).y[:, -1]
    steps = [100, 200, 400, 800]
    with_s, without = [], []
    for n in steps:
        with_s.append(np.abs(np.asarray(flow(deadband.f, X0, T_END, ARGS, n, "rk4",
                                             deadband.g)) - ref).max())
        without.append(np.abs(np.asarray(flow(deadband.f, X0, T_END, ARGS, n, "rk4"))
                              - ref).max())
    assert order_estimate(with_s, steps) > 3.7
    assert order_estimate(without, steps) < 2.5
    assert with_s[-1] < 1e-9 < without[-1]


def test_crossings_are_recorded_with_time_state_and_direction(deadband):
    ref = _reference(X0, events=_walls())
    xs, rec = trajectory(deadband.f, X0, T_END, ARGS, 800, "rk4", deadband.g, crossings=True)
    surf = np.asarray(rec.surface)
    rows, slots = np.nonzero(surf >= 0)
    h = T_END / 800
    times = rows * h + np.asarray(rec.dt)[rows, slots]
    expected = np.sort(np.concatenate(ref.t_events))
    assert times == pytest.approx(expected, abs=1e-8)
    states = np.asarray(rec.x)[rows, slots]
    assert np.abs(np.abs(states[:, 0]) - ETA).max() < 1e-12  # exactly on the walls
    # directions: |x| - eta decreases when x leaves the wall +eta downwards or -eta upwards
    dirs = np.asarray(rec.direction)[rows, slots]
    vx = np.array([_numpy_field(s)[0] for s in states])
    assert np.all(dirs == np.sign(np.sign(states[:, 0]) * vx))


def test_adaptive_solver_steps_onto_the_walls(deadband):
    ref = _reference(X0, events=_walls())
    sol = solve(deadband.f, X0, T_END, ARGS, rtol=1e-11, atol=1e-13, surfaces=deadband.g,
                max_crossings=8)
    n = int(sol.n_crossings)
    expected = np.sort(np.concatenate(ref.t_events))
    assert n == expected.size
    assert np.asarray(sol.crossings.dt)[:n] == pytest.approx(expected, abs=1e-9)
    assert np.abs(np.abs(np.asarray(sol.crossings.x)[:n, 0]) - ETA).max() < 1e-12
    assert np.abs(np.asarray(sol.x) - ref.y[:, -1]).max() < 1e-9


@pytest.mark.slow
def test_monodromy_across_wall_crossings_matches_finite_differences(deadband):
    """An orbit of the cycle branch beyond grazing (μ = 0.5 > η²): four wall crossings a period."""
    eq = contin.equilibria(deadband, "mu", stop=0.3)
    po = contin.cycles(eq.special("H", 1), stop=0.5, settings={"ds_max": 0.05})
    assert po.values[-1] == pytest.approx(0.5)
    x0, T = po.x[-1], float(po.period[-1])
    pv = jnp.asarray(deadband.with_params(mu=0.5).param_vector())
    F = jax.jit(lambda x: flow(deadband.f, x, T, pv, 800, "rk4", deadband.g))
    M = np.asarray(jax.jacfwd(F)(jnp.asarray(x0)))
    h = 1e-6
    M_fd = np.stack([(np.asarray(F(jnp.asarray(x0 + h * e))) - np.asarray(F(jnp.asarray(x0 - h * e))))
                     / (2 * h) for e in np.eye(2)], axis=1)
    assert np.abs(M - M_fd).max() < 1e-7  # the exact derivative of the discrete flow
    # ... and of the true flow (scipy, independent), far better than ignoring the walls
    end = lambda x: solve_ivp(lambda t, y: _numpy_field(y), (0, T), x, method="DOP853",
                              rtol=1e-13, atol=1e-14).y[:, -1]
    hr = 1e-5
    M_ref = np.stack([(end(x0 + hr * e) - end(x0 - hr * e)) / (2 * hr) for e in np.eye(2)], axis=1)
    F_plain = jax.jit(lambda x: flow(deadband.f, x, T, pv, 800, "rk4"))
    M_plain = np.asarray(jax.jacfwd(F_plain)(jnp.asarray(x0)))
    err, err_plain = np.abs(M - M_ref).max(), np.abs(M_plain - M_ref).max()
    assert err < 1e-6
    assert err_plain > 20 * err
    # the trivial multiplier is 1 and the other one is the exp of the divergence integral
    mu = np.sort(np.abs(np.linalg.eigvals(M)))
    assert mu[1] == pytest.approx(1.0, abs=1e-7)
    xs = np.asarray(trajectory(deadband.f, jnp.asarray(x0), T, pv, 4000, "rk4", deadband.g))
    div = np.array([np.trace(np.asarray(jax.jacfwd(deadband.f)(jnp.asarray(x), pv)))
                    for x in xs[:-1]])
    assert mu[0] == pytest.approx(math.exp(div.mean() * T), rel=1e-3)
    n_cross = np.sum(np.asarray(trajectory(deadband.f, jnp.asarray(x0), T, pv, 800, "rk4",
                                           deadband.g, crossings=True)[1].surface) >= 0)
    assert n_cross == 4


def test_grazing_point_where_the_cycle_radius_equals_the_dead_band(deadband):
    eq = contin.equilibria(deadband, "mu", stop=0.5)
    po = contin.cycles(eq.special("H", 1), stop=0.4, settings={"ds_max": 0.02})
    gr = po.special("GR")
    assert len(gr) == 1
    assert gr[0].params["mu"] == pytest.approx(ETA**2, abs=1e-6)
    assert gr[0].data["surface"] == "wall" and gr[0].data["extreme"] == "max"
    assert gr[0].converged
    # inside the dead band the cycle is the normal form's circle; beyond it the walls act
    inside = po.values < ETA**2 - 1e-3
    assert po.amplitude[inside, 0] == pytest.approx(np.sqrt(po.values[inside]), rel=1e-6)
    outside = po.values > ETA**2 + 1e-2
    assert np.all(np.abs(po.amplitude[outside, 0] - np.sqrt(po.values[outside])) > 1e-4)
    assert po.status == "completed" and po.values[-1] == pytest.approx(0.4)


# -- a field only once differentiable at the Hopf point ---------------------------------------

@pytest.mark.parametrize("s", [-1.0, 1.0])
def test_l1_undefined_and_hopf_type_from_the_cycle_branch(s):
    """z' = (μ + i) z + s|z|z: the cycles are circles of radius −μ/s (exact), on the side μ > 0
    (stable, supercritical) for s = −1 and μ < 0 (unstable, subcritical) for s = +1."""
    p = load_problem("hopf_abs").with_params(s=s, mu=0.5 * s)
    # the Jacobian at |z| = 0 is exact (the safe norm): the linear part, no NaN
    J = np.asarray(jax.jacfwd(p.f)(jnp.zeros(2), jnp.asarray(p.param_vector())))
    assert J == pytest.approx(np.array([[0.5 * s, -1.0], [1.0, 0.5 * s]]))
    eq = contin.equilibria(p, "mu", stop=-0.5 * s)
    h = eq.special("H", 1)
    assert h.params["mu"] == pytest.approx(0.0, abs=1e-12)
    assert h.data["l1"] is None and h.data["c1"] is None
    assert "not three times differentiable" in h.data["reason"]
    po = contin.cycles(h, stop=-0.3 * s)
    start = po.special_points[0].data
    assert start["hopf_type"] == ("supercritical" if s < 0 else "subcritical")
    assert start["first_cycles_stable"] == (s < 0)
    assert po.amplitude[:, 0] == pytest.approx(-po.values / s, rel=1e-7)
    assert np.all(po.stable == (s < 0))


def test_smooth_hopf_keeps_its_l1():
    """The finite-difference smoothness probe does not flag a smooth field (l1 = 2a/ω exactly)."""
    p = load_problem("hopf_normal_form")
    h = contin.equilibria(p, "mu", stop=1.0).special("H", 1)
    assert h.data["l1"] == pytest.approx(2 * p.params["a"] / p.params["omega"], rel=1e-10)


def test_cycle_branch_stops_where_the_model_is_not_defined():
    """A problem with state bounds (like the bogie's contact table): the branch of cycles ends
    with a message naming the bound instead of extrapolating (radius √mu reaches 0.6 at 0.36)."""
    from contin import Problem

    base = load_problem("hopf_normal_form").with_params(a=-1.0, b=0.0, omega=1.0)
    p = Problem(base.vector_field, x0=[0.0, 0.0], params=base.params, state=("x", "y"),
                name="bounded_hopf", bounds={"x": (-0.6, 0.6)},
                bounds_note="the table covers |x| <= 0.6")
    eq = contin.equilibria(p, "mu", stop=1.0)
    po = contin.cycles(eq.special("H", 1), stop=1.0, settings={"ds_max": 0.02})
    assert po.status == "bound"
    assert "the table covers |x| <= 0.6" in po.message and "x reaches" in po.message
    r = float(np.max(po.amplitude[:, 0]))
    assert 0.58 < r <= 0.6 and po.values[-1] < 0.37
