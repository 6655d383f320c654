"""Normal-form coefficients (Hopf ``c1``/``l1``, fold ``a``) checked against independent references.

Every reference here is computed without contin's normal-form code (``contin/normal_forms.py``):

* closed forms (the Hopf normal form, the fold normal form and a linearly transformed copy of it);
* the Guckenheimer–Holmes planar formula (G&H 1983, eq. (3.4.11)) with derivatives written out by
  hand in numpy, in the real coordinates ``w = (Re z, Im z)`` of contin's normalisation;
* a hand-coded numpy evaluation of Kuznetsov's formula (Lorenz) and the reference value of
  docs/lyapunov-coefficient.md;
* the dynamics: the averaged amplitude equation ``|z|' = Re(c1)|z|³ + O(|z|⁵)`` measured on
  trajectories integrated by scipy (the wheelset of ``problems/aki_wheelset.py``).

Conventions (docs/lyapunov-coefficient.md): ``A q = iωq``, ``Aᵀp = −iωp``,
``⟨q, q⟩ = 1``, ``⟨p, q⟩ = 1`` with ``⟨u, v⟩ = ū·v``; ``x − x* ≈ z q + z̄ q̄``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import contin


# --------------------------------------------------------------------------------------------
# helpers (numpy only)
# --------------------------------------------------------------------------------------------
def critical_pair(J):
    """The eigenvalue with positive imaginary part closest to the imaginary axis, and ω."""
    lam = np.linalg.eigvals(J)
    up = lam[lam.imag > 0]
    z = up[np.argmin(np.abs(up.real))]
    return z, float(z.imag)


def hopf_eigenvectors(J, omega, phase=0.0):
    """``q`` (``Jq = iωq``, ``|q| = 1``, multiplied by ``e^{i phase}``) and ``p`` (``Jᵀp = −iωp``,
    ``⟨p, q⟩ = 1``), both from ``numpy.linalg.eig``."""
    lam, V = np.linalg.eig(J)
    q = V[:, np.argmin(np.abs(lam - 1j * omega))]
    q = np.exp(1j * phase) * q / np.linalg.norm(q)
    lt, W = np.linalg.eig(J.T)
    p = W[:, np.argmin(np.abs(lt + 1j * omega))]
    p = p / np.conj(np.vdot(p, q))
    assert abs(np.vdot(q, q) - 1) < 1e-12 and abs(np.vdot(p, q) - 1) < 1e-12
    return q, p


def gh_planar_a(J, H, T):
    """Guckenheimer & Holmes (1983), eq. (3.4.11), in contin's normalisation.

    ``J``, ``H[k,i,j]``, ``T[k,i,j,l]``: first, second and third derivatives of a planar field at
    its Hopf point. With ``q`` a unit eigenvector for ``+iω`` (an arbitrary phase: ``a`` must not
    depend on it) and ``P = [2 Re q, −2 Im q]`` one has ``x − x* = P w`` for ``w = (Re z, Im z)``,
    and ``w' = P⁻¹ f(x* + P w)`` is in G&H's canonical form ``u' = −ωv + f``, ``v' = ωu + g``.
    """
    _, omega = critical_pair(J)
    q, _ = hopf_eigenvectors(J, omega, phase=0.9)
    P = np.column_stack([2 * q.real, -2 * q.imag])
    Pinv = np.linalg.inv(P)
    np.testing.assert_allclose(Pinv @ J @ P, [[0.0, -omega], [omega, 0.0]],
                               atol=1e-12 * max(1.0, omega))
    G2 = np.einsum("km,mij,ia,jb->kab", Pinv, H, P, P)
    G3 = np.einsum("km,mijl,ia,jb,lc->kabc", Pinv, T, P, P, P)
    f, g, u, v = 0, 1, 0, 1
    fuu, fuv, fvv = G2[f, u, u], G2[f, u, v], G2[f, v, v]
    guu, guv, gvv = G2[g, u, u], G2[g, u, v], G2[g, v, v]
    fuuu, fuvv, guuv, gvvv = G3[f, u, u, u], G3[f, u, v, v], G3[g, u, u, v], G3[g, v, v, v]
    return ((fuuu + fuvv + guuv + gvvv) / 16.0
            + (fuv * (fuu + fvv) - guv * (guu + gvv) - fuu * guu + fvv * gvv) / (16.0 * omega))


def sym3(T, k, i, j, l, value):
    """Set ``T[k]`` at every permutation of ``(i, j, l)``."""
    for a, b, c in {(i, j, l), (i, l, j), (j, i, l), (j, l, i), (l, i, j), (l, j, i)}:
        T[k, a, b, c] = value


def hopf_special(branch, k=1):
    sp = branch.special("H", k)
    assert sp is not None, f"no H{k} on the branch: {branch.labels()}"
    assert sp.converged
    return sp


# --------------------------------------------------------------------------------------------
# 1. the Hopf normal form: c1 = 2(a + ib) in closed form
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module", params=[{}, {"a": 0.7}, {"a": 0.7, "b": -1.1, "omega": 0.5}],
                ids=["default", "a=0.7", "a=0.7,b=-1.1,omega=0.5"])
def hnf(request):
    return request.param, contin.equilibria("hopf_normal_form", "mu", stop=1.0,
                                            params=request.param or None)


def test_hopf_normal_form_closed_form(hnf):
    """Reference: the derivation in problems/hopf_normal_form.py (Kuznetsov §3.4): with
    ⟨q,q⟩ = 1, |x|² = 2|z|², so ż = (μ + iω)z + 2(a + ib) z|z|²: c1 = 2(a + ib), l1 = 2a/ω."""
    overrides, eq = hnf
    p = {"mu": -1.0, "omega": 2.0, "a": -0.5, "b": 0.3, **overrides}
    assert eq.status == "completed"
    assert eq.labels().count("H1") == 1 and "H2" not in eq.labels()
    h = hopf_special(eq)
    assert abs(h.params["mu"]) < 1e-10
    np.testing.assert_allclose(h.x, [0.0, 0.0], atol=1e-10)
    d = h.data
    assert d["omega"] == pytest.approx(p["omega"], rel=1e-12)
    np.testing.assert_allclose(d["c1"], [2 * p["a"], 2 * p["b"]], rtol=1e-12, atol=1e-12)
    assert d["l1"] == pytest.approx(2 * p["a"] / p["omega"], rel=1e-12)
    assert d["hopf_type"] == ("subcritical" if p["a"] > 0 else "supercritical")


# --------------------------------------------------------------------------------------------
# 2. Guckenheimer–Holmes planar formula (3.4.11): Brusselator and a system with quadratic terms
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module", params=[1.0, 2.0], ids=["A=1", "A=2"])
def brusselator(request):
    A = request.param
    eq = contin.equilibria("brusselator", "B", stop=1.0 + A * A + 2.0, params={"A": A},
                           start=np.array([A, 1.0 / A]))
    return A, eq


def test_brusselator_gh_formula(brusselator):
    """Reference: G&H (1983) eq. (3.4.11) applied to the Brusselator
    x' = A − (B+1)x + x²y, y' = Bx − x²y, with all derivatives written out by hand, at the exact
    Hopf point B = 1 + A², x* = (A, B/A), ω = A (not at contin's point)."""
    A, eq = brusselator
    assert eq.status == "completed"
    h = hopf_special(eq)
    B = 1.0 + A * A
    assert h.params["B"] == pytest.approx(B, rel=1e-10)
    np.testing.assert_allclose(h.x, [A, B / A], rtol=1e-10)
    assert h.data["omega"] == pytest.approx(A, rel=1e-10)

    x1, x2 = A, B / A
    J = np.array([[-(B + 1.0) + 2 * x1 * x2, x1 * x1], [B - 2 * x1 * x2, -x1 * x1]])
    H = np.zeros((2, 2, 2))
    H[0, 0, 0], H[0, 0, 1], H[0, 1, 0] = 2 * x2, 2 * x1, 2 * x1      # d²(x1² x2)
    H[1] = -H[0]
    T = np.zeros((2, 2, 2, 2))
    sym3(T, 0, 0, 0, 1, 2.0)                                         # d³(x1² x2)
    T[1] = -T[0]
    a_gh = gh_planar_a(J, H, T)
    assert h.data["c1"][0] == pytest.approx(a_gh, rel=1e-9)
    assert h.data["l1"] == pytest.approx(a_gh / A, rel=1e-9)
    assert h.data["hopf_type"] == "supercritical" and a_gh < 0


def _quadratic_planar(x, p):
    mu = p["mu"]
    return jnp.array([
        mu * x[0] - x[1] + x[0] ** 2 - x[0] * x[1] + 0.3 * x[1] ** 2,
        x[0] + mu * x[1] + 0.5 * x[0] ** 2 + x[0] * x[1] ** 2,
    ])


@pytest.fixture(scope="module")
def quadratic_planar():
    prob = contin.Problem(_quadratic_planar, x0=[0.0, 0.0], params={"mu": -0.5},
                          state=("x", "y"), name="gh_quadratic_planar")
    return contin.equilibria(prob, "mu", stop=0.5)


def test_quadratic_planar_gh_formula(quadratic_planar):
    """Reference: G&H (1983) eq. (3.4.11) for x' = μx − y + x² − xy + 0.3y²,
    y' = x + μy + 0.5x² + xy², at its Hopf point μ = 0, x* = 0, ω = 1. The quadratic terms make
    the 1/(16ω) part of the formula (and contin's h20, h11 terms) matter."""
    eq = quadratic_planar
    assert eq.status == "completed"
    h = hopf_special(eq)
    assert abs(h.params["mu"]) < 1e-10
    np.testing.assert_allclose(h.x, [0.0, 0.0], atol=1e-10)
    assert h.data["omega"] == pytest.approx(1.0, rel=1e-10)

    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    H = np.zeros((2, 2, 2))
    H[0, 0, 0], H[0, 0, 1], H[0, 1, 0], H[0, 1, 1] = 2.0, -1.0, -1.0, 0.6
    H[1, 0, 0] = 1.0                          # 0.5x² ; xy² has no second derivative at 0
    T = np.zeros((2, 2, 2, 2))
    sym3(T, 1, 0, 1, 1, 2.0)                  # d³(x y²)
    a_gh = gh_planar_a(J, H, T)
    # the quadratic part must contribute, or this test would not exercise it
    a_cubic_only = gh_planar_a(J, np.zeros_like(H), T)
    assert abs(a_gh - a_cubic_only) > 0.1 * abs(a_gh)
    assert h.data["c1"][0] == pytest.approx(a_gh, rel=1e-9)
    assert h.data["l1"] == pytest.approx(a_gh / 1.0, rel=1e-9)
    assert h.data["hopf_type"] == ("subcritical" if a_gh > 0 else "supercritical")


# --------------------------------------------------------------------------------------------
# 3. Lorenz: the subcritical Hopf of C± after the pitchfork at r = 1
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def lorenz(lorenz_branches):
    """conftest.py: contin.equilibria("lorenz", "r", stop=30.0) from the origin, then the switch
    at its BP1 (the same call with start=eq.point("BP1"))."""
    return lorenz_branches


def _kuznetsov_c1_numpy(J, Bform, Cform, omega):
    """Kuznetsov's formula (Elements, 3rd ed., (3.20) and §8.7) written again in numpy with the
    forms given by hand, as a check of contin's implementation by nested jax.jvp."""
    n = J.shape[0]
    q, p = hopf_eigenvectors(J, omega, phase=0.4)
    qb = np.conj(q)
    h11 = np.linalg.solve(J, Bform(q, qb))
    h20 = np.linalg.solve(2j * omega * np.eye(n) - J, Bform(q, q))
    return 0.5 * np.vdot(p, Cform(q, q, qb) - 2 * Bform(q, h11) + Bform(qb, h20))


def test_lorenz_hopf(lorenz):
    """References: r_H = σ(σ+b+3)/(σ−b−1) = 470/19 and ω² = b(σ+r_H) (problems/lorenz.py);
    c1 ≈ (0.0025555, −0.0276578), l1 ≈ 2.6552e−4 (the reference of docs/lyapunov-coefficient.md),
    and Kuznetsov's formula re-evaluated in numpy with the hand-written second derivatives of the
    field."""
    eq, eq2 = lorenz
    assert "BP1" in eq.labels()
    assert eq.point("BP1").params["r"] == pytest.approx(1.0, rel=1e-8)
    assert eq2.status == "completed"
    h = hopf_special(eq2)
    sigma, b = 10.0, 8.0 / 3.0
    r = h.params["r"]
    assert r == pytest.approx(470.0 / 19.0, rel=1e-10)
    c = math.sqrt(b * (r - 1.0))
    np.testing.assert_allclose(np.abs(h.x), [c, c, r - 1.0], rtol=1e-9)
    omega = math.sqrt(b * (sigma + r))
    assert h.data["omega"] == pytest.approx(omega, rel=1e-10)
    np.testing.assert_allclose(h.data["c1"], [0.0025555, -0.0276578], rtol=2e-5)
    assert h.data["l1"] == pytest.approx(2.6552e-4, rel=2e-4)
    assert h.data["l1"] == pytest.approx(h.data["c1"][0] / h.data["omega"], rel=1e-12)
    assert h.data["hopf_type"] == "subcritical"

    x, y, z = h.x
    J = np.array([[-sigma, sigma, 0.0], [r - z, -1.0, -x], [y, x, -b]])
    Bform = lambda u, v: np.array([0.0 * u[0], -(u[0] * v[2] + u[2] * v[0]),
                                   u[0] * v[1] + u[1] * v[0]])
    Cform = lambda u, v, w: np.zeros(3, dtype=complex)
    c1 = _kuznetsov_c1_numpy(J, Bform, Cform, critical_pair(J)[1])
    np.testing.assert_allclose(h.data["c1"], [c1.real, c1.imag], rtol=1e-9)


# --------------------------------------------------------------------------------------------
# 4. the wheelset: Re(c1) from the dynamics (averaged amplitude equation)
# --------------------------------------------------------------------------------------------
def wheelset_rhs(t, s, P):
    """Equation (1) of Aki (docstring of problems/aki_wheelset.py), written again in numpy:
    m y'' + (2 f22/v) y' + 2 ky y − 2 f22 ψ + α(y, ψ) = 0,
    I ψ'' + (2 a² f11/v) ψ' + (2 f11 a γ/r0) y + 2 kx L² ψ + β(y, ψ) = 0."""
    y, dy, psi, dpsi = s
    v = P["v"]
    fy = (P["alpha_yyy"] * y**3 + P["alpha_yypsi"] * y**2 * psi
          + P["alpha_ypsipsi"] * y * psi**2 + P["alpha_psipsipsi"] * psi**3)
    fpsi = (P["beta_yyy"] * y**3 + P["beta_yypsi"] * y**2 * psi
            + P["beta_ypsipsi"] * y * psi**2 + P["beta_psipsipsi"] * psi**3)
    ddy = -(2 * P["f22"] / v * dy + 2 * P["ky"] * y - 2 * P["f22"] * psi + fy) / P["m"]
    ddpsi = -(2 * P["a"] ** 2 * P["f11"] / v * dpsi + 2 * P["f11"] * P["a"] * P["gamma"] / P["r0"] * y
              + 2 * P["kx"] * P["L"] ** 2 * psi + fpsi) / P["I"]
    return np.array([dy, ddy, dpsi, ddpsi])


def wheelset_jacobian(P):
    """The Jacobian of equation (1) at the trivial equilibrium, by hand (the cubic terms vanish)."""
    v, m, I = P["v"], P["m"], P["I"]
    return np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-2 * P["ky"] / m, -2 * P["f22"] / (v * m), 2 * P["f22"] / m, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-2 * P["f11"] * P["a"] * P["gamma"] / (P["r0"] * I), 0.0, -2 * P["kx"] * P["L"] ** 2 / I,
         -2 * P["a"] ** 2 * P["f11"] / (v * I)],
    ])


