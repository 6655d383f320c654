"""``contin simulate``, ``sweep`` and ``scan``: motions by simulation."""

from __future__ import annotations

import json
from typing import List, Optional

import numpy as np
import typer

from .common import (_DT_OPTION, JSON_OPTION, QUIET_OPTION, SET_OPTION, VERBOSE_OPTION, _X0_OPTION,
                     app, _console, _enable_cache, _err, examples, exit_code_for, _guard,
                     _parse_direction, _parse_range, _parse_sets, _parse_x0)


@app.command("simulate", epilog=examples(
    "contin simulate wang_bogie --set v=100 --x0 y_w1=0.009,dy_w1=0.04 --t-end 12 "
    "--transient 8 --json      # a 1-1-1 hunting cycle",
    "contin simulate lorenz --t-end 200 --transient 50 -o lorenz_traj.h5   # chaotic"))
@_guard
def simulate_cmd(
    problem: str = typer.Argument(..., help="problem (file, module:attr or built-in name)"),
    t_end: float = typer.Option(..., "--t-end", help="end time (time units of the problem)"),
    transient: float = typer.Option(0.0, "--transient", help="time discarded before the "
                                    "sections and impacts are recorded"),
    set_: Optional[List[str]] = SET_OPTION,
    x0: Optional[str] = _X0_OPTION,
    method: str = typer.Option("dopri5", "--method", help="dopri5 (adaptive) or rk4 (fixed "
                               "step, --dt)"),
    dt: Optional[float] = _DT_OPTION,
    rtol: float = typer.Option(1e-9, "--rtol"),
    out: Optional[str] = typer.Option(None, "-o", "--output", help="trajectory file (.h5)"),
    as_json: bool = JSON_OPTION,
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
):
    """Simulate a trajectory through the switching surfaces; classify the motion after the
    transient (equilibrium, periodic n with impacts per surface and the problem's n-p-q label,
    or unidentified with a hint: quasi-periodic, chaotic, or transient — not settled yet, with
    what to raise).  Exit status 1 when the trajectory diverged (the reason on stderr).
    Progress is shown for both integrators. With --method rk4 the run goes in compiled chunks:
    Ctrl-C (SIGTERM) stops at the next chunk keeping the trajectory so far (-o
    NAME.partial.h5, status "interrupted", exit 130/143). A dopri5 run is one long compiled
    call (it reports progress from inside, but cannot stop half-way): Ctrl-C aborts it at once,
    exit 130 (143), with nothing partial to keep."""
    from ..io import check_output

    if out:
        check_output(out, (".h5",), what="trajectory")
    _enable_cache()
    from ..problem import load_problem
    from ..classify import classify
    from ..simulate import simulate
    from ..simulation_inputs import check_settings, check_times, initial_state
    from ..trajectory_files import save_trajectory

    check_times(t_end, transient)
    check_settings(method, dt, rtol)
    prob = load_problem(problem)
    params = _parse_sets(set_)
    start = _parse_x0(x0)
    initial_state(prob.with_params(**params) if params else prob, start)
    if method == "dopri5":
        from ..interrupt import abort_at_once

        abort_at_once()  # one compiled call: a stop request could not be seen until its end
    from ..progress import Progress

    with Progress("simulate", param="t", total=t_end, units={"t": prob.units.get("t", "")},
                  quiet=quiet or as_json, verbose=verbose) as prog:
        traj = simulate(prob, t_end, params=params, x0=start, transient=transient,
                        method=method, dt=dt, rtol=rtol,
                        on_progress=lambda t, T: prog.update(done=t, value=t))
    motion = classify(traj)
    if out and traj.status == "interrupted":
        from ..io import RunOutput

        with RunOutput(out, resuming=True) as output:
            out = output.finish(lambda p: save_trajectory(traj, p, motion), True)
    elif out:
        save_trajectory(traj, out, motion)
    code = exit_code_for(traj.status)
    summary = {"kind": "trajectory", "problem": prob.name, "params": traj.params,
               "status": traj.status, "message": traj.message, "exit_code": code, "file": out,
               "motion": motion.to_dict(), "units": dict(prob.units),
               "impact_velocity_max": {k: (float(np.max(v.velocity)) if len(v.velocity) else None)
                                       for k, v in traj.impacts.items()}}
    if as_json:
        from ..branch import _jsonable

        print(json.dumps(_jsonable(summary)))
    elif traj.status != "diverged":
        from ..units import unit

        m = summary["motion"]
        tu = unit(prob.units, "t")
        console = _console()
        console.print(f"{prob.name}: {m['type']}"
                      + (f", n = {m['n']}, period {m['period']:.6g}{' ' + tu if tu else ''}"
                         if m.get("n") else "")
                      + (f" ({m['hint']})" if m.get("hint") else "")
                      + (f"; label {m['label']}" if m.get("label") else ""), soft_wrap=True)
        if m.get("suggestion"):
            console.print(m["suggestion"], soft_wrap=True)
        if m.get("impacts"):
            console.print("impacts per n periods: " + ", ".join(f"{k} {v}" for k, v in
                                                                m["impacts"].items()))
        console.print(f"status {traj.status}" + (f"; file {out}" if out else ""))
    if not traj.ok:
        _err(f"{prob.name}: {traj.status}: {traj.message}"
             + (f" (the trajectory up to there is in {out})" if out else ""))
    if code:
        raise typer.Exit(code)


