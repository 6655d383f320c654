"""Benchmark of periodic-orbit continuation (``contin.cycles``): cost per point against a plain
SciPy shooting baseline, the dense/Krylov crossover in the state dimension, and single against
multiple shooting.

What it measures
----------------
Three parts, each run in this one process (one case of part (b) in a subprocess, for its memory):

(a) ``branch``: the periodic branch of the seed wheelset from its Hopf point H1
    (``contin.equilibria("aki_wheelset", "v", stop=400.0)``, then ``contin.cycles(h,
    stop=200.0)`` with the default ``Shooting()``: single shooting, 400 RK4 steps per period,
    dense linear algebra). The branch is subcritical: it runs down in ``v`` to a fold of cycles
    (LPC, ~219.7 m/s) and back up until it leaves the parameter window.

    * ``first_call_s``: the first ``cycles`` call in the process (traces and compiles the shooting
      corrector, the orbit extent, the bilinear form ...); ``compile_s``: that minus the best
      post-compile run of the same call (``repeats`` runs; ``retraces`` must be 0).
    * ``per_point_ms``: best run / points stored on the branch (special points included).
      ``first_k_per_point_ms``: the same from the ``on_point`` time stamps of points 0 .. K-1
      (the first K = 20 points, before the fold), the stretch the baseline computes.
    * ``baseline_per_point_ms``: a straightforward SciPy single shooting at the same ``v`` values
      as contin's first K points: numpy right-hand side, ``solve_ivp`` DOP853 (``rtol=1e-10``,
      ``atol=1e-14``) for the flow, the monodromy matrix by forward differences of the flow,
      ``scipy.optimize.fsolve`` on ``[phi(x0, T) - x0; (x0 - x_ref).f(x_ref)] = 0`` (unknowns
      ``x0, T``; the Jacobian ``[[M - I, f(phi)], [f(x_ref), 0]]`` as ``fprime``; ``x_ref``: the
      previous solution) from a secant prediction in ``v`` (the first guess is contin's first
      orbit), then the Floquet multipliers as eigenvalues of a fresh monodromy matrix. Natural
      continuation cannot pass the fold, so it stops before it. ``ratio`` =
      ``first_k_per_point_ms / baseline_per_point_ms``: contin per point over SciPy per point on
      the same stretch (below 1: contin is faster). ``baseline_period_dev`` (max relative
      difference of the period) and ``baseline_multiplier_dev`` (max difference of the moduli of
      the multipliers) show that both computed the same orbits.
    * ``where time goes`` (JSON): ``engine_s`` (inside ``contin.continuation.run``),
      ``corrector_calls``, ``compiled_call_ms`` (one compiled corrector call at a mid-branch point,
      device arrays in, ``block_until_ready``; its Newton iterations are in
      ``newton_iterations_at_probe``, the branch's mean in ``mean_newton_iterations``; failed
      calls run all ``max_newton_iter`` iterations), ``describe_ms`` (``CycleCurve.describe`` at
      that point: Floquet multipliers from the Jacobian, orbit extent), and ``time_shares``: one
      extra run with timers wrapped around contin's parts (corrector calls, describe, accept,
      test functions, Hopf start, building the Branch, the rest), printed under the table.

(b) ``crossover``: one periodic-orbit continuation step (the compiled corrector: Newton on the
    bordered shooting system plus the new tangent) with ``Shooting(linear="dense")`` against
    ``Shooting(linear="gmres")`` at growing state dimension n, on the 1-D Brusselator
    ``problems/brusselator_1d.py`` (``make(N)``, n = 2N; a local ring of N diffusively coupled
    Brusselator cells if that file is missing or its interface differs). 1000 RK4 steps per
    period for every n (the fine grid needs ~905 for RK4 stability). At each n: the first orbit
    is corrected from a Hopf-normal-form prediction (amplitude 0.1 along the critical mode; this
    call also compiles: ``first_s``), then one continuation step (predictor ``ds = 0.02`` along the
    tangent, phase reference updated) is timed (``step_s``, best of up to ``repeats``; slow ones
    once). ``newton_it``: Newton iterations of that step; ``per_solve_ms`` = ``step_s`` /
    (``newton_it`` + 1), the +1 being the tangent solve; for GMRES ``jvps_per_solve`` =
    ``per_solve_ms`` / one JVP of the residual (about the number of Krylov iterations).
    ``floquet_s``: ``describe`` at the corrected orbit (dense: eigenvalues of the monodromy
    matrix read off the Jacobian; GMRES: Arnoldi on JVPs, the 8 multipliers of largest modulus),
    second call. Dense is skipped where its step would take longer than a cap (20 s, 5 s with
    ``--quick``; estimated from the
    last dense case as ~n^2; the estimate is shown). ``dense/gmres`` = dense ``step_s`` / gmres
    ``step_s``; ``crossover_n`` (JSON): the n where that ratio crosses 1 (log-log interpolation
    between the measured sizes). The largest n with gmres runs in a fresh subprocess, whose peak
    resident memory (``resource.getrusage(RUSAGE_SELF).ru_maxrss``, launched through a small
    intermediate process because Linux carries ``ru_maxrss`` over fork and exec; ``VmHWM`` from
    ``/proc`` as a check) is reported, with the same process's peak after importing contin and
    starting JAX, before the case (``rss_baseline_mb``).

(c) ``segments``: the wheelset branch of (a) with ``Shooting(segments=m)``, m = 1, 2, 4, 8 (400 RK4
    steps per period in all, 400/m per segment: the same discrete flow map, so the branches must
    agree to the Newton tolerance), and with ``Collocation(ntst=20, ncol=4)`` (the second orbit
    method: another discretisation, so its LPC differs by its discretisation error).
    ``per_point_ms`` (best post-compile run / points), ``ratio`` = this method / single shooting
    per point, ``first_call_s``, the LPC speed and its difference from single shooting.

Timings are ``time.perf_counter`` wall times on whatever JAX backend is active (``environment``
in the JSON line), float64. On a small shared machine single numbers move by tens of percent
between runs; compare ratios from the same run. NumPy's LAPACK (the Floquet eigenvalues, fsolve)
runs with whatever thread count the environment sets (``OPENBLAS_NUM_THREADS``; recorded).

Usage: ``python benchmarks/bench_cycles.py [--quick] [--repeats N]`` (``--quick``: one run per
measurement, n up to 128, segments 1 and 4; ``--sizes`` picks the n of part (b), default 8, 32,
128, 256, 512, 2000). The tables go to stdout, followed by exactly one JSON
line ``{"benchmark": "cycles", ...}``; progress goes to stderr. A part that raises a contin error
gives a ``FAILED`` line (and an ``error`` in the JSON), the others still run, and the exit status
is 1.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_equilibria import check_numpy_model, wheelset_f, wheelset_jac  # noqa: E402

STEPS_B = 1000      # RK4 steps per period in part (b)
K_BASELINE = 20     # points of the branch the SciPy baseline computes


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def vmhwm_mb() -> float | None:
    """Peak resident set of this process's own address space (Linux ``VmHWM``), or None."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