@pytest.fixture(scope="module", params=[{}, {"kx": 1e6}], ids=["default", "kx=1e6"])
def wheelset(request):
    if not request.param:        # conftest.py: contin.equilibria("aki_wheelset", "v", stop=400.0)
        return request.param, request.getfixturevalue("wheelset_branch")
    return request.param, contin.equilibria("aki_wheelset", "v", stop=400.0, params=request.param)


def test_wheelset_l1_from_dynamics(wheelset):
    """Reference: direct simulation. The field is odd, so on the centre manifold
    x = zq + z̄q̄ + O(|z|³) and |z|' = Re(c1)|z|³ + l₂|z|⁵ + ... : the mean slope of 1/|z(t)|²
    over a window is −2 Re(c1) − 2 l₂⟨|z|²⟩. We measure it at two amplitudes (z = ⟨p, x(t)⟩,
    after the stable eigenpair has decayed) and extrapolate linearly in ⟨|z|²⟩ to zero."""
    overrides, eq = wheelset
    assert eq.status == "completed"
    h = hopf_special(eq)
    P = dict(h.params)
    c_contin = h.data["c1"][0]
    expected_type = "supercritical" if overrides.get("kx") == 1e6 else "subcritical"
    assert h.data["hopf_type"] == expected_type

    J = wheelset_jacobian(P)
    lam = np.linalg.eigvals(J)
    z_crit, omega = critical_pair(J)
    assert omega == pytest.approx(h.data["omega"], rel=1e-8)
    others = lam[np.minimum(np.abs(lam - z_crit), np.abs(lam - np.conj(z_crit))) > 1e-6 * omega]
    assert others.size == 2
    decay = -np.max(others.real)
    assert decay > 10.0          # the other pair decays fast (Re ≈ −39 at kx=1e7, −126 at kx=1e6)
    q, p = hopf_eigenvectors(J, omega)

    T_end = 1.5                  # ~30 (kx=1e6: ~16) periods
    t0 = 30.0 / decay            # the stable transient has decayed by e^-30
    ts = np.linspace(t0, T_end, 4001)
    estimates, mean_z2 = [], []
    for frac in (0.1, 0.2):      # 1/|z|² changes by about frac over the window
        z0 = math.sqrt(frac / (2 * abs(c_contin) * T_end))
        sol = solve_ivp(wheelset_rhs, (0.0, T_end), 2 * np.real(z0 * q), method="DOP853",
                        rtol=1e-11, atol=1e-16, t_eval=ts, args=(P,))
        assert sol.success
        z = sol.y.T @ np.conj(p)                    # ⟨p, x(t)⟩
        # small amplitude: lateral displacement below 1 mm, cubic force below 1 % of the spring
        y_max = np.max(np.abs(sol.y[0]))
        assert y_max < 1e-3
        assert P["alpha_yyy"] * y_max**2 < 0.01 * 2 * P["ky"]
        # ... but a measurable drift of the amplitude over the window
        change = abs(abs(z[-1]) / abs(z[0]) - 1.0)
        assert change > 0.02
        # the linear part is neutral at contin's v_H, so the drift is nonlinear
        assert abs(z_crit.real) / np.min(np.abs(z) ** 2) < 1e-6 * abs(c_contin)
        slope = np.polyfit(ts, 1.0 / np.abs(z) ** 2, 1)[0]
        estimates.append(-slope / 2.0)
        mean_z2.append(np.mean(np.abs(z) ** 2))
    # each amplitude alone agrees to about 1 %; the extrapolation to zero amplitude much better
    for est in estimates:
        assert est == pytest.approx(c_contin, rel=0.02)
    (e1, e2), (m1, m2) = estimates, mean_z2
    extrapolated = e1 - (e2 - e1) / (m2 - m1) * m1
    assert extrapolated == pytest.approx(c_contin, rel=5e-3)


