"""contin.orbits.floquet: the monodromy matrix read off the dense shooting Jacobian (single and multiple
shooting) against the analytic monodromy ``expm(A T)`` of a linear system and against the exact
discrete map; Arnoldi multipliers against a matrix with a known, well separated spectrum; the
trivial multiplier and its accuracy warning."""

import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.linalg import expm

import contin  # noqa: F401  (float64)
from contin.orbits import floquet
from contin.orbits.shooting import make_residual, orbit_flow

# x' = s A x with s = p[0] (the "continued parameter", 1 here): a damped oscillator coupled to a
# growing and a decaying mode; expm(A T) is the exact monodromy of the flow over time T.
A = np.array([[-0.1, 2.0, 0.0, 0.3],
              [-2.0, -0.1, 0.2, 0.0],
              [0.0, 0.0, 0.25, 0.5],
              [0.1, 0.0, 0.0, -0.7]])
N_STATE = A.shape[0]
T = 2.7


def linear(x, p):
    return p[0] * (jnp.asarray(A) @ x)


def rk4_matrix(h):
    """The RK4 step of x' = A x is the matrix R(hA) = I + hA + (hA)²/2 + (hA)³/6 + (hA)⁴/24."""
    Z = h * A
    Z2 = Z @ Z
    return np.eye(N_STATE) + Z + Z2 / 2 + Z2 @ Z / 6 + Z2 @ Z2 / 24


def shooting_jacobian(m, n_steps, x0):
    """The dense Jacobian of contin's shooting residual at ``u = (X_0..X_{m-1}, T, s=1)`` by
    ``jax.jacfwd`` (what the dense corrector forms)."""
    res = make_residual(linear, N_STATE, m, n_steps, "rk4")
    fr = np.asarray(linear(jnp.asarray(x0), jnp.ones(1)))
    args = {"p": jnp.ones(1), "k": jnp.asarray(0, dtype=jnp.int32), "xr": jnp.asarray(x0),
            "fr": jnp.asarray(fr)}
    # the segment starts on the exact trajectory (only the Jacobian matters here)
    X = np.stack([expm(A * T * i / m) @ x0 for i in range(m)])
    u = jnp.asarray(np.concatenate([X.ravel(), [T, 1.0]]))
    return np.asarray(jax.jacfwd(res)(u, args)), X, fr


X0 = np.array([1.0, -0.5, 0.2, 0.3])


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_monodromy_from_the_shooting_jacobian_is_expm(m):
    """Single (m = 1) and multiple shooting: the monodromy assembled from the Jacobian blocks is
    exactly the discrete map R(hA)^N (to round-off, 1e-13 relative) and the exact expm(A T) to the
    RK4 global error (h = T/240: ~1e-9)."""
    n_steps = 240  # divisible by m = 1..4: every segment has N/m steps of h = T/N
    J, X, fr = shooting_jacobian(m, n_steps, X0)
    assert J.shape == (m * N_STATE + 1, m * N_STATE + 2)
    M = floquet.monodromy_from_jacobian(J, N_STATE, m)
    M_discrete = np.linalg.matrix_power(rk4_matrix(T / n_steps), n_steps)
    M_exact = expm(A * T)
    scale = np.max(np.abs(M_exact))
    assert np.max(np.abs(M - M_discrete)) < 1e-13 * scale
    assert np.max(np.abs(M - M_exact)) < 1e-8 * scale
    # the other blocks: −I couplings to the next segment, the phase row, the period column
    n = N_STATE
    for i in range(m):
        r = slice(i * n, (i + 1) * n)
        nxt = (i + 1) % m
        if m > 1:
            np.testing.assert_allclose(J[r, nxt * n:(nxt + 1) * n], -np.eye(n), atol=1e-15)
        # ∂R_i/∂T = f(φ(X_i, T/m)) / m (the flow of the discrete map, to RK4 accuracy)
        end = expm(A * T / m) @ X[i]
        np.testing.assert_allclose(J[r, m * n], A @ end / m, atol=1e-8)
        # ∂R_i/∂s for x' = s A x: φ = expm(s A T/m) X_i, so ∂φ/∂s = (T/m) A φ at s = 1
        np.testing.assert_allclose(J[r, m * n + 1], T / m * A @ end, atol=1e-7)
    np.testing.assert_allclose(J[-1, :n], fr, atol=0)
    assert np.all(J[-1, n:] == 0.0)
    mu = floquet.multipliers_dense(M)
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(np.linalg.eigvals(M_exact)),
                               atol=1e-8)
    assert np.all(np.diff(np.abs(mu)) <= 1e-15)  # largest modulus first


