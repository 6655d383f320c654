"""Periodic-orbit branches (shooting, Floquet multipliers, LPC / PD / NS / BPC, switching) against
named independent references: closed-form normal forms, systems built so that the bifurcation is
known exactly, published values (Lorenz, Rössler), brute-force simulation with scipy, and the seed
wheelset checked by direct simulation of an independent numpy right-hand side.

Every branch is computed once per module (JAX compiles dominate the run time).
"""

import math
import warnings

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import curve_fit

import contin
from contin import InputError, Problem, Settings, Shooting, SpecialPoint

TWO_PI = 2 * math.pi


def nontrivial(mu):
    """The multipliers without the trivial one (the one closest to 1)."""
    mu = np.asarray(mu)
    return np.delete(mu, int(np.argmin(np.abs(mu - 1.0))))


def as_complex(pairs):
    return np.array([complex(re, im) for re, im in pairs])


def types(branch):
    return {sp.type for sp in branch.special_points}


# -- 1. Hopf normal form: r' = mu r + a r^3, theta' = omega + b r^2 (exact) ------------------

@pytest.fixture(scope="module")
def hopf_cycles():
    eq = contin.equilibria("hopf_normal_form", "mu", stop=1.0,
                           params={"a": -1.0, "b": 0.0, "omega": 1.0})
    return contin.cycles(eq.special("H", 1), stop=0.5)