# --------------------------------------------------------------------------------------------
# 5. the fold coefficient a = ½⟨p, B(q, q)⟩
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fold():
    return contin.equilibria("fold", "mu", stop=-1.0)


def test_fold_normal_form(fold):
    """Reference: x' = μ − x² (problems/fold.py) is its own normal form: LP at μ = 0, x = 0 with
    q = (1, 0) (largest component positive), p = (1, 0), a = ½·(−2) = −1."""
    eq = fold
    assert eq.status == "left_window"  # it turns at the fold: mu = -1 is never reached
    assert eq.labels().count("LP1") == 1 and "LP2" not in eq.labels()
    lp = eq.point("LP1")
    assert lp.converged
    assert abs(lp.params["mu"]) < 1e-8
    np.testing.assert_allclose(lp.x, [0.0, 0.0], atol=1e-8)
    assert lp.data["a"] == pytest.approx(-1.0, rel=1e-8)
    # the branch turns back at the fold: μ decreases on x = +√μ, then increases on x = −√μ
    i = lp.index
    mu, x = eq.values, eq.x[:, 0]
    assert np.all(np.diff(mu[: i + 1]) < 0) and np.all(x[:i] > 0)
    assert np.all(np.diff(mu[i:]) > 0) and np.all(x[i + 1:] < 0)
    assert mu[-1] > 0.5
    np.testing.assert_allclose(x**2, mu, atol=1e-10)


