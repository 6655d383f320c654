"""``contin plot``, ``info`` and ``problems``: reading what contin wrote."""

from __future__ import annotations

import json
import os
import sys
from typing import List, Optional

import typer

from .common import (_PROBLEM_OPTION, _TRUST_OPTION, _file_kind, _guard, _parse_floats, app)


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
    from ..branch import load
    from ..io import FIGURE_EXTENSIONS, check_output
    from ..plot import plot_branch, plot_phase

    if out:
        check_output(out, FIGURE_EXTENSIONS, what="figure")
    kind = _file_kind(files[0])
    if kind == "scan":
        from ..plot_scan import plot_scan
        from ..scan import load_scan

        if len(files) > 1:
            from ..errors import InputError

            raise InputError("plot: give one scan file")
        out = out or os.path.splitext(files[0])[0] + ".png"
        plot_scan(load_scan(files[0]), out, maps=maps)
        print(f"figure written to {out}", file=sys.stderr)
        return
    if kind == "sweep":
        from ..plot_scan import plot_sweep
        from ..simulate import load_sweeps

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
            from ..errors import InputError

            raise InputError(f"--phase takes two states X,Y, got {phase!r}")
        if problem is not None or trust:
            branches[0] = load(files[0], problem=problem, trust_changed_problem=trust)
        plot_phase(branches[0], xy[0], xy[1], at=_parse_floats(at, "--at") if at else None,
                   path=out)
    else:
        plot_branch(branches, out, state=state)
    print(f"figure written to {out}", file=sys.stderr)


@app.command("info")
@_guard
def info_cmd(target: str = typer.Argument(..., help="a problem, or a file contin wrote "
                                          "(branch, scan, sweep, trajectory)")):
    """Show a problem's states and parameters, or what a file holds — its kind, the problem's
    recorded identity (never loaded or run), its status and special points."""
    if target.endswith(".h5") or (os.path.exists(target) and not target.endswith(".py")):
        print(json.dumps(_file_info(target), indent=2))
        return
    from ..problem import load_problem

    p = load_problem(target)
    print(json.dumps({"name": p.name, "states": list(p.state_names), "params": p.params,
                      "param_bounds": {k: p.describe_bounds(k) for k in p.param_bounds},
                      "x0": p.x0.tolist(), "surfaces": list(p.surfaces),
                      "identity": p.identity}, indent=2))


def _file_info(path: str) -> dict:
    """``contin info FILE``: validated, and nothing named in the file is imported."""
    from ..branch import _jsonable, load
    from ..io import _attr, json_attr, open_h5, reading
    from ..problem import describe_identity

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
    from ..branch import read_header

    b = load(path)  # validates; resolves no problem
    d = b.to_dict(path)
    return {"file": path, "kind": b.kind, "format_version": read_header(path)["format_version"],
            "problem": describe_identity(b.identity), "problem_identity": b.identity,
            **{k: v for k, v in d.items() if k not in ("kind", "problem_identity")},
            "contin_version": b.contin_version, "settings": _jsonable(b.settings)}


def _kind_loader(kind: str):
    """The validating loader of a kind of simulation file, if this contin has one."""
    from .. import scan as _scan
    from .. import simulate as _simulate

    return {"scan": getattr(_scan, "load_scan", None),
            "sweep": getattr(_simulate, "load_sweeps", None),
            "trajectory": getattr(_simulate, "load_trajectory", None)}.get(kind)


@app.command("problems")
def problems_cmd():
    """List the built-in problems."""
    from ..problem import builtin_problems

    for name in builtin_problems():
        print(name)
