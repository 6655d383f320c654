"""The ``contin`` command (typer). Exit status: 0 success, 2 bad input, 1 numerical failure; the
message on stderr says what failed and what to try. ``--json`` prints exactly one JSON object on
stdout; progress and logs go to stderr.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
from typing import List, Optional

import numpy as np
import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Numerical continuation and bifurcation analysis on JAX.")


def _err(msg: str) -> None:
    print(f"contin: {msg}", file=sys.stderr)


def _enable_cache() -> None:
    """JAX's persistent compilation cache, so a repeated run starts fast."""
    import jax

    d = os.environ.get("CONTIN_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "contin", "jax")
    try:
        os.makedirs(d, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", d)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    except Exception as e:  # the cache is an optimisation, never a reason to fail
        _err(f"warning: persistent compilation cache disabled ({e})")


def _fail(message: str, code: int, status: str, as_json: bool) -> None:
    """Report a failure: the message on stderr, and with ``--json`` one object on stdout."""
    _err(message)
    if as_json:
        print(json.dumps({"status": status, "message": message, "exit_code": code}))


def exit_code_for(status: str) -> int:
    """The exit status of a finished run (design.md contract 5)."""
    from .continuation import FAILED

    if status == "interrupted":
        from .interrupt import exit_code

        return exit_code()
    return 1 if status in FAILED else 0


def _guard(fn):
    """Map contin's errors to exit statuses and one-line messages (and, with ``--json``, one
    JSON object on stdout); SIGINT/SIGTERM ask the command to stop at its next step."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from .errors import ContinError, InputError
        from .interrupt import exit_code, handling_signals, stop_requested

        as_json = bool(kwargs.get("as_json"))
        try:
            with handling_signals():
                out = fn(*args, **kwargs)
                if stop_requested():  # the command kept its work and said where
                    raise typer.Exit(exit_code())
                return out
        except ContinError as e:
            status = "input_error" if isinstance(e, InputError) else getattr(e, "status",
                                                                            "newton_failed")
            _fail(str(e), e.exit_code, status, as_json)
            raise typer.Exit(e.exit_code)
        except KeyboardInterrupt:
            code = exit_code()
            _fail("interrupted; nothing was lost that had been written", code, "interrupted",
                  as_json)
            raise typer.Exit(code)

    return wrapper


def _parse_sets(sets: Optional[List[str]]) -> dict:
    from .errors import InputError

    out = {}
    for item in sets or []:
        if "=" not in item:
            raise InputError(f"--set {item!r}: expected NAME=VALUE, e.g. --set kx=1e7")
        name, value = item.split("=", 1)
        name = name.strip()
        try:
            v = float(value)
        except ValueError:
            raise InputError(f"--set {item!r}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise InputError(f"--set {item!r}: parameters must be finite numbers")
        out[name] = v
    return out


def _parse_floats(text: Optional[str], what: str):
    from .errors import InputError

    if text is None:
        return None
    try:
        vals = [float(s) for s in text.replace(",", " ").split()]
    except ValueError:
        raise InputError(f"{what} {text!r}: expected numbers separated by commas") from None
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"{what} {text!r}: values must be finite")
    return vals


def _progress(quiet: bool, param: str, p0: float, stop: float):
    """A rich progress bar on stderr, driven by the parameter's distance from the start."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    prog = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                    TextColumn("{task.fields[status]}"), TimeElapsedColumn(),
                    console=console, transient=True, disable=quiet or not console.is_terminal)
    span = abs(stop - p0) or 1.0
    task = prog.add_task(f"continuing in {param}", total=span, status="")

    def on_point(i, pt):
        p = float(pt.u[-1])
        prog.update(task, completed=min(abs(p - p0), span),
                    status=f"{param}={p:.6g}  points={i + 1}")

    return prog, on_point


def _settings(ds, ds_max, ds_min, max_steps, direction):
    from .continuation import Settings

    kw = {k: v for k, v in dict(ds=ds, ds_max=ds_max, ds_min=ds_min, max_steps=max_steps,
                                direction=direction).items() if v is not None}
    return Settings(**kw)


def _load_start(spec: str, problem=None, trust: bool = False):
    """The special point ``FILE:LABEL``, with its problem resolved by the trust model: a built-in
    name from ``problems/``, a user's problem only from ``--problem`` (SHA-256 checked)."""
    from .branch import load, parse_file_label

    file, label = parse_file_label(spec)
    sp = load(file, problem=problem, trust_changed_problem=trust).point(label)
    sp.resolved_problem()
    return sp


#: the options every FILE:LABEL command takes (design.md: trust model)
_PROBLEM_OPTION = typer.Option(None, "--problem", help="the problem file (or module:attr) a "
                               "branch of a user's problem was computed with; contin never "
                               "loads code named in a file")
_TRUST_OPTION = typer.Option(False, "--trust-changed-problem", help="accept --problem although "
                             "its source's SHA-256 differs from the one the file recorded")


def _check_out(out, extensions=(".h5",), option="-o"):
    from .io import check_output

    return check_output(out, extensions, option=option) if out else None


def _hopf_rows(branch):
    rows = []
    for sp in branch.special("H"):
        d = sp.data
        rows.append({"label": sp.label, branch.param: sp.params[branch.param],
                     "omega": d.get("omega"), "frequency_hz": d.get("frequency_hz"),
                     "l1": d.get("l1"), "re_c1": None if d.get("c1") is None else d["c1"][0],
                     "type": d.get("hopf_type"), "converged": sp.converged})
    return rows


def _console():
    from rich.console import Console

    c = Console()
    return c if c.is_terminal else Console(width=120)


def _summary(branch, file):
    from rich.console import Console
    from rich.table import Table

    console = _console()
    t = Table(title=f"{branch.problem_name}: {branch.kind} in {branch.param} "
                    f"({len(branch)} points, {branch.status})")
    for col in ("label", branch.param, "x", "data"):
        t.add_column(col)
    t.caption = f"status {branch.status}: {branch.message}"
    for sp in branch.special_points:
        data = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                         for k, v in sp.data.items() if k != "c1")
        x = "[" + ", ".join(f"{v:.4g}" for v in sp.x) + "]"
        t.add_row(sp.label, f"{sp.params[branch.param]:.10g}", x, data)
    console.print(t)
    if file:
        console.print(f"branch written to {file}")


