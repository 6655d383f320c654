"""Collocation on switching surfaces (contin/orbits/collocation_surfaces.py and the crossings of
contin.Collocation): the polynomial and its crossings against closed forms, the layout's
hysteresis, and the dead-band Hopf normal form, whose cycle grazes the walls exactly at
mu = eta², continued past the grazing point on a mesh whose pieces end at the crossings and
checked against shooting (which steps exactly onto the surfaces; marked slow: about 90 s)."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

import contin
from contin.orbits import collocation_mesh as cm
from contin.orbits import collocation_surfaces as cs
from contin.orbits import method_from_settings


def _circle(ntst=40, ncol=4):
    tau = np.linspace(0.0, 1.0, ntst + 1)
    s = cm.node_positions(tau, ncol)
    X = np.stack([np.cos(2 * math.pi * s), np.sin(2 * math.pi * s)], axis=1)
    return X, tau, ncol


def test_polynomial_values_and_derivatives_match_the_circle():
    X, tau, ncol = _circle()
    s = np.linspace(0.0, 1.0, 97)
    x, dx = cs.evaluate(X, tau, ncol, s)
    np.testing.assert_allclose(x[:, 0], np.cos(2 * math.pi * s), atol=1e-8)
    np.testing.assert_allclose(dx[:, 1], 2 * math.pi * np.cos(2 * math.pi * s), atol=1e-5)


def test_crossings_of_the_circle_are_located_on_the_polynomial():
    """x = cos 2πs crosses 1/2 at s = 1/6 and 5/6, y = sin 2πs crosses 1/2 at 1/12 and 5/12."""
    X, tau, ncol = _circle()
    gfun = lambda P: np.stack([P[:, 0] - 0.5, P[:, 1] - 0.5], axis=1)
    found = cs.crossings_of(X, tau, ncol, gfun)
    assert [j for _, j in found] == [1, 0, 1, 0]
    np.testing.assert_allclose([s for s, _ in found], [1 / 12, 1 / 6, 5 / 12, 5 / 6], atol=1e-9)
    roots = cs.refined_roots(X, tau, ncol, gfun, [0.17, 0.83], [0, 0])
    np.testing.assert_allclose(roots, [1 / 6, 5 / 6], atol=1e-9)


def test_short_excursions_enter_and_leave_the_layout_with_hysteresis():
    short = 0.5 * (cs.LEAVE + cs.ENTER)               # between the two thresholds
    a = [(0.1, 0), (0.1 + short, 0), (0.6, 1), (0.7, 1)]
    # a new pair closer than ENTER: not yet in the layout
    assert cs.wanted(a, []) == [(0.6, 1), (0.7, 1)]
    # the same pair held by the layout stays until it is shorter than LEAVE
    assert cs.wanted(a, a) == a
    b = [(0.1, 0), (0.1 + 0.5 * cs.LEAVE, 0), (0.6, 1), (0.7, 1)]
    assert cs.wanted(b, b) == [(0.6, 1), (0.7, 1)]
    assert cs.same_layout(a, list(reversed(a))) and not cs.same_layout(a[:2], a)
    # a pair about to vanish at a tangency leaves even with another surface's crossing between
    c = [(0.1, 0), (0.1 + 0.2 * cs.LEAVE, 1), (0.1 + 0.5 * cs.LEAVE, 0), (0.6, 1)]
    assert cs.wanted(c, c) == [(0.1 + 0.2 * cs.LEAVE, 1), (0.6, 1)]


def test_crossings_of_different_surfaces_about_to_pass_each_other_hold_one_mesh_point():
    """Two crossings of different surfaces closer than NEAR_ENTER: the layout takes only the one
    it already holds (else the first); held ones part only below NEAR_LEAVE; the rest stay."""
    gap = 0.5 * (cs.NEAR_LEAVE + cs.NEAR_ENTER)
    a = [(0.2, 0), (0.2 + gap, 1), (0.5, 0), (0.8, 1)]
    assert cs.wanted(a, []) == [(0.2, 0), (0.5, 0), (0.8, 1)]
    assert cs.wanted(a, [(0.2 + gap, 1), (0.5, 0), (0.8, 1)]) == [(0.2 + gap, 1), (0.5, 0),
                                                                  (0.8, 1)]
    assert cs.wanted(a, a) == a                          # held: kept down to NEAR_LEAVE
    b = [(0.2, 0), (0.2 + 0.5 * cs.NEAR_LEAVE, 1), (0.5, 0), (0.8, 1)]
    assert cs.wanted(b, b) == [(0.2, 0), (0.5, 0), (0.8, 1)]
    # the quick test on grid values that change sign in the held order 0, 1, 0, 1 sees it too
    G = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    assert cs.unchanged(G, a) and not cs.unchanged(G, b)


def test_kinks_measure_the_jump_of_the_field_s_derivative():
    """On the circle, f = (cos-like smooth part, max(y - 1/2, 0)): the second component kinks
    where y crosses 1/2 (s = 1/12, 5/12), its slope jumping by 2π cos(π/6), and nothing kinks
    where x crosses 1/2; each state is scaled by the range of f over the nodes."""
    X, tau, ncol = _circle()
    gfun = lambda P: np.stack([P[:, 0] - 0.5, P[:, 1] - 0.5], axis=1)
    fv = lambda P: np.stack([P[:, 0], np.maximum(P[:, 1] - 0.5, 0.0)], axis=1)
    found = cs.crossings_of(X, tau, ncol, gfun)
    k = cs.kinks(X, tau, ncol, fv, found)
    scale = np.ptp(fv(X)[:, 1])
    expect = [2 * math.pi * math.cos(math.pi / 6) / scale if j == 1 else 0.0 for _, j in found]
    np.testing.assert_allclose(k, expect, rtol=1e-5, atol=1e-4)
    # of two crossings closer than NEAR_ENTER the milder kink leaves the layout, held or not
    gap = 0.5 * (cs.NEAR_LEAVE + cs.NEAR_ENTER)
    a = [(0.2, 0), (0.2 + gap, 1), (0.5, 0), (0.8, 1)]
    assert cs.wanted(a, [], [5.0, 1.0, 5.0, 1.0]) == [(0.2, 0), (0.5, 0), (0.8, 1)]
    assert cs.wanted(a, [], [1.0, 5.0, 1.0, 5.0]) == [(0.2 + gap, 1), (0.5, 0), (0.8, 1)]


def test_bad_crossings_are_input_errors():
    for bad in (((1, 0),), ((0, 0), (0, 1)), ((0, 0), (40, 0)), (("a", 0),), ((0, -1),)):
        with pytest.raises(contin.InputError):
            contin.Collocation(ntst=40, crossings=bad)
    with pytest.raises(contin.InputError, match="switching surfaces"):
        contin.Collocation(ntst=40, crossings=((0, 0),)).compiled(
            contin.load_problem("hopf_normal_form"), "gmres")


def test_layouts_with_as_many_crossings_share_one_compilation():
    """The crossings' mesh indices are traced: a second layout with as many crossings reuses the
    compiled functions, and its residual is that of a system built on its crossings."""
    from contin.orbits import collocation_linear as lin

    prob = contin.load_problem("hopf_deadband")
    n, ntst, ncol = prob.n, 12, 4
    a = contin.Collocation(ntst=ntst, ncol=ncol, crossings=((0, 0), (5, 0)))
    b = contin.Collocation(ntst=ntst, ncol=ncol, crossings=((0, 0), (8, 0)))
    fa, fb = a.compiled(prob, "gmres"), b.compiled(prob, "gmres")
    assert fa is fb
    rng = np.random.default_rng(3)
    pvec = prob.param_vector()
    y = np.r_[rng.normal(size=b.nodes * n), 6.0, 0.4]
    u = jnp.asarray(np.r_[y, 0.3])
    args = {"p": jnp.asarray(pvec), "k": 0, **b.reference_args(fb, y, pvec, n)}
    static = lin.System(prob.f, n, ntst, ncol, prob.g_or_none, b.crossings)
    np.testing.assert_allclose(np.asarray(fb["residual"](u, args)),
                               np.asarray(static.residual(u, {**args, "mesh": jnp.asarray(b.tau)})),
                               rtol=1e-13, atol=1e-13)
    # and it differs from the first layout's (the marks do reach the residual)
    args_a = {**args, "mesh": a._mesh_traced}
    assert not np.allclose(np.asarray(fa["residual"](u, args_a)), np.asarray(fb["residual"](u, args)))


@pytest.fixture(scope="module")
def deadband():
    eq = contin.equilibria("hopf_deadband", "mu", stop=1.0)
    h = eq.special("H", 1)
    po = contin.cycles(h, stop=0.6, method=contin.Collocation(ntst=40))
    ref = contin.cycles(h, stop=0.6, method=contin.Shooting(steps=1600))
    return h, po, ref


@pytest.mark.slow
def test_deadband_grazing_is_at_mu_eta_squared(deadband):
    _, po, ref = deadband
    assert po.status == "completed" and po.values[-1] == pytest.approx(0.6, abs=1e-12)
    (gr,) = po.special("GR")
    assert gr.data["surface"] == "wall" and gr.converged
    assert gr.params["mu"] == pytest.approx(0.25, abs=1e-10)          # eta² exactly
    # before the grazing the cycle is the normal form's circle of radius sqrt(mu)
    i = gr.index
    np.testing.assert_allclose(po.period[:i], 2 * math.pi, atol=1e-9)
    np.testing.assert_allclose(po.amplitude[:i, 0], np.sqrt(po.values[:i]), rtol=1e-8)
    # past it the mesh has a piece per crossing: two walls, each crossed in and out
    method = method_from_settings(po.settings)
    assert method.crossings is not None and len(method.crossings) == 4
    assert po.u.shape[1] == method.size(2) + 1
    assert np.all(np.isnan(po.u[0, method.size(2) - 2:]))   # the first layout had no crossings
    assert np.max(po.trivial_error) < 1e-5


@pytest.mark.slow
def test_deadband_cycles_past_grazing_match_shooting(deadband):
    _, po, ref = deadband
    from scipy.interpolate import CubicSpline

    # the period along the branch past the grazing point, against exact-event shooting
    # interpolated (cubic spline; mu increases along both branches) at the same mu
    assert np.all(np.diff(ref.values) > 0) and np.all(np.diff(po.values) > 0)
    past = po.values > 0.26
    T_ref = CubicSpline(ref.values, ref.period)(po.values[past])
    np.testing.assert_allclose(po.period[past], T_ref, rtol=2e-6)
    assert po.period[-1] == pytest.approx(ref.period[-1], rel=1e-6)
    assert po.amplitude[-1] == pytest.approx(ref.amplitude[-1], rel=1e-6)
    mu_po = np.sort(np.abs(po.multipliers[-1]))
    mu_ref = np.sort(np.abs(ref.multipliers[-1]))
    np.testing.assert_allclose(mu_po, mu_ref, rtol=1e-5, atol=1e-7)


@pytest.mark.slow
def test_deadband_branch_resumes_on_its_last_layout(deadband, tmp_path):
    h, _, ref = deadband
    part = contin.cycles(h, stop=0.6, method=contin.Collocation(ntst=40),
                         settings=contin.Settings(max_steps=120))
    assert part.status == "max_steps" and part.values[-1] > 0.25
    path = tmp_path / "po.h5"
    part.save(path)
    back = contin.load(path)
    assert method_from_settings(back.settings) == method_from_settings(part.settings)
    po = contin.cycles(None, 0.6, resume=str(path))
    assert po.status == "completed" and po.values[-1] == pytest.approx(0.6, abs=1e-12)
    assert po.period[-1] == pytest.approx(ref.period[-1], rel=1e-6)
