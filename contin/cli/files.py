"""``contin plot``, ``info`` and ``problems``: reading what contin wrote."""

from __future__ import annotations

import json
import os
import sys
from typing import List, Optional

import typer

from ..plot import MEASURES
from .common import (QUIET_OPTION, VERBOSE_OPTION, _PROBLEM_OPTION, _TRUST_OPTION, _err,
                     _file_kind, _guard, _parse_floats, app, examples)


_MEASURE_HELP = ("the vertical axis of a one-parameter diagram: **value** (default) — an "
                 "equilibrium's state, the cycles' max and min of it over the orbit; "
                 "**amplitude** — |x| of an equilibrium, max |x| over a cycle (a sweep's "
                 "measure); **norm** — the Euclidean norm of the state vector (cycles: of the "
                 "amplitude vector)")


@app.command("plot", epilog=examples(
    "contin plot eq.h5 po.h5 --state y --measure amplitude -o bif.png",
    "contin plot po.h5 --multipliers LPC1"))
@_guard
def plot_cmd(
    files: List[str] = typer.Argument(..., help="branch files (.h5) overlaid in one diagram; "
                                      "or a scan file, or a sweep file, first, with branch "
                                      "files after it overlaid"),
    out: Optional[str] = typer.Option(None, "-o", "--output", help="the figure (.png, .pdf, "
                                      ".svg; default: the first file's name with .png)"),
    state: Optional[str] = typer.Option(None, "--state", help="the state drawn (default: with "
                                        "a cycle branch the first state, else the one that "
                                        "varies most along the first branch; a sweep: the "
                                        "largest amplitude)"),
    measure: Optional[str] = typer.Option(None, "--measure", help=_MEASURE_HELP),
    x: Optional[str] = typer.Option(None, "--x", help="the parameter across: for a "
                                    "one-parameter diagram the continued one (the default); "
                                    "for two-parameter curves and scan maps either parameter "
                                    "(default: the curve's continued parameter, the scan's x)"),
    y: Optional[str] = typer.Option(None, "--y", help="the parameter up, for two-parameter "
                                    "curves and scan maps (default: the other one); with "
                                    "one-parameter branches a parameter draws their special "
                                    "points in the (--x, --y) plane, and amplitude, norm or "
                                    "value (not parameters) stand for --measure"),
    multipliers: Optional[str] = typer.Option(None, "--multipliers", help="LABEL: the Floquet "
                                              "multipliers at that special point of a cycle "
                                              "branch on the unit circle (the eigenvalues of "
                                              "an equilibrium branch, with the imaginary "
                                              "axis), the critical ones highlighted; labels "
                                              "are case-insensitive"),
    phase: Optional[str] = typer.Option(None, "--phase", help="X,Y: phase portraits of orbits "
                                        "of a cycle branch (e.g. y_w1,dy_w1), with the "
                                        "switching surfaces on X drawn as lines"),
    at: Optional[str] = typer.Option(None, "--at", help="with --phase: parameter values "
                                     "(comma-separated; default: the special points)"),
    maps: str = typer.Option("both", "--maps", help="scan files: patterns, impacts or both"),
    problem: Optional[str] = _PROBLEM_OPTION,
    trust: bool = _TRUST_OPTION,
    quiet: bool = QUIET_OPTION,
    verbose: bool = VERBOSE_OPTION,
):
    """Draw a bifurcation diagram: every branch file overlaid (a legend names them), stable
    solid, unstable dashed, special points marked and labelled (H1, LPC1, ...), the axes in the
    units the files declare.  Equilibria and cycles together show an equilibrium's state beside
    the cycles' (--measure).  Two-parameter curves are drawn in their parameter plane (--x,
    --y), with the special points of any one-parameter branch given at their parameter values.
    --multipliers LABEL draws the multipliers (or eigenvalues) at one special point, --phase
    the orbits of a cycle branch.  A scan file gives its pattern and impact-velocity maps, with
    any branch files after it drawn on them (curves as lines, special points as labelled
    markers); a sweep file its diagram (amplitude, section points, impact velocities), with the
    branch files after it overlaid.  -v: a line per file read."""
    from ..branch import load
    from ..errors import InputError
    from ..io import FIGURE_EXTENSIONS, check_output

    if out:
        check_output(out, FIGURE_EXTENSIONS, what="figure")
    if measure is not None and measure not in MEASURES:
        raise InputError(f"--measure {measure!r}: expected one of {', '.join(MEASURES)}")
    if at is not None and not phase:
        raise InputError("--at goes with --phase X,Y (the parameter values of the orbits)")
    if phase and multipliers:
        raise InputError("--phase and --multipliers draw different figures: give one")
    kinds = [_file_kind(f) for f in files]
    for f, k in zip(files[1:], kinds[1:]):
        if k in ("scan", "sweep", "trajectory"):
            raise InputError(f"plot: {f} is a {k} file; a scan or sweep file goes first, "
                             "followed by branch files only")
    if kinds[0] == "trajectory":
        raise InputError(f"plot: {files[0]} is a trajectory file; contin plot draws branch, "
                         "scan and sweep files (contin info shows a trajectory file)")
    stem = os.path.splitext(files[0])[0]

    def read(f, **kw):
        b = load(f, **kw)
        if verbose:
            _err(f"read {f}: {b.kind} of {b.problem_name} in "
                 f"{', '.join(b.varying) if b.kind.endswith('_curve') else b.param}, "
                 f"{len(b)} points, special points {', '.join(b.labels()) or 'none'}")
        return b

    def done(path):
        if not quiet:
            print(f"figure written to {path}", file=sys.stderr)

    if kinds[0] in ("scan", "sweep"):
        for opt, v in (("--multipliers", multipliers), ("--phase", phase)):
            if v is not None:
                raise InputError(f"{opt} draws branch files, not a {kinds[0]} file")
        branches = [read(f) for f in files[1:]]
        out = out or stem + ".png"
        if kinds[0] == "scan":
            from ..plot_scan import plot_scan
            from ..scan_files import load_scan

            for opt, v in (("--state", state), ("--measure", measure)):
                if v is not None:
                    raise InputError(f"{opt} applies to diagrams; a scan file gives maps "
                                     "(--maps, --x, --y)")
            res = load_scan(files[0])
            if verbose:
                _err(f"read {files[0]}: scan of {res.definition.get('problem')} over "
                     f"({res.x_param}, {res.y_param}), {int(res.done.sum())} of "
                     f"{res.done.size} cells done")
            plot_scan(res, out, maps=maps, branches=branches, x=x, y=y)
        else:
            from ..plot_scan import plot_sweep
            from ..sweep import load_sweeps

            if y is not None:
                if y in MEASURES:
                    measure = measure or y
                else:
                    raise InputError(f"--y {y}: a sweep diagram's vertical axes are its "
                                     "amplitude, section points and impact velocities")
            data = load_sweeps(files[0])
            if verbose:
                _err(f"read {files[0]}: sweep of {data['problem']} in {data['param']} "
                     f"({', '.join(data['runs'])})")
            plot_sweep(data, branches, out, state=state, x=x, measure=measure)
        done(out)
        return
    branches = [read(f) for f in files]
    if multipliers is not None:
        from ..plot import plot_multipliers

        out = out or f"{stem}.{multipliers}.png"
        check_output(out, FIGURE_EXTENSIONS, what="figure")
        for opt, v in (("--state", state), ("--measure", measure), ("--x", x), ("--y", y)):
            if v is not None:
                raise InputError(f"{opt} does not apply to --multipliers (the complex plane)")
        plot_multipliers(branches, multipliers, out)
    elif phase:
        from ..plot import plot_phase

        out = out or stem + ".phase.png"
        check_output(out, FIGURE_EXTENSIONS, what="figure")
        xy = [s.strip() for s in phase.split(",")]
        if len(xy) != 2 or not all(xy):
            raise InputError(f"--phase takes two states X,Y, got {phase!r}")
        if problem is not None or trust:
            branches[0] = load(files[0], problem=problem, trust_changed_problem=trust)
        plot_phase(branches[0], xy[0], xy[1], at=_parse_floats(at, "--at") if at else None,
                   path=out)
    else:
        from ..plot import plot_branch

        out = out or stem + ".png"
        check_output(out, FIGURE_EXTENSIONS, what="figure")
        plot_branch(branches, out, state=state, measure=measure, x=x, y=y)
    done(out)


