"""Shooting for periodic orbits: the dense (Jacobian + LU) and the matrix-free (GMRES on JVPs)
correctors follow the same branch, single and multiple shooting find the same orbits and fold of
cycles, and a 2000-state discretised PDE (problems/brusselator_1d.py) is continued matrix-free, its
Hopf point checked against the exact eigenvalue of the discrete Laplacian.

The large case runs in a subprocess (``python tests/test_shooting.py --large OUT.json``) so that its
time and peak memory are measured in a fresh process: ``ru_maxrss`` (the kernel's peak resident
set, which includes XLA's buffers, unlike ``tracemalloc``), reset per phase through
``/proc/self/clear_refs`` where the kernel allows it.
"""

import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import contin
from contin import Settings, Shooting

# -- the seed wheelset: dense vs GMRES, single vs multiple shooting ----------------------------

WHEELSET_SETTINGS = Settings(max_steps=32, ds_max=25.0)  # reaches the LPC (219.67 m/s) in ~20 steps


@pytest.fixture(scope="module")
def wheelset_cycles(wheelset_branch):
    """Hunting cycles from the (subcritical) Hopf point at 340.55 m/s down through the fold of
    cycles, by the dense and the GMRES corrector (single shooting) and by 4-segment multiple
    shooting (dense): the same 400 RK4 steps per period in every case."""
    h = wheelset_branch.special("H", 1)
    runs = {}
    for key, sh in {"dense": Shooting(linear="dense"), "gmres": Shooting(linear="gmres"),
                    "m4": Shooting(linear="dense", segments=4)}.items():
        t = time.perf_counter()
        runs[key] = contin.cycles(h, stop=100.0, shooting=sh, settings=WHEELSET_SETTINGS)
        runs[key].stats["wall"] = time.perf_counter() - t
    return runs


def test_dense_and_gmres_give_the_same_wheelset_cycles(wheelset_cycles):
    """Both correctors converge each step to the same orbit (Newton tolerance 1e-10): the steps,
    the parameter values, periods and initial states agree to round-off (measured: values 3e-13,
    periods 1e-15, states 1e-13 relative), and so does the located fold of cycles
    (LPC v = 219.673897250082 m/s, 3e-14 apart). The matrix-free branch's multipliers (for n = 4
    from the monodromy formed by 4 JVPs) equal those read off the dense Jacobian."""
    d, g = wheelset_cycles["dense"], wheelset_cycles["gmres"]
    assert d.settings["linear"] == "dense" and g.settings["linear"] == "gmres"
    assert d.status == g.status == "max_steps"   # WHEELSET_SETTINGS: 32 steps, past the LPC
    # the same Newton iteration counts => the same step-size sequence
    np.testing.assert_array_equal(d.newton_iterations, g.newton_iterations)
    assert len(d) == len(g)
    np.testing.assert_allclose(g.values, d.values, rtol=0, atol=1e-9)
    np.testing.assert_allclose(g.period, d.period, rtol=1e-12)
    scale = np.max(np.abs(d.x), axis=0)
    assert np.max(np.abs(g.x - d.x) / scale) < 1e-9
    np.testing.assert_allclose(g.amplitude, d.amplitude, rtol=1e-9)
    assert np.max(g.residual_norm) < 1e-9 and np.max(d.residual_norm) < 1e-9
    ld, lg = d.special("LPC", 1), g.special("LPC", 1)
    assert ld.converged and lg.converged
    assert ld.params["v"] == pytest.approx(219.67, abs=0.01)
    assert lg.params["v"] == pytest.approx(ld.params["v"], rel=0, abs=1e-8)
    assert lg.data["period"] == pytest.approx(ld.data["period"], rel=1e-10)
    assert d.multipliers.shape[1] == 4 and g.multipliers.shape[1] == 4
    np.testing.assert_allclose(g.multipliers, d.multipliers, atol=1e-9)
    np.testing.assert_array_equal(g.n_unstable, d.n_unstable)


