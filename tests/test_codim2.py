"""Hopf curves in two parameters: l1 along the curve, GH points with l2, the end of the wheelset's
Hopf curve where the critical speed grows without bound."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import contin
from contin import InputError, Problem

M, I, F11, F22, A, R0, GAMMA, KY, L, ALPHA = (1400.0, 915.0, 1e7, 1e7, 0.7465, 0.4575, 0.15,
                                              5e6, 1.0, 1e11)


def jac(v, kx):
    """Aki's eq. (1) linearised at x = 0, by hand."""
    return np.array([
        [0, 1, 0, 0],
        [-2 * KY / M, -2 * F22 / (v * M), 2 * F22 / M, 0],
        [0, 0, 0, 1],
        [-2 * F11 * A * GAMMA / (R0 * I), 0, -2 * kx * L**2 / I, -2 * A**2 * F11 / (v * I)]])


def hopf_speed(kx, lo=20.0, hi=5000.0):
    g = lambda v: np.max(np.linalg.eigvals(jac(v, kx)).real)
    vs = np.geomspace(lo, hi, 300)
    i = int(np.argmax([g(v) > 0 for v in vs]))
    return brentq(g, vs[i - 1], vs[i], xtol=1e-13, rtol=1e-15)


def hopf_vectors(Aj):
    """A q = iωq, Aᵀ p = −iωp with ⟨q, q⟩ = 1, ⟨p, q⟩ = 1 (docs/lyapunov-coefficient.md), by
    numpy."""
    lam, V = np.linalg.eig(Aj)
    i = int(np.argmax(lam.imag * (np.abs(lam.real) < 1e-6)))
    q = V[:, i] / np.linalg.norm(V[:, i])
    lt, W = np.linalg.eig(Aj.T)
    p = W[:, int(np.argmin(np.abs(lt + 1j * lam[i].imag)))]
    return q, p / np.conj(np.vdot(p, q))


def re_c1(kx):
    """Re c1 at the Hopf point by Kuznetsov's formula in numpy. The field is odd (B = 0) and its
    only cubic term is −α y³/m in the dy equation: C(u, v, w) = −6α/m u_y v_y w_y e_dy."""
    v = hopf_speed(kx)
    Aj = jac(v, kx)
    q, p = hopf_vectors(Aj)
    C = np.zeros(4, complex)
    C[1] = -6 * ALPHA / M * q[0] * q[0] * np.conj(q[0])
    return 0.5 * np.vdot(p, C).real


@pytest.fixture(scope="module")
def wheelset_h(wheelset_branch):
    return wheelset_branch.special("H", 1)


def test_wheelset_gh_against_l1_on_a_grid(wheelset_h):
    """GH: the k_x where l1 changes sign, by a scalar root finder on an independent l1(k_x)."""
    hc = contin.hopf_curve(wheelset_h, "kx", stop=1e6)
    assert hc.status == "completed" and hc.param_values[-1, 1] == pytest.approx(1e6)
    (gh,) = hc.special("GH")
    grid = np.geomspace(1e6, 1e7, 12)
    vals = [re_c1(k) for k in grid]
    j = int(np.argmax(np.sign(vals[:-1]) != np.sign(vals[1:])))
    kx_gh = brentq(re_c1, grid[j], grid[j + 1], xtol=1e-6, rtol=1e-12)
    assert gh.converged and gh.params["kx"] == pytest.approx(kx_gh, rel=1e-6)
    assert gh.params["v"] == pytest.approx(hopf_speed(kx_gh), rel=1e-6)
    assert gh.data["l2"] is not None and math.isfinite(gh.data["l2"])
    # l1 along the curve: subcritical above the GH, supercritical below, equal to the grid values
    kx, l1 = hc.param_values[:, 1], hc.l1
    assert np.all(l1[kx > kx_gh * 1.001] > 0) and np.all(l1[kx < kx_gh * 0.999] < 0)
    k = len(kx) // 2
    assert hc.re_c1[k] == pytest.approx(re_c1(kx[k]), rel=1e-6)
    df = hc.to_dataframe()
    assert {"v", "kx", "omega", "l1"} <= set(df.columns)