def test_single_and_multiple_shooting_monodromy_agree_when_segments_do_not_divide_the_steps():
    """steps = 250 with m = 3: each segment takes 250 // 3 = 83 steps of T/(3·83): the monodromy is
    R(T/249 · A)^249, still within the RK4 error of expm(A T)."""
    J, _, _ = shooting_jacobian(3, 250, X0)
    M = floquet.monodromy_from_jacobian(J, N_STATE, 3)
    M_discrete = np.linalg.matrix_power(rk4_matrix(T / 249), 249)
    np.testing.assert_allclose(M, M_discrete, rtol=0, atol=1e-13 * np.max(np.abs(M)))
    np.testing.assert_allclose(M, expm(A * T), rtol=0, atol=1e-8)


def test_arnoldi_on_the_jvp_of_the_flow_matches_the_dense_monodromy():
    """The matrix-free path of cycles.describe: v -> ∂φ/∂x0 v by one JVP of ``orbit_flow``, fed to
    ARPACK, gives the largest multipliers of the dense monodromy (a 12-state linear system with
    exp(λT) well separated)."""
    rng = np.random.default_rng(3)
    n = 12
    lam = np.array([0.3, -0.2 + 1.1j, -0.2 - 1.1j, -0.45, -0.7 + 0.4j, -0.7 - 0.4j]
                   + list(-1.5 - rng.random(6)))
    V = rng.normal(size=(n, n))
    # a real matrix with eigenvalues lam: blocks [[a, b], [-b, a]] for complex pairs
    D = np.zeros((n, n))
    i = 0
    while i < n:
        z = lam[i]
        if abs(z.imag) > 0:
            D[i:i + 2, i:i + 2] = [[z.real, z.imag], [-z.imag, z.real]]
            i += 2
        else:
            D[i, i] = z.real
            i += 1
    B = V @ D @ np.linalg.inv(V)
    f = lambda x, p: jnp.asarray(B) @ x
    full = orbit_flow(f, n, 2, 400, "rk4")
    mv = jax.jit(lambda v: jax.jvp(lambda y: full(y, T, jnp.ones(1)), (jnp.zeros(n),), (v,))[1])
    mu = floquet.multipliers_arnoldi(lambda v: mv(jnp.asarray(v)), n, k=4)
    exact_mu = np.exp(lam * T)
    exact_mu = exact_mu[np.argsort(-np.abs(exact_mu), kind="stable")]
    assert mu.shape == (4,)
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(exact_mu[:4]), rtol=1e-7)


def test_arnoldi_matches_dense_eigenvalues_on_a_separated_spectrum():
    """A 300 × 300 matrix ``Q diag(μ) Q⁻¹`` (random, non-normal Q) whose six largest eigenvalues
    2, −1.5, 1, 0.8 ± 0.3i, 0.7 are well separated from the rest (|μ| < 0.4): ARPACK returns those
    six, largest modulus first, to 1e-9 — and agrees with numpy's dense eigenvalues."""
    rng = np.random.default_rng(7)
    n = 300
    top = [2.0, -1.5, 1.0, 0.8 + 0.3j, 0.8 - 0.3j, 0.7]
    rest_r = 0.4 * np.sqrt(rng.random(n - 6)) * np.where(rng.random(n - 6) < 0.5, 1, -1)
    D = np.diag(np.concatenate([[2.0, -1.5, 1.0], [0.0, 0.0], [0.7], rest_r]))
    D[3:5, 3:5] = [[0.8, 0.3], [-0.3, 0.8]]
    Q = np.eye(n) + 0.3 * rng.normal(size=(n, n)) / np.sqrt(n)
    M = Q @ D @ np.linalg.inv(Q)
    mu = floquet.multipliers_arnoldi(lambda v: M @ v, n, k=6)
    dense = floquet.multipliers_dense(M)
    assert mu.shape == (6,)
    assert np.all(np.diff(np.abs(mu)) <= 1e-12)
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(np.array(top)), atol=1e-9)
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(dense[:6]), atol=1e-9)


def test_arnoldi_asked_for_more_than_n_minus_2_returns_all():
    """ARPACK computes at most n − 2 eigenvalues of an n × n matrix: asking for more forms M from
    n products and returns all n multipliers, largest modulus first."""
    M = np.diag([3.0, 2.0, 1.0, 0.5, 0.25, 0.1])
    mu = floquet.multipliers_arnoldi(lambda v: M @ v, 6, k=8)
    np.testing.assert_allclose(mu.real, [3.0, 2.0, 1.0, 0.5, 0.25, 0.1], atol=1e-10)


