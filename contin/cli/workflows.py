"""``contin analyze`` and ``contin hopf-type``: the workflows of :mod:`contin.workflows` from the
command line (tables and sentences on stdout, or one JSON object with ``--json``)."""

from __future__ import annotations

import json
from typing import List, Optional

import typer

from .common import (JSON_OPTION, QUIET_OPTION, SET_OPTION, VERBOSE_OPTION, WORKFLOW_PROBLEM, app,
                     _console, _enable_cache, _err, examples, exit_code_for, _guard, _parse_over,
                     _parse_sets)


@app.command("hopf-type", epilog=examples(
    "contin hopf-type aki_wheelset --over kx=1e6:1e9     # GH: where the Hopf type changes",
    "contin hopf-type aki_wheelset --over ky=1e6:1e7 --set kx=5e6 -o study --json"))
@_guard
def hopf_type_cmd(
    problem: str = WORKFLOW_PROBLEM,
    over: str = typer.Option("kx=1e6:1e9", "--over", help="second parameter and its range, "
                             "NAME=LO:HI"),
    param: str = typer.Option("v", "--param", "-p", help="the speed parameter"),
    stop: float = typer.Option(400.0, "--stop", help="highest speed searched for the first Hopf"),
    set_: Optional[List[str]] = SET_OPTION,
    prefix: Optional[str] = typer.Option(None, "-o", "--output", help="prefix of the files "
                                         "written (default: PROBLEM_NAME)"),
    figure: Optional[str] = typer.Option(None, "--figure", help="the figure (.png, .pdf, "
                                         ".svg; default PREFIX.png)"),
    as_json: bool = JSON_OPTION,
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
):
    """Sub- vs supercritical hunting across a second parameter: the Hopf curve (linear critical
    speed) with l1 along it, its GH points, the fold-of-cycles curve (nonlinear critical speed)
    over the subcritical stretch, and where the Hopf ceases to exist. Writes files and a figure."""
    from ..io import check_prefix

    if prefix:
        check_prefix(prefix)
    _enable_cache()
    from ..units import label, unit
    from ..workflows import hopf_type

    result = hopf_type(problem, _parse_over(over), param, stop, params=_parse_sets(set_),
                       prefix=prefix, figure=figure).to_dict()
    if as_json:
        from ..branch import _jsonable

        print(json.dumps(_jsonable(result)))
        return
    from rich.table import Table

    name, lo, hi, u = result["over"], *result["range"], result["units"]
    console = _console()
    t = Table(title=f"{result['problem']}: Hopf type across {name} in [{lo:g}, {hi:g}]")
    for col in (label(name, u), f"Hopf {label(param, u)}", "l1", "type", f"LPC {label(param, u)}"):
        t.add_column(col)
    for r in result["table"]:
        t.add_row(f"{r[name]:.6g}", f"{r[f'{param}_hopf']:.6g}", f"{r['l1']:.4g}", r["type"],
                  f"{r[f'{param}_lpc']:.6g}" if f"{param}_lpc" in r else "–")
    console.print(t)
    un, up = unit(u, name), unit(u, param)
    for sp in result["gh"]:
        console.print(f"{sp['label']}: the Hopf type changes at {name} = "
                      f"{sp['params'][name]:.8g} {un} ({param} = {sp['params'][param]:.6g} "
                      f"{up}), l2 = {sp['data'].get('l2'):.4g}")
    for lim in result["hopf_limit"]:
        console.print(f"no Hopf point for {name} beyond {lim:.8g} {un}: the critical speed grows "
                      "without bound there")
    if not quiet:
        console.print(f"files: {', '.join(result['files'])}   figure: {result['figure']}")


@app.command("analyze", epilog=examples(
    "contin analyze aki_wheelset                     # linear and nonlinear critical speeds",
    "contin analyze wang_bogie --set mu=0.12 --stop 170 -o bogie --json"))
