"""Benchmark of brute-force scans: contin's batched fixed-step RK4 cells against a straightforward
NumPy/SciPy implementation of the same model and method, run in the same command; and the
projected time of the seed's 400 × 400 (v, μ) scan on this machine.

What it measures
----------------
* **bogie** (``problems/wang_bogie.py``, the seed's 7-DOF bogie, 14 states, 6 switching surfaces
  plus the Poincaré section y_t = 0): ``--cells`` cells at μ = 0.15 and v evenly in [80, 160] m/s
  from the seed's initial state (y_w1 = 9 mm, dy_w1 = 0.04 m/s), RK4 with ``--dt`` for ``--t-end``
  seconds, every surface crossing located and stepped onto:

  - ``contin batched``: :func:`contin.simulate.simulate_batch` (all cells as one batch;
    :func:`contin.integrate.trajectory_batched`), compile time reported apart;
  - ``contin one by one``: :func:`contin.simulate.simulate` per cell (``method="rk4"``);
  - ``numpy/scipy``: a Python loop of RK4 steps on NumPy arrays calling the same vector field
    compiled by ``jax.jit`` (the model is written in JAX: re-coding its contact tables in NumPy
    would benchmark a different model), a sign change of a surface located by
    ``scipy.optimize.brentq`` on the step's cubic Hermite interpolant, the step cut there and
    finished from the surface — how one would write it with NumPy and SciPy.  It runs on
    ``--baseline-cells`` of the cells (it is slow); its time per cell-step is what is compared.

  ``ratio`` = baseline time per cell / contin batched time per cell (> 1: contin faster).
  The crossing counts of both are printed as a check that they do the same work.
* **projection**: the seed scanned 400 × 400 cells.  With this script's per-cell-step cost of
  the batched integrator, plus the measured classification time per cell, a cell of
  ``--scan-t-end`` seconds (the docs' scan: 8 s at dt = 5e-4) and 160 000 cells give the time of
  a full scan on this machine (all cores of one process; dask workers divide it further).
* **bautin** (2 states, no surfaces, section only): the same three ways with a NumPy re-coding
  of the field (a polynomial) for the baseline — the regime where per-step overhead dominates.
* **dask**: the Bautin scan through a ``LocalCluster`` against the local run (results identical).

Run: ``python benchmarks/bench_scan.py [--cells 16 --t-end 1 --dt 5e-4 --json]``.  Numbers vary
from run to run on shared machines: read the ratios, which are measured in the same process.
"""

import argparse
import json
import math
import sys
import time

import numpy as np


# -- the NumPy/SciPy baseline --------------------------------------------------------------------

def rk4(f, x, h, p):
    k1 = f(x, p)
    k2 = f(x + 0.5 * h * k1, p)
    k3 = f(x + 0.5 * h * k2, p)
    k4 = f(x + h * k3, p)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), k1


def numpy_rk4_events(f, g, x0, p, dt, n_steps):
    """RK4 with ``n_steps`` steps of ``dt``; a step whose end changes the sign of a component of
    ``g`` is cut at the first crossing (brentq on the cubic Hermite interpolant) and finished
    from there.  Returns the final state and the number of crossings."""
    from scipy.optimize import brentq

    x = np.array(x0, float)
    gx = g(x, p)
    n_cross = 0
    for _ in range(n_steps):
        x1, k1 = rk4(f, x, dt, p)
        g1 = g(x1, p)
        changed = np.nonzero(np.sign(g1) != np.sign(gx))[0]
        if changed.size:
            f1 = f(x1, p)

            def H(th, x=x, x1=x1, k1=k1, f1=f1):
                return ((2 * th**3 - 3 * th**2 + 1) * x + (th**3 - 2 * th**2 + th) * dt * k1
                        + (-2 * th**3 + 3 * th**2) * x1 + (th**3 - th**2) * dt * f1)

            roots = []
            for j in changed:
                try:
                    roots.append(brentq(lambda th: g(H(th), p)[j], 0.0, 1.0, xtol=1e-14))
                except ValueError:        # no sign change on the interpolant: skip it
                    roots.append(math.inf)
            th = min(roots)
            if math.isfinite(th):
                xs, _ = rk4(f, x, th * dt, p)
                n_cross += 1
                x1, _ = rk4(f, xs, (1.0 - th) * dt, p)
                g1 = g(x1, p)
        x, gx = x1, g1
    return x, n_cross