def test_single_and_multiple_shooting_give_the_same_wheelset_fold(wheelset_cycles):
    """4 segments of 100 RK4 steps compose the same discrete map as 400 single-shooting steps, so
    the LPC and its period agree to the localisation tolerance (measured 2e-13 m/s), the Floquet
    multipliers at the LPC (similar monodromy matrices) to 1e-7, and the multiple-shooting orbit
    is a periodic orbit of the single-shooting map with the same extent."""
    from contin.integrate import flow, trajectory

    s, m = wheelset_cycles["dense"], wheelset_cycles["m4"]
    assert m.settings["shooting_segments"] == 4
    ls, lm = s.special("LPC", 1), m.special("LPC", 1)
    assert ls.converged and lm.converged
    assert lm.params["v"] == pytest.approx(ls.params["v"], rel=0, abs=1e-8)
    assert lm.data["period"] == pytest.approx(ls.data["period"], rel=1e-10)
    mu_s = np.array([complex(*z) for z in ls.data["multipliers"]])
    mu_m = np.array([complex(*z) for z in lm.data["multipliers"]])
    np.testing.assert_allclose(np.sort_complex(mu_m), np.sort_complex(mu_s), atol=1e-7)
    # the m = 4 orbit's X_0 closes under the single-shooting map (400 steps over the period)
    prob = m.problem.with_params(v=lm.params["v"])
    pvec = prob.param_vector()
    x0, T = lm.x, lm.data["period"]
    gap = np.asarray(flow(prob.f, x0, T, pvec, 400, "rk4")) - x0
    assert np.max(np.abs(gap)) < 1e-9 * np.max(np.abs(x0))
    # phase-independent comparison: the extent of both orbits, sampled finely (8000 steps: the
    # sampling error of a maximum is ~(π/8000)²/2 = 8e-8 relative)
    fine = lambda x, p: np.asarray(trajectory(prob.f, x, T, p, 8000, "rk4"))
    ext_m = np.abs(fine(x0, pvec)).max(axis=0)
    ext_s = np.abs(fine(ls.x, s.problem.with_params(v=ls.params["v"]).param_vector())).max(axis=0)
    np.testing.assert_allclose(ext_m, ext_s, rtol=1e-6)


@pytest.fixture(scope="module")
def hopf_normal_form_cycles():
    """r' = μr − r³, θ' = 1 + 0.5 r² (a = −1, b = 0.5, ω = 1): the cycles r = √μ have period
    2π/(1 + 0.5 μ) exactly. Dense and GMRES correctors, the same settings."""
    eq = contin.equilibria("hopf_normal_form", "mu", stop=1.0,
                           params={"a": -1.0, "b": 0.5, "omega": 1.0})
    h = eq.special("H", 1)
    st = Settings(max_steps=15)
    return {lin: contin.cycles(h, stop=0.5, shooting=Shooting(linear=lin), settings=st)
            for lin in ("dense", "gmres")}


def _nontrivial_multiplier(br):
    return np.array([np.delete(row, np.argmin(np.abs(row - 1)))[0] for row in br.multipliers])


def test_dense_and_gmres_hopf_normal_form_cycles_are_exact(hopf_normal_form_cycles):
    """Every orbit of both branches has the exact period, radius and radial multiplier
    exp(−2μT) (to RK4's error with 400 steps per period: measured 3.2e-9 relative in the
    period)."""
    for lin, br in hopf_normal_form_cycles.items():
        assert br.settings["linear"] == lin and br.status == "max_steps"   # 15 steps
        mu = br.values
        np.testing.assert_allclose(br.period, 2 * math.pi / (1 + 0.5 * mu), rtol=1e-8)
        radius = np.max(br.maximum, axis=1)  # max over 400 samples of x (= r on a circle)
        np.testing.assert_allclose(radius, np.sqrt(mu), rtol=1e-4)
        np.testing.assert_allclose(np.abs(_nontrivial_multiplier(br)),
                                   np.exp(-2 * mu * br.period), rtol=1e-6)