@app.command("info", epilog=examples("contin info aki_wheelset", "contin info po.h5"))
@_guard
def info_cmd(target: str = typer.Argument(..., help="a problem, or a file contin wrote "
                                          "(branch, scan, sweep, trajectory)"),
             quiet: bool = QUIET_OPTION, verbose: bool = VERBOSE_OPTION):
    """Show a problem's states, parameters and units, or what a file holds — its kind, the
    problem's recorded identity (never loaded or run), the units it declares ({} when none),
    its status and special points.  One JSON object on stdout.  -v: every dataset of a scan,
    sweep or trajectory file (default: the first 40)."""
    if target.endswith(".h5") or (os.path.exists(target) and not target.endswith(".py")):
        print(json.dumps(_file_info(target, every=verbose), indent=2))
        return
    from ..problem import load_problem

    p = load_problem(target)
    print(json.dumps({"name": p.name, "states": list(p.state_names), "params": p.params,
                      "units": dict(getattr(p, "units", {}) or {}),
                      "param_bounds": {k: p.describe_bounds(k) for k in p.param_bounds},
                      "x0": p.x0.tolist(), "surfaces": list(p.surfaces),
                      "identity": p.identity}, indent=2))


def _file_info(path: str, every: bool = False) -> dict:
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
                      "impact_surfaces", "problem_identity", "units"):
                if k in attrs:
                    attrs[k] = json_attr(f, k, path)
            attrs.pop("problem_source", None)
            units = attrs.pop("units", None)
            if units is None and isinstance(attrs.get("definition"), dict):
                units = attrs["definition"].get("units")
            datasets = []
            f.visit(lambda name: datasets.append(name) if hasattr(f[name], "shape") and
                    (every or name.count("/") < 2) else None)
        return _jsonable({"file": path, "kind": kind, "problem": describe_identity(identity),
                          "problem_identity": identity, "units": dict(units or {}),
                          "attributes": attrs,
                          "datasets": sorted(datasets) if every else sorted(datasets)[:40]})
    from ..branch import read_header

    b = load(path)  # validates; resolves no problem
    d = b.to_dict(path)
    return {"file": path, "kind": b.kind, "format_version": read_header(path)["format_version"],
            "problem": describe_identity(b.identity), "problem_identity": b.identity,
            "units": dict(b.units),
            **{k: v for k, v in d.items() if k not in ("kind", "problem_identity", "units")},
            "contin_version": b.contin_version, "settings": _jsonable(b.settings)}


