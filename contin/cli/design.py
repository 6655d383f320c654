"""``contin sensitivity``: exact derivatives of a saved special point (:mod:`contin.sensitivity`)
as a table sorted by elasticity, one JSON object with ``--json``, and a tornado figure;
``contin design``: the suspension optimiser (:mod:`contin.design`)."""

from __future__ import annotations

import json
from typing import List, Optional

import typer

from .common import (JSON_OPTION, QUIET_OPTION, SET_OPTION, VERBOSE_OPTION, WORKFLOW_PROBLEM,
                     _PROBLEM_OPTION, _TRUST_OPTION, _console, _enable_cache, _guard,
                     _load_start, _parse_over, _parse_range, _parse_sets, app, examples,
                     exit_code_for)


def _fmt(v) -> str:
    return "–" if v is None else f"{v + 0.0:.6g}"


@app.command("sensitivity", epilog=examples(
    "contin sensitivity eq.h5:H1                       # every parameter, sorted by elasticity",
    "contin sensitivity eq.h5:H1 --wrt kx,ky --json",
    "contin sensitivity po.h5:LPC1 --figure tornado.png"))
@_guard
def sensitivity_cmd(
    spec: str = typer.Argument(..., help="FILE:LABEL of a special point (H, LP, BP, LPC, PD, "
                               "NS, BPC, GH, BT)"),
    wrt: Optional[str] = typer.Option(None, "--wrt", help="parameters, comma-separated "
                                      "(default: all that were not continued)"),
    figure: Optional[str] = typer.Option(None, "--figure", help="a tornado chart (.png, .pdf, "
                                         ".svg)"),
    no_l1: bool = typer.Option(False, "--no-l1", help="leave out dl1/dp at a Hopf point (its "
                               "fourth derivatives dominate the cost on a large model)"),
    problem: Optional[str] = _PROBLEM_OPTION,
    trust: bool = _TRUST_OPTION,
    as_json: bool = JSON_OPTION,
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
):
    """How the special point moves with every other parameter: dv/dp by the implicit function
    theorem on its defining system (exact, not finite differences), with elasticities
    (p/v)·dv/dp, and at a Hopf point the frequency and the first Lyapunov coefficient l1 (whose
    sign is the Hopf type); on cycle points the period, at NS the angle theta."""
    from ..plot_common import check_figure

    check_figure(figure)
    _enable_cache()
    from ..problem import load_problem
    from ..sensitivity import sensitivity

    prob = load_problem(problem) if problem else None
    sp = _load_start(spec, prob, trust)
    d = sensitivity(sp, wrt=wrt, l1=not no_l1)
    if figure:
        from ..plot_sensitivity import tornado

        tornado(d, figure)
    if as_json:
        print(json.dumps(d.to_dict()))
        return
    _print(d, figure, quiet)


def _print(d, figure, quiet: bool) -> None:
    from rich.table import Table

    console = _console()
    q = d.critical[0]
    u = d.units.get(q, "")
    head = ", ".join(f"{c} = {d.values[c]:.10g} {d.units.get(c, '')}".rstrip()
                     for c in d.critical)
    extra = [f"{k} = {d.values[k]:.6g} {d.units.get(k, '')}".rstrip()
             for k in ("omega", "l1", "period", "theta") if k in d.values]
    console.print(f"{d.problem} {d.label} ({d.type}): {head}" + (f"; {', '.join(extra)}"
                                                               if extra else ""))
    t = Table(title=f"sensitivities of {q}, sorted by |elasticity|")
    cols = ["parameter", "value", f"d{q}/dp", "unit", "elasticity"]
    others = [k for k in d.derivatives if k != q]
    cols += [f"d{k}/dp" for k in others]
    for c in cols:
        t.add_column(c, justify="left" if c in ("parameter", "unit") else "right")
    for p, dv, el in d.rows(q):
        t.add_row(p, _fmt(d.params[p]), _fmt(dv), d.derivative_unit(q, p), _fmt(el),
                  *[_fmt(d.derivatives[k][p]) for k in others])
    console.print(t)
    top = next((r for r in d.rows(q) if r[2] is not None), None)
    if top is not None and not quiet:
        p, dv, el = top
        console.print(f"1 % more {p} moves {q} by {el:+.3g} % ({dv * d.params[p] / 100:+.4g}"
                      f"{' ' + u if u else ''})")
    if figure and not quiet:
        console.print(f"figure: {figure}")


@app.command("design", epilog=examples(
    "contin design aki_wheelset --vary kx=1e6:1e7 --require supercritical",
    "contin design aki_wheelset --vary kx=1e6:1e7 --vary ky=1e6:1e7 --require supercritical "
    "--json",
    "contin design aki_wheelset --vary kx=1e6:1e7 --over gamma=0.1:0.3:3 --require supercritical"))
