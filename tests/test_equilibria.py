"""Equilibrium branches: LP, H, BP against exact or independently computed values, branch
switching, neutral saddles, and what bad input gets."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import contin
from contin import InputError, NumericalError, Problem, Settings

# -- the seed wheelset: Hopf location against an independent eigenvalue root -----------------

M, I, F11, F22, A, R0, GAMMA, KY, L = 1400.0, 915.0, 1e7, 1e7, 0.7465, 0.4575, 0.15, 5e6, 1.0


def wheelset_jacobian(v, kx):
    """Linearisation of Aki's eq. (1) at x = 0, written out by hand (no autodiff)."""
    return np.array([
        [0, 1, 0, 0],
        [-2 * KY / M, -2 * F22 / (v * M), 2 * F22 / M, 0],
        [0, 0, 0, 1],
        [-2 * F11 * A * GAMMA / (R0 * I), 0, -2 * kx * L**2 / I, -2 * A**2 * F11 / (v * I)],
    ])


def critical_speed(kx, lo=20.0, hi=400.0):
    """Hopf speed by a scalar root finder on the largest real part of the eigenvalues."""
    g = lambda v: np.max(np.linalg.eigvals(wheelset_jacobian(v, kx)).real)
    vs = np.linspace(lo, hi, 400)
    i = int(np.argmax([g(v) > 0 for v in vs]))
    v_h = brentq(g, vs[i - 1], vs[i], xtol=1e-14, rtol=1e-15, maxiter=200)
    lam = np.linalg.eigvals(wheelset_jacobian(v_h, kx))
    return v_h, float(np.max(np.abs(lam[np.argsort(np.abs(lam.real))[:2]].imag)))


def test_wheelset_one_hopf_at_the_eigenvalue_crossing(wheelset_branch):
    hs = wheelset_branch.special("H")
    assert len(hs) == 1
    h = hs[0]
    v_h, omega = critical_speed(1e7)
    assert h.converged
    assert h.params["v"] == pytest.approx(v_h, rel=1e-9)
    assert h.data["omega"] == pytest.approx(omega, rel=1e-9)
    assert h.data["l1"] > 0 and h.data["hopf_type"] == "subcritical"
    assert h.data["l1"] == pytest.approx(h.data["c1"][0] / h.data["omega"], rel=1e-12)
    # stability: stable before the Hopf, unstable after
    v = wheelset_branch.values
    assert np.all(wheelset_branch.stable[v < v_h - 1e-6])
    assert not np.any(wheelset_branch.stable[v > v_h + 1e-6])


def test_wheelset_soft_primary_stiffness_gives_a_supercritical_hopf():
    eq = contin.equilibria("aki_wheelset", "v", stop=400.0, params={"kx": 1e6})
    (h,) = eq.special("H")
    v_h, omega = critical_speed(1e6)
    assert h.params["v"] == pytest.approx(v_h, rel=1e-9)
    assert h.data["omega"] == pytest.approx(omega, rel=1e-9)
    assert h.data["l1"] < 0 and h.data["hopf_type"] == "supercritical"


# -- Lorenz: pitchfork at r = 1, Hopf at r = 470/19 -------------------------------------------

def test_lorenz_branch_point_and_switch(lorenz_branches):
    origin, switched = lorenz_branches
    (bp,) = origin.special("BP")
    assert bp.converged and bp.params["r"] == pytest.approx(1.0, abs=1e-10)
    assert np.allclose(bp.x, 0.0, atol=1e-12)
    assert origin.special("H") == [] and origin.special("LP") == []
    # points of the switched branch are the exact C± equilibria
    b = 8.0 / 3.0
    r, X = switched.values, switched.x
    assert np.all(r >= 1.0 - 1e-12)
    assert np.allclose(X[:, 0] ** 2, b * (r - 1.0), atol=1e-9)
    assert np.allclose(X[:, 0], X[:, 1], atol=1e-9)
    assert np.allclose(X[:, 2], r - 1.0, atol=1e-9)
    assert abs(X[-1, 0]) > 1.0  # it really left the origin