def test_dense_and_gmres_take_the_same_steps_on_the_hopf_normal_form(hopf_normal_form_cycles):
    d, g = hopf_normal_form_cycles["dense"], hopf_normal_form_cycles["gmres"]
    assert d.stats["rejected_steps"] == 0
    assert g.stats["rejected_steps"] == 0
    np.testing.assert_allclose(g.values, d.values, rtol=1e-9)


def test_gmres_solve_is_homogeneous_in_the_right_hand_side():
    """Solving for 1e-17 b must give 1e-17 A⁻¹b (the Newton right-hand side near convergence)."""
    import jax
    import jax.numpy as jnp
    import lineax as lx
    from contin import linalg

    rng = np.random.default_rng(1)
    A = rng.normal(size=(4, 4)) + 3 * np.eye(4)
    b = rng.normal(size=4)
    op = lx.FunctionLinearOperator(lambda v: jnp.asarray(A) @ v,
                                   jax.ShapeDtypeStruct((4,), jnp.float64))
    for scale in (1.0, 1e-17):
        x, res, _ = linalg.gmres_solve(op, jnp.asarray(scale * b), 1e-11, 400, 60)
        assert float(res) < 1e-10
        np.testing.assert_allclose(np.asarray(x), scale * np.linalg.solve(A, b), rtol=1e-9)


# -- the 1-D Brusselator: its Hopf formula --------------------------------------------------------

def test_brusselator_1d_hopf_formula_against_the_jacobian():
    """The docstring's B_H = 1 + A² + (D1 + D2) κ_1 with the exact discrete eigenvalue
    κ_1 = (4/dx²) sin²(π dx / 2L) and ω_H² = A² + (D1 − D2) A² κ_1 − D2² κ_1²: on a 40-point grid
    (unequal diffusions, so the general formula is exercised) the rightmost eigenvalues of the
    autodiff Jacobian at B_H are ±iω_H, all others in the left half plane; on the default
    1000-point grid the analytic mode sin(π x_i / L) (u, v) = (1, b) is an eigenvector with
    eigenvalue iω_H to round-off (one JVP, no eigen-decomposition)."""
    import jax
    import jax.numpy as jnp
    from contin.problems import brusselator_1d as b

    N, A, D1, D2, L = 40, 1.3, 2e-3, 5e-3, 1.7
    prob = b.make(N, A=A, D1=D1, D2=D2, L=L)
    B_H, w_H = b.hopf(N, A=A, D1=D1, D2=D2, L=L)
    assert B_H == pytest.approx(1 + A * A + (D1 + D2) * (math.pi / L) ** 2, rel=1e-3)  # → continuum
    pv = prob.with_params(B=B_H).param_vector()
    x = b.homogeneous(N, A, B_H)
    assert np.max(np.abs(prob(x, {"B": B_H}))) < 1e-13  # the homogeneous state is an equilibrium
    J = np.asarray(jax.jacfwd(prob.f)(jnp.asarray(x), jnp.asarray(pv)))
    lam = np.linalg.eigvals(J)
    lam = lam[np.argsort(-lam.real)]
    assert abs(lam[0].real) < 1e-11 and abs(lam[1].real) < 1e-11
    assert abs(lam[0].imag) == pytest.approx(w_H, rel=1e-11)
    assert lam[2].real < -1e-3
    # the default problem, N = 1000 (D1 = D2 = 1e-4): J q = iω_H q for the analytic q
    big = b.problem
    B_H, w_H = b.hopf()
    A = big.params["A"]
    N = big.n // 2
    s = np.sin(math.pi * np.arange(1, N + 1) / (N + 1))
    kap = b.kappa(N)
    D = big.params["D1"]
    # (J0 − Dκ I)(1, c) = iω (1, c) with J0 = [[B−1, A²], [−B, −A²]]  =>  c = (iω − B + 1 + Dκ)/A²
    c = (1j * w_H - (B_H - 1) + D * kap) / A**2
    q = np.concatenate([s, c * s])
    pv = jnp.asarray(big.with_params(B=B_H).param_vector())
    xs = jnp.asarray(b.homogeneous(N, A, B_H))
    Jv = lambda v: np.asarray(jax.jvp(lambda y: big.f(y, pv), (xs,), (jnp.asarray(v),))[1])
    Jq = Jv(q.real) + 1j * Jv(q.imag)
    assert np.max(np.abs(Jq - 1j * w_H * q)) < 1e-9 * np.max(np.abs(q))
    assert big.n == 2000 and big.state_names[0] == "u0" and big.state_names[N] == "v0"


