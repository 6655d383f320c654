"""Benchmark of the bogie's cycle branch (issue 14): ``contin po`` from H1 of ``wang_bogie`` at
mu = 0.12, the 7-DOF non-smooth model whose orbits cross the flange and creep-saturation
switching surfaces (integrated exactly onto them by :func:`contin.integrate.event_step`).

What it runs, each in a fresh process (as a user runs the CLI):

1. ``contin eq wang_bogie --param v --stop 170 --set mu=0.12 -o eq.h5`` (not timed: it only
   provides the Hopf point);
2. ``contin po eq.h5:H1 --stop 170 --window v=30:200 -o po.h5`` with an empty compile cache
   (``CONTIN_CACHE_DIR`` a fresh folder): the **cold** run, what a first run costs;
3. the same ``po`` again with that cache now filled: the **warm** run (skipped by ``--cold-only``).

Per ``po`` run: ``wall_s`` (the whole ``po`` command inside the worker process: tracing,
compiling, continuing, writing the file; the process's import of contin and JAX is
``import_s``, not included), ``compile_s`` (the sum of JAX's trace, lowering and XLA compile
durations reported through ``jax.monitoring``; on a warm run the XLA part is a cache read),
``points`` and ``corrector_calls`` of the branch, ``peak_rss_mb`` (``VmHWM`` of the worker, read
from ``/proc/self/status`` at its end: every byte the process ever held at once, compilation
included) and the special points H (of the equilibria), LPC, GR (with the surface), BPC. The
ratio ``cold/warm`` is the cold wall time over the warm one (what the compile cache saves).

``--reference`` (default: the values recorded on main at b7616e1, before issue 14's work, in
``REFERENCE`` below) is compared point by point: ``max_dev`` is the largest difference in ``v``
between a special point and the reference point of the same type (and surface) nearest to it,
and ``missing``/``extra`` count the points without a partner within 1e-3.  The goal of the issue:
wall <= 120 s, peak <= 1.5 GB, compile <= 30 s, the same H/LPC/GR points to 1e-6.

How reproducible the points are: on b7616e1 itself, ``--ds-max 0.9`` instead of the default
0.9012 (other points along the same branch) moves the LPC and saturation GR points by <= 1.2e-8,
but the flange GR points by 4.8e-7 (flange_1) and 1.4e-6 (flange_2), and the BPC points by
1.1e-5 and 2.8e-4: near grazing a flange the discrete flow map is not smooth (a surface crossed
twice within one step counts as not crossed), so those points are defined only to about 1e-6
(the flange_2 GR moves by 8e-6 with the rounding-level changes of issue 14's integrator).

Timings are wall times on whatever JAX backend is active; on a small shared machine they move by
tens of percent with the load (``load_avg`` is recorded).  Usage: ``python
benchmarks/bench_bogie.py [--cold-only] [--workdir DIR] [-- OPTIONS]``, OPTIONS going to
``contin po`` (``-- --method collocation --ntst 120``: the branch by collocation, which finds
every point of ``REFERENCE`` but the two BPC).  Prints a table, then exactly one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

#: the special points of this branch on main at b7616e1 (before issue 14's changes), from
#: ``contin po`` as above: (type, surface or "", v)
REFERENCE = [
    ("H", "", 147.47031557898734),
    ("LPC", "", 94.79472186521052), ("LPC", "", 96.67163064602026),
    ("LPC", "", 93.91421667392427), ("LPC", "", 96.09571291161623),
    ("LPC", "", 88.86618778979503),
    ("GR", "saturation_1L", 96.49800426191803), ("GR", "saturation_1R", 96.49800426191769),
    ("GR", "saturation_2L", 96.26113932832148), ("GR", "saturation_2R", 96.26113932832067),
    ("GR", "flange_1", 88.96468957467226), ("GR", "flange_2", 96.61945432841983),
    ("BPC", "", 132.14667609862371), ("BPC", "", 150.20665515597676),
]


def vmhwm_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def worker(mode: str, workdir: str, extra: list) -> None:
    """One CLI command in this process; a JSON line with its measurements on the last line."""
    t0 = time.perf_counter()
    import jax.monitoring

    from contin.cli import app
    import_s = time.perf_counter() - t0
    durations = {}

    def listen(event, secs, **kw):
        if event.startswith("/jax/core/compile/") or event.startswith("/jax/compilation_cache/"):
            durations[event] = durations.get(event, 0.0) + secs

    jax.monitoring.register_event_duration_secs_listener(listen)
    eq, po = os.path.join(workdir, "eq.h5"), os.path.join(workdir, f"po_{mode}.h5")
    if mode == "eq":
        argv = ["eq", "wang_bogie", "--param", "v", "--stop", "170", "--set", "mu=0.12", "-o", eq,
                "-q"]
    else:
        argv = ["po", f"{eq}:H1", "--stop", "170", "--window", "v=30:200", "-o", po, "-q",
                *extra]
    t1 = time.perf_counter()
    try:
        app(argv, standalone_mode=False)
    except SystemExit as e:  # noqa: PERF203
        if e.code not in (0, None):
            raise
    wall = time.perf_counter() - t1
    import contin
    out = {"mode": mode, "wall_s": wall, "import_s": import_s, "peak_rss_mb": vmhwm_mb(),
           "compile_s": sum(v for k, v in durations.items() if k in (
               "/jax/core/compile/jaxpr_trace_duration",
               "/jax/core/compile/jaxpr_to_mlir_module_duration",
               "/jax/core/compile/backend_compile_duration")),
           "durations": durations}
    b = contin.load(eq if mode == "eq" else po)
    out["points"] = len(b)
    out["corrector_calls"] = (b.stats or {}).get("corrector_calls")
    out["status"] = str(b.status)
    out["special"] = [(sp.type, sp.data.get("surface", "") if sp.type == "GR" else "",
                       float(sp.params["v"])) for sp in b.special_points
                      if sp.type in ("H", "LPC", "GR", "BPC")]
    print(json.dumps(out))


def run_worker(mode, workdir, cache, extra, timeout=3600):
    env = dict(os.environ, CONTIN_CACHE_DIR=cache)
    r = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", mode,
                        "--workdir", workdir, *(["--"] + extra if extra else [])],
                       env=env, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"{mode} worker failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def compare(found, reference):
    """Largest |dv| between found points and the nearest reference point of the same kind."""
    dev, matched, missing = 0.0, set(), 0
    for typ, surf, v in reference:
        cands = [(abs(v - w), i) for i, (t, s, w) in enumerate(found)
                 if t == typ and s == surf and i not in matched]
        if not cands or min(cands)[0] > 1e-3:
            missing += 1
            continue
        d, i = min(cands)
        matched.add(i)
        dev = max(dev, d)
    return dev, missing, len(found) - len(matched)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worker", default=None)
    ap.add_argument("--workdir", default=None)
    ap.add_argument("--cold-only", action="store_true", help="skip the warm-cache run")
    ap.add_argument("extra", nargs="*", help="after --: more options for contin po")
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.worker, args.workdir, args.extra)
    workdir = args.workdir or tempfile.mkdtemp(prefix="bench_bogie_")
    os.makedirs(workdir, exist_ok=True)
    cache = tempfile.mkdtemp(prefix="cache_", dir=workdir)
    print(f"bench_bogie: work in {workdir} (fresh compile cache {cache})", file=sys.stderr)
    eq = run_worker("eq", workdir, cache, [])
    h = [s for s in eq["special"] if s[0] == "H"]
    runs = {"cold": run_worker("cold", workdir, cache, args.extra)}
    if not args.cold_only:
        runs["warm"] = run_worker("warm", workdir, cache, args.extra)
    rows = []
    for name, r in runs.items():
        dev, missing, extra = compare(h + r["special"], REFERENCE)
        r.update(max_dev=dev, missing=missing, extra=extra)
        rows.append((name, r))
    print(f"{'run':6} {'wall s':>8} {'compile s':>10} {'points':>7} {'calls':>6} {'peak MB':>8} "
          f"{'max dev':>9} {'miss':>5} {'extra':>5}")
    for name, r in rows:
        print(f"{name:6} {r['wall_s']:8.1f} {r['compile_s']:10.1f} {r['points']:7d} "
              f"{r['corrector_calls'] or 0:6d} {r['peak_rss_mb']:8.0f} {r['max_dev']:9.2e} "
              f"{r['missing']:5d} {r['extra']:5d}")
    print("special points (cold run):")
    for typ, surf, v in h + runs["cold"]["special"]:
        print(f"  {typ:4} {surf:14} v = {v:.10f}")
    ratio = runs["cold"]["wall_s"] / runs["warm"]["wall_s"] if "warm" in runs else None
    if ratio:
        print(f"cold/warm wall: {ratio:.2f}")
    import platform
    print(json.dumps({"bench": "bogie", "cold": runs["cold"], "warm": runs.get("warm"),
                      "ratio_cold_over_warm": ratio, "hopf": h, "extra_options": args.extra,
                      "load_avg": os.getloadavg(), "cpus": os.cpu_count(),
                      "machine": platform.machine()}))


if __name__ == "__main__":
    main()