# ---------------------------------------------------------------------------------------------
# (a) the SciPy baseline: single shooting at fixed v, natural continuation
# ---------------------------------------------------------------------------------------------
def scipy_shooting(params, values, x_first, T_first, rtol=1e-10, atol=1e-14, fd=1e-6):
    """Periodic orbits of the wheelset at each ``v`` in ``values``; ``(Z, multipliers, failures,
    flows)`` with ``Z[i] = (x0, T)``."""
    p = dict(params)
    nflow = [0]

    def flow(x0, T):
        nflow[0] += 1
        sol = solve_ivp(lambda t, x: wheelset_f(x, p), (0.0, T), x0, method="DOP853", rtol=rtol,
                        atol=atol)
        return sol.y[:, -1]

    cache = {}

    def phi(z):  # fsolve evaluates F and fprime at the same z: integrate once
        key = (z.tobytes(), p["v"])
        if key not in cache:
            cache.clear()
            cache[key] = flow(z[:4], z[4])
        return cache[key]

    def monodromy(z, xT):
        x0, T = z[:4], z[4]
        M = np.empty((4, 4))
        scale = float(np.max(np.abs(x0)))
        for j in range(4):
            d = fd * max(abs(x0[j]), 1e-2 * scale)
            xh = x0.copy()
            xh[j] += d
            M[:, j] = (flow(xh, T) - xT) / d
        return M

    Z, mus, failures = [], [], 0
    for i, v in enumerate(values):
        p["v"] = float(v)
        if i == 0:
            guess = np.concatenate([x_first, [T_first]])
        elif i == 1:
            guess = Z[-1]
        else:
            guess = Z[-1] + (Z[-1] - Z[-2]) * ((v - values[i - 1]) / (values[i - 1] - values[i - 2]))
        xr = guess[:4].copy() if i == 0 else Z[-1][:4].copy()
        fr = wheelset_f(xr, p)

        def F(z):
            return np.concatenate([phi(z) - z[:4], [(z[:4] - xr) @ fr]])

        def J(z):
            xT = phi(z)
            Jm = np.zeros((5, 5))
            Jm[:4, :4] = monodromy(z, xT) - np.eye(4)
            Jm[:4, 4] = wheelset_f(xT, p)
            Jm[4, :4] = fr
            return Jm

        z, info, ier, _ = fsolve(F, guess, fprime=J, xtol=1e-10, full_output=True)
        failures += int(ier != 1 and float(np.max(np.abs(info["fvec"]))) > 1e-8)
        mu = np.linalg.eigvals(monodromy(z, phi(z)))
        mus.append(mu[np.argsort(-np.abs(mu), kind="stable")])
        Z.append(z)
    return np.array(Z), np.array(mus), failures, nflow[0]