def test_arnoldi_on_a_two_state_system():
    M = np.array([[0.5, 1.0], [0.0, 0.25]])
    mu = floquet.multipliers_arnoldi(lambda v: M @ v, 2, k=8)
    np.testing.assert_allclose(np.sort(mu.real), [0.25, 0.5], atol=1e-12)


def test_arnoldi_completes_a_conjugate_pair_cut_by_k():
    """k = 2 on a spectrum 2, 0.9 ± 0.3i, (rest |μ| < 0.3): the pair is returned whole."""
    rng = np.random.default_rng(11)
    n = 40
    D = np.diag(np.concatenate([[2.0, 0.0, 0.0], 0.3 * rng.random(n - 3)]))
    D[1:3, 1:3] = [[0.9, 0.3], [-0.3, 0.9]]
    Q = np.eye(n) + 0.2 * rng.normal(size=(n, n)) / np.sqrt(n)
    M = Q @ D @ np.linalg.inv(Q)
    mu = floquet.multipliers_arnoldi(lambda v: M @ v, n, k=2)
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex([2.0, 0.9 - 0.3j, 0.9 + 0.3j]),
                               atol=1e-9)


def test_split_trivial_takes_the_multiplier_closest_to_one():
    mu = np.array([1.5 + 0j, 0.3 + 0.2j, 1.0 - 2e-7j, 0.3 - 0.2j, -0.9 + 0j])
    triv, rest = floquet.split_trivial(mu)
    assert triv == mu[2]
    np.testing.assert_array_equal(rest, mu[[0, 1, 3, 4]])  # order kept
    # two near 1: the nearer one is trivial, the other stays (e.g. at a fold of cycles)
    triv, rest = floquet.split_trivial(np.array([1.001, 0.99999, 0.5]))
    assert triv == 0.99999 and rest.tolist() == [1.001, 0.5]


def test_trivial_error_and_its_warning():
    good = np.array([1.0 + 3e-9j, 0.2, -0.1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert floquet.trivial_error(good) == pytest.approx(3e-9, rel=1e-12)
    poor = np.array([0.5, 1.0 + 4e-4, 0.2])
    with pytest.warns(RuntimeWarning, match=r"trivial Floquet multiplier is 4\.00e-04 away from 1"):
        assert floquet.trivial_error(poor) == pytest.approx(4e-4, rel=1e-9)
    # the threshold is adjustable
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        floquet.trivial_error(poor, warn_above=1e-3)
    with pytest.warns(RuntimeWarning):
        floquet.trivial_error(good, warn_above=1e-9)


def test_trivial_multiplier_of_a_computed_orbit_measures_the_integration_error():
    """Hopf normal form a = −1, b = 0, ω = 1 at μ = 0.25: the orbit r = 0.5 has period 2π and the
    multipliers {1, exp(−2μ·2π)} exactly. From the dense single-shooting Jacobian of contin's
    residual at the exact orbit (not at the fixed point of the RK4 map, so this sees the
    integration error): the nontrivial one to 1e-7, the trivial one within RK4's error of 1,
    converging at 4th order (measured 1.1e-7 and 7.1e-9 at 100 and 200 steps: ratio 15.6)."""
    from contin.problems import hopf_normal_form as hnf

    mu_p, n = 0.25, 2
    prob = hnf.problem.with_params(mu=mu_p, a=-1.0, b=0.0, omega=1.0)
    pvec = jnp.asarray(prob.param_vector())
    k = prob.param_names.index("mu")
    x0 = np.array([0.5, 0.0])
    errs = []
    for steps in (100, 200):
        res = make_residual(prob.f, n, 1, steps, "rk4")
        args = {"p": pvec, "k": jnp.asarray(k, dtype=jnp.int32), "xr": jnp.asarray(x0),
                "fr": jnp.asarray(np.asarray(prob.f(jnp.asarray(x0), pvec)))}
        J = np.asarray(jax.jacfwd(res)(jnp.asarray([0.5, 0.0, 2 * math.pi, mu_p]), args))
        mu = floquet.multipliers_dense(floquet.monodromy_from_jacobian(J, n, 1))
        triv, rest = floquet.split_trivial(mu)
        assert rest[0].real == pytest.approx(math.exp(-2 * mu_p * 2 * math.pi), abs=1e-7)
        errs.append(floquet.trivial_error(mu, warn_above=1.0))
    assert errs[1] < 1e-6
    assert errs[0] / errs[1] == pytest.approx(16.0, rel=0.2)
