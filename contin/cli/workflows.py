"""``contin hopf-type`` and ``contin analyze``: workflows that chain several runs."""

from __future__ import annotations

import json
from typing import List, Optional

import numpy as np
import typer

from .common import (_console, _enable_cache, _err, _guard, _hopf_rows, _parse_over, _parse_sets, _progress, app, exit_code_for)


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
    from .. import codim2
    from ..cycles import cycles
    from ..equilibria import equilibria
    from ..errors import NumericalError
    from ..plot import plot_curves
    from ..problem import load_problem

    from ..io import check_prefix

    if prefix:
        check_prefix(prefix)
    prob = load_problem(problem)
    prob = prob.with_params(**_parse_sets(set_))
    name, lo, hi = _parse_over(over)
    prob.check_param(name)
    prob.check_param(param)
    if name == param:
        from ..errors import InputError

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
        from ..branch import _jsonable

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
    from ..cycles import cycles
    from ..equilibria import equilibria
    from ..plot import plot_branch
    from ..problem import load_problem

    from ..io import check_prefix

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
        from ..branch import _jsonable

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