def _finish(branch, as_json):
    """Print a finished run (table or JSON), say what was kept, and exit by its status."""
    from .continuation import FAILED

    file = branch.file
    if as_json:
        obj = branch.to_dict(file)
        obj["exit_code"] = exit_code_for(branch.status)
        print(json.dumps(obj))
    else:
        _summary(branch, file)
    if branch.status == "interrupted":
        _err(f"interrupted: the {len(branch)} points computed are in {file}; run the same "
             "command with --resume to go on" if file else
             f"interrupted after {len(branch)} points (nothing written: no -o)")
        raise typer.Exit(exit_code_for("interrupted"))
    if branch.status in FAILED:
        _err(f"the branch ended early ({branch.status}): {branch.message}" + (
            f" (the {len(branch)} points computed are in {file}; --resume goes on from the "
            "last one)" if file else ""))
        raise typer.Exit(1)


@app.command("eq")
@_guard
def eq_cmd(
    problem: str = typer.Argument(..., help="problem file, module:attr, or built-in name"),
    param: str = typer.Option(..., "--param", "-p", help="parameter to continue"),
    stop: float = typer.Option(..., "--stop", help="parameter value where the branch ends"),
    start_from: Optional[str] = typer.Option(None, "--start-from", help="FILE:LABEL to restart "
                                             "from (a BP switches branches)"),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="NAME=VALUE parameter override"),
    x0: Optional[str] = typer.Option(None, "--x0", help="start state, comma separated"),
    out: Optional[str] = typer.Option(None, "-o", "--output", help="branch file (.h5)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
    ds: Optional[float] = typer.Option(None, "--ds", help="initial arclength step"),
    ds_max: Optional[float] = typer.Option(None, "--ds-max"),
    ds_min: Optional[float] = typer.Option(None, "--ds-min"),
    max_steps: Optional[int] = typer.Option(None, "--max-steps", min=1),
    direction: Optional[int] = typer.Option(None, "--direction", help="+1 or -1"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress display"),
    resume: bool = typer.Option(False, "--resume", help="continue the run in the -o file "
                                "(NAME.partial.h5 of an interrupted run, or a branch that "
                                "failed or hit --max-steps) from its last point"),
    trust: bool = _TRUST_OPTION,
):
    """Continue an equilibrium branch; detect and locate LP, H (with l1) and BP. While it runs
    the branch is in NAME.partial.h5 (renamed to NAME.h5 when it ends); --resume continues an
    interrupted run."""
    _check_out(out)
    _enable_cache()
    from .equilibria import equilibria
    from .problem import load_problem

    prob = load_problem(problem)
    sets = _parse_sets(set_)
    for k in sets:
        prob.check_param(k)
    prob = prob.with_params(**sets)
    prob.check_param(param)
    start = _load_start(start_from, prob, trust) if start_from else None
    if start is not None and sets:
        start.params = {**start.params, **sets}
    x = _state_vector(prob, _parse_x0(x0))
    settings = _settings(ds, ds_max, ds_min, max_steps, direction)
    old = None
    if resume:
        from .branch import resumable
        from .errors import InputError

        if not out:
            raise InputError("--resume needs -o FILE naming the branch file to continue "
                             "(its NAME.partial.h5 is found from it)")
        old = resumable(out, "equilibria", prob.name, param, problem=prob)
    p0 = (float(old.values[-1]) if old is not None else
          start.params.get(param, prob.params[param]) if start is not None else prob.params[param])
    prog, on_point = _progress(quiet or as_json, param, p0, stop)
    with prog:
        branch = equilibria(prob, param, stop, start=start, settings=settings, x0=x,
                            on_point=on_point, output=out, resume=old)
    _finish(branch, as_json)


def _state_vector(prob, x):
    """``--x0`` as a state vector: n numbers, or NAME=VALUE entries over the problem's x0."""
    from .errors import InputError

    if x is None or not isinstance(x, dict):
        return x
    vec = np.array(prob.x0, dtype=float)
    for name, value in x.items():
        if name not in prob.state_names:
            raise InputError(f"--x0: unknown state {name!r}; the states of {prob.name} are "
                             f"{', '.join(prob.state_names)}")
        if not math.isfinite(value):
            raise InputError(f"--x0 {name}={value}: values must be finite")
        vec[prob.state_names.index(name)] = value
    return vec


def _shooting(segments, steps, method, linear, amplitude, max_period):
    from .cycles import Shooting

    kw = {k: v for k, v in dict(segments=segments, steps=steps, method=method, linear=linear,
                                initial_amplitude=amplitude,
                                max_period=max_period).items() if v is not None}
    return Shooting(**kw)


@app.command("po")
@_guard
def po_cmd(
    start_from: str = typer.Argument(..., help="FILE:LABEL of an H point (equilibrium branch) or "
                                     "a PD/BPC point (cycle branch)"),
    stop: float = typer.Option(..., "--stop", help="parameter value where the branch ends"),
    param: Optional[str] = typer.Option(None, "--param", "-p", help="continued parameter "
                                        "(default: that of the saved branch)"),
    out: Optional[str] = typer.Option(None, "-o", "--output", help="branch file (.h5)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
    segments: Optional[int] = typer.Option(None, "--segments", min=1, help="shooting segments"),
    steps: Optional[int] = typer.Option(None, "--steps", min=4, help="integration steps per "
                                        "period"),
    method: Optional[str] = typer.Option(None, "--method", help="rk4 or dopri5"),
    linear: Optional[str] = typer.Option(None, "--linear", help="dense, gmres or auto"),
    amplitude: Optional[float] = typer.Option(None, "--initial-amplitude", help="the first "
                                              "orbit's amplitude (max deviation from the Hopf "
                                              "equilibrium); default: chosen from l1"),
    max_period: Optional[float] = typer.Option(None, "--max-period", help="end where the period "
                                               "exceeds this multiple of the first one"),
    direction: Optional[int] = typer.Option(None, "--direction", help="+1/-1: side of a "
                                            "pitchfork (BPC) branch"),
    store_orbits: int = typer.Option(8, "--store-orbits", min=0, help="orbits kept for plots"),
    window: Optional[str] = typer.Option(None, "--window", help="LO,HI: the branch also ends "
                                         "where the parameter leaves this interval (default: "
                                         "the start-stop interval widened by its length)"),
    ds: Optional[float] = typer.Option(None, "--ds"),
    ds_max: Optional[float] = typer.Option(None, "--ds-max"),
    ds_min: Optional[float] = typer.Option(None, "--ds-min"),
    max_steps: Optional[int] = typer.Option(None, "--max-steps", min=1),
    quiet: bool = typer.Option(False, "--quiet", "-q"),
    resume: bool = typer.Option(False, "--resume", help="continue the run in the -o file "
                                "(NAME.partial.h5 of an interrupted run, or a branch that "
                                "failed or hit --max-steps) from its last orbit"),
    problem: Optional[str] = _PROBLEM_OPTION,
    trust: bool = _TRUST_OPTION,
):
    """Continue periodic orbits from a Hopf point, or switch at PD / BPC; detect LPC, PD, NS,
    BPC and GR (grazing of a switching surface). FILE:LABEL may be given as - with --resume."""
    _check_out(out)
    _enable_cache()
    from .cycles import cycles
    from .errors import InputError

    settings = _settings(ds, ds_max, ds_min, max_steps, direction)
    win = _parse_floats(window, "--window")
    if win is not None and (len(win) != 2 or not win[0] < win[1]):
        raise InputError(f"--window {window!r}: expected LO,HI with LO < HI")
    if resume:
        from .branch import load, resume_source

        if not out:
            raise InputError("--resume needs -o FILE naming the branch file to continue")
        old = load(resume_source(out), problem=problem, trust_changed_problem=trust)
        given = {k: v for k, v in dict(ds=ds, ds_max=ds_max, ds_min=ds_min,
                                       max_steps=max_steps).items() if v is not None}
        prog, on_point = _progress(quiet or as_json, old.param, float(old.values[-1]), stop)
        with prog:
            branch = cycles(None, stop, given or None, resume=old, store_orbits=store_orbits,
                            on_point=on_point, output=out)
        _finish(branch, as_json)
        return
    sp = _load_start(start_from, problem, trust)
    sh = _shooting(segments, steps, method, linear, amplitude, max_period)
    p = param or sp.param
    prog, on_point = _progress(quiet or as_json, p, sp.params.get(p, 0.0), stop)
    with prog:
        branch = cycles(sp, stop, settings, param=param, shooting=sh, store_orbits=store_orbits,
                        on_point=on_point, output=out, window=tuple(win) if win else None)
    _finish(branch, as_json)


def _curve_cmd(kind, start_from, param, stop, log, out, as_json, ds, ds_max, max_steps, quiet,
               resume, problem, trust):
    from . import codim2
    from .errors import InputError

    settings = _settings(ds, ds_max, None, max_steps, None)
    fn = {"hopf": codim2.hopf_curve, "fold": codim2.fold_curve, "lpc": codim2.lpc_curve}[kind]
    if resume:
        if not out:
            raise InputError("--resume needs -o FILE naming the curve file to continue")
        given = {k: v for k, v in dict(ds=ds, ds_max=ds_max, max_steps=max_steps).items()
                 if v is not None}
        branch = fn(None, param, stop, given or None, output=out, resume=out, problem=problem,
                    trust_changed_problem=trust)
    else:
        sp = _load_start(start_from, problem, trust)
        branch = fn(sp, param, stop, settings, log=log, output=out)
    _finish(branch, as_json)


def _curve_options(kind: str, what: str):
    def command(
        start_from: str = typer.Argument(..., help=f"FILE:LABEL of {what}"),
        param: str = typer.Option(..., "--param", "-p", help="the second parameter"),
        stop: float = typer.Option(..., "--stop", help="its value where the curve ends"),
        log: Optional[bool] = typer.Option(None, "--log/--no-log", help="continue in log10 of "
                                           "the parameter (default: automatic for wide ranges)"),
        out: Optional[str] = typer.Option(None, "-o", "--output", help="curve file (.h5)"),
        as_json: bool = typer.Option(False, "--json"),
        ds: Optional[float] = typer.Option(None, "--ds"),
        ds_max: Optional[float] = typer.Option(None, "--ds-max"),
        max_steps: Optional[int] = typer.Option(None, "--max-steps", min=1),
        quiet: bool = typer.Option(False, "--quiet", "-q"),
        resume: bool = typer.Option(False, "--resume", help="continue the curve in the -o file "
                                    "(interrupted, failed or at --max-steps) towards --stop"),
        problem: Optional[str] = _PROBLEM_OPTION,
        trust: bool = _TRUST_OPTION,
    ):
        _check_out(out)
        _enable_cache()
        _curve_cmd(kind, start_from, param, stop, log, out, as_json, ds, ds_max, max_steps, quiet,
                   resume, problem, trust)

    return command


app.command("hopf-curve", help="Continue a Hopf point (H) in two parameters: l1 along the curve, "
            "GH (with l2), ZH, BT, and the end where the first parameter diverges.")(
    _guard(_curve_options("hopf", "an H point of an equilibrium branch")))
app.command("fold-curve", help="Continue a fold (LP) in two parameters: CP, BT, ZH.")(
    _guard(_curve_options("fold", "an LP point of an equilibrium branch")))
app.command("lpc-curve", help="Continue a fold of cycles (LPC) in two parameters: the nonlinear "
            "critical speed against a second parameter.")(
    _guard(_curve_options("lpc", "an LPC point of a cycle branch")))


def _parse_over(text: str):
    from .errors import InputError

    try:
        name, rng = text.split("=", 1)
        lo, hi = (float(v) for v in rng.split(":"))
    except ValueError:
        raise InputError(f"--over {text!r}: expected NAME=LO:HI, e.g. kx=1e6:1e9") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo == hi:
        raise InputError(f"--over {text!r}: LO and HI must be finite and different")
    return name.strip(), min(lo, hi), max(lo, hi)


@app.command("hopf-type")
@_guard
def hopf_type_cmd(
    problem: str = typer.Argument("aki_wheelset", help="problem (default: the seed wheelset)"),
    over: str = typer.Option("kx=1e6:1e9", "--over", help="second parameter and its range, "
                             "NAME=LO:HI"),
    param: str = typer.Option("v", "--param", "-p", help="the speed parameter"),
    stop: float = typer.Option(400.0, "--stop", help="highest speed searched for the first Hopf"),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="NAME=VALUE parameter override"),
    prefix: Optional[str] = typer.Option(None, "-o", "--output", help="output prefix"),
    as_json: bool = typer.Option(False, "--json"),
    quiet: bool = typer.Option(False, "--quiet", "-q"),
):
    """Sub- vs supercritical hunting across a second parameter: the Hopf curve (linear critical
    speed) with l1 along it, its GH points, the fold-of-cycles curve (nonlinear critical speed)
    over the subcritical stretch, and where the Hopf ceases to exist. Writes files and a figure."""
    _enable_cache()
    from . import codim2
    from .cycles import cycles
    from .equilibria import equilibria
    from .errors import NumericalError
    from .plot import plot_curves
    from .problem import load_problem

    from .io import check_prefix

    if prefix:
        check_prefix(prefix)
    prob = load_problem(problem)
    prob = prob.with_params(**_parse_sets(set_))
    name, lo, hi = _parse_over(over)
    prob.check_param(name)
    prob.check_param(param)
    if name == param:
        from .errors import InputError

        raise InputError(f"--over must name a parameter other than {param!r}")
    for v in (lo, hi):
        prob.check_value(name, v, "--over")
    prob.check_value(param, stop, "--stop")
    prefix = prefix or f"{prob.name}_{name}"
    check_prefix(prefix)
    eq = equilibria(prob, param, stop)
    hs = eq.special("H")
    if not hs:
        raise NumericalError(f"no Hopf point of {prob.name} up to {param}={stop:g} at "
                             f"{name}={prob.params[name]:g}; raise --stop or change {name}")
    h = hs[0]
    curves, files = [], []
    for target in (lo, hi):
        if target == prob.params[name]:
            continue
        hc = codim2.hopf_curve(h, name, target)
        curves.append(hc)
    gh = [sp for c in curves for sp in c.special("GH")]
    limits = [c.special_points[-1].data["limit"] for c in curves
              if "limit" in c.special_points[-1].data]
    lpcs = []
    if h.data.get("hopf_type") == "subcritical":
        po = cycles(h, eq.values[0], window=(eq.values[0], stop))
        if po.special("LPC"):
            for target in (lo, hi):
                if target == prob.params[name]:
                    continue
                lpcs.append(codim2.lpc_curve(po.special("LPC", 1), name, target))
    for i, c in enumerate(curves + lpcs):
        f = f"{prefix}_{c.kind}_{i + 1}.h5"
        c.save(f)
        files.append(f)
    fig = f"{prefix}.png"
    plot_curves(curves + lpcs, fig, title=f"{prob.name}: Hopf type across {name}")
    rows = []
    for c in sorted(curves, key=lambda c: c.param_values[0, 1]):
        order = np.argsort(c.param_values[:, 1])
        for i in order[:: max(1, len(order) // 8)]:
            p1v, p2v = c.param_values[i]
            row = {name: float(p2v), f"{param}_hopf": float(p1v), "l1": float(c.l1[i]),
                   "type": "subcritical" if c.l1[i] > 0 else "supercritical"}
            for lc in lpcs:
                P = lc.param_values
                if P[:, 1].min() <= p2v <= P[:, 1].max():
                    k = np.argsort(P[:, 1])
                    row[f"{param}_lpc"] = float(np.interp(p2v, P[k, 1], P[k, 0]))
            rows.append(row)
    rows.sort(key=lambda r: r[name])
    result = {"problem": prob.name, "param": param, "over": name, "range": [lo, hi],
              "gh": [sp.to_dict() for sp in gh], "hopf_limit": limits, "table": rows,
              "files": files, "figure": fig}
    if as_json:
        from .branch import _jsonable

        print(json.dumps(_jsonable(result)))
        return
    from rich.table import Table

    console = _console()
    t = Table(title=f"{prob.name}: Hopf type across {name} in [{lo:g}, {hi:g}]")
    for col in (name, f"{param} Hopf", "l1", "type", f"{param} LPC"):
        t.add_column(col)
    for r in rows:
        t.add_row(f"{r[name]:.6g}", f"{r[f'{param}_hopf']:.6g}", f"{r['l1']:.4g}", r["type"],
                  f"{r[f'{param}_lpc']:.6g}" if f"{param}_lpc" in r else "—")
    console.print(t)
    for sp in gh:
        console.print(f"{sp.label}: Hopf type changes at {name}={sp.params[name]:.8g} "
                      f"({param}={sp.params[param]:.6g}), l2={sp.data.get('l2'):.4g}")
    for lim in limits:
        console.print(f"no Hopf point for {name} beyond {lim:.8g}: the critical speed grows "
                      "without bound there")
    console.print(f"files: {', '.join(files)}   figure: {fig}")


@app.command("plot")
@_guard
def plot_cmd(
    files: List[str] = typer.Argument(..., help="branch file(s) (.h5), a scan file, or a sweep "
                                      "file followed by branch files to overlay"),
    out: Optional[str] = typer.Option(None, "-o", "--output", help="figure file (.png)"),
    state: Optional[str] = typer.Option(None, "--state", help="state to draw (default: the one "
                                        "that varies most)"),
    phase: Optional[str] = typer.Option(None, "--phase", help="X,Y: phase portraits of orbits "
                                        "of a cycle branch (e.g. y_w1,dy_w1), with the "
                                        "switching surfaces on X drawn as lines"),
    at: Optional[str] = typer.Option(None, "--at", help="with --phase: parameter values "
                                     "(comma-separated; default: the special points)"),
    maps: str = typer.Option("both", "--maps", help="scan files: patterns, impacts or both"),
    problem: Optional[str] = _PROBLEM_OPTION,
    trust: bool = _TRUST_OPTION,
):
    """Draw a bifurcation diagram (stable solid, unstable dashed, special points labelled), or
    with --phase the phase portraits of orbits of a cycle branch.  A scan file gives its
    pattern and maximum-impact-velocity maps; a sweep file its diagram (amplitude, section
    points, impact velocities), with any branch files after it overlaid."""
    from .branch import load
    from .io import FIGURE_EXTENSIONS, check_output
    from .plot import plot_branch, plot_phase

    if out:
        check_output(out, FIGURE_EXTENSIONS, what="figure")
    kind = _file_kind(files[0])
    if kind == "scan":
        from .plot_scan import plot_scan
        from .scan import load_scan

        if len(files) > 1:
            from .errors import InputError

            raise InputError("plot: give one scan file")
        out = out or os.path.splitext(files[0])[0] + ".png"
        plot_scan(load_scan(files[0]), out, maps=maps)
        print(f"figure written to {out}", file=sys.stderr)
        return
    if kind == "sweep":
        from .plot_scan import plot_sweep
        from .simulate import load_sweeps

        out = out or os.path.splitext(files[0])[0] + ".png"
        plot_sweep(load_sweeps(files[0]), [load(f) for f in files[1:]], out, state=state)
        print(f"figure written to {out}", file=sys.stderr)
        return
    branches = [load(f) for f in files]
    out = out or os.path.splitext(files[0])[0] + (".phase.png" if phase else ".png")
    check_output(out, FIGURE_EXTENSIONS, what="figure")
    if phase:
        xy = [s.strip() for s in phase.split(",")]
        if len(xy) != 2:
            from .errors import InputError

            raise InputError(f"--phase takes two states X,Y, got {phase!r}")
        if problem is not None or trust:
            branches[0] = load(files[0], problem=problem, trust_changed_problem=trust)
        plot_phase(branches[0], xy[0], xy[1], at=_parse_floats(at, "--at") if at else None,
                   path=out)
    else:
        plot_branch(branches, out, state=state)
    print(f"figure written to {out}", file=sys.stderr)


def _file_kind(path: str) -> str:
    """The ``kind`` of a contin HDF5 file, after the checks of :func:`contin.io.open_h5`."""
    from .io import _attr, open_h5

    with open_h5(path) as f:
        return str(_attr(f, "kind"))


@app.command("analyze")
@_guard
def analyze_cmd(
    problem: str = typer.Argument("aki_wheelset", help="problem (default: the seed wheelset)"),
    param: str = typer.Option("v", "--param", "-p", help="speed parameter"),
    stop: float = typer.Option(400.0, "--stop", help="highest speed"),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="NAME=VALUE parameter override"),
    prefix: Optional[str] = typer.Option(None, "-o", "--output", help="output prefix "
                                         "(default: the problem's name)"),
    no_cycles: bool = typer.Option(False, "--no-cycles", help="skip the periodic branches"),
    as_json: bool = typer.Option(False, "--json"),
    quiet: bool = typer.Option(False, "--quiet", "-q"),
):
    """Hunting analysis: the equilibrium branch in the speed; each Hopf point with its speed,
    frequency, l1 and type (sub-/supercritical); the hunting cycles from each Hopf point with the
    fold of cycles (LPC: the nonlinear critical speed). Writes the branch files and a figure."""
    _enable_cache()
    from .cycles import cycles
    from .equilibria import equilibria
    from .plot import plot_branch
    from .problem import load_problem

    from .io import check_prefix

    if prefix:
        check_prefix(prefix)
    prob = load_problem(problem)
    sets = _parse_sets(set_)
    prob = prob.with_params(**sets)
    prob.check_param(param)
    prob.check_value(param, stop, "--stop")
    prefix = prefix or prob.name
    check_prefix(prefix)
    file, fig = f"{prefix}_eq.h5", f"{prefix}_eq.png"
    v0 = prob.params[param]
    prog, on_point = _progress(quiet or as_json, param, v0, stop)
    with prog:
        branch = equilibria(prob, param, stop, on_point=on_point, output=file)
    _stop_if_interrupted(branch, "analyze")
    rows = _hopf_rows(branch)
    cycle_files, branches = [], [branch]
    lo, hi = min(v0, stop), max(v0, stop)
    for r, h in zip(rows, branch.special("H")):
        r["lpc"] = []
        if no_cycles:
            continue
        # subcritical: unstable cycles below the Hopf speed, turning at the LPC; supercritical:
        # stable cycles above it. Either way the analysis window [start, stop] bounds the branch.
        target = lo if r["type"] == "subcritical" else hi
        if target == h.params[param]:
            continue
        cfile = f"{prefix}_po_{h.label}.h5"
        prog, on_point = _progress(quiet or as_json, param, h.params[param], target)
        with prog:
            po = cycles(h, target, store_orbits=8, on_point=on_point, output=cfile,
                        window=(lo, hi))
        _stop_if_interrupted(po, "analyze")
        cycle_files.append(cfile)
        branches.append(po)
        r["cycles_file"] = cfile
        r["cycles_status"] = po.status
        r["lpc"] = [{"label": sp.label, param: sp.params[param], "period": sp.data["period"],
                     "frequency_hz": 1.0 / sp.data["period"]} for sp in po.special("LPC")]
        r["other_cycle_bifurcations"] = [sp.label for sp in po.special_points
                                         if sp.type in ("PD", "NS", "BPC")]
        r["grazing"] = [{"label": sp.label, param: sp.params[param],
                         "surface": sp.data.get("surface")} for sp in po.special("GR")]
        start = po.special_points[0].data
        if r["type"] not in ("subcritical", "supercritical") and start.get("hopf_type"):
            # l1 undefined (a field only C1 at the Hopf point): the cycles decide
            r["type"] = start["hopf_type"]
            r["type_from"] = start.get("hopf_type_from")
    plot_branch(branches, fig, title=f"{prob.name}: hunting analysis in {param}")
    failed = [b for b in branches if b.status in ("newton_failed", "diverged")]
    if as_json:
        from .branch import _jsonable

        print(json.dumps(_jsonable({"problem": prob.name, "param": param, "file": file,
                                    "cycle_files": cycle_files, "figure": fig,
                                    "status": branch.status, "hopf": rows,
                                    "special_points": [sp.to_dict()
                                                       for sp in branch.special_points]})))
    else:
        _print_analysis(prob, param, stop, branch, rows, file, cycle_files, fig)
    if failed:
        _err("a branch ended early: " + "; ".join(b.message for b in failed))
        raise typer.Exit(1)


def _stop_if_interrupted(branch, what: str) -> None:
    """A workflow interrupted inside one of its runs: say what was kept, exit 130/143."""
    if branch.status == "interrupted":
        _err(f"{what} interrupted: the {len(branch)} points computed are in {branch.file}; "
             "contin eq/po --resume -o FILE goes on from there")
        raise typer.Exit(exit_code_for("interrupted"))


def _print_analysis(prob, param, stop, branch, rows, file, cycle_files, fig):
    from rich.table import Table

    console = _console()
    t = Table(title=f"Hopf points of {prob.name} in {param} up to {stop:g}")
    for col in ("label", f"{param}", "frequency (Hz)", "ω (rad/s)", "l1", "Re c1", "type",
                f"LPC {param}"):
        t.add_column(col)
    fmt = lambda v: "undefined" if v is None else f"{v:.6g}"
    for r in rows:
        lpc = ", ".join(f"{x[param]:.6g}" for x in r.get("lpc", [])) or "—"
        t.add_row(r["label"], f"{r[param]:.8g}", fmt(r["frequency_hz"]), fmt(r["omega"]),
                  fmt(r["l1"]), fmt(r["re_c1"]), str(r["type"]), lpc)
    console.print(t)
    if not rows:
        console.print(f"no Hopf point up to {param}={stop:g}: the equilibrium "
                      f"{'stays stable' if branch.stable[-1] else 'is unstable'}")
    for r in rows:
        if r["type"] == "subcritical":
            msg = (f"{r['label']}: subcritical (l1 > 0) — unstable cycles exist below "
                   f"{param}={r[param]:.6g}; a large disturbance can start hunting below the "
                   "linear critical speed")
            if r.get("lpc"):
                low = min(x[param] for x in r["lpc"])
                msg += (f", down to the lowest fold of cycles at {param}={low:.6g} "
                        "(the nonlinear critical speed).")
            console.print(msg)
        elif r["type"] == "supercritical":
            console.print(f"{r['label']}: supercritical (l1 < 0) — stable small hunting cycles "
                          f"grow from {param}={r[param]:.6g}.")
    for r in rows:
        if r.get("type_from"):
            console.print(f"{r['label']}: l1 is undefined (the field is not three times "
                          f"differentiable there); type from the cycle branch: {r['type_from']}")
        for g in r.get("grazing", []):
            console.print(f"{g['label']}: the cycles graze {g['surface']} at "
                          f"{param}={g[param]:.8g}")
    console.print(f"branch: {file}   cycles: {', '.join(cycle_files) or '—'}   figure: {fig}")


#: options shared by the simulation commands (simulate, sweep, scan)
_X0_OPTION = typer.Option(None, "--x0", help="initial state: n comma-separated numbers, or "
                          "NAME=VALUE,... over the problem's x0")
_DT_OPTION = typer.Option(None, "--dt", help="RK4 step (time units of the problem)")


@app.command("simulate")
@_guard
def simulate_cmd(
    problem: str = typer.Argument(..., help="problem (file, module:attr or built-in name)"),
    t_end: float = typer.Option(..., "--t-end", help="end time (time units of the problem)"),
    transient: float = typer.Option(0.0, "--transient", help="time discarded before the "
                                    "sections and impacts are recorded"),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="NAME=VALUE parameter override"),
    x0: Optional[str] = _X0_OPTION,
    method: str = typer.Option("dopri5", "--method", help="dopri5 (adaptive) or rk4 (fixed "
                               "step, --dt)"),
    dt: Optional[float] = _DT_OPTION,
    rtol: float = typer.Option(1e-9, "--rtol"),
    out: Optional[str] = typer.Option(None, "-o", "--output", help="trajectory file (.h5)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
):
    """Simulate a trajectory through the switching surfaces; classify the motion after the
    transient (equilibrium, periodic n with impacts per surface and the problem's n-p-q label,
    or unidentified with a quasi-periodic / chaotic hint).  Exit status 1 when the trajectory
    diverged (the reason on stderr).  The integration is one long compiled call that cannot
    stop half-way: Ctrl-C (or SIGTERM) aborts it at once, exit 130 (143), and there is nothing
    partial to keep — the trajectory file is written only when the run is done."""
    from .interrupt import abort_at_once
    from .io import check_output

    if out:
        check_output(out, (".h5",), what="trajectory")
    _enable_cache()
    from .problem import load_problem
    from .simulate import (_initial_state, check_settings, check_times, classify,
                           save_trajectory, simulate)

    check_times(t_end, transient)
    check_settings(method, dt, rtol)
    prob = load_problem(problem)
    params = _parse_sets(set_)
    start = _parse_x0(x0)
    _initial_state(prob.with_params(**params) if params else prob, start)
    abort_at_once()
    traj = simulate(prob, t_end, params=params, x0=start, transient=transient, method=method,
                    dt=dt, rtol=rtol)
    motion = classify(traj)
    if out:
        save_trajectory(traj, out, motion)
    code = exit_code_for(traj.status)
    summary = {"kind": "trajectory", "problem": prob.name, "params": traj.params,
               "status": traj.status, "message": traj.message, "exit_code": code, "file": out,
               "motion": motion.to_dict(),
               "impact_velocity_max": {k: (float(np.max(v.velocity)) if len(v.velocity) else None)
                                       for k, v in traj.impacts.items()}}
    if as_json:
        from .branch import _jsonable

        print(json.dumps(_jsonable(summary)))
    elif traj.status != "diverged":
        m = summary["motion"]
        console = _console()
        console.print(f"{prob.name}: {m['type']}"
                      + (f", n = {m['n']}, period {m['period']:.6g}" if m.get("n") else "")
                      + (f" ({m['hint']})" if m.get("hint") else "")
                      + (f"; label {m['label']}" if m.get("label") else ""))
        if m.get("impacts"):
            console.print("impacts per n periods: " + ", ".join(f"{k} {v}" for k, v in
                                                                m["impacts"].items()))
        console.print(f"status {traj.status}" + (f"; file {out}" if out else ""))
    if not traj.ok:
        _err(f"{prob.name}: {traj.status}: {traj.message}"
             + (f" (the trajectory up to there is in {out})" if out else ""))
    if code:
        raise typer.Exit(code)


def _parse_x0(text: Optional[str]):
    """``--x0``: n comma-separated numbers, or NAME=VALUE,... over the problem's x0 (finite
    numbers; the count and the names are checked against the problem)."""
    from .errors import InputError

    if text is None:
        return None
    if not text.strip():
        raise InputError("--x0 '': give n comma-separated numbers or NAME=VALUE,...")
    if "=" not in text:
        return _parse_floats(text, "--x0")
    start = {}
    for item in text.split(","):
        k, eq, v = item.partition("=")
        if not eq or not k.strip():
            raise InputError(f"--x0 {text!r}: give n numbers or NAME=VALUE pairs (not both); "
                             f"{item!r} is not NAME=VALUE")
        try:
            val = float(v)
        except ValueError:
            raise InputError(f"--x0 {item!r}: {v!r} is not a number") from None
        if not math.isfinite(val):
            raise InputError(f"--x0 {item!r}: the initial state must be finite")
        start[k.strip()] = val
    return start


def _parse_range(text: str, what: str):
    """``NAME=LO:HI:COUNT`` -> (name, values); LO, HI finite, COUNT a whole number >= 1."""
    from .errors import InputError

    name, eq, rng = text.partition("=")
    parts = rng.split(":")
    form = f"{what} {text!r}: expected NAME=LO:HI:COUNT, e.g. v=70:170:101"
    if not eq or not name.strip() or len(parts) != 3:
        raise InputError(form)
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(form) from None
    try:
        count = int(parts[2])
    except ValueError:
        raise InputError(f"{what} {text!r}: COUNT must be a whole number, got "
                         f"{parts[2]!r}") from None
    if count < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"{what} {text!r}: COUNT must be >= 1 and LO, HI finite")
    if count > 1 and hi <= lo:
        raise InputError(f"{what} {text!r}: the range is reversed or empty (LO >= HI); sweep "
                         "down with --both or give LO < HI")
    return name.strip(), np.linspace(lo, hi, count)


@app.command("sweep")
@_guard
def sweep_cmd(
    problem: str = typer.Argument(..., help="problem (file, module:attr or built-in name)"),
    over: str = typer.Option(..., "--over", help="NAME=LO:HI:COUNT, e.g. v=70:170:101"),
    t_end: float = typer.Option(..., "--t-end", help="time simulated at each value"),
    transient: float = typer.Option(0.0, "--transient", help="unrecorded part of each run"),
    both: bool = typer.Option(False, "--both", help="sweep up and then down, and flag the "
                              "values where the two disagree (coexisting motions)"),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="NAME=VALUE parameter override"),
    x0: Optional[str] = _X0_OPTION,
    kick: float = typer.Option(1e-6, "--kick", help="relative perturbation of the state carried "
                               "from one value to the next"),
    method: str = typer.Option("dopri5", "--method", help="dopri5 (adaptive) or rk4 (fixed "
                               "step, --dt)"),
    dt: Optional[float] = _DT_OPTION,
    out: Optional[str] = typer.Option(None, "-o", "--output", help="sweep file (.h5)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
):
    """A bifurcation diagram by simulation: each value started from the previous final state
    (the seed's speed sweeps), the motion classified at each value.  Ctrl-C (SIGTERM) stops
    after the value being simulated: the values done are written to NAME.partial.h5 (status
    "interrupted"; sweeps do not resume, run the command again to redo them), exit 130 (143)."""
    import contextlib

    from .io import RunOutput, check_output

    if out:
        check_output(out, (".h5",), what="sweep")
    # sweeps do not resume: an earlier interrupted sweep's NAME.partial.h5 is simply replaced
    with RunOutput(out, resuming=True) if out else contextlib.nullcontext() as output:
        _enable_cache()
        from .problem import load_problem
        from .simulate import check_settings, check_times, coexistence, save_sweeps, sweep

        check_times(t_end, transient, "sweep: ")
        check_settings(method, dt, who="sweep: ")
        prob = load_problem(problem)
        name, values = _parse_range(over, "--over")
        prob.check_param(name)
        params = _parse_sets(set_)
        start = _parse_x0(x0)
        opts = dict(method=method, dt=dt)
        up = sweep(prob, name, values, t_end, transient=transient, x0=start, params=params,
                   kick=kick, **opts)
        runs = {"up": up}
        if both and not up.interrupted:
            runs["down"] = sweep(prob, name, values[::-1], t_end, transient=transient,
                                 x0=up.x_end, params=params, kick=kick, **opts)
        stopped = any(r.interrupted for r in runs.values())
        flags = coexistence(up, runs["down"]) if both and not stopped else None
        written = None
        if out and (not stopped or any(len(r.values) for r in runs.values())):
            written = output.finish(lambda p: save_sweeps(p, prob, runs, flags), stopped)
    status = "interrupted" if stopped else "completed"
    summary = {"kind": "sweep", "problem": prob.name, "param": name, "status": status,
               "file": written, **{k: r.summary() for k, r in runs.items()}}
    if flags is not None:
        summary["coexistence"] = [float(v) for v, f in zip(values, flags) if f]
    if stopped:
        n_done = sum(len(r.values) for r in runs.values())
        n_all = len(values) * (2 if both else 1)
        message = (f"interrupted after {n_done}/{n_all} values: "
                   + (f"the values done are in {written} (status 'interrupted'); "
                      if written else "no value was finished, nothing was written; ")
                   + "sweeps do not resume: run the command again to redo them")
        summary.update(message=message, exit_code=exit_code_for("interrupted"))
    if as_json:
        from .branch import _jsonable

        print(json.dumps(_jsonable(summary)))
    else:
        console = _console()
        for k, r in runs.items():
            for v, m in zip(r.values, r.motions):
                lab = f" {m.label}" if m.label else ""
                console.print(f"{k:4s} {name}={v:.6g}: {m.type}"
                              + (f" n={m.n}" if m.n else "") + (f" ({m.hint})" if m.hint else "")
                              + lab)
        if flags is not None:
            console.print(f"coexisting motions at {name} = "
                          + (", ".join(f"{v:.6g}" for v, f in zip(values, flags) if f) or "—"))
    if stopped:
        _err(summary["message"])
        raise typer.Exit(exit_code_for("interrupted"))


@app.command("scan")
@_guard
def scan_cmd(
    problem: str = typer.Argument(..., help="problem (file, module:attr or built-in name)"),
    x: str = typer.Option(..., "--x", help="columns: NAME=LO:HI:COUNT, e.g. v=70:170:400"),
    y: str = typer.Option(..., "--y", help="rows: NAME=LO:HI:COUNT, e.g. mu=0.1:0.2:400"),
    t_end: float = typer.Option(..., "--t-end", help="time simulated per cell"),
    transient: float = typer.Option(0.0, "--transient", help="unrecorded part of each cell"),
    mode: str = typer.Option("rows", "--mode", help="rows: each row a sweep in x with the "
                             "state carried over (the seed's way); cells: every cell from x0"),
    direction: str = typer.Option("up", "--direction", help="rows mode: sweep x up or down"),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="NAME=VALUE parameter override"),
    x0: Optional[str] = _X0_OPTION,
    method: str = typer.Option("rk4", "--method", help="rk4 (fixed step --dt, batched) or "
                               "dopri5 (adaptive, cell by cell)"),
    dt: Optional[float] = _DT_OPTION,
    rtol: float = typer.Option(1e-9, "--rtol", help="dopri5 tolerance"),
    kick: float = typer.Option(1e-6, "--kick", help="rows mode: relative perturbation of the "
                               "carried state"),
    chunk: Optional[int] = typer.Option(None, "--chunk", help="cells (cells mode) or rows "
                                        "(rows mode) per chunk: the batch width, and what an "
                                        "interruption can lose"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="run chunks as dask "
                                            "tasks: 'local' (a LocalCluster) or a scheduler "
                                            "address tcp://host:port"),
    workers: Optional[int] = typer.Option(None, "--workers", help="LocalCluster workers"),
    timeout: float = typer.Option(5.0, "--timeout", help="seconds a scheduler has to answer"),
    out: str = typer.Option(..., "-o", "--output", help="scan file NAME.h5; while unfinished "
                            "the work is in NAME.partial.h5, written after every chunk and "
                            "resumed by the same command"),
    lyapunov: bool = typer.Option(True, "--lyapunov/--no-lyapunov", help="tell chaotic from "
                                  "quasi-periodic cells by the largest Lyapunov exponent (about "
                                  "a third of a bogie scan's time; without it the hint comes "
                                  "from the section residuals only)"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress lines on stderr"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
    trust: bool = typer.Option(False, "--trust-changed-problem", help="resume a scan although "
                               "the problem's source changed since it was started"),
):
    """A two-parameter map by simulation: every cell classified (equilibrium, periodic n with
    impacts, the problem's n-p-q label, unidentified) with its largest impact velocity per
    surface.  Resumable: Ctrl-C (SIGTERM) stops after the current chunk (or column), keeps the
    cells done in NAME.partial.h5 and exits 130 (143); run the same command again to resume.
    NAME.h5 appears (replacing an older file) only when every cell is done."""
    import time

    from .io import OutputLock, check_output

    check_output(out, (".h5",), what="scan")
    with OutputLock(out):
        _enable_cache()
        from .problem import load_problem
        from .scan import scan, scan_summary
        from .simulate import check_settings

        check_settings(method, dt, rtol, who="scan: ")
        prob = load_problem(problem)
        xn, xv = _parse_range(x, "--x")
        yn, yv = _parse_range(y, "--y")
        xs, ys = (xn, float(xv[0]), float(xv[-1]), len(xv)), (yn, float(yv[0]), float(yv[-1]),
                                                              len(yv))
        opts = {"method": method, "dt": dt}
        if method != "rk4":
            opts = {"method": method, "rtol": rtol}
        t0 = time.perf_counter()
        res = scan(prob, xs, ys, t_end=t_end, transient=transient, mode=mode,
                   direction=direction, x0=_parse_x0(x0), params=_parse_sets(set_), path=out,
                   chunk=chunk, scheduler=scheduler, progress=not quiet, kick=kick,
                   timeout=timeout, n_workers=workers, trust_changed_problem=trust,
                   classify_kw=None if lyapunov else {"lyap": False}, **opts)
    summary = scan_summary(res)
    summary.update(status="interrupted" if res.interrupted else "completed",
                   file=res.path if res.interrupted else out,
                   elapsed_s=round(time.perf_counter() - t0, 3))
    if res.interrupted:
        kept = (f"{summary['done']}/{summary['cells']} cells are kept in {res.path}"
                if res.path else "no cell was finished, nothing was written")
        summary.update(message=f"interrupted: {kept}; run the same command again to resume",
                       exit_code=exit_code_for("interrupted"))
    if as_json:
        from .branch import _jsonable

        print(json.dumps(_jsonable(summary)))
    elif not res.interrupted:
        console = _console()
        console.print(f"{prob.name}: {summary['done']}/{summary['cells']} cells, "
                      f"{summary['failed']} failed; file {out}")
        for key, counts in summary["patterns"].items():
            console.print(f"{key}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    if summary["failed"]:
        _err(f"{summary['failed']} cell(s) failed; first: {summary['first_failure']}")
    if res.interrupted:
        _err(summary["message"])
        raise typer.Exit(exit_code_for("interrupted"))


@app.command("info")
@_guard
def info_cmd(target: str = typer.Argument(..., help="a problem, or a file contin wrote "
                                          "(branch, scan, sweep, trajectory)")):
    """Show a problem's states and parameters, or what a file holds — its kind, the problem's
    recorded identity (never loaded or run), its status and special points."""
    if target.endswith(".h5") or (os.path.exists(target) and not target.endswith(".py")):
        print(json.dumps(_file_info(target), indent=2))
        return
    from .problem import load_problem

    p = load_problem(target)
    print(json.dumps({"name": p.name, "states": list(p.state_names), "params": p.params,
                      "param_bounds": {k: p.describe_bounds(k) for k in p.param_bounds},
                      "x0": p.x0.tolist(), "surfaces": list(p.surfaces),
                      "identity": p.identity}, indent=2))


def _file_info(path: str) -> dict:
    """``contin info FILE``: validated, and nothing named in the file is imported."""
    from .branch import _jsonable, load
    from .io import _attr, json_attr, open_h5, reading
    from .problem import describe_identity

    kind = _file_kind(path)
    if kind in ("scan", "sweep", "trajectory"):
        loader = _kind_loader(kind)
        if loader is not None:
            loader(path)  # full validation of the kind's datasets
        with open_h5(path) as f, reading(path):
            attrs = {k: _attr(f, k) for k in f.attrs}
            identity = (json_attr(f, "problem_identity", path) if "problem_identity" in f.attrs
                        else {"kind": "legacy", "name": attrs.get("problem"),
                              "source": attrs.get("problem_source")})
            for k in ("definition", "params", "motion", "state_names", "surfaces",
                      "impact_surfaces", "problem_identity"):
                if k in attrs:
                    attrs[k] = json_attr(f, k, path)
            attrs.pop("problem_source", None)
            datasets = []
            f.visit(lambda name: datasets.append(name) if hasattr(f[name], "shape") and
                    name.count("/") < 2 else None)
        return _jsonable({"file": path, "kind": kind, "problem": describe_identity(identity),
                          "problem_identity": identity, "attributes": attrs,
                          "datasets": sorted(datasets)[:40]})
    from .branch import read_header

    b = load(path)  # validates; resolves no problem
    d = b.to_dict(path)
    return {"file": path, "kind": b.kind, "format_version": read_header(path)["format_version"],
            "problem": describe_identity(b.identity), "problem_identity": b.identity,
            **{k: v for k, v in d.items() if k not in ("kind", "problem_identity")},
            "contin_version": b.contin_version, "settings": _jsonable(b.settings)}


def _kind_loader(kind: str):
    """The validating loader of a kind of simulation file, if this contin has one."""
    from . import scan as _scan
    from . import simulate as _simulate

    return {"scan": getattr(_scan, "load_scan", None),
            "sweep": getattr(_simulate, "load_sweeps", None),
            "trajectory": getattr(_simulate, "load_trajectory", None)}.get(kind)


@app.command("problems")
def problems_cmd():
    """List the built-in problems."""
    from .problem import builtin_problems

    for name in builtin_problems():
        print(name)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"contin: warning: {message}", file=sys.stderr)


def main(argv=None):
    """The console script: click's usage errors become one line (exit 2), with ``--json`` one
    JSON object on stdout too."""
    import warnings

    try:  # typer >= 0.2x vendors click as typer._click
        from typer._click import exceptions as click
    except ImportError:  # pragma: no cover
        from click import exceptions as click

    warnings.showwarning = _show_warning
    args = list(sys.argv[1:] if argv is None else argv)
    as_json = "--json" in args
    try:
        rv = typer.main.get_command(app).main(args=args, prog_name="contin",
                                               standalone_mode=False)
    except click.NoArgsIsHelpError as e:
        click.echo(e.ctx.get_help() if e.ctx else str(e))
        sys.exit(0)
    except click.UsageError as e:
        msg = e.format_message().replace("\n", " ")
        cmd = e.ctx.command_path if e.ctx else "contin"
        _fail(f"{msg} (see '{cmd} --help')", 2, "input_error", as_json)
        sys.exit(2)
    except click.ClickException as e:
        _fail(e.format_message(), e.exit_code, "input_error", as_json)
        sys.exit(e.exit_code)
    except (getattr(click, "Abort", KeyboardInterrupt), KeyboardInterrupt):
        _fail("interrupted", 130, "interrupted", as_json)
        sys.exit(130)
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