def test_wheelset_hopf_curve_ends_where_the_critical_speed_diverges(wheelset_h):
    """Near k_x ≈ 1.129e7 N/m the creep damping (∝ 1/v) cannot destabilise any more: the Hopf
    speed grows without bound. Reference: the k_x root of max Re λ at v = 1e7 m/s."""
    hc = contin.hopf_curve(wheelset_h, "kx", stop=1e9)
    ep = hc.special_points[-1]
    assert ep.type == "EP" and "grows without bound" in ep.data["reason"]
    g = lambda kx: np.max(np.linalg.eigvals(jac(1e7, kx)).real)
    kx_lim = brentq(g, 1.0e7, 1.2e7, xtol=1e-3)
    assert ep.data["limit"] == pytest.approx(kx_lim, rel=1e-6)
    assert hc.special("GH") == []
    assert np.all(np.diff(hc.param_values[:, 0]) > 0)  # v increases monotonically to the end


def bautin_conjugated():
    """The Bautin normal form (problems/bautin.py) seen through the near-identity change
    x = y + (0.7 y1², −0.4 y1 y2): l1 and l2 are invariant (the linear part is unchanged)."""
    base = contin.load_problem("bautin")

    def g(y, p):
        h = y + jnp.array([0.7 * y[0] ** 2, -0.4 * y[0] * y[1]])
        Dh = jnp.array([[1 + 1.4 * y[0], 0.0], [-0.4 * y[1], 1 - 0.4 * y[0]]])
        return jnp.linalg.solve(Dh, base.vector_field(h, p))

    return Problem(g, x0=[0.0, 0.0], params=base.params, name="bautin_conjugated")


@pytest.mark.parametrize("prob", ["bautin", bautin_conjugated()], ids=["normal_form", "conjugated"])
def test_second_lyapunov_coefficient_on_the_bautin_normal_form(prob):
    """r' = β1 r + β2 r³ − r⁵: with |x|² = 2|z|², Re c1 = 2β2 and Re c2 = −4 (ω = 1), so the
    Hopf curve β1 = 0 has its GH at β2 = 0 with l2 = −4 exactly."""
    eq = contin.equilibria(prob, "beta1", stop=1.0)
    h = eq.special("H", 1)
    assert h.data["l1"] == pytest.approx(2.0, rel=1e-9)          # beta2 = 1
    hc = contin.hopf_curve(h, "beta2", stop=-1.0)
    (gh,) = hc.special("GH")
    assert gh.params["beta2"] == pytest.approx(0.0, abs=1e-9)
    assert gh.params["beta1"] == pytest.approx(0.0, abs=1e-9)
    assert gh.data["l2"] == pytest.approx(-4.0, rel=1e-8)
    assert np.allclose(hc.l1, 2 * hc.param_values[:, 1], atol=1e-8)


def test_hopf_curve_bad_input(wheelset_h, wheelset_branch):
    with pytest.raises(InputError, match="must differ from the first"):
        contin.hopf_curve(wheelset_h, "v", stop=100.0)
    with pytest.raises(InputError, match="unknown parameter 'kxx'"):
        contin.hopf_curve(wheelset_h, "kxx", stop=1e9)
    with pytest.raises(InputError, match="includes zero or negatives"):
        contin.hopf_curve(wheelset_h, "kx", stop=-1e6, log=True)
    with pytest.raises(InputError, match="must be an H special point"):
        contin.hopf_curve(wheelset_branch.special_points[0], "kx", stop=1e9)


# -- fold curves: AUTO's demo `ab` (Uppal, Ray & Poore 1974) ------------------------------------

def ab_fold_x2(k, sign):
    """Folds of the ab model: with x1 = k x2, k = (1 + β)/B, dD/dx2 = 0 gives k x2² − x2 + 1 = 0."""
    return (1 + sign * math.sqrt(1 - 4 * k)) / (2 * k)


def ab_bt_B(beta=2.0):
    """B at the Bogdanov–Takens point: on the fold (upper root) the trace of the Jacobian
    [[−1 − x1/(1−x1), x1], [−B x1/(1−x1), −(1+β) + B x1]] (steady state used) vanishes."""
    def trace(B):
        k = (1 + beta) / B
        x2 = ab_fold_x2(k, -1.0)
        x1 = k * x2
        return -1 - x1 / (1 - x1) - (1 + beta) + B * x1
    return brentq(trace, 4 * (1 + beta) + 1e-9, 40.0, xtol=1e-14)   # above the cusp B = 4(1 + β)