# ---------------------------------------------------------------------------------------------
# (b) the scalable problem and one continuation step at dimension n
# ---------------------------------------------------------------------------------------------
def ring_brusselator(N: int):
    """Fallback scalable problem: a ring of N Brusselator cells, nearest-neighbour diffusion."""
    import jax.numpy as jnp
    from contin import Problem

    def ring(x, p):
        u, v = x[:N], x[N:]
        lap = lambda w: jnp.roll(w, 1) - 2.0 * w + jnp.roll(w, -1)
        u2v = u * u * v
        return jnp.concatenate([p["A"] - (p["B"] + 1.0) * u + u2v + p["d1"] * lap(u),
                                p["B"] * u - u2v + p["d2"] * lap(v)])

    A = 1.0
    B_H = 1.0 + A * A  # the homogeneous mode of the ring: the single cell's Hopf point
    prob = Problem(ring, x0=np.concatenate([np.full(N, A), np.full(N, B_H / A)]),
                   params={"A": A, "B": B_H, "d1": 0.05, "d2": 0.05}, name=f"ring_brusselator_{N}")
    mode = np.ones(N) / math.sqrt(N)
    return prob, B_H, mode


def scalable(N: int, source: str):
    """``(problem, param, p_H, omega, x_star, q, source)``: a problem with n = 2N states, its Hopf
    point in ``param``, the critical eigenvector ``q`` (complex, unit norm)."""
    import jax
    import jax.numpy as jnp

    prob = None
    if source == "brusselator_1d":
        path = os.path.join(os.path.dirname(HERE), "problems", "brusselator_1d.py")
        try:
            spec = importlib.util.spec_from_file_location("_bench_brusselator_1d", path)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            base = mod.make(N)
            p = base.params
            A, D1, D2, L = p["A"], p["D1"], p["D2"], p["L"]
            dx = L / (N + 1)
            k1 = 4.0 / dx**2 * math.sin(math.pi * dx / (2.0 * L)) ** 2
            B_H = 1.0 + A * A + (D1 + D2) * k1
            prob = base.with_params(B=B_H)
            mode = np.sin(math.pi * dx * np.arange(1, N + 1) / L)
            mode /= np.linalg.norm(mode)
        except Exception as e:  # missing file or another interface: fall back
            log(f"note: problems/brusselator_1d.py unusable ({type(e).__name__}: {e}); "
                "using the local Brusselator ring")
            prob, source = None, "ring"
    if prob is None:
        prob, B_H, mode = ring_brusselator(N)
        source = "ring"
    A = prob.params["A"]
    J0 = np.array([[B_H - 1.0, A * A], [-B_H, -A * A]])
    lam, V = np.linalg.eig(J0)
    i = int(np.argmax(lam.imag))
    q = np.concatenate([mode * V[0, i], mode * V[1, i]])
    q /= np.linalg.norm(q)
    x_star = np.concatenate([np.full(N, A), np.full(N, B_H / A)])
    pvec = jnp.asarray(prob.param_vector())
    # check: x_star is an equilibrium and J q = i omega q (two JVPs), else the formulas are stale
    fx = np.asarray(prob.f(jnp.asarray(x_star), pvec))
    jv = lambda w: np.asarray(jax.jvp(lambda y: prob.f(y, pvec), (jnp.asarray(x_star),),
                                      (jnp.asarray(w),))[1])
    Jq = jv(q.real) + 1j * jv(q.imag)
    omega = float((np.vdot(q, Jq)).imag)
    bad = np.max(np.abs(fx)) > 1e-10 or np.max(np.abs(Jq - 1j * omega * q)) > 1e-8 * max(1, omega)
    if bad:
        if source == "ring":
            raise SystemExit("internal error: the ring's Hopf data are wrong")
        log("note: brusselator_1d's Hopf point is not where its docstring says; using the ring")
        return scalable(N, "ring")
    return prob, "B", B_H, omega, x_star, q, source