# -- the measurements --------------------------------------------------------------------------

def _time(fn, repeat=1):
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def bench_problem(name, cells, t_end, dt, n_base, np_field=None):
    import jax
    import jax.numpy as jnp

    from contin.problem import load_problem
    from contin.classify import classify
    from contin.simulate import _default_section, _surfaces_fn, simulate, simulate_batch
    from contin.simulation_inputs import initial_state

    P = load_problem(name)
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    t = time.perf_counter()
    simulate_batch(P, t_end, cells, dt=dt)                        # compile (and one run)
    first = time.perf_counter() - t
    t_b, trajs = _time(lambda: simulate_batch(P, t_end, cells, dt=dt), repeat=2)
    compile_s = max(first - t_b, 0.0)
    t = time.perf_counter()
    for tr in trajs:
        classify(tr)
    classify_first = time.perf_counter() - t
    t_c, _ = _time(lambda: [classify(tr) for tr in trajs])
    simulate(P, t_end, params=cells[0][0], x0=cells[0][1], method="rk4", dt=dt)   # compile
    t_1, ones = _time(lambda: [simulate(P, t_end, params=p, x0=x0, method="rk4", dt=dt)
                               for p, x0 in cells])
    # the baseline: the same field (and surfaces + section) through jax.jit, or a NumPy coding
    h, _ = _default_section(P)
    G = jax.jit(_surfaces_fn(P, h))
    if np_field is None:
        fj = jax.jit(P.f)
        f = lambda x, p: np.asarray(fj(x, p))
    else:
        f = np_field
    g = lambda x, p: np.asarray(G(x, p))
    base = []
    for (p, x0) in cells[:n_base]:
        pr = P.with_params(**p)
        pv = np.asarray(pr.param_vector(), float)
        pvj = jnp.asarray(pv) if np_field is None else pr.params
        x0v = initial_state(P, x0)
        f(x0v, pvj), g(x0v, jnp.asarray(pv))                        # compile the jitted parts
        gg = (lambda x, _p, pv=jnp.asarray(pv): g(x, pv))
        tb, (xe, nc) = _time(lambda: numpy_rk4_events(f, gg, x0v, pvj, dt, n_steps))
        base.append((tb, xe, nc))
    t_base_cell = float(np.mean([b[0] for b in base]))
    agree = []
    for (tb, xe, nc), tr in zip(base, trajs):
        ref = np.asarray(tr.x_end)
        agree.append({"crossings_numpy": int(nc), "crossings_contin": int(tr.stats["n_crossings"]),
                      "x_end_rel_diff": float(np.max(np.abs(xe - ref)) / max(np.max(np.abs(ref)),
                                                                               1e-300))})
    B = len(cells)
    return {
        "problem": name, "cells": B, "steps_per_cell": n_steps, "dt": dt,
        "compile_s": compile_s,
        "contin_batched": {"s": t_b, "cells_per_s": B / t_b, "steps_per_s": B * n_steps / t_b},
        "contin_one_by_one": {"s": t_1, "cells_per_s": B / t_1,
                              "steps_per_s": B * n_steps / t_1},
        "numpy_scipy": {"cells": len(base), "s_per_cell": t_base_cell,
                        "cells_per_s": 1.0 / t_base_cell,
                        "steps_per_s": n_steps / t_base_cell, "check": agree},
        "classify_s_per_cell": t_c / B, "classify_first_call_s": classify_first,
        "ratio_vs_numpy": t_base_cell / (t_b / B),
        "ratio_batched_vs_one_by_one": t_1 / t_b,
    }