def _kind_loader(kind: str):
    """The validating loader of a kind of simulation file, if this contin has one."""
    from .. import scan_files, sweep, trajectory_files

    return {"scan": getattr(scan_files, "load_scan", None),
            "sweep": getattr(sweep, "load_sweeps", None),
            "trajectory": getattr(trajectory_files, "load_trajectory", None)}.get(kind)


@app.command("problems", epilog=examples("contin problems", "contin problems -v"))
def problems_cmd(quiet: bool = QUIET_OPTION, verbose: bool = VERBOSE_OPTION):
    """List the built-in problems, one name a line; -v adds each one's first docstring line
    (read from its file, nothing imported)."""
    from ..problem import builtin_problems

    for name in builtin_problems():
        print(f"{name:<20} {_summary_line(name)}".rstrip() if verbose else name)


def _summary_line(name: str) -> str:
    """The first line of a built-in problem's module docstring, read without importing it."""
    import ast
    import importlib.util

    try:
        spec = importlib.util.find_spec(f"contin.problems.{name}")
        origin = spec.origin if spec is not None else None
        with open(origin, encoding="utf-8") as f:
            doc = ast.get_docstring(ast.parse(f.read())) or ""
    except (OSError, SyntaxError, ImportError, TypeError, ValueError):
        return ""
    para = " ".join(doc.strip().split("\n\n")[0].split()).replace("``", "")
    return para if len(para) <= 96 else para[:95].rsplit(" ", 1)[0].rstrip(",;:") + " …"