def crossover_case(N: int, linear: str, source: str, repeats: int, cap_s: float | None = None):
    """First correction (compiles) and one timed continuation step at n = 2N; a dict."""
    import jax
    import jax.numpy as jnp
    from contin.continuation import Point, Settings
    from contin.curves.cycle import CycleCurve
    from contin.orbits import Shooting

    prob, param, p_h, omega, x_star, q, source = scalable(N, source)
    n = prob.n
    sh = Shooting(steps=STEPS_B, linear=linear)
    T0 = 2 * math.pi / omega
    x0 = x_star + 2 * 0.05 * q.real
    d = q.real / np.linalg.norm(q.real)
    curve = CycleCurve(prob, prob.param_names.index(param), sh, x0, T0)
    st = Settings()
    tol, mi = jnp.asarray(st.newton_tol), jnp.asarray(st.max_newton_iter)
    correct = curve.fns["correct"]
    m = n + 2
    u_pred = np.concatenate([x0, [T0, p_h]])
    t0 = np.concatenate([d, [0.0, 0.0]])

    def unpack(out):
        out = np.asarray(out)
        J = out[2 * m: 2 * m + (m - 1) * m].reshape(m - 1, m) if linear == "dense" else None
        return Point(out[:m].copy(), out[m:2 * m].copy(), J, int(out[-4]), float(out[-2]), 0.0), \
            bool(out[-3])

    first_s, out = timed(lambda: jax.block_until_ready(correct(u_pred, t0, curve.args, tol, mi)))
    pt, ok = unpack(out)
    if not ok:
        return {"n": n, "linear": linear, "source": source, "error": "first correction failed"}
    curve.accept(pt)
    ds = 0.02
    u1, t1 = pt.u + ds * pt.t, pt.t
    step_s, step_pt, step_ok = math.inf, None, False
    for r in range(repeats):
        dt, out = timed(lambda: jax.block_until_ready(correct(u1, t1, curve.args, tol, mi)))
        step_s = min(step_s, dt)
        step_pt, step_ok = unpack(out)
        if dt > 2.0:  # slow: once is enough
            break
    fl1, info = timed(lambda: curve.describe(pt))   # first call compiles extent / monodromy JVP
    fl2, info = timed(lambda: curve.describe(pt))
    row = {"n": n, "linear": linear, "source": source, "steps": STEPS_B, "first_s": first_s,
           "step_s": step_s, "newton_it": step_pt.newton_iterations, "step_converged": step_ok,
           "first_newton_it": pt.newton_iterations,
           "per_solve_ms": step_s / (step_pt.newton_iterations + 1) * 1e3,
           "floquet_first_s": fl1, "floquet_s": fl2,
           "trivial_error": info["trivial_error"],
           "multipliers": [[float(z.real), float(z.imag)] for z in info["multipliers"][:4]],
           "period": float(pt.u[n]), "param": float(pt.u[-1])}
    if linear == "gmres":
        res = curve.fns["residual"]
        jvp = jax.jit(lambda u, v, a: jax.jvp(lambda w: res(w, a), (u,), (v,))[1])
        ud, vd = jnp.asarray(pt.u), jnp.asarray(pt.t)
        jax.block_until_ready(jvp(ud, vd, curve.args))
        best = math.inf
        for _ in range(3):
            dt, _ = timed(lambda: jax.block_until_ready(jvp(ud, vd, curve.args)))
            best = min(best, dt)
        row["jvp_ms"] = best * 1e3
        row["jvps_per_solve"] = row["per_solve_ms"] / row["jvp_ms"]
    row["rss_mb"] = rss_mb()
    row["vmhwm_mb"] = vmhwm_mb()
    return row


def worker(argv):
    """``--worker N LINEAR SOURCE REPEATS``: one crossover case in this (fresh) process; prints
    one JSON line. ``N = 0``: only import contin and start JAX (the memory baseline)."""
    N, linear, source, repeats = int(argv[0]), argv[1], argv[2], int(argv[3])
    import contin  # noqa: F401
    import jax
    import jax.numpy as jnp

    jax.block_until_ready(jax.jit(lambda a: a + 1.0)(jnp.ones(2)))
    before = {"rss_before_mb": rss_mb(), "vmhwm_before_mb": vmhwm_mb()}
    if N == 0:
        print(json.dumps(before))
        return 0
    row = crossover_case(N, linear, source, repeats)
    row.update(before)
    print(json.dumps(row))
    return 0


# Linux keeps a process's ru_maxrss across fork and exec: a worker forked straight from this
# (large) process would report at least this process's resident size. A small intermediate
# Python forks the worker instead, so the worker's ru_maxrss is its own.
_LAUNCH = "import subprocess, sys; sys.exit(subprocess.call(sys.argv[1:]))"