_M = np.array([[2.0, 1.0], [1.0, 1.0]])     # X = M (u, v), det M = 1
_A_NF = 1.5


def _transformed_fold(X, p):
    u = X[0] - X[1]                           # M⁻¹ = [[1, −1], [−1, 2]]
    v = -X[0] + 2.0 * X[1]
    du = p["mu"] + _A_NF * u**2
    dv = -v
    return jnp.array([2.0 * du + dv, du + dv])    # M (du, dv)


@pytest.fixture(scope="module")
def transformed_fold():
    u0 = -math.sqrt(1.0 / _A_NF)              # an equilibrium at μ = −1
    prob = contin.Problem(_transformed_fold, x0=_M @ np.array([u0, 0.0]), params={"mu": -1.0},
                          state=("X1", "X2"), name="transformed_fold")
    return contin.equilibria(prob, "mu", stop=1.0)


def test_fold_coefficient_transformed(transformed_fold):
    """Reference: the normal form u' = μ + a₀u², v' = −v (a₀ = 1.5) in coordinates X = M(u, v).
    Then q = m/|m| with m = M e₁ = (2, 1) (largest component positive), M⁻¹q = e₁/|m|, so
    B(q, q) = 2a₀ m/|m|², and with ⟨p, q⟩ = 1: a = ½⟨p, B(q, q)⟩ = a₀/|m| = 1.5/√5. Here p and q
    are not coordinate vectors and p ≠ q."""
    eq = transformed_fold
    assert eq.status == "left_window"  # it turns at the fold: mu = 1 is never reached
    lp = eq.point("LP1")
    assert lp.converged
    assert abs(lp.params["mu"]) < 1e-8
    np.testing.assert_allclose(lp.x, [0.0, 0.0], atol=1e-8)
    assert lp.data["a"] == pytest.approx(_A_NF / math.sqrt(5.0), rel=1e-8)