def test_ab_fold_curve_cusp_and_bogdanov_takens():
    """AUTO-07p demo `ab` (B = 14, β = 2 at the start): the fold curve in (D, B) has a cusp at
    B = 4(1 + β) = 12 exactly (the two roots of k x2² − x2 + 1 = 0 merge at k = 1/4) and a BT point
    where the trace vanishes on the fold (scalar root solve)."""
    eq = contin.equilibria("ab", "D", stop=0.15)
    lp = eq.special("LP", 1)
    fc = contin.fold_curve(lp, "B", stop=5.0)
    (cp,) = fc.special("CP")
    assert cp.params["B"] == pytest.approx(12.0, rel=1e-8)
    assert cp.params["D"] == pytest.approx(math.exp(-2.0), rel=1e-8)   # x2 = 2, x1 = 1/2
    k = 0.25
    x2 = ab_fold_x2(k, 1.0)
    assert cp.x[1] == pytest.approx(x2, rel=1e-7) and cp.x[0] == pytest.approx(k * x2, rel=1e-7)
    (bt,) = fc.special("BT")
    assert bt.params["B"] == pytest.approx(ab_bt_B(), rel=1e-7)
    # every point is a fold of the exact steady-state curve
    D, B = fc.param_values[:, 0], fc.param_values[:, 1]
    x1, x2s = fc.x[:, 0], fc.x[:, 1]
    assert np.allclose(x1, 3.0 * x2s / B, rtol=1e-9)
    assert np.allclose(D, x1 * np.exp(-x2s) / (1 - x1), rtol=1e-8)
    assert np.allclose(3.0 / B * x2s**2 - x2s + 1, 0.0, atol=1e-8)


# -- LPC curves: the nonlinear critical speed across k_x ------------------------------------------

@pytest.fixture(scope="module")
def wheelset_lpc(wheelset_h):
    po = contin.cycles(wheelset_h, stop=200.0, settings=contin.Settings(max_steps=50))
    return po.special("LPC", 1)


def test_lpc_curve_agrees_with_one_parameter_folds(wheelset_lpc):
    """Each point of the LPC curve is a fold of the cycle branch at its k_x: compare with the LPC
    located on a one-parameter cycle branch computed from scratch at k_x = 8e6."""
    lc = contin.lpc_curve(wheelset_lpc, "kx", stop=8e6)
    assert lc.status == "completed" and lc.param_values[-1, 1] == pytest.approx(8e6)
    eq = contin.equilibria("aki_wheelset", "v", stop=400.0, params={"kx": 8e6})
    po = contin.cycles(eq.special("H", 1), stop=150.0, settings=contin.Settings(max_steps=60))
    lpc = po.special("LPC", 1)
    assert lc.param_values[-1, 0] == pytest.approx(lpc.params["v"], rel=1e-7)
    assert lc.period[-1] == pytest.approx(lpc.data["period"], rel=1e-6)
    # below the linear critical speed at every k_x (subcritical side)
    for v_lpc, kx in lc.param_values[::6]:
        assert v_lpc < hopf_speed(kx)


def test_lpc_curve_ends_at_the_gh_point(wheelset_lpc, wheelset_h):
    lc = contin.lpc_curve(wheelset_lpc, "kx", stop=5e6)
    ep = lc.special_points[-1]
    assert lc.status == "completed" and "generalised Hopf" in ep.data["reason"]
    (gh,) = contin.hopf_curve(wheelset_h, "kx", stop=1e6).special("GH")
    # the end lies within a few percent of the GH, where the fold meets the Hopf curve
    assert ep.params["kx"] == pytest.approx(gh.params["kx"], rel=0.03)
    assert ep.params["v"] == pytest.approx(gh.params["v"], rel=0.03)


# -- the normal-form amplitude against shooting ----------------------------------------------------

