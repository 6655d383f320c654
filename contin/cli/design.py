"""``contin sensitivity``: exact derivatives of a saved special point (:mod:`contin.sensitivity`)
as a table sorted by elasticity, one JSON object with ``--json``, and a tornado figure."""

from __future__ import annotations

import json
from typing import Optional

import typer

from .common import (JSON_OPTION, QUIET_OPTION, VERBOSE_OPTION, _PROBLEM_OPTION, _TRUST_OPTION,
                     _console, _enable_cache, _guard, _load_start, app, examples)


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
    d = sensitivity(sp, wrt=wrt)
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