@_guard
def design_cmd(
    problem: str = WORKFLOW_PROBLEM,
    maximize: str = typer.Option("critical-speed", "--maximize", help="critical-speed (the "
                                 "first Hopf point) or nonlinear-critical-speed (the lowest "
                                 "speed with a stable hunting cycle)"),
    vary: List[str] = typer.Option(..., "--vary", help="a design parameter and its bounds, "
                                   "NAME=LO:HI in SI units (repeatable)"),
    require: Optional[str] = typer.Option(None, "--require", help="supercritical: the Hopf "
                                          "point must be supercritical (l1 <= -margin)"),
    margin: float = typer.Option(0.0, "--margin", help="required l1 s^2 <= -margin "
                                 "(dimensionless; s = --state-scale)"),
    state_scale: Optional[float] = typer.Option(None, "--state-scale", help="the state scale s "
                                                "that makes l1 dimensionless (l1 s^2; default "
                                                "the problem's, else 1)"),
    skip_nonlinear: bool = typer.Option(False, "--skip-nonlinear", help="do not report the "
                                        "nonlinear critical speed at the optimum (a cycle "
                                        "branch: minutes on the bogie)"),
    over: Optional[str] = typer.Option(None, "--over", help="robust design: maximise the "
                                       "smallest critical speed over NAME=LO:HI:N"),
    start: Optional[List[str]] = typer.Option(None, "--start", help="NAME=VALUE: where the "
                                              "search starts (default: the middle of the box)"),
    param: str = typer.Option("v", "--param", "-p", help="the speed parameter"),
    stop: float = typer.Option(400.0, "--stop", help="highest speed searched for the Hopf "
                               "point"),
    max_evaluations: int = typer.Option(100, "--max-evaluations", help="evaluations allowed"),
    starts: int = typer.Option(1, "--starts", help="searches from this many starting points "
                               "(the given one, then a Halton sequence); the best is kept"),
    set_: Optional[List[str]] = SET_OPTION,
    out: Optional[str] = typer.Option(None, "-o", "--output", help="the result as HDF5 (.h5)"),
    figure: Optional[str] = typer.Option(None, "--figure", help="the search and the design "
                                         "chart (.png, .pdf, .svg)"),
    as_json: bool = JSON_OPTION,
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
):
    """Optimise the suspension: the largest linear (or nonlinear) critical speed over the box of
    --vary, with exact gradients (SLSQP), optionally requiring a supercritical Hopf point (no
    hunting below the critical speed). Reports the optimum, the active constraints (a bound, or
    the Bautin point where l1 = 0), the critical speeds there and the search."""
    from ..design import design
    from ..errors import InputError
    from ..io import check_output
    from ..plot_common import check_figure
    from ..problem import load_problem

    if out:
        check_output(out)
    check_figure(figure)
    _enable_cache()
    box = {}
    for text in vary:
        name, lo, hi = _parse_over(text, "--vary")
        if name in box:
            raise InputError(f"--vary {name} is given twice")
        box[name] = (lo, hi)
    over_spec = None
    if over:
        name, values = _parse_range(over, "--over")
        over_spec = {name: (float(values[0]), float(values[-1]), len(values))}
    prob = load_problem(problem).with_params(**_parse_sets(set_))
    res = design(prob, maximize.replace("-", "_"), box, require=require or (),
                 start=_parse_sets(start) or None, over=over_spec, param=param, stop=stop,
                 margin=margin, state_scale=state_scale, max_evaluations=max_evaluations,
                 starts=starts, report_nonlinear=not skip_nonlinear, figure=figure, output=out)
    if as_json:
        print(json.dumps(res.to_dict()))
    else:
        _print_design(res, quiet)
    raise typer.Exit(exit_code_for(res.status))


def _print_design(res, quiet: bool) -> None:
    from ..units import unit

    console = _console()
    u = res.units
    sp = unit(u, res.param)
    console.print(f"{res.problem}: {res.status} after {res.evaluations} evaluations")
    for k, v in res.optimum.items():
        console.print(f"  optimum {k} = {v:.8g} {unit(u, k)}".rstrip())
    console.print(f"  linear critical speed {res.critical_speeds['linear']:.6g} {sp}".rstrip())
    if res.critical_speeds.get("nonlinear") is not None:
        console.print(f"  nonlinear critical speed {res.critical_speeds['nonlinear']:.6g} "
                      f"{sp}".rstrip())
    at_bautin = any(a.startswith("supercritical") for a in res.active)
    if res.l1 is None:
        console.print("  l1 undefined (the field is not three times differentiable there)")
    else:
        kind = ("the Bautin point: the requirement is active" if at_bautin else
                "supercritical" if res.l1 < 0 else "subcritical")
        console.print(f"  l1 = {res.l1:.4g} ({kind})")
    if res.active_member:
        console.print("  the slowest member: " + ", ".join(f"{k} = {v:g}" for k, v in
                                                             res.active_member.items()))
    console.print("  active: " + ("; ".join(res.active) if res.active else "none (an interior "
                                                                            "optimum)"))
    if len(res.ends) > 1:
        console.print(f"  {len(res.ends)} searches ended at:")
        for e in res.ends:
            at = ", ".join(f"{k} = {e[k]:.6g}" for k in res.optimum)
            note = "" if e["feasible"] else " (infeasible)"
            console.print(f"    {at}: {e['objective']:.6g} {sp}{note}")
    if not quiet:
        if res.file:
            console.print(f"file: {res.file}")
        if res.figure:
            console.print(f"figure: {res.figure}")
