"""``contin eq``, ``po`` and the two-parameter curve commands."""

from __future__ import annotations

from typing import List, Optional

import typer

from .common import (COLUMNS_OPTION, DS_MAX_OPTION, DS_MIN_OPTION, DS_OPTION, EVENT_OPTION,
                     JSON_OPTION, MAX_STEPS_OPTION, _PROBLEM_OPTION, QUIET_OPTION, SET_OPTION,
                     _TRUST_OPTION, VERBOSE_OPTION, app, _check_out, _enable_cache, examples,
                     _finish, _guard, _load_start, _parse_direction, _parse_events, _parse_sets,
                     _parse_window, _parse_x0, _progress, _settings, _state_vector)

from ..tables import check_columns

_DIRECTION_HELP = "up or down: the sense the parameter starts in (default: towards --stop)"


@app.command("eq", epilog=examples(
    "contin eq aki_wheelset --param v --stop 400 -o eq.h5      # H1: the linear critical speed",
    "contin eq lorenz -p r --stop 30 --start-from origin.h5:BP1 -o c.h5   # switch at a BP"))
@_guard
def eq_cmd(
    problem: str = typer.Argument(..., help="problem file, module:attr, or built-in name"),
    param: str = typer.Option(..., "--param", "-p", help="parameter to continue"),
    stop: float = typer.Option(..., "--stop", help="parameter value where the branch ends"),
    start_from: Optional[str] = typer.Option(None, "--start-from", help="FILE:LABEL to restart "
                                             "from (a BP switches branches)"),
    set_: Optional[List[str]] = SET_OPTION,
    x0: Optional[str] = typer.Option(None, "--x0", help="start state: n comma-separated numbers "
                                     "or NAME=VALUE,... over the problem's x0"),
    out: Optional[str] = typer.Option(None, "-o", "--output", help="branch file (.h5)"),
    as_json: bool = JSON_OPTION,
    ds: Optional[float] = DS_OPTION,
    ds_max: Optional[float] = DS_MAX_OPTION,
    ds_min: Optional[float] = DS_MIN_OPTION,
    max_steps: Optional[int] = MAX_STEPS_OPTION,
    direction: Optional[str] = typer.Option(None, "--direction", help=_DIRECTION_HELP),
    columns: Optional[str] = COLUMNS_OPTION,
    event: Optional[List[str]] = EVENT_OPTION,
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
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
    from ..curves import equilibria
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
    check_columns("equilibria", columns, [param], prob.state_names)
    events = _parse_events(event, prob, cycle=False)
    x = _state_vector(prob, _parse_x0(x0))
    settings = _settings(ds, ds_max, ds_min, max_steps, _parse_direction(direction))
    old = None
    if resume:
        from ..resume import resumable
        from ..errors import InputError

        if not out:
            raise InputError("--resume needs -o FILE naming the branch file to continue "
                             "(its NAME.partial.h5 is found from it)")
        old = resumable(out, "equilibria", prob.name, param, problem=prob)
    p0 = (float(old.values[-1]) if old is not None else
          start.params.get(param, prob.params[param]) if start is not None else prob.params[param])
    with _progress("eq", quiet or as_json, param, p0, stop, prob.units, verbose,
                   settings.max_steps) as prog:
        branch = equilibria(prob, param, stop, start=start, settings=settings, x0=x,
                            on_point=prog.on_point, output=out, resume=old, events=events)
    _finish(branch, as_json, columns, quiet)


def _shooting(segments, steps, method, linear, amplitude, max_period, ntst=None, ncol=None):
    """The orbit method of ``po``: Shooting with the integrator ``--method rk4|dopri5``, or
    ``--method collocation`` (``--ntst``, ``--ncol``)."""
    from ..errors import InputError
    from ..orbits import Collocation, Shooting

    common = dict(initial_amplitude=amplitude, max_period=max_period)
    if method == "collocation":
        given = [name for name, v in (("--segments", segments), ("--steps", steps),
                                      ("--linear", linear)) if v is not None]
        if given:
            raise InputError(f"{', '.join(given)} belong to shooting; with --method collocation "
                             "use --ntst and --ncol")
        kw = {k: v for k, v in dict(ntst=ntst, ncol=ncol, **common).items() if v is not None}
        return Collocation(**kw)
    if ntst is not None or ncol is not None:
        raise InputError("--ntst and --ncol belong to --method collocation")
    kw = {k: v for k, v in dict(segments=segments, steps=steps, method=method, linear=linear,
                                **common).items() if v is not None}
    return Shooting(**kw)


@app.command("po", epilog=examples(
    "contin po eq.h5:H1 --stop 200 -o po.h5        # hunting cycles from H1 to their fold (LPC)",
    "contin po beq.h5:h1 --stop 170 --window v=30:200 --columns label,v,frequency,"
    "amplitude:y_w1,multipliers -o bpo.h5",
    "contin po bautin --x0 0.9,0 --period 6.28 --param beta1 --stop -0.3 --set beta2=1   "
    "# from an orbit of your own",
    "contin po traj.h5 --param v --stop 150 -o po.h5   # from a simulation that settled on a "
    "cycle"))
@_guard
def po_cmd(
    start_from: str = typer.Argument(..., help="FILE:LABEL of an H point (equilibrium branch) or "
                                     "a PD/BPC point (cycle branch); or a simulation file "
                                     "(contin simulate -o traj.h5) that settled on a cycle; or "
                                     "a PROBLEM with --x0 and --period"),
    stop: float = typer.Option(..., "--stop", help="parameter value where the branch ends"),
    param: Optional[str] = typer.Option(None, "--param", "-p", help="continued parameter "
                                        "(default: that of the saved branch)"),
    out: Optional[str] = typer.Option(None, "-o", "--output", help="branch file (.h5)"),
    as_json: bool = JSON_OPTION,
    segments: Optional[int] = typer.Option(None, "--segments", min=1, help="shooting segments"),
    steps: Optional[int] = typer.Option(None, "--steps", min=4, help="integration steps per "
                                        "period"),
    method: Optional[str] = typer.Option(None, "--method", help="rk4 or dopri5 (shooting's "
                                         "integrator), or collocation"),
    ntst: Optional[int] = typer.Option(None, "--ntst", min=2, help="collocation: mesh "
                                       "intervals (default 40)"),
    ncol: Optional[int] = typer.Option(None, "--ncol", min=2, max=7, help="collocation: "
                                       "Gauss points per interval, 2 to 7 (default 4)"),
    linear: Optional[str] = typer.Option(None, "--linear", help="dense, gmres or auto"),
    amplitude: Optional[float] = typer.Option(None, "--initial-amplitude", help="the first "
                                              "orbit's amplitude (max deviation from the Hopf "
                                              "equilibrium); default: chosen from l1"),
    max_period: Optional[float] = typer.Option(None, "--max-period", help="end where the period "
                                               "exceeds this multiple of the first one"),
    direction: Optional[str] = typer.Option(None, "--direction", help="up or down: the sense "
                                            "the parameter starts in (from a BPC: the side of "
                                            "the pitchfork)"),
    store_orbits: int = typer.Option(8, "--store-orbits", min=0, help="orbits kept for plots"),
    x0: Optional[str] = typer.Option(None, "--x0", help="with a PROBLEM: a state on the cycle, n "
                                     "comma-separated numbers or NAME=VALUE,... over the "
                                     "problem's x0"),
    period: Optional[float] = typer.Option(None, "--period", help="with a PROBLEM: the cycle's "
                                           "period (time units)"),
    set_: Optional[List[str]] = SET_OPTION,
    event: Optional[List[str]] = EVENT_OPTION,
    window: Optional[str] = typer.Option(None, "--window", help="NAME=LO:HI: the branch also "
                                         "ends where the parameter NAME (the continued one) "
                                         "leaves this interval (default: the start-stop "
                                         "interval widened by its length)"),
    ds: Optional[float] = DS_OPTION,
    ds_max: Optional[float] = DS_MAX_OPTION,
    ds_min: Optional[float] = DS_MIN_OPTION,
    max_steps: Optional[int] = MAX_STEPS_OPTION,
    columns: Optional[str] = COLUMNS_OPTION,
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
    resume: bool = typer.Option(False, "--resume", help="continue the run in the -o file "
                                "(NAME.partial.h5 of an interrupted run, or a branch that "
                                "failed or hit --max-steps) from its last orbit"),
    problem: Optional[str] = _PROBLEM_OPTION,
    trust: bool = _TRUST_OPTION,
):
    """Continue periodic orbits from a Hopf point, switch at PD / BPC, or start from an orbit of
    your own (a PROBLEM with --x0 and --period, or a simulation file); detect LPC, PD, NS, BPC and
    GR (grazing of a switching surface). FILE:LABEL may be given as - with --resume."""
    _check_out(out)
    _enable_cache()
    from ..curves import cycles, cycles_from_orbit
    from ..errors import InputError

    settings = _settings(ds, ds_max, ds_min, max_steps, _parse_direction(direction))
    if resume:
        from ..branch import load
        from ..resume import resume_source

        if not out:
            raise InputError("--resume needs -o FILE naming the branch file to continue")
        old = load(resume_source(out), problem=problem, trust_changed_problem=trust)
        check_columns("cycles", columns, [old.param], old.state_names)
        given = {k: v for k, v in dict(ds=ds, ds_max=ds_max, ds_min=ds_min,
                                       max_steps=max_steps).items() if v is not None}
        with _progress("po", quiet or as_json, old.param, float(old.values[-1]), stop,
                       old.units, verbose, max_steps) as prog:
            branch = cycles(None, stop, given or None, resume=old, store_orbits=store_orbits,
                            on_point=prog.on_point, output=out)
        _finish(branch, as_json, columns, quiet)
        return
    sh = _shooting(segments, steps, method, linear, amplitude, max_period, ntst, ncol)
    kind, start = _po_start(start_from, problem, trust, x0, period, param, set_)
    if kind == "point":
        sp = start
        p, prob, p0 = param or sp.param, sp.problem, sp.params.get(param or sp.param, 0.0)
    else:
        prob, x_start, T, params, reason = start
        p, p0 = param, params[param]
    win = _parse_window(window, p)
    check_columns("cycles", columns, [p], prob.state_names)
    events = _parse_events(event, prob, cycle=True)
    units = getattr(prob, "units", {})
    with _progress("po", quiet or as_json, p, p0, stop, units, verbose,
                   settings.max_steps) as prog:
        if kind == "point":
            branch = cycles(sp, stop, settings, param=param, method=sh, store_orbits=store_orbits,
                            on_point=prog.on_point, output=out, window=win, events=events)
        else:
            branch = cycles_from_orbit(prob, x_start, T, p, stop, settings, params=params,
                                       method=sh, store_orbits=store_orbits,
                                       on_point=prog.on_point, output=out, window=win,
                                       events=events, reason=reason)
    _finish(branch, as_json, columns, quiet)


def _po_start(spec, problem, trust, x0, period, param, sets):
    """What ``contin po`` starts from: ``("point", SpecialPoint)`` for ``FILE.h5:LABEL`` (always
    a file and a label), else ``("orbit", (problem, x0, period, params, reason))`` for a
    simulation file ``traj.h5`` or a PROBLEM with ``--x0`` and ``--period``."""
    import os

    from ..errors import InputError
    from ..problem import load_problem

    head, sep, _ = spec.rpartition(":")
    if sep and head.endswith(".h5"):
        if x0 is not None or period is not None:
            raise InputError("--x0 and --period start from an orbit of a PROBLEM; "
                             f"{spec} already names a special point to start from")
        return "point", _load_start(spec, problem, trust)
    if param is None:
        raise InputError("starting from an orbit, --param is required: the parameter to "
                         "continue the cycles in")
    overrides = _parse_sets(sets)
    if spec.endswith(".h5"):
        if x0 is not None or period is not None:
            raise InputError(f"{spec} is a simulation file: its state and period are taken from "
                             "it, so --x0 and --period do not apply")
        if not os.path.exists(spec):
            raise InputError(f"{spec} does not exist")
        from ..classify import periodic_orbit
        from ..problem import problem_for_file
        from ..trajectory_files import load_trajectory

        data = load_trajectory(spec)
        prob = problem_for_file(data["problem_identity"], spec, given=problem,
                                trust_changed=trust)
        guess = periodic_orbit(data, problem=prob)
        params = {**guess.params, **overrides}
        prob.check_param(param)
        return "orbit", (prob, guess.x0, guess.period, params, guess.reason)
    if x0 is None or period is None:
        raise InputError(f"{spec!r} is neither FILE.h5:LABEL nor a simulation file (.h5): to "
                         "start from an orbit of the problem give --x0 (a state on the cycle) "
                         "and --period")
    prob = load_problem(spec)
    for k in overrides:
        prob.check_param(k)
    prob.check_param(param)
    x = _state_vector(prob, _parse_x0(x0))
    params = {**prob.params, **overrides}
    return "orbit", (prob, x, period, params, None)


def _curve_cmd(kind, start_from, param, stop, log, out, as_json, ds, ds_max, max_steps, quiet,
               resume, problem, trust, columns=None, verbose=False, ds_min=None):
    from .. import curves
    from ..errors import InputError

    settings = _settings(ds, ds_max, ds_min, max_steps, None)
    fn = {"hopf": curves.hopf_curve, "fold": curves.fold_curve, "lpc": curves.lpc_curve,
          "any": curves.curve}[kind]
    if resume:
        if not out:
            raise InputError("--resume needs -o FILE naming the curve file to continue")
        given = {k: v for k, v in dict(ds=ds, ds_max=ds_max, ds_min=ds_min,
                                       max_steps=max_steps).items() if v is not None}
        with _progress("curve" if kind == "any" else f"{kind}-curve", quiet or as_json, param,
                       None, stop, None, verbose,
                       max_steps) as prog:
            branch = fn(None, param, stop, given or None, output=out, resume=out,
                        problem=problem, trust_changed_problem=trust, on_point=prog.on_point)
    else:
        sp = _load_start(start_from, problem, trust)
        if kind == "any":   # the curve of the point's type (H, LP, LPC, GH)
            from ..curves.any_curve import FRONTS, front_for

            front_for(sp.type, sp.label)
            kind = FRONTS[sp.type][1].split("_")[0]
            fn = curves.curve
        check_columns(f"{kind}_curve", columns, [sp.param, param], sp.problem.state_names)
        with _progress(f"{kind}-curve", quiet or as_json, param, sp.params.get(param), stop,
                       getattr(sp.problem, "units", {}), verbose, settings.max_steps) as prog:
            branch = fn(sp, param, stop, settings, log=log, output=out, on_point=prog.on_point)
    _finish(branch, as_json, columns, quiet)


def _curve_options(kind: str, what: str):
    def command(
        start_from: str = typer.Argument(..., help=f"FILE:LABEL of {what}"),
        param: str = typer.Option(..., "--param", "-p", help="the second parameter"),
        stop: float = typer.Option(..., "--stop", help="its value where the curve ends"),
        log: Optional[bool] = typer.Option(None, "--log/--no-log", help="continue in log10 of "
                                           "the parameter (default: automatic for wide ranges)"),
        out: Optional[str] = typer.Option(None, "-o", "--output", help="curve file (.h5)"),
        as_json: bool = JSON_OPTION,
        ds: Optional[float] = DS_OPTION,
        ds_max: Optional[float] = DS_MAX_OPTION,
        ds_min: Optional[float] = DS_MIN_OPTION,
        max_steps: Optional[int] = MAX_STEPS_OPTION,
        columns: Optional[str] = COLUMNS_OPTION,
        quiet: bool = QUIET_OPTION,
        verbose: bool = VERBOSE_OPTION,
        resume: bool = typer.Option(False, "--resume", help="continue the curve in the -o file "
                                    "(interrupted, failed or at --max-steps) towards --stop"),
        problem: Optional[str] = _PROBLEM_OPTION,
        trust: bool = _TRUST_OPTION,
    ):
        _check_out(out)
        _enable_cache()
        _curve_cmd(kind, start_from, param, stop, log, out, as_json, ds, ds_max, max_steps, quiet,
                   resume, problem, trust, columns, verbose, ds_min)

    return command


app.command("curve", help="Continue a special point in two parameters, the curve of its type: "
            "H (Hopf curve), LP (fold curve), LPC or GH (fold-of-cycles curve).",
            epilog=examples("contin curve eq.h5:H1 --param kx --stop 1e9 -o hc.h5",
                            "contin curve po.h5:LPC1 -p kx --stop 5e6 --json"))(
    _guard(_curve_options("any", "a special point (H, LP, LPC, GH)")))
app.command("hopf-curve", help="Continue a Hopf point (H) in two parameters: l1 along the curve, "
            "GH (with l2), ZH, BT, and the end where the first parameter diverges.",
            epilog=examples("contin hopf-curve eq.h5:H1 --param kx --stop 1e9 -o hc.h5",
                            "contin hopf-curve eq.h5:h1 -p kx --stop 1e6 --json"))(
    _guard(_curve_options("hopf", "an H point of an equilibrium branch")))
app.command("fold-curve", help="Continue a fold (LP) in two parameters: CP, BT, ZH.",
            epilog=examples("contin fold-curve eq.h5:LP1 --param beta2 --stop 1 -o fc.h5",
                            "contin fold-curve eq.h5:lp1 -p beta2 --stop -1 --json"))(
    _guard(_curve_options("fold", "an LP point of an equilibrium branch")))
app.command("lpc-curve", help="Continue a fold of cycles (LPC) in two parameters: the nonlinear "
            "critical speed against a second parameter.",
            epilog=examples("contin lpc-curve po.h5:LPC1 --param kx --stop 1e9 -o lc.h5",
                            "contin lpc-curve po.h5:lpc1 -p kx --stop 5e6 --json"))(
    _guard(_curve_options("lpc", "an LPC point of a cycle branch")))
