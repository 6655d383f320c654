"""``contin eq``, ``po`` and the two-parameter curve commands."""

from __future__ import annotations

from typing import List, Optional

import typer

from .common import (_PROBLEM_OPTION, _TRUST_OPTION, _check_out, _enable_cache, _finish, _guard, _load_start, _parse_floats, _parse_sets, _parse_x0, _progress, _settings, _state_vector, app)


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
    from ..equilibria import equilibria
    from ..problem import load_problem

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
        from ..branch import resumable
        from ..errors import InputError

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


def _shooting(segments, steps, method, linear, amplitude, max_period):
    from ..cycles import Shooting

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
    from ..cycles import cycles
    from ..errors import InputError

    settings = _settings(ds, ds_max, ds_min, max_steps, direction)
    win = _parse_floats(window, "--window")
    if win is not None and (len(win) != 2 or not win[0] < win[1]):
        raise InputError(f"--window {window!r}: expected LO,HI with LO < HI")
    if resume:
        from ..branch import load, resume_source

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
    from .. import codim2
    from ..errors import InputError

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