def test_lorenz_hopf(lorenz_branches):
    _, switched = lorenz_branches
    (h,) = switched.special("H")
    sigma, b = 10.0, 8.0 / 3.0
    r_h = sigma * (sigma + b + 3) / (sigma - b - 1)  # = 470/19
    assert h.converged and h.params["r"] == pytest.approx(r_h, rel=1e-10)
    assert h.data["omega"] == pytest.approx(math.sqrt(b * (sigma + r_h)), rel=1e-10)
    assert h.data["hopf_type"] == "subcritical"
    r = switched.values
    inside = (r > 1.0 + 1e-3) & (r < r_h - 1e-6)
    assert np.all(switched.stable[inside]) and not np.any(switched.stable[r > r_h + 1e-6])


# -- pitchfork and transcritical: exact branch points and switching ----------------------------

def test_pitchfork_switch_lands_on_the_exact_branch():
    triv = contin.equilibria("pitchfork", "mu", stop=1.0)
    (bp,) = triv.special("BP")
    assert bp.params["mu"] == pytest.approx(0.0, abs=1e-10)
    new = contin.equilibria("pitchfork", "mu", stop=1.0, start=bp)
    mu, X = new.values, new.x
    assert new.status == "completed" and mu[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(X[:, 0] ** 2, mu, atol=1e-9)   # x = ±sqrt(mu)
    assert np.allclose(X[:, 1], mu, atol=1e-9)        # y = x² = mu
    assert np.all(new.stable[1:])                      # supercritical pitchfork: stable branch
    assert new.special("BP") == [] and new.special("LP") == []


def transcritical_problem():
    return Problem(lambda x, p: jnp.array([p["mu"] * x[0] - x[0] ** 2]), x0=[0.0],
                   params={"mu": -1.0}, name="transcritical")


def test_transcritical_switch_uses_the_branching_equation():
    prob = transcritical_problem()
    triv = contin.equilibria(prob, "mu", stop=1.0)
    (bp,) = triv.special("BP")
    assert bp.params["mu"] == pytest.approx(0.0, abs=1e-10)
    new = contin.equilibria(prob, "mu", stop=1.0, start=bp)
    assert np.allclose(new.x[:, 0], new.values, atol=1e-10)      # x = mu
    assert new.values[-1] == pytest.approx(1.0)
    # exchange of stability: x = mu is stable for mu > 0, the trivial branch unstable
    assert np.all(new.stable[new.values > 1e-6])
    assert not np.any(triv.stable[triv.values > 1e-6])


# -- neutral saddles are not Hopf points --------------------------------------------------------

def neutral_saddle_problem():
    def f(x, p):
        mu = p["mu"]
        r2 = x[2] ** 2 + x[3] ** 2
        return jnp.array([
            x[0],                                   # eigenvalue 1
            mu * x[1],                              # eigenvalue mu: neutral saddle at mu = -1
            (mu + 0.5) * x[2] - x[3] - x[2] * r2,   # Hopf at mu = -0.5
            x[2] + (mu + 0.5) * x[3] - x[3] * r2,
        ])

    return Problem(f, x0=[0.0] * 4, params={"mu": -2.0}, name="neutral_saddle")


def test_neutral_saddle_is_not_reported_as_hopf():
    eq = contin.equilibria(neutral_saddle_problem(), "mu", stop=-0.25)
    hs = eq.special("H")
    assert len(hs) == 1
    assert hs[0].params["mu"] == pytest.approx(-0.5, abs=1e-10)
    assert hs[0].data["omega"] == pytest.approx(1.0, rel=1e-10)
    # the Hopf normal form x' = ... - x r² gives c1 = -2 (see problems/hopf_normal_form.py)
    assert hs[0].data["c1"][0] == pytest.approx(-2.0, rel=1e-10)


# -- bad input and failures -------------------------------------------------------------------

def test_unknown_parameter():
    with pytest.raises(InputError, match="unknown parameter 'vv'.*parameters are"):
        contin.equilibria("aki_wheelset", "vv", stop=400.0)
    with pytest.raises(InputError, match="unknown parameter 'kxx'"):
        contin.equilibria("aki_wheelset", "v", stop=400.0, params={"kxx": 1.0})


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "abc"])
def test_non_finite_or_malformed_parameters(bad):
    with pytest.raises(InputError, match="kx"):
        contin.equilibria("aki_wheelset", "v", stop=400.0, params={"kx": bad})