# -- the large case: 2000 states, matrix-free ------------------------------------------------------

def _rss_now_kb() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


class _PeakMemory:
    """Peak resident memory of a phase of this process, above the resident memory at its start.

    Where the kernel allows it, writing 5 to /proc/self/clear_refs resets the high-water mark that
    ``getrusage(RUSAGE_SELF).ru_maxrss`` reports, so each phase's own peak is measured; otherwise
    the delta of the process-lifetime peak is reported (a lower bound) and ``exact`` is False."""

    def __init__(self):
        self.exact = True
        self.start()

    def start(self):
        import resource

        try:
            with open("/proc/self/clear_refs", "w") as fh:
                fh.write("5")
        except OSError:
            self.exact = False
        self.rss0 = _rss_now_kb()
        self.max0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    def extra_mb(self) -> float:
        import resource

        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return (peak - (self.rss0 if self.exact else self.max0)) / 1024


def _large_case(out_path: str) -> None:
    """The 2000-state run, timed and measured phase by phase; results as JSON."""
    t_all = time.perf_counter()
    import jax.numpy as jnp
    from contin.integrate import flow
    from contin.problems import brusselator_1d as b

    mem = _PeakMemory()
    res = {"rss_after_import_mb": _rss_now_kb() / 1024, "memory_exact": mem.exact}
    N = 1000
    B_H, w_H = b.hopf(N)
    res.update(B_H=B_H, omega_H=w_H)

    # equilibria in B from just below B_H (dense Jacobian, all 2000 eigenvalues per point): one
    # step across the Hopf point, which is located and its l1 computed
    B0 = B_H - 5e-4
    t = time.perf_counter()
    mem.start()
    # arclength: the state moves with B (v = B/A in 1000 components): ds = 0.025 is dB ≈ 8e-4
    eq = contin.equilibria("brusselator_1d", "B", stop=B_H + 1e-2, params={"B": B0},
                           x0=b.homogeneous(N, 1.0, B0), eigenvalues="all",
                           settings=Settings(ds=0.025, ds_max=0.03, max_steps=3,
                                             locate_tol=1e-10))
    res["equilibria_s"] = time.perf_counter() - t
    res["equilibria_extra_mb"] = mem.extra_mb()
    res["equilibria_corrector_calls"] = eq.stats["corrector_calls"]
    h = eq.special("H", 1)
    res["H"] = {"B": h.params["B"], "omega": h.data["omega"], "l1": h.data["l1"],
                "converged": bool(h.converged), "labels": eq.labels()}

    # periodic orbits, matrix-free: GMRES corrector, 4 multipliers by Arnoldi
    phases = {}
    t = time.perf_counter()
    mem.start()

    def on_point(i, pt):
        if i == 0:  # the first orbit is converged: the start phase (Hopf data, compiles) is over
            phases["start_s"] = time.perf_counter() - t
            phases["start_extra_mb"] = mem.extra_mb()
            phases["t_steps"] = time.perf_counter()
            mem.start()

    sh = Shooting(linear="gmres", floquet=4, steps=1000, hopf_shift=5e-4)
    br = contin.cycles(h, stop=B_H + 3e-3, shooting=sh, on_point=on_point,
                       settings=Settings(max_steps=3, ds=0.1, ds_max=0.3))
    res["cycles_s"] = time.perf_counter() - t
    res["steps_s"] = time.perf_counter() - phases.pop("t_steps")
    res["steps_extra_mb"] = mem.extra_mb()
    res.update(phases)
    res["branch"] = {
        "linear": br.settings["linear"], "status": br.status, "message": br.message,
        "values": br.values.tolist(), "period": br.period.tolist(),
        "residual_norm": br.residual_norm.tolist(),
        "newton_iterations": br.newton_iterations.tolist(),
        "trivial_error": br.trivial_error.tolist(),
        "multipliers": [[[z.real, z.imag] for z in row] for row in br.multipliers],
        "stable": br.stable.tolist(), "ptp": (br.maximum - br.minimum).max(axis=1).tolist(),
        "corrector_calls": br.stats["corrector_calls"],
    }
    # independent check: each orbit closes under a finer integration (2000 RK4 steps)
    prob = br.problem
    gaps = []
    for x0, T, B in zip(br.x, br.period, br.values):
        pv = jnp.asarray(prob.with_params(B=float(B)).param_vector())
        gaps.append(float(np.max(np.abs(np.asarray(flow(prob.f, jnp.asarray(x0), T, pv, 2000,
                                                          "rk4")) - x0))))
    res["branch"]["fine_gap"] = gaps
    res["total_s"] = time.perf_counter() - t_all
    with open(out_path, "w") as fh:
        json.dump(res, fh, indent=1)