def test_hopf_normal_form_cycles_radius_period_and_multiplier_are_exact(hopf_cycles):
    """a = −1, b = 0, ω = 1: the cycles are r = √μ with period 2π exactly; the radial rate on
    them is d/dr(μr − r³) = μ − 3r² = −2μ, so the nontrivial multiplier is exp(−2μ·2π).
    Tolerances: RK4 with the default 400 steps per period (local error ~h⁵, h = 2π/400)."""
    po = hopf_cycles
    mu = po.values
    assert po.status == "completed" and mu[-1] == pytest.approx(0.5)
    assert len(po) > 10 and np.all(mu > 0)
    # r² = μ to Newton's tolerance (1e-10 on u); the phase condition keeps x0 on the positive
    # x axis, where x is at its maximum
    np.testing.assert_allclose(po.x[:, 0] ** 2 + po.x[:, 1] ** 2, mu, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(po.amplitude[:, 0] ** 2, mu, rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(po.period, TWO_PI, rtol=1e-8)
    assert np.max(po.trivial_error) < 1e-10
    rest = np.array([nontrivial(m)[0] for m in po.multipliers])
    assert np.all(np.abs(rest.imag) < 1e-12)
    np.testing.assert_allclose(rest.real, np.exp(-2 * mu * TWO_PI), rtol=1e-7)
    # supercritical (l1 < 0): stable cycles, no bifurcation of cycles on the way
    assert np.all(po.stable) and np.all(po.n_unstable == 0)
    assert types(po) == {"EP"}


def test_hopf_normal_form_twist_sets_the_period():
    """Default parameters a = −0.5, b = 0.3, ω = 2: r² = −μ/a = 2μ, angular speed ω + b r², so the
    period is 2π/(ω + b r²) = 2π/(2 + 0.6 μ); radial multiplier exp(−2μ T) (rate μ + 3a r²)."""
    eq = contin.equilibria("hopf_normal_form", "mu", stop=1.0)
    po = contin.cycles(eq.special("H", 1), stop=0.5)
    mu = po.values
    r2 = 2 * mu
    T = TWO_PI / (2.0 + 0.3 * r2)
    np.testing.assert_allclose(po.x[:, 0] ** 2 + po.x[:, 1] ** 2, r2, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(po.period, T, rtol=1e-8)
    rest = np.array([nontrivial(m)[0] for m in po.multipliers])
    np.testing.assert_allclose(rest.real, np.exp(-2 * mu * T), rtol=1e-7)
    assert np.all(po.stable)


# -- 2. Bautin normal form: r' = beta1 r + beta2 r^3 − r^5: fold of cycles at −beta2²/4 -----------

@pytest.fixture(scope="module")
def bautin_cycles():
    eq = contin.equilibria("bautin", "beta1", stop=1.0)
    h = eq.special("H", 1)
    return h, contin.cycles(h, stop=-0.5, settings=Settings(max_steps=70))


def test_bautin_fold_of_cycles_is_exact(bautin_cycles):
    """β2 = 1: cycles r² = (β2 ∓ √(β2² + 4β1))/2 (period 2π) meet in an LPC at β1 = −β2²/4,
    r² = β2/2 (Kuznetsov, Elements of Applied Bifurcation Theory, §8.3). The inner cycle born at
    the subcritical Hopf is unstable, the outer one stable; multipliers exp(2π(β1 + 3β2r² − 5r⁴))."""
    h, po = bautin_cycles
    beta2 = 1.0
    assert h.data["hopf_type"] == "subcritical"
    assert h.data["l1"] == pytest.approx(2 * beta2, rel=1e-10)   # c1 = 2 beta2 (⟨q, q⟩ = 1)
    lpcs = po.special("LPC")
    assert len(lpcs) == 1 and lpcs[0].converged
    lpc = lpcs[0]
    assert lpc.params["beta1"] == pytest.approx(-beta2**2 / 4, rel=1e-6)
    r2_lpc = lpc.x[0] ** 2 + lpc.x[1] ** 2
    assert r2_lpc == pytest.approx(beta2 / 2, rel=1e-6)
    assert np.max(po.amplitude[lpc.index]) == pytest.approx(math.sqrt(beta2 / 2), rel=1e-6)
    assert lpc.data["period"] == pytest.approx(TWO_PI, rel=1e-8)
    assert not types(po) & {"PD", "NS", "BPC"}
    # both sheets of r²(β1), before and after the fold
    i = lpc.index
    b1 = po.values
    r2 = po.x[:, 0] ** 2 + po.x[:, 1] ** 2
    disc = np.sqrt(np.maximum(beta2**2 + 4 * b1, 0.0))
    np.testing.assert_allclose(r2[:i], (beta2 - disc[:i]) / 2, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(r2[i + 1:], (beta2 + disc[i + 1:]) / 2, rtol=1e-6)
    np.testing.assert_allclose(po.period, TWO_PI, rtol=1e-8)
    # unstable before the LPC, stable after
    assert np.all(po.n_unstable[:i] == 1)
    assert np.all(po.stable[i + 1:])
    rest = np.array([nontrivial(m)[0].real for m in po.multipliers])
    np.testing.assert_allclose(rest, np.exp(TWO_PI * (b1 + 3 * beta2 * r2 - 5 * r2**2)),
                               rtol=1e-6)


# -- 3. Lorenz: the subcritical Hopf at r = 470/19 and the homoclinic explosion ----------------

SIGMA, B_LORENZ, R_HOPF = 10.0, 8.0 / 3.0, 470.0 / 19.0
R_HOMOCLINIC = 13.926   # Sparrow, The Lorenz Equations (1982); Kaplan & Yorke (1979)


@pytest.fixture(scope="module")
def lorenz_cycles(lorenz_branches):
    _, switched = lorenz_branches
    h = switched.special("H", 1)
    # amplitude 0.3: the first orbit close enough to the Hopf point for the period comparison
    # (the default amplitude, from l1, moves r by 2e-3 relative and the period by 3e-3);
    # max_period 4: end where the period has grown to 4 times the first (the homoclinic orbit)
    po = contin.cycles(h, stop=13.0, shooting=Shooting(initial_amplitude=0.3, max_period=4.0))
    return h, po


def test_lorenz_cycles_born_at_the_subcritical_hopf(lorenz_cycles):
    """Kuznetsov §7 / Sparrow (1982): the Hopf of C± at r = σ(σ+b+3)/(σ−b−1) = 470/19 has
    ω² = b(σ + r) and is subcritical: the unstable (saddle) cycles exist for r below it and
    their period tends to 2π/ω as their amplitude tends to 0."""
    h, po = lorenz_cycles
    omega = math.sqrt(B_LORENZ * (SIGMA + R_HOPF))
    assert h.params["r"] == pytest.approx(R_HOPF, rel=1e-10)
    T_hopf = TWO_PI / omega
    assert po.period[0] == pytest.approx(T_hopf, rel=1e-3)
    # the period leaves 2π/ω as the amplitude grows: monotone along the first part of the branch
    first = slice(0, 20)
    assert np.all(np.diff(po.period[first]) > 0)
    amp = np.max(po.maximum - po.minimum, axis=1)
    assert np.all(np.diff(amp[first]) > 0)
    dev = np.abs(po.period[first] / T_hopf - 1)
    assert dev[0] < 0.1 * dev[-1]
    # subcritical: the branch goes to smaller r, and the cycles are saddles
    assert np.all(po.values < R_HOPF) and np.all(np.diff(po.values) < 0)
    assert np.all(po.n_unstable >= 1) and not np.any(po.stable)
    assert np.max(po.trivial_error) < 1e-5


def test_lorenz_cycles_end_at_the_homoclinic_orbit(lorenz_cycles):
    """The cycles end in the homoclinic explosion at r_h ≈ 13.926 (Sparrow 1982). The origin is a
    saddle with λu = (−(σ+1) + √((σ+1)² + 4σ(r−1)))/2 ≈ 7.13 and leading stable λs = −b; its
    saddle index ν = b/λu < 1, so the cycle's period grows like T ≈ A − ln(r − r_h)/|λs|
    = A − (3/8) ln(r − r_h). The fit of (A, slope, r_h) to the branch must give both."""
    _, po = lorenz_cycles
    # the period grows without bound: the branch ends "diverged" (issue 13: not "completed")
    assert po.status == contin.Status.DIVERGED and "homoclinic" in po.message
    assert po.period[-1] > 4.0 * po.period[0] * 0.99
    assert R_HOMOCLINIC < po.values[-1] < R_HOMOCLINIC + 0.1
    k = po.period > 1.6
    assert k.sum() >= 10
    law = lambda r, A, slope, rh: A - slope * np.log(r - rh)
    (A, slope, rh), _ = curve_fit(law, po.values[k], po.period[k], p0=[1.0, 0.3, 13.9])
    assert rh == pytest.approx(R_HOMOCLINIC, abs=2e-3)
    assert slope == pytest.approx(1.0 / B_LORENZ, rel=2e-2)
    assert np.max(np.abs(law(po.values[k], A, slope, rh) - po.period[k])) < 5e-3


def test_cycle_continuation_does_not_jump_onto_zero_period(lorenz_branches):
    _, switched = lorenz_branches
    po = contin.cycles(switched.special("H", 1), stop=14.0, shooting=Shooting(initial_amplitude=0.1))
    assert np.all(po.period > 0.6)
    assert po.status == "completed" and po.values[-1] == pytest.approx(14.0)


# -- 4. Rössler: period doubling and the switch onto the doubled orbit ---------------------------

A_ROSSLER = B_ROSSLER = 0.2
#: the first period doubling of the period-1 orbit and the one of the doubled orbit, located by
#: brute force (`poincare_pd_reference` below: scipy DOP853 rtol = atol = 1e-12, Poincaré map on
#: x = 0, finite-difference Jacobian, secant on multiplier + 1; ~25 s and ~60 s, not run here)
C_PD1, C_PD2 = 2.8324450318, 3.8373581658
T_PD1, T_PD2 = 5.7698200167, 11.5726888042   # the periods there (same computation)
#: ChaosBook, "Roessler's model" (http://cns.physics.gatech.edu/ChaosBook/extras/simon/
#: Roessler.html), a = b = 0.2, c = 5.7: the prime cycles "1" and "10"
T1_57, MU1_57 = 5.88108845586, -2.403953527
T2_57, MU2_57 = 11.7586260717, -3.512006980


def rossler_rhs(t, u, c):
    x, y, z = u
    return [-y - z, x + A_ROSSLER * y, B_ROSSLER + z * (x - c)]


def rossler_monodromy(x0, T, c):
    """Monodromy matrix by the variational equations with scipy (independent of contin)."""
    def rhs(t, w):
        x, y, z = w[:3]
        J = np.array([[0.0, -1.0, -1.0], [1.0, A_ROSSLER, 0.0], [z, 0.0, x - c]])
        return np.concatenate([rossler_rhs(t, w[:3], c), (J @ w[3:].reshape(3, 3)).ravel()])

    s = solve_ivp(rhs, (0.0, T), np.concatenate([x0, np.eye(3).ravel()]), method="DOP853",
                  rtol=1e-11, atol=1e-12)
    return s.y[:3, -1], s.y[3:, -1].reshape(3, 3)


def poincare_pd_reference(c_lo, c_hi, returns=1, seed_c=2.5):
    """Brute-force PD location (the reference C_PD1 / C_PD2): the fixed point of the ``returns``-th
    Poincaré return map to x = 0 (x decreasing) by Newton with a central-difference Jacobian,
    its multipliers, and a secant (regula falsi) on ``min multiplier + 1`` in c."""
    sec = lambda t, u, c: u[0]
    sec.direction = -1

    def ret(yz, c):
        T = 0.0
        for _ in range(returns):
            s = solve_ivp(rossler_rhs, (0, 50), [0.0, *yz], args=(c,), method="DOP853",
                          rtol=1e-12, atol=1e-12, events=sec)
            k = np.nonzero(s.t_events[0] > 1e-6)[0][0]
            yz, T = s.y_events[0][k][1:], T + s.t_events[0][k]
        return yz, T

    def fixed(yz, c):
        for _ in range(20):
            P, T = ret(yz, c)
            J = np.column_stack([(ret(yz + e, c)[0] - ret(yz - e, c)[0]) / 2e-6
                                 for e in 1e-6 * np.eye(2)])
            d = np.linalg.solve(J - np.eye(2), yz - P)
            yz = yz + d
            if np.max(np.abs(d)) < 1e-12:
                break
        return yz, T, np.linalg.eigvals(J)

    s = solve_ivp(rossler_rhs, (0, 300), [1, 1, 0], args=(seed_c,), method="DOP853",
                  rtol=1e-10, atol=1e-12, events=sec)
    state = {"yz": s.y_events[0][-1][1:]}

    def g(c):
        state["yz"], T, mu = fixed(state["yz"], c)
        return float(np.min(mu.real)) + 1.0, T

    lo, hi = c_lo, c_hi
    glo, ghi = g(lo)[0], g(hi)[0]
    for _ in range(40):
        c = (lo * ghi - hi * glo) / (ghi - glo)
        gc, T = g(c)
        if gc * glo > 0:
            lo, glo = c, gc
        else:
            hi, ghi = c, gc
        if abs(gc) < 1e-11:
            break
    return c, T


@pytest.fixture(scope="module")
def rossler_cycles():
    eq = contin.equilibria("rossler", "c", stop=0.3)
    po = contin.cycles(eq.special("H", 1), stop=5.7)
    doubled = contin.cycles(po.point("PD1"), stop=5.7)
    return eq, po, doubled


def test_rossler_hopf_is_at_the_fold_of_equilibria(rossler_cycles):
    """a = b: the equilibria fold at c = 2√(ab) = 0.4 where the trace a + x − c also vanishes
    (a fold–Hopf point, ω = √(2 − a²) = 1.4 exactly)."""
    eq, _, _ = rossler_cycles
    (lp,) = eq.special("LP")
    (h,) = eq.special("H")
    assert lp.params["c"] == pytest.approx(2 * math.sqrt(A_ROSSLER * B_ROSSLER), rel=1e-8)
    assert h.params["c"] == pytest.approx(0.4, rel=1e-8)
    assert h.data["omega"] == pytest.approx(math.sqrt(2 - A_ROSSLER**2), rel=1e-8)
    # at a fold–Hopf point A is singular: l1 is undefined and contin says so, not a number
    assert h.data["l1"] is None and h.data["hopf_type"] == "undetermined"
    assert "zero-Hopf" in h.data["reason"]


def test_rossler_period_doubling_against_brute_force_and_chaosbook(rossler_cycles):
    """PD1 of the period-1 orbit at the brute-force value C_PD1; the multiplier −1 there checked
    by an independent variational integration (scipy); beyond it, at c = 5.7, the orbit and its
    multiplier are ChaosBook's published cycle "1"."""
    _, po, _ = rossler_cycles
    pds = po.special("PD")
    assert len(pds) == 1 and pds[0].converged
    pd = pds[0]
    assert pd.params["c"] == pytest.approx(C_PD1, rel=1e-6)
    assert pd.data["period"] == pytest.approx(T_PD1, rel=1e-7)
    mu = as_complex(pd.data["multipliers"])
    assert np.min(np.abs(mu + 1)) < 1e-7
    # independent: the monodromy of contin's orbit at PD1, integrated by scipy
    x_end, M = rossler_monodromy(pd.x, pd.data["period"], pd.params["c"])
    assert np.max(np.abs(x_end - pd.x)) < 1e-6
    assert np.min(np.abs(np.linalg.eigvals(M) + 1)) < 1e-5
    # stable before the PD, one multiplier below −1 after
    i = pd.index
    assert np.all(po.stable[:i]) and np.all(po.n_unstable[i + 1:] == 1)
    assert not types(po) & {"LPC", "NS", "BPC"}
    # the published period-1 orbit at c = 5.7 (the stop value)
    assert po.values[-1] == pytest.approx(5.7, abs=1e-12)
    assert po.period[-1] == pytest.approx(T1_57, rel=1e-7)
    assert np.min(nontrivial(po.multipliers[-1]).real) == pytest.approx(MU1_57, rel=1e-5)
    assert np.max(po.trivial_error) < 1e-8


def test_rossler_switch_at_pd_onto_the_doubled_orbit(rossler_cycles):
    """At PD1 the new branch has twice the period, is a genuinely new orbit (its half-period map
    does not close, its multipliers are not those of the single orbit), period-doubles again at
    the brute-force value C_PD2, and at c = 5.7 it is ChaosBook's published cycle "10"."""
    _, po, doubled = rossler_cycles
    pd = po.point("PD1")
    T_pd = pd.data["period"]
    assert doubled.status == "completed"
    assert doubled.period[0] == pytest.approx(2 * T_pd, rel=1e-3)
    assert doubled.values[0] == pytest.approx(pd.params["c"], abs=0.05)
    # a new orbit: after half its period it is not back (the single orbit would be)
    k = 5
    x0, T, c = doubled.x[k], doubled.period[k], doubled.values[k]
    extent = np.max(doubled.maximum[k] - doubled.minimum[k])
    half = solve_ivp(rossler_rhs, (0, T / 2), x0, args=(c,), method="DOP853", rtol=1e-11,
                     atol=1e-12).y[:, -1]
    full = solve_ivp(rossler_rhs, (0, T), x0, args=(c,), method="DOP853", rtol=1e-11,
                     atol=1e-12).y[:, -1]
    assert np.max(np.abs(full - x0)) < 1e-6
    assert np.max(np.abs(half - x0)) > 1e-2 * extent
    # near the switch its nontrivial multiplier is ≈ (−1)² = +1, not −1
    assert np.min(np.abs(nontrivial(doubled.multipliers[0]) - 1.0)) < 0.1
    # the second period doubling
    pds = doubled.special("PD")
    assert len(pds) == 1 and pds[0].converged
    assert pds[0].params["c"] == pytest.approx(C_PD2, rel=1e-6)
    assert pds[0].data["period"] == pytest.approx(T_PD2, rel=1e-7)
    # the published period-2 orbit at c = 5.7, not the single orbit traversed twice
    assert doubled.values[-1] == pytest.approx(5.7, abs=1e-12)
    assert doubled.period[-1] == pytest.approx(T2_57, rel=1e-7)
    assert abs(doubled.period[-1] - 2 * T1_57) > 1e-3
    assert np.min(nontrivial(doubled.multipliers[-1]).real) == pytest.approx(MU2_57, rel=1e-5)
    assert np.max(doubled.trivial_error) < 1e-8


# -- 5, 6. Exactly known NS and BPC: a cycle with decoupled transverse dynamics --------------------

OMEGA2 = 0.7      # transverse frequency: theta = 2π·0.7 folded into [0, π] = 0.6π
MU_NS, MU_BPC = 0.5, 0.2


def transverse(x, p):
    """(x1, x2): a cycle r1² = mu + 1 with angular speed 1 (period 2π), born in a Hopf of the
    origin at mu = −1; (x3, x4): a focus with linear part (mu − MU_NS) ± i·OMEGA2 and cubic
    saturation; x5: a pitchfork (mu − MU_BPC) x5 − x5³ (Z2: x5 → −x5). On the cycle (x3..x5 = 0)
    the multipliers are 1, exp(−2(mu+1)2π), exp((mu − MU_NS ± i OMEGA2)2π), exp((mu − MU_BPC)2π):
    NS at mu = MU_NS, BPC at mu = MU_BPC exactly; the asymmetric cycles have x5 = ±√(mu − MU_BPC)."""
    mu = p["mu"]
    r1 = x[0] ** 2 + x[1] ** 2
    r2 = x[2] ** 2 + x[3] ** 2
    return jnp.array([
        (mu + 1) * x[0] - x[1] - x[0] * r1,
        x[0] + (mu + 1) * x[1] - x[1] * r1,
        (mu - MU_NS) * x[2] - OMEGA2 * x[3] - x[2] * r2,
        OMEGA2 * x[2] + (mu - MU_NS) * x[3] - x[3] * r2,
        (mu - MU_BPC) * x[4] - x[4] ** 3,
    ])


@pytest.fixture(scope="module")
def transverse_cycles():
    prob = Problem(transverse, x0=np.zeros(5), params={"mu": -2.0}, name="transverse_test",
                   symmetry=np.diag([1.0, 1.0, 1.0, 1.0, -1.0]))
    eq = contin.equilibria(prob, "mu", stop=-0.5)
    po = contin.cycles(eq.special("H", 1), stop=1.0)
    asym = contin.cycles(po.point("BPC1"), stop=1.0)
    return po, asym


def theta_exact():
    return abs(np.angle(np.exp(1j * TWO_PI * OMEGA2)))


def test_neimark_sacker_exact(transverse_cycles):
    """Reference: the construction (`transverse`): NS1 at mu = MU_NS exactly with
    theta = |arg exp(2πi·OMEGA2)| = 0.6π; no PD or LPC on the way."""
    po, _ = transverse_cycles
    np.testing.assert_allclose(po.period, TWO_PI, rtol=1e-8)
    # r1² = mu + 1 to the RK4 error of the strongly contracting radial direction (rate −2(mu+1))
    np.testing.assert_allclose(po.x[:, 0] ** 2 + po.x[:, 1] ** 2, po.values + 1, rtol=1e-7,
                               atol=1e-10)
    nss = po.special("NS")
    assert len(nss) == 1 and nss[0].converged
    ns = nss[0]
    assert ns.params["mu"] == pytest.approx(MU_NS, rel=1e-6)
    assert ns.data["theta"] == pytest.approx(theta_exact(), rel=1e-6)
    assert ns.data["theta"] == pytest.approx(0.6 * math.pi, rel=1e-6)
    mu = as_complex(ns.data["multipliers"])
    pair = mu[np.abs(mu.imag) > 1e-6]
    np.testing.assert_allclose(np.abs(pair), 1.0, atol=1e-7)
    # the transverse pair along the branch: exp((mu − MU_NS ± i OMEGA2) 2π)
    for m, mu_p in zip(po.multipliers[::5], po.values[::5]):
        z = m[np.argmin(np.abs(m - np.exp((mu_p - MU_NS + 1j * OMEGA2) * TWO_PI)))]
        assert abs(z - np.exp((mu_p - MU_NS + 1j * OMEGA2) * TWO_PI)) < 1e-7
    assert not types(po) & {"PD", "LPC"}
    assert np.all(po.n_unstable[po.values > MU_NS + 1e-6] == 3)


def test_branch_point_of_cycles_exact_and_switch(transverse_cycles):
    """Reference: the construction (`transverse`): BPC1 at mu = MU_BPC exactly (a multiplier
    exp((mu − MU_BPC)2π) crosses 1 with t_p ≠ 0, so not an LPC); the switched branch is the
    asymmetric cycle x5² = mu − MU_BPC with period 2π, and it crosses the same NS."""
    po, asym = transverse_cycles
    bpcs = po.special("BPC")
    assert len(bpcs) == 1
    bpc = bpcs[0]
    assert bpc.params["mu"] == pytest.approx(MU_BPC, rel=1e-6)   # (converged: see below)
    # the declared symmetry x5 -> -x5 holds on the cycle at the BPC (x5 = 0): the pitchfork of
    # cycles breaks it (Problem.symmetry)
    assert bpc.data["symmetric_cycle"] is True
    assert not types(po) & {"PD", "LPC"}
    # stable below the BPC, one real multiplier exp((mu − MU_BPC) 2π) above 1 after it
    assert np.all(po.stable[po.values < MU_BPC - 1e-6])
    above = (po.values > MU_BPC + 1e-6) & (po.values < MU_NS - 1e-6)
    assert np.all(po.n_unstable[above] == 1)
    # the asymmetric branch: x5 = ±√(mu − MU_BPC), period 2π, exactly
    assert asym.status == "completed" and asym.values[-1] == pytest.approx(1.0)
    mu = asym.values
    assert np.all(mu >= MU_BPC - 1e-9)
    x5 = asym.x[:, 4]
    assert np.all(np.sign(x5[1:]) == np.sign(x5[-1]))
    # x5² = mu − MU_BPC (squared: the root amplifies the 1e-9 error of the BPC location)
    np.testing.assert_allclose(x5**2, mu - MU_BPC, rtol=1e-7, atol=3e-9)  # BPC to 1e-8 rel
    np.testing.assert_allclose(asym.period, TWO_PI, rtol=1e-8)
    np.testing.assert_allclose(asym.x[:, 0] ** 2 + asym.x[:, 1] ** 2, mu + 1, rtol=1e-7,
                               atol=1e-10)
    # its x5 multiplier exp(−2(mu − MU_BPC)2π): stable in x5, and it meets the same NS
    for m, mu_p in zip(asym.multipliers[5::5], mu[5::5]):
        assert np.min(np.abs(m - np.exp(-2 * (mu_p - MU_BPC) * TWO_PI))) < 1e-7
    (ns,) = asym.special("NS")
    assert ns.params["mu"] == pytest.approx(MU_NS, rel=1e-6)
    assert ns.data["theta"] == pytest.approx(theta_exact(), rel=1e-6)
    assert not types(asym) & {"PD", "LPC", "BPC"}


def test_branch_point_of_cycles_is_reported_converged(transverse_cycles):
    po, _ = transverse_cycles
    bpc = po.special("BPC", 1)
    assert bpc.params["mu"] == pytest.approx(MU_BPC, rel=1e-8)
    assert bpc.converged


# -- 7. The seed wheelset: the hunting cycles and their fold, checked by direct simulation --------

@pytest.fixture(scope="module")
def wheelset_cycles(wheelset_branch):
    h = wheelset_branch.special("H", 1)
    return h, contin.cycles(h, stop=200.0, settings=Settings(max_steps=60))


def wheelset_rhs(t, x, v):
    """Aki's eq. (1) (problems/aki_wheelset.py docstring) in plain numpy, first-order form."""
    from contin.problems.aki_wheelset import PARAMS as P

    y, dy, psi, dpsi = x
    fy = (P["alpha_yyy"] * y**3 + P["alpha_yypsi"] * y**2 * psi + P["alpha_ypsipsi"] * y * psi**2
          + P["alpha_psipsipsi"] * psi**3)
    fpsi = (P["beta_yyy"] * y**3 + P["beta_yypsi"] * y**2 * psi + P["beta_ypsipsi"] * y * psi**2
            + P["beta_psipsipsi"] * psi**3)
    ddy = -(2 * P["f22"] / v * dy + 2 * P["ky"] * y - 2 * P["f22"] * psi + fy) / P["m"]
    ddpsi = -(2 * P["a"] ** 2 * P["f11"] / v * dpsi
              + 2 * P["f11"] * P["a"] * P["gamma"] / P["r0"] * y
              + 2 * P["kx"] * P["L"] ** 2 * psi + fpsi) / P["I"]
    return [dy, ddy, dpsi, ddpsi]


def test_wheelset_hunting_cycles_fold_below_the_hopf_speed(wheelset_cycles):
    """l1 > 0 (subcritical hunting): the small cycles are unstable and exist below the Hopf speed;
    they turn at a fold of cycles (v ≈ 219.7 m/s at the defaults) into the stable large hunting
    cycle, which then exists up to and beyond the Hopf speed."""
    h, po = wheelset_cycles
    v_h = h.params["v"]
    assert h.data["l1"] > 0
    lpcs = po.special("LPC")
    assert len(lpcs) == 1 and lpcs[0].converged
    lpc = lpcs[0]
    i = lpc.index
    assert lpc.params["v"] == pytest.approx(219.7, abs=0.5)
    assert np.all(po.values[: i + 1] < v_h)
    assert np.all(po.n_unstable[:i] == 1) and not np.any(po.stable[:i])
    assert np.all(po.stable[i + 1:])
    # amplitude grows through the fold: the stable cycle is the large one
    assert np.all(np.diff(po.amplitude[:, 0]) > 0)
    np.testing.assert_allclose(po.period[0], TWO_PI / h.data["omega"], rtol=2e-2)
    assert np.max(po.trivial_error) < 1e-6
    assert not types(po) & {"PD", "NS", "BPC"}


def test_wheelset_fold_of_cycles_by_direct_simulation(wheelset_cycles):
    """Independent check (scipy DOP853 on the numpy RHS above): started on the stable large cycle
    of the branch near v_LPC + 2 m/s, a trajectory keeps hunting at v_LPC + 2 and dies out at
    v_LPC − 2 (no cycle below the fold, the equilibrium is stable there)."""
    _, po = wheelset_cycles
    lpc = po.special("LPC", 1)
    v_lpc = lpc.params["v"]
    k = np.nonzero(po.stable & (np.arange(len(po)) > lpc.index))[0]
    j = k[np.argmin(np.abs(po.values[k] - (v_lpc + 2.0)))]
    x0 = po.x[j]
    y0 = po.amplitude[j, 0]
    t = np.linspace(0.0, 3.0, 3001)
    late = t >= 2.5

    def late_amplitude(v):
        s = solve_ivp(wheelset_rhs, (0.0, 3.0), x0, args=(v,), method="DOP853", rtol=1e-8,
                      atol=1e-12, t_eval=t)
        assert s.success
        return np.max(np.abs(s.y[0][late]))

    assert late_amplitude(v_lpc + 2.0) > 0.9 * y0
    assert late_amplitude(v_lpc - 2.0) < 1e-3 * y0


# -- 8. Bad input ---------------------------------------------------------------------------------

def test_cycles_refuse_points_they_cannot_start_from(hopf_cycles, bautin_cycles):
    """EP / LPC labels, a branch instead of a point, H or PD on the wrong kind of branch, bad
    stop values: InputError naming what is accepted."""
    h, bautin = bautin_cycles
    eq = contin.equilibria("bautin", "beta1", stop=1.0)
    for sp in (eq.point("EP1"), bautin.point("LPC1"), hopf_cycles.point("EP1")):
        with pytest.raises(InputError, match=r"H \(Hopf\).*PD or BPC"):
            contin.cycles(sp, stop=-0.5)
    with pytest.raises(InputError, match="special point"):
        contin.cycles(eq, stop=-0.5)
    # the right type on the wrong kind of branch
    fake_pd = SpecialPoint("PD", "PD1", h.index, dict(h.params), h.x, {"period": TWO_PI},
                           branch_kind="equilibria", param="beta1", problem=h.problem)
    with pytest.raises(InputError, match="not on a cycle branch"):
        contin.cycles(fake_pd, stop=-0.5)
    fake_h = SpecialPoint("H", "H9", 0, dict(h.params), h.x, {}, branch_kind="cycles",
                          param="beta1", problem=h.problem)
    with pytest.raises(InputError, match="not on an equilibrium branch"):
        contin.cycles(fake_h, stop=-0.5)
    with pytest.raises(InputError, match="finite"):
        contin.cycles(h, stop=float("nan"))
    with pytest.raises(InputError, match="equals the start"):
        contin.cycles(h, stop=0.0)


def test_switching_needs_the_dense_path(rossler_cycles):
    _, po, _ = rossler_cycles
    with pytest.raises(InputError, match="dense"):
        contin.cycles(po.point("PD1"), stop=5.7, shooting=Shooting(linear="gmres"))


def test_hopf_with_zero_frequency_is_refused():
    """A point labelled H where the Jacobian is a nilpotent Jordan block (the Bogdanov–Takens
    normal form x' = y, y' = β1 + β2 x + x² + x y at β1 = β2 = 0): ω = 0, no cycle to start."""
    bt = Problem(lambda x, p: jnp.array([x[1], p["b1"] + p["b2"] * x[0] + x[0] ** 2
                                         + x[0] * x[1]]),
                 x0=[0.0, 0.0], params={"b1": 0.0, "b2": 0.0}, name="bt_test")
    sp = SpecialPoint("H", "H1", 0, {"b1": 0.0, "b2": 0.0}, np.zeros(2), {},
                      branch_kind="equilibria", param="b2", problem=bt)
    with pytest.raises(InputError, match="ω = 0 ≈ 0"):
        contin.cycles(sp, stop=1.0)


if __name__ == "__main__":  # regenerate the brute-force references C_PD1, C_PD2 (~1.5 min)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        print("PD1", poincare_pd_reference(2.8, 2.86, returns=1, seed_c=2.5))
        print("PD2", poincare_pd_reference(3.8, 3.87, returns=2, seed_c=3.5))


def test_switching_at_pd_keeps_the_orbit_method_of_the_branch():
    """Without ``method=``, the doubled branch uses the parent branch's method, doubled
    (Shooting(steps=600) -> 1200 steps), not the default Shooting(); the PD it starts from is
    still the brute-force one."""
    from contin.orbits import method_from_settings

    eq = contin.equilibria("rossler", "c", stop=0.3)
    po = contin.cycles(eq.special("H", 1), stop=3.0, method=contin.Shooting(steps=600))
    pd = po.point("PD1")
    assert pd.params["c"] == pytest.approx(C_PD1, rel=1e-6)
    doubled = contin.cycles(pd, stop=3.0, settings=contin.Settings(max_steps=4))
    m = method_from_settings(doubled.settings)
    assert isinstance(m, contin.Shooting) and m.steps == 1200
    assert doubled.period[0] == pytest.approx(2 * pd.data["period"], rel=1e-3)