@app.command("sweep", epilog=examples(
    "contin sweep bautin --over beta1=-0.4:0.1:11 --t-end 150 --transient 80 --both "
    "--x0 0.001,0     # hysteresis: coexisting motions",
    "contin sweep wang_bogie --over v=70:170:21 --direction down --t-end 8 --transient 5 "
    "--method rk4 --dt 5e-4 --x0 y_w1=0.009,dy_w1=0.04 -o vsweep.h5"))
@_guard
def sweep_cmd(
    problem: str = typer.Argument(..., help="problem (file, module:attr or built-in name)"),
    over: str = typer.Option(..., "--over", help="NAME=LO:HI:N (N values, LO < HI), e.g. "
                             "v=70:170:101"),
    t_end: float = typer.Option(..., "--t-end", help="time simulated at each value"),
    transient: float = typer.Option(0.0, "--transient", help="unrecorded part of each run"),
    both: bool = typer.Option(False, "--both", help="sweep there and back, and flag the "
                              "values where the two disagree (coexisting motions)"),
    direction: str = typer.Option("up", "--direction", help="up (LO to HI) or down (HI to LO): "
                                  "the sense of the (first) sweep"),
    set_: Optional[List[str]] = SET_OPTION,
    x0: Optional[str] = _X0_OPTION,
    kick: float = typer.Option(1e-6, "--kick", help="relative perturbation of the state carried "
                               "from one value to the next"),
    method: str = typer.Option("dopri5", "--method", help="dopri5 (adaptive) or rk4 (fixed "
                               "step, --dt)"),
    dt: Optional[float] = _DT_OPTION,
    out: Optional[str] = typer.Option(None, "-o", "--output", help="sweep file (.h5)"),
    as_json: bool = JSON_OPTION,
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
):
    """A bifurcation diagram by simulation: each value started from the previous final state
    (the seed's speed sweeps), the motion classified at each value.  Ctrl-C (SIGTERM) stops
    after the value being simulated: the values done are written to NAME.partial.h5 (status
    "interrupted"; sweeps do not resume, run the command again to redo them), exit 130 (143)."""
    import contextlib

    from ..io import RunOutput, check_output

    if out:
        check_output(out, (".h5",), what="sweep")
    # sweeps do not resume: an earlier interrupted sweep's NAME.partial.h5 is simply replaced
    with RunOutput(out, resuming=True) if out else contextlib.nullcontext() as output:
        _enable_cache()
        from ..problem import load_problem
        from ..simulation_inputs import check_settings, check_times
        from ..sweep import coexistence, save_sweeps, sweep

        check_times(t_end, transient, "sweep: ")
        check_settings(method, dt, who="sweep: ")
        prob = load_problem(problem)
        name, values = _parse_range(over, "--over")
        prob.check_param(name)
        params = _parse_sets(set_)
        start = _parse_x0(x0)
        sense = _parse_direction(direction)
        opts = dict(method=method, dt=dt)
        first, second = ("up", "down") if sense > 0 else ("down", "up")
        seq = values if sense > 0 else values[::-1]
        from ..progress import Progress
        from ..units import unit

        n_all = len(values) * (2 if both else 1)
        with Progress("sweep", param=name, total=n_all, units=prob.units,
                      quiet=quiet or as_json, verbose=verbose) as prog:
            def on_value(k, offset):
                return lambda i, v, m: prog.update(done=offset + i + 1, value=float(v),
                                                   detail=m.type + (f" n={m.n}" if m.n else ""))
            runs = {first: sweep(prob, name, seq, t_end, transient=transient, x0=start,
                                 params=params, kick=kick, on_value=on_value(first, 0), **opts)}
            if both and not runs[first].interrupted:
                runs[second] = sweep(prob, name, seq[::-1], t_end, transient=transient,
                                     x0=runs[first].x_end, params=params, kick=kick,
                                     on_value=on_value(second, len(values)), **opts)
        stopped = any(r.interrupted for r in runs.values())
        flags = (coexistence(runs["up"], runs["down"]) if both and not stopped else None)
        written = None
        if out and (not stopped or any(len(r.values) for r in runs.values())):
            written = output.finish(lambda p: save_sweeps(p, prob, runs, flags), stopped)
    status = "interrupted" if stopped else "completed"
    summary = {"kind": "sweep", "problem": prob.name, "param": name, "status": status,
               "file": written, "units": dict(prob.units),
               **{k: r.summary() for k, r in runs.items()}}
    if flags is not None:
        summary["coexistence"] = [float(v) for v, f in zip(values, flags) if f]
    if stopped:
        n_done = sum(len(r.values) for r in runs.values())
        message = (f"interrupted after {n_done}/{n_all} values: "
                   + (f"the values done are in {written} (status 'interrupted'); "
                      if written else "no value was finished, nothing was written; ")
                   + "sweeps do not resume: run the command again to redo them")
        summary.update(message=message, exit_code=exit_code_for("interrupted"))
    if as_json:
        from ..branch import _jsonable

        print(json.dumps(_jsonable(summary)))
    else:
        console = _console()
        pu = unit(prob.units, name)
        for k, r in runs.items():
            for v, m in zip(r.values, r.motions):
                lab = f" {m.label}" if m.label else ""
                console.print(f"{k:4s} {name}={v:.6g}{' ' + pu if pu else ''}: {m.type}"
                              + (f" n={m.n}" if m.n else "") + (f" ({m.hint})" if m.hint else "")
                              + lab)
        notes = {m.suggestion for r in runs.values() for m in r.motions
                 if getattr(m, "suggestion", None)}
        if notes:
            console.print("some values did not settle: raise --t-end or --transient",
                          soft_wrap=True)
        if flags is not None:
            console.print(f"coexisting motions at {name} = "
                          + (", ".join(f"{v:.6g}" for v, f in zip(values, flags) if f) or "—"))
    if stopped:
        _err(summary["message"])
        raise typer.Exit(exit_code_for("interrupted"))