def test_unknown_problem():
    with pytest.raises(InputError, match="unknown problem 'nosuch'.*aki_wheelset"):
        contin.equilibria("nosuch", "v", stop=1.0)


def test_start_point_that_is_not_an_equilibrium():
    # x' = mu - x² has no equilibrium for mu < 0: Newton must fail and say so, with the residual
    with pytest.raises(NumericalError, match=r"not an equilibrium: \|f\(x0\)\|_inf = 1\.0"):
        contin.equilibria("fold", "mu", stop=1.0, params={"mu": -1.0}, start=[0.0, 0.0])


def test_stop_equal_or_already_passed():
    with pytest.raises(InputError, match="equals the start value"):
        contin.equilibria("lorenz", "r", stop=0.5)
    with pytest.raises(InputError, match="already passed"):
        contin.equilibria("lorenz", "r", stop=0.2, settings=Settings(direction=+1))
    with pytest.raises(InputError, match="stop value must be finite"):
        contin.equilibria("lorenz", "r", stop=float("nan"))


def test_repeated_newton_failure_ends_with_EP_and_converged_points_only():
    # the vector field is NaN beyond mu = 1: the corrector fails there, the step shrinks to
    # ds_min, and the branch ends with an EP saying so; every stored point is converged
    prob = Problem(lambda x, p: jnp.array([x[0] - jnp.sqrt(1.0 - p["mu"])]), x0=[1.0],
                   params={"mu": 0.0}, name="sqrt_wall")
    eq = contin.equilibria(prob, "mu", stop=2.0, settings=Settings(ds_min=1e-6))
    assert eq.status == "newton_failed"
    assert "Newton's method failed" in eq.message and "ds_min" in eq.message
    ep = eq.special_points[-1]
    assert ep.type == "EP" and not ep.converged and "failed" in ep.data["reason"]
    x, mu = eq.x[:, 0], eq.values
    assert np.all(mu < 1.0)
    assert np.allclose(mu, 1.0 - x**2, atol=1e-10)   # (x as a function of mu is ill-conditioned)
    assert mu[-1] > 0.99  # it got as close to the wall as the step control allows


def test_branch_leaving_the_state_range_fails_clearly():
    prob = Problem(lambda x, p: jnp.array([p["mu"] * x[0] - 1.0]), x0=[1.0],
                   params={"mu": 1.0}, name="hyperbola")
    eq = contin.equilibria(prob, "mu", stop=-1.0, settings=Settings(x_bound=50.0))
    assert eq.status == "diverged" and "left the state range" in eq.message
    assert np.allclose(eq.x[:, 0] * eq.values, 1.0, atol=1e-9)


def test_settings_are_validated():
    with pytest.raises(InputError, match="ds must be a positive"):
        Settings(ds=-1.0)
    with pytest.raises(InputError, match="direction"):
        Settings(direction=2)
    with pytest.raises(InputError, match="ds_min <= ds <= ds_max"):
        contin.equilibria("lorenz", "r", stop=30.0, settings=Settings(ds=1.0, ds_max=0.1))


# -- partial branches: written as they grow, resumed where they stopped ---------------------

def test_checkpoint_and_resume_lose_nothing(tmp_path, lorenz_branches):
    """A run cut short (here by max_steps) leaves its points in the file; resuming from the file
    gives the same special points as an uninterrupted run."""
    origin, switched = lorenz_branches
    bp = origin.point("BP1")
    path = tmp_path / "partial.h5"
    part = contin.equilibria("lorenz", "r", stop=30.0, start=bp, output=str(path),
                             checkpoint_seconds=0.0, settings=Settings(max_steps=15))
    saved = contin.load(path)
    assert len(saved) == len(part) == 15 and saved.special("H") == []
    full = contin.equilibria("lorenz", "r", stop=30.0, resume=str(path))
    assert full.values[-1] == pytest.approx(30.0)
    assert np.array_equal(full.x[:14], part.x[:14])         # the old points are kept as they were
    (h,) = full.special("H")
    assert h.params["r"] == pytest.approx(470 / 19, rel=1e-10)
    assert [sp.type for sp in full.special_points] == ["EP", "H", "EP"]
    assert np.all(np.diff(full.values[1:]) > 0)                # no duplicated or repeated points
    # the statistics count the whole branch: both runs' corrector calls, every point
    assert full.stats["points"] == len(full)
    assert full.stats["corrector_calls"] >= part.stats["corrector_calls"] + len(full) - 14
    with pytest.raises(InputError, match="nothing to resume"):
        contin.equilibria("lorenz", "r", stop=30.0, resume=full)
    with pytest.raises(InputError, match="cannot resume"):
        contin.equilibria("lorenz", "sigma", stop=30.0, resume=full)