def run_worker(N, linear, source, repeats, timeout):
    cmd = [sys.executable, "-c", _LAUNCH, sys.executable, os.path.abspath(__file__), "--worker",
           str(N), linear, source, str(repeats)]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"n": 2 * N, "linear": linear, "error": f"subprocess timed out after {timeout} s"}
    lines = [ln for ln in out.stdout.strip().splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        return {"n": 2 * N, "linear": linear,
                "error": f"subprocess failed (rc {out.returncode}): {out.stderr.strip()[-400:]}"}
    return json.loads(lines[-1])


#: the collocation row of part (c): AUTO's default NCOL=4 on 20 mesh intervals
COLLOCATION = "colloc20x4"


def orbit_method(m):
    """Part (c)'s orbit method: ``Shooting(segments=m)`` for an integer, else collocation."""
    import contin

    return contin.Shooting(segments=m) if isinstance(m, int) else contin.Collocation(ntst=20,
                                                                                     ncol=4)


def instrumented_run(fn) -> dict:
    """Run ``fn`` (one ``contin.cycles`` call) once with timers wrapped around contin's parts:
    seconds in the corrector calls (compiled Newton + tangent, transfer, Point), ``describe``
    (Floquet multipliers, orbit extent), ``accept`` (new phase reference), the test functions,
    the Hopf start (normal-form prediction), building the Branch; ``other``: the rest (engine
    bookkeeping, predictor, step control). Not the timed runs: the wrappers cost a little."""
    cont = sys.modules["contin.continuation"]
    cyc = sys.modules["contin.curves.cycle"]
    start = sys.modules["contin.curves.cycle_start"]
    detect = sys.modules["contin.curves.detect"]
    acc: dict = {}
    patched = []

    def wrap(owner, name, key):
        orig = owner.__dict__[name]
        func = orig.__func__ if isinstance(orig, staticmethod) else orig

        def timed_call(*a, **k):
            t0 = time.perf_counter()
            try:
                return func(*a, **k)
            finally:
                acc[key] = acc.get(key, 0.0) + time.perf_counter() - t0

        setattr(owner, name, staticmethod(timed_call) if isinstance(orig, staticmethod)
                else timed_call)
        patched.append((owner, name, orig))

    wrap(cont.Corrector, "__call__", "corrector")
    wrap(cyc.CycleCurve, "describe", "describe")
    wrap(cyc.CycleCurve, "accept", "accept")
    for name in ("_tp", "_pd_value", "_ns_value", "_lpc_confirm", "_bpc_confirm", "_pd_confirm",
                 "_ns_confirm", "_pd_crossed", "_ns_crossed"):
        if name in cyc.CycleCurve.__dict__:
            wrap(cyc.CycleCurve, name, "test_functions")
    wrap(detect.BorderedDeterminant, "value", "test_functions")
    for name, key in (("_hopf_start", "hopf_start"), ("build_branch", "build_branch")):
        wrap(start, name, key)
    try:
        total, _ = timed(fn)
    finally:
        for owner, name, orig in reversed(patched):
            setattr(owner, name, orig)
    # corrector calls made inside describe/test functions are not double counted: none are
    acc["other"] = total - sum(acc.values())
    acc["total"] = total
    return acc


# ---------------------------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------------------------
def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--worker":
        return worker(argv[1:])
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="fast smoke run: one post-compile run, n <= 128, segments 1 and 4")
    ap.add_argument("--repeats", type=int, default=None,
                    help="post-compile runs per measurement (default 3, 1 with --quick)")
    ap.add_argument("--sizes", type=str, default=None,
                    help="comma-separated state dimensions n (even) for part (b)")
    args = ap.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 3)
    sizes = ([int(s) for s in args.sizes.split(",")] if args.sizes
             else [8, 32, 128] if args.quick else [8, 32, 128, 256, 512, 2000])
    # shooting with m segments, and collocation (ntst x ncol) through the same OrbitMethod seam
    segments = (1, 4, COLLOCATION) if args.quick else (1, 2, 4, 8, COLLOCATION)
    dense_cap = 5.0 if args.quick else 20.0
    t_start = time.perf_counter()

    t0 = time.perf_counter()
    import contin
    import_s = time.perf_counter() - t0
    import jax
    import jax.numpy as jnp

    cont = sys.modules["contin.continuation"]
    jax_init_s, _ = timed(lambda: jax.block_until_ready(jax.jit(lambda a: a + 1.0)(jnp.ones(2))))
    wheel = contin.load_problem("aki_wheelset")
    check_numpy_model(wheel, wheelset_f, wheelset_jac, np.random.default_rng(0))

    def traces():
        return sum(cont.trace_counts.values())

    results, errors = {}, []

    # ---- (a) the wheelset branch -----------------------------------------------------------------
    log("(a) wheelset: equilibria ...")
    part_a = None
    branches = {}
    try:
        eq_first_s, eq = timed(lambda: contin.equilibria(wheel, "v", stop=400.0))
        h = eq.special("H", 1)

        def cycles_run(m=1, stamps=None):
            on_point = (lambda i, pt: stamps.append(time.perf_counter())) if stamps is not None \
                else None
            return contin.cycles(h, stop=200.0, method=orbit_method(m), on_point=on_point)

        def measure_branch(m):
            n0 = traces()
            first_s, br = timed(lambda: cycles_run(m))
            comp, n1 = traces() - n0, traces()
            run_s, best, best_stamps = math.inf, None, None
            for _ in range(repeats):
                stamps = []
                t0 = time.perf_counter()
                b = cycles_run(m, stamps)
                dt = time.perf_counter() - t0
                if dt < run_s:
                    run_s, best, best_stamps = dt, b, [s - t0 for s in stamps]
            return dict(first_s=first_s, run_s=run_s, branch=best, stamps=best_stamps,
                        compilations=comp, retraces=traces() - n1)

        log("(a) wheelset: cycles from H1 ...")
        ma = measure_branch(1)
        br = ma["branch"]
        branches[1] = ma
        K = K_BASELINE
        lpc = [sp.index for sp in br.special_points if sp.type == "LPC"]
        K = min(K, lpc[0] if lpc else len(br))
        stamps = ma["stamps"]
        first_k_pp = (stamps[K - 1] - stamps[0]) / (K - 1)
        log(f"(a) SciPy single-shooting baseline at {K} speeds ...")
        base_s = math.inf
        for _ in range(repeats):
            dt, (Z, mus, fails, nflows) = timed(lambda: scipy_shooting(
                wheel.params, br.values[:K], br.x[0], br.period[0]))
            base_s = min(base_s, dt)
        period_dev = float(np.max(np.abs(Z[:, 4] - br.period[:K]) / br.period[:K]))
        mult_dev = float(np.max(np.abs(np.sort(np.abs(mus), axis=1)
                                       - np.sort(np.abs(br.multipliers[:K]), axis=1))))
        # where the time goes: one compiled corrector call and one describe at a mid-branch point
        from contin.continuation import Point, Settings
        from contin.curves.cycle import CycleCurve

        i = K // 2
        at = wheel.with_params(v=float(br.values[i]))
        curve = CycleCurve(at, at.param_names.index("v"), contin.Shooting(),
                           br.x[max(i - 1, 0)], float(br.period[0]))
        u = np.concatenate([br.x[i], [br.period[i], br.values[i]]])
        t = np.asarray(br.tangent[i], float)
        ud, td = jnp.asarray(u), jnp.asarray(t)
        st = Settings()
        tol, mi = jnp.asarray(st.newton_tol), jnp.asarray(st.max_newton_iter)
        comp = curve.fns["correct"]
        out = np.asarray(comp(ud, td, curve.args, tol, mi))
        best_c = best_d = math.inf
        mm = u.size
        pt = Point(out[:mm], out[mm:2 * mm], out[2 * mm: 2 * mm + (mm - 1) * mm].reshape(mm - 1, mm),
                   int(out[-4]), float(out[-2]), 0.0)
        for _ in range(5):
            dt, _ = timed(lambda: jax.block_until_ready(comp(ud, td, curve.args, tol, mi)))
            best_c = min(best_c, dt)
            dt, _ = timed(lambda: curve.describe(pt))
            best_d = min(best_d, dt)
        shares = instrumented_run(lambda: cycles_run(1))
        engine, calls = br.stats["seconds"], br.stats["corrector_calls"]
        part_a = {
            "part": "a", "task": "wheelset:H1->cycles", "points": len(br),
            "status": br.status, "message": br.message,
            "lpc_v": float(br.special("LPC", 1).params["v"]) if lpc else None,
            "equilibria_first_call_s": eq_first_s,
            "first_call_s": ma["first_s"], "run_s": ma["run_s"],
            "compile_s": ma["first_s"] - ma["run_s"],
            "per_point_ms": ma["run_s"] / len(br) * 1e3,
            "first_k": K, "first_k_per_point_ms": first_k_pp * 1e3,
            "baseline_per_point_ms": base_s / K * 1e3,
            "ratio": first_k_pp / (base_s / K),
            "baseline_flows_per_point": nflows / K, "baseline_failures": fails,
            "baseline_period_dev": period_dev, "baseline_multiplier_dev": mult_dev,
            "engine_s": engine, "corrector_calls": int(calls),
            "rejected_steps": int(br.stats["rejected_steps"]),
            "compiled_call_ms": best_c * 1e3, "describe_ms": best_d * 1e3,
            "newton_iterations_at_probe": pt.newton_iterations,
            "mean_newton_iterations": float(np.mean(br.newton_iterations)),
            "time_shares": shares,
            "compilations": ma["compilations"], "retraces": ma["retraces"],
        }
        results["branch"] = part_a
    except contin.ContinError as e:
        log(f"error: (a): {e}")
        errors.append(f"(a) {type(e).__name__}: {e}")
        results["branch"] = {"part": "a", "error": f"{type(e).__name__}: {e}"}

    # ---- (b) dense vs gmres crossover -------------------------------------------------------------
    log("(b) crossover ...")
    source = "brusselator_1d" if os.path.exists(os.path.join(os.path.dirname(HERE), "problems",
                                                             "brusselator_1d.py")) else "ring"
    rows_b = []
    largest = max(sizes)
    last_dense = None
    try:
        for n in sizes:
            N = n // 2
            row = {"n": n}
            for linear in ("dense", "gmres"):
                if linear == "dense" and last_dense is not None:
                    est = last_dense[1] * (n / last_dense[0]) ** 2
                    if est > dense_cap:
                        row["dense"] = {"skipped": True, "estimated_step_s": est}
                        log(f"  n={n} dense: skipped (estimated step {est:.0f} s > {dense_cap:g} s)")
                        continue
                log(f"  n={n} {linear} ...")
                if linear == "gmres" and n == largest:
                    r = run_worker(N, linear, source, repeats, timeout=420)
                    r["subprocess"] = True
                else:
                    r = crossover_case(N, linear, source, repeats)
                if "source" in r:
                    source = r["source"]
                row[linear] = r
                if linear == "dense" and "error" not in r:
                    last_dense = (n, r["step_s"])
            d, g = row.get("dense", {}), row.get("gmres", {})
            if "step_s" in d and "step_s" in g:
                row["dense_over_gmres"] = d["step_s"] / g["step_s"]
            rows_b.append(row)
        # crossover: first measured n where gmres is faster, interpolated in log-log
        cross = None
        ratios = [(r["n"], r["dense_over_gmres"]) for r in rows_b if "dense_over_gmres" in r]
        for (n0, r0), (n1, r1) in zip(ratios, ratios[1:]):
            if r0 < 1.0 <= r1:
                w = -math.log(r0) / (math.log(r1) - math.log(r0))
                cross = math.exp(math.log(n0) + w * (math.log(n1) - math.log(n0)))
                break
        if cross is None and ratios and ratios[0][1] >= 1.0:
            cross = f"<= {ratios[0][0]}"
        if cross is None and ratios:
            cross = f"> {ratios[-1][0]}"
        big = next((r.get("gmres", {}) for r in rows_b if r["n"] == largest), {})
        results["crossover"] = {"part": "b", "source": source, "steps": STEPS_B, "rows": rows_b,
                                "crossover_n": cross, "largest_n": largest,
                                "largest_gmres_rss_mb": big.get("rss_mb"),
                                "largest_gmres_vmhwm_mb": big.get("vmhwm_mb"),
                                "rss_baseline_mb": big.get("rss_before_mb"),
                                "vmhwm_baseline_mb": big.get("vmhwm_before_mb")}
    except contin.ContinError as e:
        log(f"error: (b): {e}")
        errors.append(f"(b) {type(e).__name__}: {e}")
        results["crossover"] = {"part": "b", "error": f"{type(e).__name__}: {e}", "rows": rows_b}

    # ---- (c) single vs multiple shooting ----------------------------------------------------------
    log("(c) segments ...")
    rows_c = []
    if part_a is not None:
        for m in segments:
            log(f"  segments={m} ...")
            try:
                mc = branches[m] if m in branches else measure_branch(m)
            except contin.ContinError as e:
                rows_c.append({"segments": m, "error": f"{type(e).__name__}: {e}"})
                errors.append(f"(c) m={m}: {e}")
                continue
            b = mc["branch"]
            lp = [sp for sp in b.special_points if sp.type == "LPC"]
            rows_c.append({"segments": m, "unknowns": orbit_method(m).size(4) + 1,
                           "points": len(b),
                           "first_call_s": mc["first_s"], "run_s": mc["run_s"],
                           "compile_s": mc["first_s"] - mc["run_s"],
                           "per_point_ms": mc["run_s"] / len(b) * 1e3,
                           "corrector_calls": int(b.stats["corrector_calls"]),
                           "engine_s": b.stats["seconds"],
                           "lpc_v": float(lp[0].params["v"]) if lp else None,
                           "lpc_converged": bool(lp[0].converged) if lp else None,
                           "status": b.status, "retraces": mc["retraces"]})
        ref = rows_c[0] if rows_c and "error" not in rows_c[0] else None
        for r in rows_c:
            if ref and "error" not in r:
                r["ratio"] = r["per_point_ms"] / ref["per_point_ms"]
                r["lpc_dv"] = (r["lpc_v"] - ref["lpc_v"]) if (r["lpc_v"] is not None and
                                                              ref["lpc_v"] is not None) else None
    results["segments"] = {"part": "c", "rows": rows_c}

    # ---- output -----------------------------------------------------------------------------------
    def f(v, fmt, width):
        return ("-" if v is None else fmt.format(v)).rjust(width)

    print("(a) wheelset periodic branch from H1 (single shooting, 400 RK4 steps, dense)")
    if part_a is None:
        print(f"FAILED: {results['branch'].get('error')}")
    else:
        a = part_a
        hdr = ("points  first_call_s  compile_s   run_s  per_point_ms  first20_pp_ms  "
               "baseline_pp_ms   ratio")
        print(hdr)
        print("-" * len(hdr))
        print(f"{a['points']:>6d}{a['first_call_s']:>14.3f}{a['compile_s']:>11.3f}"
              f"{a['run_s']:>8.3f}{a['per_point_ms']:>14.2f}{a['first_k_per_point_ms']:>15.2f}"
              f"{a['baseline_per_point_ms']:>16.2f}{a['ratio']:>8.3f}")
        print(f"  LPC at v={a['lpc_v']:.6f}; {a['corrector_calls']} corrector calls "
              f"({a['rejected_steps']} rejected steps); engine {a['engine_s'] * 1e3:.0f} ms of "
              f"{a['run_s'] * 1e3:.0f} ms; one compiled corrector call {a['compiled_call_ms']:.2f} ms"
              f" ({a['newton_iterations_at_probe']} Newton it.), describe {a['describe_ms']:.2f} ms;"
              f" mean Newton it. per stored point {a['mean_newton_iterations']:.2f}; compilations "
              f"{a['compilations']}, retraces {a['retraces']}; equilibria first call "
              f"{a['equilibria_first_call_s']:.2f} s")
        sh_ = a["time_shares"]
        print("  where the time of one run goes (instrumented run, ms): " + ", ".join(
            f"{k} {sh_[k] * 1e3:.0f}" for k in ("corrector", "describe", "accept",
                                                "test_functions", "hopf_start", "build_branch",
                                                "other", "total") if k in sh_))
        print(f"  baseline: {a['baseline_flows_per_point']:.1f} solve_ivp calls per point, "
              f"{a['baseline_failures']} failures, period dev {a['baseline_period_dev']:.1e}, "
              f"multiplier dev {a['baseline_multiplier_dev']:.1e}")
    print()
    print(f"(b) dense vs gmres, one continuation step ({results['crossover'].get('source')}, "
          f"{STEPS_B} RK4 steps/period)")
    hdr = ("     n  dense_step_s  gmres_step_s  dense/gmres  it_d  it_g  dense_first_s  "
           "gmres_first_s  floq_d_s  floq_g_s  jvps/solve")
    print(hdr)
    print("-" * len(hdr))
    for r in rows_b:
        d, g = r.get("dense", {}), r.get("gmres", {})
        ds = (f"~{d['estimated_step_s']:.0f} (skip)".rjust(12) if d.get("skipped")
              else "ERR".rjust(12) if "error" in d else f(d.get("step_s"), "{:.3f}", 12))
        print(f"{r['n']:>6d}  {ds}  {f(g.get('step_s'), '{:.3f}', 12)}  "
              f"{f(r.get('dense_over_gmres'), '{:.2f}', 11)}  {f(d.get('newton_it'), '{:d}', 4)}  "
              f"{f(g.get('newton_it'), '{:d}', 4)}  {f(d.get('first_s'), '{:.2f}', 13)}  "
              f"{f(g.get('first_s'), '{:.2f}', 13)}  {f(d.get('floquet_s'), '{:.3f}', 8)}  "
              f"{f(g.get('floquet_s'), '{:.3f}', 8)}  {f(g.get('jvps_per_solve'), '{:.0f}', 10)}")
        for k, x in (("dense", d), ("gmres", g)):
            if "error" in x:
                print(f"  n={r['n']} {k}: FAILED: {x['error']}")
    cb = results["crossover"]
    cn = cb.get("crossover_n")
    cmsg = ("not determined" if cn is None else f"gmres faster than dense from n ~ {cn:.0f}"
            if not isinstance(cn, str) else f"gmres faster than dense for n {cn}"
            if cn.startswith("<")
            else f"dense faster than gmres at every n measured (crossover at n {cn})")
    print(f"  {cmsg}; "
          f"peak RSS at n={cb.get('largest_n')} with gmres (own subprocess): "
          f"{f(cb.get('largest_gmres_rss_mb'), '{:.0f}', 0)} MB (of which import contin + JAX start: "
          f"{f(cb.get('rss_baseline_mb'), '{:.0f}', 0)} MB)")
    print()
    print("(c) orbit methods on the wheelset branch: shooting with m segments (400 RK4 steps per "
          f"period in all) and {COLLOCATION}")
    hdr = ("segments  unknowns  points  first_call_s  per_point_ms  ratio  corrector_calls  "
           "LPC_v          dv_vs_m1")
    print(hdr)
    print("-" * len(hdr))
    for r in rows_c:
        if "error" in r:
            print(f"{str(r['segments']):>8}  FAILED: {r['error']}")
            continue
        print(f"{str(r['segments']):>8}{r['unknowns']:>10d}{r['points']:>8d}{r['first_call_s']:>14.3f}"
              f"{r['per_point_ms']:>14.2f}{r['ratio']:>7.2f}{r['corrector_calls']:>17d}  "
              f"{f(r['lpc_v'], '{:.9f}', 13)}  {f(r.get('lpc_dv'), '{:+.1e}', 8)}")
    print()
    total_s = time.perf_counter() - t_start
    env = {"jax": jax.__version__, "backend": jax.default_backend(),
           "devices": [str(d) for d in jax.devices()], "python": platform.python_version(),
           "machine": platform.machine(), "cpus": os.cpu_count(), "quick": bool(args.quick),
           "repeats": repeats, "import_s": import_s, "jax_init_s": jax_init_s,
           "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
           "omp_num_threads": os.environ.get("OMP_NUM_THREADS"), "total_s": total_s}
    print(f"JAX {jax.__version__} on {jax.default_backend()}; {repeats} post-compile run(s), min "
          f"taken; whole benchmark {total_s:.0f} s.")
    print(json.dumps({"benchmark": "cycles", "results": results, "errors": errors,
                      "environment": env}))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