@pytest.mark.parametrize("kx", [1e6, 1e7], ids=["supercritical", "subcritical"])
def test_cycle_amplitude_approaches_the_normal_form_prediction(kx):
    """Near a Hopf point x − x* ≈ 2 Re(z q), |z|² = −Re λ'(v_H) (v − v_H) / Re c1: the amplitude
    of y is 2 |q_y| |z|. Re λ' = Re⟨p, J_v q⟩ with J_v written by hand; q, p from numpy; c1 from
    the independent numpy formula above. Shooting amplitudes must approach it as v → v_H."""
    eq = contin.equilibria("aki_wheelset", "v", stop=400.0, params={"kx": kx})
    h = eq.special("H", 1)
    v_h = hopf_speed(kx)
    Aj = jac(v_h, kx)
    q, p = hopf_vectors(Aj)
    Jv = np.zeros((4, 4))
    Jv[1, 1] = 2 * F22 / (v_h**2 * M)
    Jv[3, 3] = 2 * A**2 * F11 / (v_h**2 * I)
    alpha = np.vdot(p, Jv @ q).real
    c1 = re_c1(kx)
    po = contin.cycles(h, stop=v_h + (60.0 if c1 < 0 else -60.0),
                       settings=contin.Settings(max_steps=25, ds_max=2.0))
    dv = po.values - v_h
    predicted = 2 * abs(q[0]) * np.sqrt(np.clip(-alpha * dv / c1, 0, None))
    rel = np.abs(po.amplitude[:, 0] / predicted - 1)
    near = np.abs(dv) < 0.01 * v_h
    assert near.sum() >= 2 and np.all(rel[near] < 0.01)
    order = np.argsort(np.abs(dv))
    assert rel[order[0]] < rel[order[-1]]   # the agreement improves towards the Hopf point


def test_ab_hopf_curve_ends_at_the_bogdanov_takens_point():
    """The Hopf curve of AUTO's demo `ab` in (D, B) runs into ω = 0: it must stop there, at the
    BT point that the fold curve has too (scalar root solve above), after the GH point."""
    eq = contin.equilibria("ab", "D", stop=0.15)
    hc = contin.hopf_curve(eq.special("H", 1), "B", stop=3.0)
    ep = hc.special_points[-1]
    assert hc.status == "completed" and "Bogdanov–Takens" in ep.data["reason"]
    (bt,) = hc.special("BT")
    assert bt.params["B"] == pytest.approx(ab_bt_B(), rel=1e-6)
    assert len(hc.special("GH")) == 1 and np.all(hc.omega > -1e-12)
    assert bt.index == len(hc) - 1


def test_bogdanov_takens_refinement_is_not_reused_across_curves():
    """Two Hopf curves of `ab` on one problem object (the compiled BT system is cached per
    problem): the second, at β = 2.5, must find its own BT point, not the first's at β = 2."""
    eq2 = contin.equilibria("ab", "D", stop=0.15)
    contin.hopf_curve(eq2.special("H", 1), "B", stop=3.0)
    p25 = eq2.problem.with_params(beta=2.5)          # shares the compiled functions' cache
    eq25 = contin.equilibria(p25, "D", stop=0.15)
    hc = contin.hopf_curve(eq25.special("H", 1), "B", stop=30.0)   # its BT is above B = 14
    (bt,) = hc.special("BT")
    assert bt.converged
    assert bt.params["B"] == pytest.approx(ab_bt_B(2.5), rel=1e-6)
    assert abs(ab_bt_B(2.5) - ab_bt_B()) > 0.1       # the two BT points are far apart


def test_lpc_curve_born_at_the_gh_point(wheelset_h, wheelset_lpc):
    """Started from the GH point itself, the LPC curve reaches k_x = 1e7 at the fold of cycles
    located on the one-parameter cycle branch there."""
    gh = contin.hopf_curve(wheelset_h, "kx", stop=1e6).special("GH", 1)
    assert gh.varying == ["v", "kx"]
    lc = contin.lpc_curve(gh, "kx", stop=1e7)
    assert lc.status == "completed" and "near GH1" in lc.special_points[0].data["reason"]
    assert lc.param_values[0, 1] == pytest.approx(gh.params["kx"], rel=0.05)
    assert lc.param_values[-1, 0] == pytest.approx(wheelset_lpc.params["v"], rel=1e-7)


def test_rossler_hopf_curve_has_its_zero_hopf_point_at_a_equal_b():
    """Rössler (problems/rossler.py): the equilibria fold at c = 2√(ab), where the trace a + x − c
    of the Jacobian (x = c/2) vanishes iff a = b; so with a = 0.2 the Hopf curve in (c, b) passes
    a zero-Hopf point at b = 0.2, c = 0.4 exactly, with ω = √(2 − a²)."""
    eq = contin.equilibria("rossler", "c", stop=0.3, params={"b": 0.3})
    hc = contin.hopf_curve(eq.special("H", 1), "b", stop=0.1)
    zh = hc.special("ZH", 1)
    assert zh.params["b"] == pytest.approx(0.2, rel=1e-8)
    assert zh.params["c"] == pytest.approx(0.4, rel=1e-8)
    assert zh.data["omega"] == pytest.approx(math.sqrt(2 - 0.2**2), rel=1e-8)