def bautin_numpy(x, p):
    r2 = x[0] ** 2 + x[1] ** 2
    a = p["beta1"] + p["beta2"] * r2 - r2 ** 2
    return np.array([a * x[0] - x[1], x[0] + a * x[1]])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells", type=int, default=16, help="bogie cells (the batch width)")
    ap.add_argument("--baseline-cells", type=int, default=2)
    ap.add_argument("--t-end", type=float, default=1.0, help="seconds simulated per cell")
    ap.add_argument("--dt", type=float, default=5e-4)
    ap.add_argument("--scan-t-end", type=float, default=8.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-bogie", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    out = {}
    # check the NumPy coding of the Bautin field against the problem's own
    from contin.problem import load_problem
    bp = load_problem("bautin")
    xt = np.array([0.3, -0.2])
    assert np.allclose(bautin_numpy(xt, bp.params), np.asarray(bp.f(xt, bp.param_vector())),
                       rtol=1e-14), "the NumPy Bautin field differs from problems/bautin.py"
    bc = [({"beta1": b1, "beta2": 1.0}, [0.3, 0.0]) for b1 in np.linspace(-0.8, 0.7, 32)]
    out["bautin"] = bench_problem("bautin", bc, 40.0, 0.01, 4, np_field=bautin_numpy)
    if not a.skip_bogie:
        x0 = {"y_w1": 0.009, "dy_w1": 0.04}
        cells = [({"v": float(v), "mu": 0.15}, x0) for v in np.linspace(80, 160, a.cells)]
        b = bench_problem("wang_bogie", cells, a.t_end, a.dt, a.baseline_cells)
        out["bogie"] = b
        per_cell = (b["contin_batched"]["s"] / b["cells"]) * (a.scan_t_end / a.t_end) \
            + b["classify_s_per_cell"]
        per_cell_np = b["numpy_scipy"]["s_per_cell"] * (a.scan_t_end / a.t_end) \
            + b["classify_s_per_cell"]
        out["projection_400x400"] = {"cells": 160000, "t_end": a.scan_t_end, "dt": a.dt,
                                     "contin_h": 160000 * per_cell / 3600,
                                     "numpy_scipy_h": 160000 * per_cell_np / 3600}
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        out["dask"] = "dask.distributed not installed"
    else:
        from contin.scan import scan

        kw = dict(t_end=160.0, transient=100.0, x0=[0.01, 0.0], progress=False)
        gx, gy = ("beta1", -0.8, 0.7, 8), ("beta2", 0.4, 1.4, 4)
        t_l, ref = _time(lambda: scan("bautin", gx, gy, mode="cells", **kw))
        t_d, res = _time(lambda: scan("bautin", gx, gy, mode="cells", chunk=8,
                                      scheduler="local", n_workers=a.workers, **kw))
        out["dask"] = {"local_s": t_l, "dask_s": t_d, "workers": a.workers,
                       "dask_time_over_local": t_d / t_l, "identical": bool(res.equal(ref))}
    rows = []
    for k in ("bautin", "bogie"):
        if k not in out:
            continue
        b = out[k]
        rows.append((k, "contin batched", b["contin_batched"]["cells_per_s"],
                     b["contin_batched"]["steps_per_s"], 1.0))
        rows.append((k, "contin one by one", b["contin_one_by_one"]["cells_per_s"],
                     b["contin_one_by_one"]["steps_per_s"], 1 / b["ratio_batched_vs_one_by_one"]))
        rows.append((k, "numpy/scipy", b["numpy_scipy"]["cells_per_s"],
                     b["numpy_scipy"]["steps_per_s"], 1 / b["ratio_vs_numpy"]))
    print(f"{'problem':>10} {'implementation':>18} {'cells/s':>10} {'steps/s':>12} "
          f"{'speed vs batched':>17}", file=sys.stderr)
    for r in rows:
        print(f"{r[0]:>10} {r[1]:>18} {r[2]:>10.3g} {r[3]:>12.4g} {r[4]:>17.3g}",
              file=sys.stderr)
    for k in ("bautin", "bogie"):
        if k in out:
            print(f"{k}: compile {out[k]['compile_s']:.1f} s; classify "
                  f"{1e3 * out[k]['classify_s_per_cell']:.1f} ms/cell; crossings (numpy, contin): "
                  + ", ".join(f"({c['crossings_numpy']}, {c['crossings_contin']})"
                              for c in out[k]["numpy_scipy"]["check"]), file=sys.stderr)
    if "projection_400x400" in out:
        pr = out["projection_400x400"]
        print(f"400 x 400 bogie scan ({pr['t_end']:g} s per cell, dt {pr['dt']:g}): contin "
              f"{pr['contin_h']:.1f} h, numpy/scipy {pr['numpy_scipy_h']:.1f} h on this machine",
              file=sys.stderr)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