@pytest.fixture(scope="module")
def large(tmp_path_factory):
    out = tmp_path_factory.mktemp("large") / "brusselator_1d.json"
    env = dict(os.environ)
    # numpy's OpenBLAS with 2 threads on a 2-vCPU machine made the dense 2000 x 2000
    # eigen-decompositions (equilibria, and the Hopf start of cycles) ~10x slower than 1 thread
    # (np.linalg.eigvals: 34 s vs 3.1 s); pin it unless the caller chose otherwise.
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env.setdefault("MPLBACKEND", "Agg")
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--large", str(out)],
                          env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]
    res = json.loads(out.read_text())
    res["subprocess_s"] = time.perf_counter() - t
    print("\nbrusselator_1d (n = 2000):", json.dumps({k: v for k, v in res.items()
                                                      if k.endswith(("_s", "_mb"))}))
    return res


@pytest.mark.slow
def test_large_brusselator_hopf_point_is_the_discrete_laplacian_one(large):
    """contin's H point on the 2000-state equilibrium branch sits at the analytic
    B_H = 1 + A² + 2Dκ_1 with the exact discrete κ_1 (measured 2e-13 apart) and ω_H; it is
    supercritical (weakly: l1 ≈ −7.5e-4 with contin's |q| = 1 normalisation over 2000 states)."""
    H = large["H"]
    assert H["converged"] and H["labels"] == ["EP1", "H1", "EP2"]
    assert H["B"] == pytest.approx(large["B_H"], rel=0, abs=1e-10)
    assert H["omega"] == pytest.approx(large["omega_H"], rel=1e-10)
    assert H["l1"] < 0