def test_l1_undefined_where_the_field_is_not_three_times_differentiable():
    """w·|w|^1.5 is twice differentiable at 0 (its Jacobian is exact there) but its third
    derivative is infinite: l1 must be reported undefined with the equation named, never a
    number (issue 4: 'do not print NaN as a number')."""
    def f(x, p):
        return jnp.array([p["mu"] * x[0] - x[1],
                          x[0] + p["mu"] * x[1] - x[1] * jnp.abs(x[1]) ** 1.5])

    prob = contin.Problem(f, x0=[0.0, 0.0], params={"mu": -1.0}, state=("u", "w"),
                          name="rough")
    (h,) = contin.equilibria(prob, "mu", stop=1.0).special("H")
    assert h.data["l1"] is None and h.data["c1"] is None
    assert h.data["hopf_type"] == "undetermined"
    assert "not three times differentiable" in h.data["reason"]
    assert "derivatives of the equation for w" in h.data["reason"]
    assert h.params["mu"] == pytest.approx(0.0, abs=1e-10)


@pytest.mark.parametrize("mu0, stop", [(-0.5, 0.5), (-0.3, 0.7), (0.5, -0.5)])
def test_van_der_pol_hopf_at_mu_0_is_degenerate(mu0, stop):
    """x' = y, y' = −x + μy − μx²y: at μ = 0 the field is linear, so l1 = 0 exactly; the located H
    has μ ≈ 1e-17 and every term of c1 is O(μ), so a test relative to the terms alone is 0/0 and
    called it sub- or supercritical by the sign of the rounding (issue 11)."""
    def vdp(x, p):
        return jnp.array([x[1], -x[0] + p["mu"] * x[1] - p["mu"] * x[0] ** 2 * x[1]])

    prob = contin.Problem(vdp, x0=[0.0, 0.0], params={"mu": mu0}, name="van_der_pol_mu")
    (h,) = contin.equilibria(prob, "mu", stop=stop).special("H")
    assert h.params["mu"] == pytest.approx(0.0, abs=1e-12)
    assert h.data["omega"] == pytest.approx(1.0, rel=1e-12)
    assert abs(h.data["l1"]) < 1e-14
    assert h.data["hopf_type"] == "degenerate"