@app.command("scan", epilog=examples(
    "contin scan wang_bogie --x v=70:170:21 --y mu=0.1:0.2:5 --t-end 8 --transient 5 "
    "--dt 5e-4 --x0 y_w1=0.009,dy_w1=0.04 --direction down -o vmu.h5",
    "contin scan hopf_deadband --x mu=0:0.6:31 --y eta=0.2:1:9 --mode cells --t-end 60 "
    "--transient 40 --x0 0.5,0 -o dead.h5 --json"))
@_guard
def scan_cmd(
    problem: str = typer.Argument(..., help="problem (file, module:attr or built-in name)"),
    x: str = typer.Option(..., "--x", help="columns: NAME=LO:HI:COUNT, e.g. v=70:170:400"),
    y: str = typer.Option(..., "--y", help="rows: NAME=LO:HI:COUNT, e.g. mu=0.1:0.2:400"),
    t_end: float = typer.Option(..., "--t-end", help="time simulated per cell"),
    transient: float = typer.Option(0.0, "--transient", help="unrecorded part of each cell"),
    mode: str = typer.Option("rows", "--mode", help="rows: each row a sweep in x with the "
                             "state carried over (the seed's way); cells: every cell from x0"),
    direction: str = typer.Option("up", "--direction", help="up or down: rows mode sweeps x "
                                  "from LO to HI (up) or from HI to LO (down)"),
    set_: Optional[List[str]] = SET_OPTION,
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
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
    as_json: bool = JSON_OPTION,
    trust: bool = typer.Option(False, "--trust-changed-problem", help="resume a scan although "
                               "the problem's source changed since it was started"),
):
    """A two-parameter map by simulation: every cell classified (equilibrium, periodic n with
    impacts, the problem's n-p-q label, unidentified) with its largest impact velocity per
    surface.  Resumable: Ctrl-C (SIGTERM) stops after the current chunk (or column), keeps the
    cells done in NAME.partial.h5 and exits 130 (143); run the same command again to resume.
    NAME.h5 appears (replacing an older file) only when every cell is done."""
    import time

    from ..io import OutputLock, check_output

    check_output(out, (".h5",), what="scan")
    with OutputLock(out):
        _enable_cache()
        from ..problem import load_problem
        from ..scan import scan
        from ..scan_result import scan_summary
        from ..simulation_inputs import check_settings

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
                   direction="up" if _parse_direction(direction) > 0 else "down",
                   x0=_parse_x0(x0), params=_parse_sets(set_), path=out,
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
        from ..branch import _jsonable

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