@pytest.mark.slow
def test_large_brusselator_cycles_matrix_free(large):
    """Periodic orbits of the 2000-state Brusselator from its Hopf point by GMRES (no Jacobian):
    the gmres path was used, every orbit converged (Newton residual ~1e-15, and it closes to 1e-8
    under an independent integration with twice the steps), the period extrapolates linearly to
    2π/ω_H at B_H (measured 3e-7 relative) and the peak-to-peak amplitude squared to zero there;
    the cycles are stable (supercritical Hopf, below the second mode's Hopf at B_H + 5.9e-3) with
    the radial multiplier exp(−2 Re λ'(B) (B − B_H) T) = exp(−(B − B_H) T) to leading order."""
    br = large["branch"]
    assert br["linear"] == "gmres"
    assert br["status"] == "max_steps", br["message"]   # three orbits by design
    assert len(br["values"]) == 3
    assert max(br["residual_norm"]) < 1e-10
    assert max(br["newton_iterations"]) <= 6
    assert max(br["fine_gap"]) < 1e-8
    mu = np.array([[complex(*z) for z in row] for row in br["multipliers"]])
    assert mu.shape == (3, 4)  # Shooting(floquet=4): the Arnoldi path
    assert max(br["trivial_error"]) < 1e-8
    assert all(br["stable"])
    B = np.array(br["values"]) - large["B_H"]
    T = np.array(br["period"])
    T_H = 2 * math.pi / large["omega_H"]
    assert np.all(B > 0) and np.all(B < 2e-3)
    assert np.all(np.abs(T / T_H - 1) < 2e-4)  # near the Hopf: T ≈ 2π/ω_H (1 + O(B − B_H))
    slope, T0 = np.polyfit(B, T, 1)
    assert T0 == pytest.approx(T_H, rel=1e-5)
    a2 = np.array(br["ptp"]) ** 2
    s2, c2 = np.polyfit(B, a2, 1)
    assert abs(-c2 / s2) < 1e-4  # ptp² → 0 at B_H (to 10 % of the distance from it)
    # ... with the slope of the normal form: x ≈ x* + 2ε Re(q e^{iωt}), ε² = Re λ' δ / |Re c1|
    # (Re λ' = 1/2), q = (a s, a c s) with s_i = sin(π x_i), c = (iω − B + 1 + Dκ_1)/A², |q| = 1
    # => ptp of v_i = 4ε |a| |c| s_i; the largest, mid-domain, gives ptp² ≈ 16 (δ/2) |a c|² / |Re c1|
    from contin.problems import brusselator_1d as b

    N, A, D = 1000, 1.0, 1e-4
    c = (1j * large["omega_H"] - (large["B_H"] - 1) + D * b.kappa(N)) / A**2
    a2_q = 1.0 / ((1 + abs(c) ** 2) * (N + 1) / 2)
    re_c1 = abs(large["H"]["l1"] * large["H"]["omega"])
    assert s2 == pytest.approx(16 * 0.5 * a2_q * abs(c) ** 2 / re_c1, rel=0.1)  # measured 4 %
    radial = np.array([np.delete(row, np.argmin(np.abs(row - 1)))[0] for row in mu])
    np.testing.assert_allclose(radial.real, np.exp(-B * T), rtol=1e-3)


@pytest.mark.slow
def test_large_brusselator_continuation_steps_need_no_dense_matrix(large):
    """The matrix-free continuation steps (Newton–GMRES on JVPs, Arnoldi on JVPs) need far less
    memory than any n × n matrix chain: one dense 2000 × 2000 float64 matrix is 32 MB, the
    Jacobian chain of 1000 RK4 steps (one n × n block per step) 32 GB; the steps' extra peak
    resident memory stays far below the chain (measured alone it stays below one dense matrix,
    ≤ 2 MB; under a loaded machine the kernel's high-water mark has been seen to include up to
    1.2 GB of unrelated allocator growth, so the assertion keeps a margin against the chain).
    (The start phase — equilibria with a dense Jacobian, and cycles' Hopf start with dense
    eigen-decompositions — is O(n²) and reported.)"""
    if not large["memory_exact"]:
        pytest.skip("/proc/self/clear_refs is not writable here: per-phase peaks unavailable")
    n, steps = 2000, 1000
    dense_mb = n * n * 8 / 2**20
    chain_mb = steps * dense_mb
    assert large["steps_extra_mb"] < chain_mb / 10, large


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--large":
        _large_case(sys.argv[2])
    else:
        sys.exit("usage: python tests/test_shooting.py --large OUT.json")