def test_side_of_a_pitchfork_is_chosen_by_direction(lorenz_branches):
    origin, switched = lorenz_branches
    assert np.all(switched.x[1:, 0] > 0)          # default: the C+ half (x > 0)
    minus = contin.equilibria("lorenz", "r", stop=5.0, start=origin.point("BP1"),
                              settings=Settings(direction=-1))
    assert np.all(minus.x[1:, 0] < 0) and minus.values[-1] == pytest.approx(5.0)


def test_rightmost_eigenvalues_by_arnoldi_find_the_same_hopf(wheelset_branch):
    """The large-system path (a few rightmost eigenvalues by ARPACK) agrees with the dense one."""
    few = contin.equilibria("brusselator", "B", stop=3.0, eigenvalues="all")
    # a 2-state problem has no room for Arnoldi; use a 12-state chain of uncoupled Brusselators
    def chain(x, p):
        u, v = x[0::2], x[1::2]
        A, B = p["A"], p["B"] + jnp.arange(6) * 0.5
        du = A - (B + 1) * u + u**2 * v
        dv = B * u - u**2 * v
        return jnp.stack([du, dv], axis=1).ravel()
    prob = Problem(chain, x0=np.tile([1.0, 1.0], 6), params={"A": 1.0, "B": -1.0}, name="chain")
    dense = contin.equilibria(prob, "B", stop=2.5, eigenvalues="all")
    # the k rightmost eigenvalues must include the crossing pair: at most 3 unstable pairs + 1
    arnoldi = contin.equilibria(prob, "B", stop=1.25, eigenvalues=8)
    hd = [h.params["B"] for h in dense.special("H")]
    ha = [h.params["B"] for h in arnoldi.special("H")]
    # cell i has its Hopf at B + 0.5 i = 1 + A² = 2  ->  B = 2, 1.5, 1, 0.5, 0, -0.5
    assert hd == pytest.approx([-0.5, 0.0, 0.5, 1.0, 1.5, 2.0], abs=1e-9)
    assert ha == pytest.approx(hd[:4], abs=1e-9)
    assert arnoldi.eigenvalues.shape[1] == 8
    assert few.special("H", 1).params["B"] == pytest.approx(2.0, abs=1e-9)


def test_rightmost_eigenvalues_of_a_diffusion_spectrum():
    """The 1-D Brusselator (problems/brusselator_1d.py, 400 states): its rightmost eigenvalues are
    a cluster 3e-3 apart at one end of a spectrum 400 wide, and every other one belongs to a mode
    antisymmetric about the middle (orthogonal to a constant start vector). Shift-invert Arnoldi
    must give the same 12 rightmost as dense eigvals, before and after the first Hopf point."""
    import jax

    from contin.curves.equilibrium import _rightmost
    from problems import brusselator_1d as b1

    N = 200
    for B in (1.9, b1.hopf(N)[0], 2.1):
        prob = b1.make(N=N, B=B)
        pv = jnp.asarray(prob.param_vector())
        A = np.asarray(jax.jacfwd(lambda x: prob.f(x, pv))(jnp.asarray(b1.homogeneous(N, 1.0, B))))
        dense = np.linalg.eigvals(A)
        dense = dense[np.lexsort((-dense.imag, -dense.real))][:12]
        np.testing.assert_allclose(_rightmost(A, 12), dense, atol=1e-10)