@pytest.mark.parametrize("eps", [1.0, 1e-6])
def test_small_but_genuine_l1_is_not_degenerate(eps):
    """x' = y, y' = −x + μy − εx²y has a genuine Hopf at μ = 0 however small ε is: Re c1 is G&H's
    (3.4.11) value (g_uuv = −2ε: −ε/8, doubled by ⟨q, q⟩ = 1), and the degeneracy floor (rounding of ω = 1) does not
    swallow ε = 1e-6."""
    def vdp(x, p):
        return jnp.array([x[1], -x[0] + p["mu"] * x[1] - eps * x[0] ** 2 * x[1]])

    prob = contin.Problem(vdp, x0=[0.0, 0.0], params={"mu": -0.5}, name=f"van_der_pol_{eps:g}")
    (h,) = contin.equilibria(prob, "mu", stop=0.5).special("H")
    T = np.zeros((2, 2, 2, 2))
    sym3(T, 1, 0, 0, 1, -2.0 * eps)                                  # d³(−ε x² y)
    a_gh = gh_planar_a(np.array([[0.0, 1.0], [-1.0, 0.0]]), np.zeros((2, 2, 2)), T)
    assert a_gh == pytest.approx(-eps / 4, rel=1e-12)
    assert h.data["c1"][0] == pytest.approx(a_gh, rel=1e-9)
    assert h.data["hopf_type"] == "supercritical"
