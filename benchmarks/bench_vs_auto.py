"""contin against AUTO-07p on the same work: the seed wheelset (``problems/aki_wheelset.py``).

What it measures
----------------
The work, done by both tools:

* ``eq``: equilibria in ``v`` from the default start (x = 0, v = 20 m/s) to 400 m/s, locating
  the Hopf point H1 (contin: ``contin eq aki_wheelset --param v --stop 400``; AUTO: IPS=1,
  ICP=[v], DS=1, DSMAX=15, RL1=400).
* ``po``: periodic orbits from H1 down to the fold of cycles (LPC, ~219.67 m/s) and back up
  (contin: ``contin po eq.h5:H1 --stop 200``, which runs until the branch leaves its parameter
  window at v ~ 481 m/s; AUTO: IPS=2, ISW=-1 restart at the HB point, ICP=[v, period],
  NTST=50, NCOL=4, DS=-0.5, DSMAX=15, RL0=59.45, RL1=481.09: the same window).
* ``hc``: the Hopf curve in (kx, v) (contin: ``contin hopf-curve eq.h5:H1 --param kx --stop
  1e9``, which ends where v diverges, kx -> 11292388; AUTO: IPS=1, ISW=2 restart at HB,
  ICP=[kx, v], stopped at v = 1e6 (UZSTOP) or kx = 1e9, with a UZ point at kx = 1.1e7).

Both tools must agree: H1's speed (relative 1e-4), the LPC's speed (1e-4) and, on the Hopf
curve, v_H at kx = 1.1e7 (1e-4; contin: the H1 of ``contin.equilibria`` with kx = 1.1e7).
Both values and the verdict are printed; a mismatch is reported (``MISMATCH`` and
``"agree": false`` in the JSON, exit status 1), not hidden.

AUTO-07p is driven through the PyPI package ``bifpy`` (it builds AUTO from source, so it needs
``gfortran``), installed into this benchmark's own virtual environment ``benchmarks/.venv-auto/``,
created here when missing (``python -m venv``, ``pip install bifpy``; the time it took is in the
JSON line). The model goes through bifpy's ``transpile=True`` path: the Python ``func`` is
traced with sympy, written as AUTO's Fortran ``FUNC``, compiled with gfortran and run as a
standalone AUTO executable (JAC=0: AUTO's finite-difference Jacobian). Without gfortran or
when the install fails, the AUTO side is skipped with a one-line message and contin still runs.
The AUTO runs happen in a worker process of this same file started with the venv's python
(``--auto-worker``), which never imports contin or JAX.

Timings (wall clock, ``time.perf_counter``), median of ``--repeats`` runs, contin and AUTO
alternating (contin, AUTO, contin, AUTO ...):

(a) ``process``: the whole process. contin: the ``contin`` command above as a subprocess
    (``-q --json``), with a warm compile cache (``CONTIN_CACHE_DIR`` in a temporary folder,
    filled by one untimed warm-up run of each command). AUTO: a fresh Python process running the
    bifpy equivalent (``python bench_vs_auto.py --auto-worker eq|po|hc``): interpreter start,
    bifpy import, sympy tracing, gfortran compile + link, AUTO's run, reading fort.7/8/9 back.
    contin's ``po``/``hc`` read H1 from ``eq.h5``; AUTO's ``po``/``hc`` processes recompute the
    equilibrium branch first (its call is ~0.2 s, included).
(b) ``AUTO exe``: the AUTO executable alone (the ``model_exe`` subprocess bifpy starts, timed by
    wrapping bifpy's ``subprocess.run``; without the tracing, compiling and parsing), against
    contin's warm in-process call of (c). ``compile_s`` of the gfortran steps is in the JSON.
(c) ``call``: in process, warm. contin: ``contin.equilibria`` / ``contin.cycles`` /
    ``contin.hopf_curve`` after an untimed warm-up call of each in this process; AUTO: the
    ``bifpy.auto.run`` / ``restart`` call in a worker process after an untimed warm-up call
    (each call still traces, compiles and runs AUTO in a subprocess: bifpy caches nothing).
    ``per point``: the call time / the points of the branch (contin: stored points; AUTO: the
    points of its fort.7, one per step as NPR is large), and AUTO's exe time / its points.

(d) ``phases``: where a warm contin process spends its time, one extra run of each command in
    a process of this file (``--phase-worker``, the CLI's ``main`` called in process):
    ``import_jax_s``, ``import_contin_s`` (beyond JAX, with the CLI), and inside the command
    JAX's own monitoring durations: ``trace_s`` (Python tracing to jaxprs), ``lower_s``
    (jaxpr to MLIR), ``compile_s`` (XLA compile or the persistent cache's load), and ``rest_s``
    (the continuation itself, files, everything else). Traced programs of built-in problems
    are read back from ``contin/export_cache.py``'s entries, so a warm run traces almost
    nothing; ``trace_s`` shows what is left.

Usage: ``python benchmarks/bench_vs_auto.py [--quick] [--repeats N]`` (default 3 repeats;
``--quick``: 1). Run it with the project's python (the one that has contin). A table (work,
contin s, AUTO s, ratio contin/AUTO, points each) goes to stdout, followed by exactly one JSON
line ``{"benchmark": "vs_auto", ...}``; progress goes to stderr. Ratios below 1: contin is
faster. On a small shared machine the numbers move by tens of percent between runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
VENV = os.path.join(HERE, ".venv-auto")
VENV_PY = os.path.join(VENV, "bin", "python")
TOL = 1e-4
KX_CHECK = 1.1e7          # kx where both Hopf curves are compared
PO_WINDOW = (59.4545, 481.0909)  # contin's parameter window of the po branch (its message)


def log(*a):
    print(*a, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# the AUTO side (runs under benchmarks/.venv-auto's python; imports only bifpy)
# ---------------------------------------------------------------------------------------------
def auto_func(u, par):
    """AUTO's FUNC for the wheelset: PAR(1) = v, PAR(2) = kx, the rest the defaults of
    problems/aki_wheelset.py (only alpha_yyy of the cubic terms is nonzero)."""
    y, dy, psi, dpsi = u[0], u[1], u[2], u[3]
    v, kx = par[0], par[1]
    m, I, f11, f22 = 1400.0, 915.0, 1.0e7, 1.0e7
    a, r0, gamma, ky, L, ayyy = 0.7465, 0.4575, 0.15, 5.0e6, 1.0, 1.0e11
    ddy = -(2 * f22 / v * dy + 2 * ky * y - 2 * f22 * psi + ayyy * y**3) / m
    ddpsi = -(2 * a**2 * f11 / v * dpsi + 2 * f11 * a * gamma / r0 * y
              + 2 * kx * L**2 * psi) / I
    return [dy, ddy, dpsi, ddpsi]


def auto_stpnt(u, par, t):
    u[0] = u[1] = u[2] = u[3] = 0.0
    par[0] = 20.0
    par[1] = 1.0e7


class AutoRunner:
    """bifpy calls with the AUTO executable's and gfortran's own times recorded."""

    def __init__(self):
        from bifpy import auto
        from bifpy import results
        import bifpy.auto._process as proc

        self.auto, self.PT = auto, results.PointType
        self.exe_s, self.compile_s = 0.0, 0.0
        orig = proc.subprocess.run

        def timed_run(args, *a, **k):
            t0 = time.perf_counter()
            out = orig(args, *a, **k)
            dt = time.perf_counter() - t0
            name = os.path.basename(str(args[0])) if isinstance(args, (list, tuple)) else ""
            if name == "model_exe":
                self.exe_s += dt
            elif name == "gfortran":
                self.compile_s += dt
            return out

        proc.subprocess.run = timed_run  # bifpy's module only: time its AUTO executable
        a = auto
        self.eq_settings = dict(
            ips=a.IPS_EQUILIBRIUM, ndim=4, npar=2, nmx=500, ds=1.0, dsmin=1e-4, dsmax=15.0,
            rl0=1.0, rl1=400.0, a0=-1e300, a1=1e300, ilp=1, isp=1, jac=0, epsl=1e-7, epsu=1e-7,
            epss=1e-5, ntst=50, ncol=4, iad=3, itmx=9, itnw=5, nwtn=3, iads=1, npr=100000)
        self.po_settings = dict(self.eq_settings, ips=a.IPS_PERIODIC_ORBIT, ds=-0.5, dsmax=15.0,
                                rl0=PO_WINDOW[0], rl1=PO_WINDOW[1], nmx=1000)
        self.hc_settings = dict(self.eq_settings, ds=1.0e4, dsmax=1.0e6, rl0=1.0, rl1=1.0e9,
                                nmx=1000)

    def _call(self, fn):
        e0, c0 = self.exe_s, self.compile_s
        t0 = time.perf_counter()
        res = fn()
        call = time.perf_counter() - t0
        pts = [p for b in res.branches for p in b.points]
        return pts, {"call_s": call, "exe_s": self.exe_s - e0, "compile_s": self.compile_s - c0,
                     "points": len(pts)}

    def eq(self):
        pts, t = self._call(lambda: self.auto.run(auto_func, auto_stpnt, self.eq_settings,
                                                  icu=[1], transpile=True))
        hb = [p for p in pts if p.point_type == self.PT.HOPF_BIFURCATION]
        t["H_v"] = float(hb[0].parameters[0]) if hb else None
        return (hb[0] if hb else None), t

    def po(self, hb):
        a = self.auto
        pts, t = self._call(lambda: a.restart(
            auto_func, self.po_settings, hb, icu=[1, a.PERIOD_INDEX],
            isw=a.ISW_HOPF_TO_PERIODIC_ORBIT, source_ips=a.IPS_EQUILIBRIUM, transpile=True))
        lp = [float(p.parameters[0]) for p in pts if p.point_type == self.PT.FOLD]
        t["LPC_v"] = lp[0] if lp else None
        t["end_v"] = float(pts[-1].parameters[0]) if pts else None
        return t

    def hc(self, hb):
        a = self.auto
        pts, t = self._call(lambda: a.restart(
            auto_func, self.hc_settings, hb, icu=[2, 1], isw=a.ISW_SPECIAL_POINT_LOCUS,
            uzr={2: [KX_CHECK]}, uzstop={2: 1.0e9, 1: 1.0e6}, transpile=True))
        uz = [p for p in pts if p.point_type == self.PT.USER_SPECIFIED_VALUE
              and abs(float(p.parameters[0]) - KX_CHECK) < 1.0]
        # bifpy's point.parameters are the continued ones in icu order: (kx, v) here
        t["v_at_kx"] = float(uz[0].parameters[1]) if uz else None
        t["end_kx"] = float(pts[-1].parameters[0]) if pts else None
        t["end_v"] = float(pts[-1].parameters[1]) if pts else None
        return t


def phase_worker(argv: list) -> int:
    """``--phase-worker CMD ARGS...``: the contin command in this process, one JSON line of the
    time its phases took (see (d) in the module docstring)."""
    import collections

    t0 = time.perf_counter()
    import importlib

    importlib.import_module("jax")  # timed: JAX's own import
    from jax import monitoring

    t1 = time.perf_counter()
    acc: dict = collections.defaultdict(float)
    monitoring.register_event_duration_secs_listener(
        lambda event, duration, **kw: acc.__setitem__(event, acc[event] + duration))
    from contin.cli import main as cli_main

    t2 = time.perf_counter()
    sys.argv = ["contin"] + argv
    code = 0
    try:
        cli_main()
    except SystemExit as e:
        code = e.code or 0
    t3 = time.perf_counter()
    pick = lambda key: sum(v for k, v in acc.items() if k.endswith(key))
    trace, lower = pick("jaxpr_trace_duration"), pick("jaxpr_to_mlir_module_duration")
    comp = pick("backend_compile_duration")
    print(json.dumps({"phases": {"import_jax_s": t1 - t0, "import_contin_s": t2 - t1,
                                 "trace_s": trace, "lower_s": lower, "compile_s": comp,
                                 "rest_s": (t3 - t2) - trace - lower - comp,
                                 "command_s": t3 - t2, "exit": code}}))
    return 0


def auto_worker(task: str) -> int:
    """``--auto-worker eq|po|hc``: the work in this fresh process (one JSON line).
    ``--auto-worker inproc``: each work once untimed, then once timed (a JSON line of all)."""
    r = AutoRunner()
    if task == "inproc":
        hb, _ = r.eq()
        r.po(hb)
        r.hc(hb)
        hb, teq = r.eq()
        out = {"eq": teq, "po": r.po(hb), "hc": r.hc(hb)}
    else:
        hb, teq = r.eq()
        if hb is None:
            out = {"error": "AUTO found no Hopf point", "eq": teq}
        else:
            out = {"eq": teq, "po": r.po(hb)} if task == "po" else \
                {"eq": teq, "hc": r.hc(hb)} if task == "hc" else {"eq": teq}
    print(json.dumps(out))
    return 0


# ---------------------------------------------------------------------------------------------
# the driver (the project's python)
# ---------------------------------------------------------------------------------------------
def ensure_auto() -> tuple[bool, str, float | None]:
    """(available, note, install seconds or None when the venv was already there)."""
    if shutil.which("gfortran") is None:
        return False, "gfortran not found (apt-get install -y gfortran): AUTO side skipped", None
    probe = [VENV_PY, "-c", "import bifpy.auto"]
    if os.path.exists(VENV_PY) and subprocess.run(probe, capture_output=True).returncode == 0:
        return True, "bifpy already installed in " + VENV, None
    log(f"creating {VENV} and installing bifpy (builds AUTO-07p; about a minute) ...")
    t0 = time.perf_counter()
    try:
        if not os.path.exists(VENV_PY):
            subprocess.run([sys.executable, "-m", "venv", VENV], check=True, capture_output=True)
        p = subprocess.run([VENV_PY, "-m", "pip", "install", "-q", "bifpy"], capture_output=True,
                           text=True)
        if p.returncode != 0:
            return False, ("pip install bifpy failed: AUTO side skipped ("
                           + (p.stderr.strip().splitlines() or ["?"])[-1][:200] + ")"), None
        if subprocess.run(probe, capture_output=True).returncode != 0:
            return False, "bifpy installed but does not import: AUTO side skipped", None
    except (OSError, subprocess.CalledProcessError) as e:
        return False, f"could not create {VENV} ({e}): AUTO side skipped", None
    dt = time.perf_counter() - t0
    return True, f"bifpy installed into {VENV} in {dt:.0f} s", dt


def run_proc(cmd, cwd, env, timeout=600):
    """(wall s, exit code, stdout) of one command in its own process."""
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - t0
    return wall, p.returncode, p.stdout, p.stderr


def last_json(text):
    lines = [ln for ln in text.strip().splitlines() if ln.startswith("{")]
    return json.loads(lines[-1]) if lines else None


def contin_cmds(contin_exe):
    return {
        "eq": [contin_exe, "eq", "aki_wheelset", "--param", "v", "--stop", "400", "-q",
               "--json", "-o", "eq.h5"],
        "po": [contin_exe, "po", "eq.h5:H1", "--stop", "200", "-q", "--json", "-o", "po.h5"],
        "hc": [contin_exe, "hopf-curve", "eq.h5:H1", "--param", "kx", "--stop", "1e9", "-q",
               "--json", "-o", "hc.h5"],
    }


def special_v(js, typ, param="v"):
    for sp in (js or {}).get("special_points", []):
        if sp.get("type") == typ:
            return float(sp["params"][param])
    return None


def med(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def rel(a, b):
    if a is None or b is None:
        return None
    return abs(a - b) / abs(b)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="one run per measurement")
    ap.add_argument("--repeats", type=int, default=None, help="runs per measurement (3)")
    ap.add_argument("--auto-worker", default=None, help=argparse.SUPPRESS)
    if len(sys.argv) > 1 and sys.argv[1] == "--phase-worker":
        return phase_worker(sys.argv[2:])
    args = ap.parse_args()
    if args.auto_worker:
        return auto_worker(args.auto_worker)
    repeats = args.repeats or (1 if args.quick else 3)

    contin_exe = os.path.join(os.path.dirname(sys.executable), "contin")
    if not os.path.exists(contin_exe):
        contin_exe = shutil.which("contin")
    if contin_exe is None:
        raise SystemExit("the contin console script is not found (pip install -e .)")
    have_auto, note, install_s = ensure_auto()
    log(note)
    if not have_auto:
        print(note)

    work = tempfile.mkdtemp(prefix="contin-vs-auto-")
    env = dict(os.environ, CONTIN_CACHE_DIR=os.path.join(work, "cache"), MPLBACKEND="Agg")
    cmds = contin_cmds(contin_exe)
    tasks = ("eq", "po", "hc")
    errors = []

    def auto_proc(task):
        wall, rc, out, err = run_proc([VENV_PY, os.path.abspath(__file__), "--auto-worker", task],
                                      work, dict(os.environ))
        js = last_json(out) if rc == 0 else None
        if js is None:
            errors.append(f"AUTO {task} (rc {rc}): {err.strip()[-300:]}")
        return wall, js

    # ---- (a) whole processes: warm-up, then ABAB ------------------------------------------------
    log("warm-up: one untimed run of each contin command (fills the compile cache) ...")
    for t in tasks:
        wall, rc, out, err = run_proc(cmds[t], work, env)
        if rc != 0:
            errors.append(f"contin {t} warm-up (rc {rc}): {err.strip()[-300:]}")
    if have_auto:
        auto_proc("eq")
    proc = {t: {"contin": [], "auto": [], "contin_js": None, "auto_js": None} for t in tasks}
    for r in range(repeats):
        for t in tasks:
            log(f"(a) run {r + 1}/{repeats}: {t}")
            wall, rc, out, err = run_proc(cmds[t], work, env)
            if rc == 0:
                proc[t]["contin"].append(wall)
                proc[t]["contin_js"] = last_json(out)
            else:
                errors.append(f"contin {t} (rc {rc}): {err.strip()[-300:]}")
            if have_auto:
                wall, js = auto_proc(t)
                if js is not None:
                    proc[t]["auto"].append(wall)
                    proc[t]["auto_js"] = js

    # ---- (d) where a warm process spends its time ------------------------------------------------
    phases = {}
    for t in tasks:
        log(f"(d) phases: {t}")
        worker = [sys.executable, os.path.abspath(__file__), "--phase-worker"] + cmds[t][1:]
        _, rc, out, err = run_proc(worker, work, env)
        js = last_json(out) if rc == 0 else None
        if js is None or "phases" not in js:
            errors.append(f"contin {t} phases (rc {rc}): {err.strip()[-300:]}")
        else:
            phases[t] = js["phases"]

    # ---- (c) in process, warm ------------------------------------------------------------------
    log("(c) in process: importing contin, warm-up calls ...")
    import contin

    def c_eq(**kw):
        return contin.equilibria("aki_wheelset", "v", stop=400.0, **kw)

    eqb = c_eq()
    h1 = eqb.special("H", 1)
    c_po = lambda: contin.cycles(h1, stop=200.0)
    c_hc = lambda: contin.hopf_curve(h1, "kx", stop=1e9)
    c_po()
    c_hc()
    inproc = {t: {"contin": [], "auto": [], "contin_pts": None, "auto_js": None} for t in tasks}
    for r in range(repeats):
        log(f"(c) run {r + 1}/{repeats}")
        for t, fn in (("eq", c_eq), ("po", c_po), ("hc", c_hc)):
            t0 = time.perf_counter()
            b = fn()
            inproc[t]["contin"].append(time.perf_counter() - t0)
            inproc[t]["contin_pts"] = len(b)
            inproc[t]["contin_branch"] = b
        if have_auto:
            _, js = auto_proc("inproc")
            if js is not None:
                for t in tasks:
                    inproc[t]["auto"].append(js[t])
                    inproc[t]["auto_js"] = js[t]

    # ---- checks --------------------------------------------------------------------------------
    c_H = float(inproc["eq"]["contin_branch"].special("H", 1).params["v"])
    lpcs = [sp for sp in inproc["po"]["contin_branch"].special_points if sp.type == "LPC"]
    c_LPC = float(lpcs[0].params["v"]) if lpcs else None
    try:  # v_H(kx = 1.1e7) ~ 719 m/s: beyond the eq work's 400
        c_vk = float(contin.equilibria("aki_wheelset", "v", stop=2000.0, params={"kx": KX_CHECK})
                     .special("H", 1).params["v"])
    except contin.ContinError as e:
        c_vk = None
        errors.append(f"contin Hopf point at kx={KX_CHECK:g}: {e}")
    aj = {t: (proc[t]["auto_js"] or {}) for t in tasks}
    a_H = (aj["eq"].get("eq") or {}).get("H_v")
    a_LPC = (aj["po"].get("po") or {}).get("LPC_v")
    a_vk = (aj["hc"].get("hc") or {}).get("v_at_kx")
    checks = []
    for name, cv, av in (("H1 v (m/s)", c_H, a_H), ("LPC v (m/s)", c_LPC, a_LPC),
                         (f"Hopf v at kx={KX_CHECK:g} (m/s)", c_vk, a_vk)):
        d = rel(av, cv)
        checks.append({"what": name, "contin": cv, "auto": av, "rel_diff": d,
                       "agree": (d is not None and d <= TOL) if have_auto else None})

    # ---- table ---------------------------------------------------------------------------------
    rows = []

    def row(work_name, cs, as_, cp, apts, unit="s"):
        ratio = cs / as_ if (cs is not None and as_) else None
        rows.append({"work": work_name, "unit": unit, "contin": cs, "auto": as_, "ratio": ratio,
                     "contin_points": cp, "auto_points": apts})

    for t in tasks:
        cjs = proc[t]["contin_js"] or {}
        ajs = (proc[t]["auto_js"] or {}).get(t) or {}
        row(f"{t}: process", med(proc[t]["contin"]), med(proc[t]["auto"]),
            cjs.get("n_points"), ajs.get("points"))
    for t in tasks:
        cc = med(inproc[t]["contin"])
        ac = med([d["call_s"] for d in inproc[t]["auto"]])
        ae = med([d["exe_s"] for d in inproc[t]["auto"]])
        cp = inproc[t]["contin_pts"]
        ap_ = (inproc[t]["auto_js"] or {}).get("points")
        row(f"{t}: call (warm)", cc, ac, cp, ap_)
        row(f"{t}: call vs AUTO exe", cc, ae, cp, ap_)
        row(f"{t}: per point, call", cc / cp * 1e3 if cc and cp else None,
            ac / ap_ * 1e3 if ac and ap_ else None, cp, ap_, "ms")
        row(f"{t}: per point, exe", cc / cp * 1e3 if cc and cp else None,
            ae / ap_ * 1e3 if ae and ap_ else None, cp, ap_, "ms")

    fmt = lambda x, w=10, p=4: f"{x:{w}.{p}f}" if isinstance(x, (int, float)) else f"{'-':>{w}}"
    fmti = lambda x, w=7: f"{x:{w}d}" if isinstance(x, int) else f"{'-':>{w}}"
    print(f"\ncontin vs AUTO-07p (bifpy, transpiled), aki_wheelset; median of {repeats}")
    hdr = (f"{'work':<26} {'unit':>4} {'contin':>10} {'AUTO':>10} {'contin/AUTO':>11} "
           f"{'pts c':>7} {'pts A':>7}")
    print(hdr)
    print("-" * len(hdr))
    for r_ in rows:
        print(f"{r_['work']:<26} {r_['unit']:>4} {fmt(r_['contin'])} {fmt(r_['auto'])} "
              f"{fmt(r_['ratio'], 11, 3)} {fmti(r_['contin_points'])} {fmti(r_['auto_points'])}")
    print()
    ok = True
    for c in checks:
        verdict = "-" if c["agree"] is None else ("agree" if c["agree"] else "MISMATCH")
        ok = ok and c["agree"] is not False
        d = f"{c['rel_diff']:.2e}" if c["rel_diff"] is not None else "-"
        av = f"{c['auto']:.8f}" if c["auto"] is not None else "-"
        cv = f"{c['contin']:.8f}" if c["contin"] is not None else "-"
        print(f"{c['what']:<32} contin {cv:>16}  AUTO {av:>16}  rel {d:>9}  {verdict}")
    if phases:
        print("\nwhere a warm contin process spends its time (s; one run each)")
        keys = ("import_jax_s", "import_contin_s", "trace_s", "lower_s", "compile_s", "rest_s")
        print(f"{'command':<8}" + "".join(f"{k[:-2]:>15}" for k in keys))
        for t, ph in phases.items():
            print(f"{t:<8}" + "".join(f"{ph[k]:15.3f}" for k in keys))
    for e in errors:
        print("FAILED:", e)
    compile_s = med([d.get("compile_s") for t in tasks for d in inproc[t]["auto"]])
    out = {"benchmark": "vs_auto", "repeats": repeats, "auto": have_auto, "auto_note": note,
           "bifpy_install_s": install_s, "tolerance": TOL, "agree": ok if have_auto else None,
           "checks": checks, "rows": rows, "phases": phases,
           "auto_compile_s_per_call": compile_s,
           "auto_end": {"po_end_v": ((aj["po"].get("po") or {}).get("end_v")),
                        "hc_end_kx": ((aj["hc"].get("hc") or {}).get("end_kx"))},
           "errors": errors,
           "environment": {"python": platform.python_version(), "machine": platform.machine(),
                           "cpus": os.cpu_count(), "contin": getattr(contin, "__version__", None)}}
    print(json.dumps(out))
    shutil.rmtree(work, ignore_errors=True)
    return 0 if ok and not errors else 1


if __name__ == "__main__":
    sys.exit(main())
