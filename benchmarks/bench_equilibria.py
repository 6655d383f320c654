"""Benchmark of equilibrium continuation (``contin.equilibria``) against a plain SciPy baseline.

What it measures
----------------
Two tasks, each run in this one process:

* ``lorenz``: the origin branch of the Lorenz system in ``r`` from 0.5 to 30 (a BP at r = 1),
  then a branch switch at BP1 onto the bifurcating branch C+ or C- (which of the two symmetric
  halves contin takes is up to it; the row name says which) continued to r = 30 (a Hopf at
  r = 24.74). Rows ``lorenz:origin`` and ``lorenz:C±`` are the two branches, ``lorenz`` their sum.
* ``aki_wheelset``: the trivial equilibrium of the seed wheelset in ``v`` from 20 to 400 (a Hopf,
  hunting, near v = 340.5).

Columns of the table (and keys of the JSON rows):

* ``points``: points stored on the branch (special points and end points included).
* ``import_s``: ``import contin`` in a fresh subprocess (the minimum over a few runs); the same
  for every row, a per-process cost.
* ``first_call_s``: wall time of the first call of the task in this process, which traces and
  compiles every JAX function it needs (corrector; at a BP switch the second-derivative form;
  at a Hopf the bi- and trilinear forms). JAX's own backend start-up is excluded: it is paid
  once, before either task, and reported as ``jax_init_s`` in the JSON line.
* ``compile_s``: ``first_call_s`` minus the best post-compile run of the same call, i.e. the
  cost of tracing plus XLA compilation (plus first-call cache misses).
* ``per_point_ms``: the best of the post-compile runs (3, 1 with ``--quick``) divided by
  ``points``. Everything contin does per point is in it: predictor, Newton on the bordered system,
  tangent, eigenvalues, test functions, localisation of special points, normal forms, building
  the Branch.
* ``baseline_per_point_ms``: natural-parameter continuation of the same branch at the same
  parameter values (the ``values`` of contin's branch, in order), each point solved by
  ``scipy.optimize.fsolve`` from a secant prediction (linear extrapolation of the last two
  solutions in the parameter) with a hand-written numpy Jacobian
  (``fprime``), plus ``numpy.linalg.eigvals`` of the Jacobian at the solution; best of the same
  number of runs (each run right after one of contin's, so both see the same machine load),
  divided by the same number of points. Natural continuation cannot switch
  branches: on the switched branch its first two guesses are contin's first two states.
* ``ratio``: ``per_point_ms / baseline_per_point_ms`` (the project rule: performance is reported
  as a ratio against a baseline run in the same process). Above 1, contin is slower per point than
  the baseline. The baseline does less (no tangent, no test functions, no localisation, no
  normal forms) and cannot pass folds, so a ratio of a few is not in itself a defect.
* ``total_s`` (JSON, and last table column): ``import_s + jax_init_s + first_call_s``, the time a
  fresh process spends to produce the task's branches.

The JSON rows also carry diagnostics: ``run_s`` (best post-compile run), ``engine_s`` (time inside
``contin.continuation.run``, from ``branch.stats``), ``corrector_calls``, ``compilations``
(traces during the first call) and ``retraces`` (traces during later runs: must be 0),
``baseline_fd_per_point_ms`` (fsolve with its own finite-difference Jacobian, eigenvalues of a
forward-difference Jacobian), ``baseline_max_dev`` (max |x_baseline - x_contin| over the branch:
shows both computed the same branch), and, per problem, ``compiled_call_us`` (one call of the
compiled corrector on device arrays, ``block_until_ready``), ``corrector_call_us`` (the same call
through ``contin.continuation.Corrector``: numpy in, ``device_get`` of six outputs, a ``Point``
out) and ``host_share`` (the fraction of ``engine_s`` not explained by compiled-corrector time,
i.e. Python/host overhead of the step loop: wrapper, eigenvalues, test functions, bookkeeping).
``host_share`` is an estimate: ``compiled_call_us`` is timed at one mid-branch point, whose
Newton iteration count need not be typical of the branch.

How to read it
--------------
``compile_s`` is what a cold run pays once per problem (the persistent compilation cache, when
enabled, removes most of it on later processes); ``per_point_ms`` x points is what every further
branch of the same problem costs; ``ratio`` compares that steady-state cost with a simple
SciPy loop on the same machine in the same process. Timings are ``time.perf_counter`` wall times
on whatever JAX backend is active (``environment`` in the JSON line). The Lorenz task runs
first, so its first call also pays JAX's process-wide first-use costs that the wheelset then
reuses; on a small, shared machine single numbers move by tens of percent between runs, so
compare ratios from the same run.

Usage: ``python benchmarks/bench_equilibria.py [--quick] [--repeats N]``. The table goes to
stdout, followed by exactly one JSON line ``{"benchmark": "equilibria", "results": [...], ...}``;
progress goes to stderr. A task that raises a contin error (e.g. no BP1 on the origin branch)
gives a ``FAILED`` row (``{"problem": ..., "error": ...}`` in the JSON), the others still run,
and the exit status is 1.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

import numpy as np
from scipy.optimize import fsolve

IMPORT_SNIPPET = ("import time; t=time.perf_counter(); import contin; "
                  "print(time.perf_counter()-t)")


def log(*a):
    print(*a, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# numpy versions of the two vector fields and their Jacobians (for the baseline)
# ---------------------------------------------------------------------------------------------
def lorenz_f(x, p):
    s, r, b = p["sigma"], p["r"], p["b"]
    return np.array([s * (x[1] - x[0]), r * x[0] - x[1] - x[0] * x[2], x[0] * x[1] - b * x[2]])


def lorenz_jac(x, p):
    s, r, b = p["sigma"], p["r"], p["b"]
    return np.array([[-s, s, 0.0], [r - x[2], -1.0, -x[0]], [x[1], x[0], -b]])


def wheelset_f(x, p):
    y, dy, psi, dpsi = x
    v = p["v"]
    fy = (p["alpha_yyy"] * y**3 + p["alpha_yypsi"] * y**2 * psi
          + p["alpha_ypsipsi"] * y * psi**2 + p["alpha_psipsipsi"] * psi**3)
    fpsi = (p["beta_yyy"] * y**3 + p["beta_yypsi"] * y**2 * psi
            + p["beta_ypsipsi"] * y * psi**2 + p["beta_psipsipsi"] * psi**3)
    ddy = -(2 * p["f22"] / v * dy + 2 * p["ky"] * y - 2 * p["f22"] * psi + fy) / p["m"]
    ddpsi = -(2 * p["a"] ** 2 * p["f11"] / v * dpsi
              + 2 * p["f11"] * p["a"] * p["gamma"] / p["r0"] * y
              + 2 * p["kx"] * p["L"] ** 2 * psi + fpsi) / p["I"]
    return np.array([dy, ddy, dpsi, ddpsi])


def wheelset_jac(x, p):
    y, dy, psi, dpsi = x
    v, m, inertia = p["v"], p["m"], p["I"]
    fy_y = 3 * p["alpha_yyy"] * y**2 + 2 * p["alpha_yypsi"] * y * psi + p["alpha_ypsipsi"] * psi**2
    fy_p = p["alpha_yypsi"] * y**2 + 2 * p["alpha_ypsipsi"] * y * psi + 3 * p["alpha_psipsipsi"] * psi**2
    fp_y = 3 * p["beta_yyy"] * y**2 + 2 * p["beta_yypsi"] * y * psi + p["beta_ypsipsi"] * psi**2
    fp_p = p["beta_yypsi"] * y**2 + 2 * p["beta_ypsipsi"] * y * psi + 3 * p["beta_psipsipsi"] * psi**2
    return np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-(2 * p["ky"] + fy_y) / m, -(2 * p["f22"] / v) / m, -(-2 * p["f22"] + fy_p) / m, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-(2 * p["f11"] * p["a"] * p["gamma"] / p["r0"] + fp_y) / inertia, 0.0,
         -(2 * p["kx"] * p["L"] ** 2 + fp_p) / inertia, -(2 * p["a"] ** 2 * p["f11"] / v) / inertia],
    ])


def fd_jac(f, x, p, fx):
    """Forward-difference Jacobian (for the fsolve-estimates-its-own-Jacobian variant)."""
    n = x.size
    J = np.empty((n, n))
    for j in range(n):
        h = 1.49e-8 * max(1.0, abs(x[j]))
        xh = x.copy()
        xh[j] += h
        J[:, j] = (f(xh, p) - fx) / h
    return J


def check_numpy_model(problem, f, jac, rng):
    """The numpy RHS and Jacobian agree with the contin problem (JAX, autodiff) at random points."""
    import jax
    import jax.numpy as jnp

    pvec = jnp.asarray(problem.param_vector())
    for _ in range(3):
        x = rng.normal(size=problem.n) * 0.1
        fj = np.asarray(problem.f(jnp.asarray(x), pvec))
        Jj = np.asarray(jax.jacfwd(problem.f)(jnp.asarray(x), pvec))
        fn, Jn = f(x, problem.params), jac(x, problem.params)
        if not (np.allclose(fn, fj, rtol=1e-12, atol=1e-12 * max(1.0, np.max(np.abs(fj))))
                and np.allclose(Jn, Jj, rtol=1e-12, atol=1e-12 * max(1.0, np.max(np.abs(Jj))))):
            raise SystemExit(f"baseline model of {problem.name} disagrees with contin's problem")


# ---------------------------------------------------------------------------------------------
# the baseline: natural-parameter continuation with fsolve + numpy eigenvalues
# ---------------------------------------------------------------------------------------------
def baseline_branch(f, jac, base_params, param, values, x_seed, n_seed, use_fprime=True):
    """Solve f(x, p)=0 at each value in turn (secant predictor); eigenvalues per point.

    Returns (states, eigenvalues, number of fsolve failures)."""
    xs = np.empty((len(values), x_seed.shape[1]))
    eigs = []
    failures = 0
    x = np.asarray(x_seed[0], float)
    p = dict(base_params)
    for i, val in enumerate(values):
        p[param] = float(val)
        if i < n_seed:
            guess = x_seed[i]
        else:  # secant predictor from the last two solutions (plain previous one if degenerate)
            guess = x
            if i >= 2:
                dp_prev = values[i - 1] - values[i - 2]
                if abs(dp_prev) > 1e-12 * max(1.0, abs(values[i - 1])):
                    guess = x + (x - xs[i - 2]) * ((val - values[i - 1]) / dp_prev)
        if use_fprime:
            x, _info, ier, _msg = fsolve(f, guess, args=(p,), fprime=jac, xtol=1e-12,
                                         full_output=True)
            J = jac(x, p)
        else:
            x, info, ier, _msg = fsolve(f, guess, args=(p,), xtol=1e-12, full_output=True)
            J = fd_jac(f, x, p, info["fvec"])
        failures += ier != 1 and float(np.max(np.abs(f(x, p)))) > 1e-8
        eigs.append(np.linalg.eigvals(J))
        xs[i] = x
    return xs, eigs, failures


# ---------------------------------------------------------------------------------------------
# measurements
# ---------------------------------------------------------------------------------------------
def import_time(samples: int) -> tuple[float, list]:
    times = []
    for _ in range(samples):
        out = subprocess.run([sys.executable, "-c", IMPORT_SNIPPET], capture_output=True,
                             text=True, check=True, cwd=os.path.dirname(os.path.abspath(__file__)))
        times.append(float(out.stdout.strip().splitlines()[-1]))
    return min(times), times


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def corrector_diagnostics(E, cont, problem, param, branch, n_calls):
    """Time one compiled corrector call (device arrays in, block_until_ready) and the same call
    through the host wrapper contin.continuation.Corrector (numpy in, Point out)."""
    import jax
    import jax.numpy as jnp

    curve = E.EquilibriumCurve(problem, problem.param_names.index(param))
    settings = cont.Settings()
    compiled = curve.fns["correct"]
    i = len(branch) // 2
    u = np.concatenate([branch.x[i], [branch.values[i]]])
    t = np.asarray(branch.tangent[i], float)
    ud, td = jnp.asarray(u), jnp.asarray(t)
    tol, mi = jnp.asarray(settings.newton_tol), jnp.asarray(settings.max_newton_iter)
    jax.block_until_ready(compiled(ud, td, curve.args, tol, mi))
    wrapper = cont.Corrector(compiled, curve, settings)
    wrapper(u, t)
    best_c = best_w = math.inf
    for _ in range(3):
        dt, _ = timed(lambda: [jax.block_until_ready(compiled(ud, td, curve.args, tol, mi))
                               for _ in range(n_calls)])
        best_c = min(best_c, dt / n_calls)
        dt, _ = timed(lambda: [wrapper(u, t) for _ in range(n_calls)])
        best_w = min(best_w, dt / n_calls)
    return best_c * 1e6, best_w * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="fast smoke run: one post-compile run, one import sample, fewer calls")
    ap.add_argument("--repeats", type=int, default=None,
                    help="post-compile runs per measurement (default 3, 1 with --quick)")
    args = ap.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 3)
    import_samples = 1 if args.quick else 3
    diag_calls = 50 if args.quick else 300

    # (a) import time, in fresh subprocesses, before this process touches JAX
    log("measuring import time ...")
    import_s, import_samples_s = import_time(import_samples)

    t0 = time.perf_counter()
    import contin
    in_process_import_s = time.perf_counter() - t0
    import jax
    import jax.numpy as jnp

    cont = sys.modules["contin.continuation"]
    E = sys.modules["contin.curves.equilibrium"]  # the module (contin.equilibria: the function)

    # JAX backend start-up, paid once per process, kept out of the first-call numbers
    jax_init_s, _ = timed(lambda: jax.block_until_ready(jax.jit(lambda a: a + 1.0)(jnp.ones(2))))

    load_s, (lorenz, wheelset) = timed(lambda: (contin.load_problem("lorenz"),
                                                contin.load_problem("aki_wheelset")))
    rng = np.random.default_rng(0)
    check_numpy_model(lorenz, lorenz_f, lorenz_jac, rng)
    check_numpy_model(wheelset, wheelset_f, wheelset_jac, rng)

    # --- the tasks -----------------------------------------------------------------------------
    def lorenz_origin():
        return contin.equilibria(lorenz, "r", stop=30.0)

    def lorenz_switch(origin):
        return contin.equilibria(lorenz, "r", stop=30.0, start=origin.special("BP", 1))

    def wheelset_task():
        return contin.equilibria(wheelset, "v", stop=400.0)

    def traces():
        return sum(cont.trace_counts.values())

    def case(name, run_fn, f, jac, problem, param, n_seed):
        """Measure one branch computation and its baseline; a row dict (or an error row).

        After the first (compiling) call, each of the `repeats` rounds runs contin once and then
        both baselines once on the same branch, so that a load change on the machine hits both
        sides of the ratio alike; the minimum of each is kept."""
        log(f"{name} ...")
        try:
            n0 = traces()
            first_s, _ = timed(run_fn)
            comp = traces() - n0
            n1 = traces()
            run_s, br2 = math.inf, None
            b = b_fd = math.inf
            for _ in range(repeats):
                dt, o = timed(run_fn)
                if dt < run_s:  # keep the branch of the best run: its stats go with run_s
                    run_s, br2 = dt, o
                dt, (xs, _eigs, fails) = timed(lambda: baseline_branch(
                    f, jac, problem.params, param, o.values, o.x, n_seed, True))
                b = min(b, dt)
                dt, _ = timed(lambda: baseline_branch(
                    f, jac, problem.params, param, o.values, o.x, n_seed, False))
                b_fd = min(b_fd, dt)
            retr = traces() - n1
        except contin.ContinError as e:
            log(f"error: {name}: {e}")
            return {"problem": name, "error": f"{type(e).__name__}: {e}"}, None
        if br2.status != "completed":
            log(f"warning: {name} ended with status {br2.status!r}: {br2.message}")
        dev = float(np.max(np.abs(xs - o.x)))
        cu, wu = corrector_diagnostics(E, cont, problem, param, br2, diag_calls)
        engine_s, calls = br2.stats["seconds"], br2.stats["corrector_calls"]
        return dict(problem=name, points=len(br2), first_call_s=first_s, run_s=run_s,
                    engine_s=engine_s, corrector_calls=calls, compilations=comp, retraces=retr,
                    baseline_s=b, baseline_fd_s=b_fd, baseline_max_dev=dev,
                    baseline_failures=fails, compiled_call_us=cu, corrector_call_us=wu,
                    status=br2.status), br2

    def finish(r):
        """Derived columns of a row."""
        if "error" in r:
            return r
        pts = r["points"]
        per_point, b_pp = r["run_s"] / pts, r["baseline_s"] / pts
        out = {"problem": r["problem"], "points": int(pts), "import_s": import_s,
               "first_call_s": r["first_call_s"], "compile_s": r["first_call_s"] - r["run_s"],
               "per_point_ms": per_point * 1e3, "baseline_per_point_ms": b_pp * 1e3,
               "ratio": per_point / b_pp, "total_s": import_s + jax_init_s + r["first_call_s"]}
        out.update({k: r[k] for k in ("run_s", "engine_s", "corrector_calls", "compilations",
                                      "retraces", "baseline_max_dev", "baseline_failures",
                                      "compiled_call_us", "corrector_call_us", "status")})
        out["corrector_calls"] = int(out["corrector_calls"])
        out["baseline_failures"] = int(out["baseline_failures"])
        out["baseline_fd_per_point_ms"] = r["baseline_fd_s"] / pts * 1e3
        engine = r["engine_s"]
        out["host_share"] = (max(0.0, 1.0 - r["corrector_calls"] * r["compiled_call_us"] * 1e-6
                                 / engine) if engine > 0 else None)
        return out

    raw = []
    r_origin, origin = case("lorenz:origin", lorenz_origin, lorenz_f, lorenz_jac, lorenz, "r", 1)
    raw.append(r_origin)
    if origin is not None:
        r_switch, switched = case("lorenz:C+-", lambda: lorenz_switch(origin), lorenz_f, lorenz_jac, lorenz, "r", 2)
        if switched is not None:
            # contin picks one of the two symmetric halves; say which
            r_switch["problem"] = "lorenz:" + ("C+" if switched.x[-1, 0] > 0 else "C-")
            log("lorenz: both branches again (total) ...")
            lt_best = math.inf
            for _ in range(repeats):
                dt, _ = timed(lambda: lorenz_switch(lorenz_origin()))
                lt_best = min(lt_best, dt)
            # the baselines of the two branches are timed separately; their sum stands for both
            both = {"problem": "lorenz", "run_s": lt_best, "status": switched.status}
            for k in ("points", "first_call_s", "engine_s", "corrector_calls", "compilations",
                      "retraces", "baseline_s", "baseline_fd_s", "baseline_failures"):
                both[k] = r_origin[k] + r_switch[k]
            both["baseline_max_dev"] = max(r_origin["baseline_max_dev"],
                                           r_switch["baseline_max_dev"])
            both["compiled_call_us"] = r_switch["compiled_call_us"]
            both["corrector_call_us"] = r_switch["corrector_call_us"]
            raw += [r_switch, both]
        else:
            raw.append(r_switch)
    r_wheel, _ = case("aki_wheelset", wheelset_task, wheelset_f, wheelset_jac, wheelset, "v", 1)
    raw.append(r_wheel)
    rows = [finish(r) for r in raw]

    # --- output ----------------------------------------------------------------------------------
    cols = [("problem", 15, "{:<15}"), ("points", 6, "{:>6d}"), ("import_s", 8, "{:>8.3f}"),
            ("first_call_s", 12, "{:>12.3f}"), ("compile_s", 9, "{:>9.3f}"),
            ("per_point_ms", 12, "{:>12.3f}"), ("baseline_per_point_ms", 21, "{:>21.4f}"),
            ("ratio", 7, "{:>7.2f}"), ("total_s", 8, "{:>8.3f}")]
    header = " ".join(c.ljust(w) if c == "problem" else c.rjust(w) for c, w, _ in cols)
    print(header)
    print("-" * len(header))
    for r in rows:
        if "error" in r:
            print(f"{r['problem']:<15} FAILED: {r['error']}")
        else:
            print(" ".join(fmt.format(r[c]) for c, _, fmt in cols))
    print()
    print(f"JAX {jax.__version__} on {jax.default_backend()}; jax_init_s={jax_init_s:.3f}, "
          f"in-process import {in_process_import_s:.3f} s, problem load {load_s:.3f} s, "
          f"{repeats} post-compile run(s), min taken.")
    for r in rows:
        if r["problem"] == "lorenz" or "error" in r:
            continue
        print(f"{r['problem']}: {r['corrector_calls']} corrector calls for {r['points']} points; "
              f"engine {r['engine_s'] * 1e3:.1f} ms of {r['run_s'] * 1e3:.1f} ms; one compiled "
              f"call {r['compiled_call_us']:.0f} us, through Corrector {r['corrector_call_us']:.0f}"
              f" us; host share of the engine ~{r['host_share']:.0%}; compilations "
              f"{r['compilations']}, retraces {r['retraces']}; baseline dev "
              f"{r['baseline_max_dev']:.1e}, fd-Jacobian baseline "
              f"{r['baseline_fd_per_point_ms']:.3f} ms/pt")
    env = {"jax": jax.__version__, "backend": jax.default_backend(),
           "devices": [str(d) for d in jax.devices()], "python": platform.python_version(),
           "machine": platform.machine(), "cpus": os.cpu_count(), "quick": bool(args.quick),
           "repeats": repeats, "jax_init_s": jax_init_s, "import_samples_s": import_samples_s,
           "compilation_cache_dir": jax.config.jax_compilation_cache_dir}
    print(json.dumps({"benchmark": "equilibria", "results": rows, "environment": env}))
    return 1 if any("error" in r for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