@_guard
def analyze_cmd(
    problem: str = WORKFLOW_PROBLEM,
    param: str = typer.Option("v", "--param", "-p", help="speed parameter"),
    stop: float = typer.Option(400.0, "--stop", help="highest speed"),
    set_: Optional[List[str]] = SET_OPTION,
    prefix: Optional[str] = typer.Option(None, "-o", "--output", help="prefix of the files "
                                         "written (default: the problem's name)"),
    figure: Optional[str] = typer.Option(None, "--figure", help="the figure (.png, .pdf, "
                                         ".svg; default PREFIX_eq.png)"),
    no_cycles: bool = typer.Option(False, "--no-cycles", help="skip the periodic branches"),
    state: Optional[str] = typer.Option(None, "--state", help="state whose cycle amplitude is "
                                        "quoted (default: the first with a length unit)"),
    as_json: bool = JSON_OPTION,
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
):
    """Hunting analysis: the equilibrium branch in the speed; each Hopf point with its speed,
    frequency, l1 and type (sub-/supercritical); the hunting cycles from each Hopf point with the
    fold of cycles (LPC). Says the linear and the nonlinear critical speed in words, with their
    files and labels. Writes the branch files and a figure."""
    from ..io import check_prefix

    if prefix:
        check_prefix(prefix)
    _enable_cache()
    from ..problem import load_problem
    from ..progress import Progress
    from ..workflows import analyze

    prob = load_problem(problem)

    def progress(what, start, stop_):
        return Progress(what, param=param, start=start, stop=stop_, units=prob.units,
                        quiet=quiet or as_json, verbose=verbose)

    res = analyze(prob, param, stop, params=_parse_sets(set_), cycles=not no_cycles,
                  prefix=prefix, state=state, progress=progress, figure=figure or True)
    if as_json:
        print(json.dumps(res.to_dict()))
    else:
        _print_analysis(res, quiet)
    if res.status == "interrupted":
        b = next(b for b in [res.equilibria] + res.cycles if b.status == "interrupted")
        _err(f"analyze interrupted: the {len(b)} points computed are in {b.file}; "
             "contin eq/po --resume -o FILE goes on from there")
        raise typer.Exit(exit_code_for("interrupted"))
    failed = [b for b in [res.equilibria] + res.cycles if b.status in ("newton_failed",
                                                                         "diverged")]
    if failed:
        _err("a branch ended early: " + "; ".join(b.message for b in failed))
        raise typer.Exit(1)


def _print_analysis(res, quiet: bool = False):
    from rich.table import Table

    from ..units import frequency_unit, label, unit

    p, u = res.param, res.units
    console = _console()
    t = Table(title=f"Hopf points of {res.problem} in {p} up to {res.stop:g} "
                    f"{unit(u, p)}".rstrip())
    fu = frequency_unit(u) or "1/time"
    for col in ("label", label(p, u), f"frequency ({fu})", "ω (rad/s)" if fu == "Hz" else "ω",
                "l1", "Re c1", "type", f"LPC {label(p, u)}"):
        t.add_column(col)
    fmt = lambda v: "undefined" if v is None else f"{v:.6g}"
    for r in res.hopf:
        lpc = ", ".join(f"{x[p]:.6g}" for x in r.get("lpc", [])) or "–"
        t.add_row(r["label"], f"{r[p]:.8g}", fmt(r["frequency_hz"]), fmt(r["omega"]),
                  fmt(r["l1"]), fmt(r["re_c1"]), str(r["type"]), lpc)
    if res.hopf:
        console.print(t)
    for line in res.sentences():
        console.print(line, soft_wrap=True)
    for r in res.hopf:
        if r.get("type_from"):
            console.print(f"{r['label']}: l1 is undefined (the field is not three times "
                          f"differentiable there); type from the cycle branch: {r['type_from']}")
    if not quiet:
        console.print(f"files: {', '.join(res.files)}   figure: {res.figure}")
