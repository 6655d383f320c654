"""Workflows that chain runs and say what they found in an engineer's words.

:func:`analyze` is the hunting analysis (``contin analyze``): the equilibrium branch in the speed,
each Hopf point with its frequency and type, the cycles born there and their folds; it names the
*linear critical speed* (the first Hopf point) and the *nonlinear critical speed* (the lowest
speed where a stable cycle exists on that Hopf point's cycle branch: the lowest fold of cycles
when the Hopf is subcritical, the Hopf speed itself when it is supercritical; see
``docs/getting-started.md``, the main job), each with its provenance (file and label).

:func:`hopf_type` follows the Hopf type across a second parameter (``contin hopf-type``): the
Hopf curve with l1 along it, its GH points, the fold-of-cycles curve over the subcritical
stretch, and where the Hopf point ceases to exist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError, NumericalError
from .units import frequency_unit, unit


def _quantity(value, u: str, digits: int = 4) -> str:
    """``340.5 m/s``; lengths in mm and angles in mrad (what a railway engineer reads)."""
    if value is None or not math.isfinite(value):
        return "undefined"
    if u == "m":
        return f"{value * 1e3:.{digits}g} mm"
    if u == "rad":
        return f"{value * 1e3:.{digits}g} mrad"
    return f"{value:.{digits}g} {u}".rstrip()


@dataclass
class CriticalSpeed:
    """A critical speed with where it comes from: ``kind`` ("linear" or "nonlinear"),
    ``value`` (the parameter's units), the special point's ``label``, the ``file`` of its branch,
    the hunting ``frequency`` (1/time unit: Hz for the railway models) and, at a fold of cycles,
    the cycle's ``amplitude`` ({state: max |x|}, the state's units)."""

    kind: str
    value: float
    label: str
    file: str | None
    how: str
    frequency: float | None = None
    amplitude: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "value": self.value, "label": self.label, "file": self.file,
                "how": self.how, "frequency": self.frequency, "amplitude": self.amplitude}


@dataclass
class Analysis:
    """What :func:`analyze` found. ``equilibria``: the branch; ``hopf``: one dict per Hopf
    point (its data, the cycle branch's file and folds); ``cycles``: the cycle branches;
    ``linear``/``nonlinear``: :class:`CriticalSpeed` or None; ``files``, ``figure``."""

    problem: str
    param: str
    stop: float
    units: dict
    equilibria: object
    hopf: list
    cycles: list
    linear: CriticalSpeed | None
    nonlinear: CriticalSpeed | None
    files: list
    figure: str | None = None
    amplitude_state: str | None = None

    @property
    def status(self) -> str:
        """``interrupted`` or a failure of any run, else the equilibrium branch's status."""
        for b in [self.equilibria] + self.cycles:
            if b.status in ("interrupted", "newton_failed", "diverged"):
                return b.status
        return self.equilibria.status

    def sentences(self) -> list[str]:
        """The findings in words, each number with its unit and provenance."""
        p, u = self.param, unit(self.units, self.param)
        fu = frequency_unit(self.units)
        out = []
        lin, non = self.linear, self.nonlinear
        if lin is None:
            stable = bool(self.equilibria.stable[-1])
            out.append(f"no Hopf point up to {p} = {_quantity(self.stop, u)}: the equilibrium "
                       f"{'stays stable (no hunting in this range)' if stable else 'is unstable'}")
            return out
        h = self.hopf[0]
        kind = h["type"]
        words = {"subcritical": "subcritical: hunting can start below it",
                 "supercritical": "supercritical: small stable hunting cycles grow above it"}
        freq = f", hunting frequency {lin.frequency:.4g} {fu}" if lin.frequency else ""
        out.append(f"linear critical speed {_quantity(lin.value, u)} (Hopf {lin.label} of "
                   f"{lin.file}; {words.get(kind, f'type {kind}')}{freq}; l1 = {h['l1']:.4g})"
                   if h.get("l1") is not None else
                   f"linear critical speed {_quantity(lin.value, u)} (Hopf {lin.label} of "
                   f"{lin.file}; {words.get(kind, f'type {kind}')}{freq})")
        if non is None:
            if kind == "subcritical" and h.get("cycles_file"):
                out.append(f"the cycle branch {h['cycles_file']} has no fold of cycles with a "
                           f"stable cycle down to {p} = "
                           f"{_quantity(min(self.equilibria.values), u)}: the nonlinear critical "
                           f"speed is not found in the range analysed (start lower: --set "
                           f"{p}=LOWER; contin plot {h['cycles_file']} shows the branch)")
            return out
        if non.label != lin.label:
            amp = ", ".join(f"{s} {_quantity(a, unit(self.units, s), 3)}"
                            for s, a in non.amplitude.items())
            out.append(f"nonlinear critical speed (fold of cycles) {_quantity(non.value, u)} "
                       f"({non.label} of {non.file}"
                       + (f"; cycle amplitude {amp}" if amp else "")
                       + (f", frequency {non.frequency:.4g} {fu}" if non.frequency else "")
                       + ")")
            out.append(f"between {_quantity(non.value, u)} and {_quantity(lin.value, u)} a large "
                       f"disturbance triggers hunting; below {_quantity(non.value, u)} this "
                       "branch has no hunting cycle (disturbances die out); above "
                       f"{_quantity(lin.value, u)} even a small one grows into hunting")
        else:
            out.append(f"nonlinear critical speed = linear critical speed "
                       f"{_quantity(non.value, u)} (supercritical Hopf: no hunting below it)")
        for r in self.hopf:
            for g in r.get("grazing", []):
                out.append(f"{g['label']} of {r['cycles_file']}: the hunting cycle touches "
                           f"the switching surface {g['surface']} at {p} = "
                           f"{_quantity(g[p], u)} (grazing)")
            if r.get("other_cycle_bifurcations"):
                out.append(f"{r['cycles_file']}: also " + ", ".join(r["other_cycle_bifurcations"]))
        for r in self.hopf[1:]:
            out.append(f"further Hopf point {r['label']} at {p} = {_quantity(r[p], u)} "
                       f"({r['type']})")
        return out

    def to_dict(self) -> dict:
        from .branch import _jsonable

        return _jsonable({
            "problem": self.problem, "param": self.param, "status": self.status,
            "units": self.units, "file": self.equilibria.file, "cycle_files":
            [b.file for b in self.cycles], "figure": self.figure,
            "linear_critical_speed": self.linear.to_dict() if self.linear else None,
            "nonlinear_critical_speed": self.nonlinear.to_dict() if self.nonlinear else None,
            "summary": self.sentences(), "hopf": self.hopf,
            "special_points": [sp.to_dict() for sp in self.equilibria.special_points]})


def _length_state(problem, name: str | None) -> str:
    """The state whose amplitude is quoted: ``name``, else the first with a length unit."""
    if name is not None:
        if name not in problem.state_names:
            raise InputError(f"--state {name!r}: the states of {problem.name} are "
                             f"{', '.join(problem.state_names)}")
        return name
    for s in problem.state_names:
        if unit(problem.units, s) == "m":
            return s
    return problem.state_names[0]


def analyze(problem, param: str = "v", stop: float = 400.0, *, params: dict | None = None,
            cycles: bool = True, prefix: str | None = None, state: str | None = None,
            figure: "bool | str" = True, progress=None) -> Analysis:
    """The hunting analysis of ``problem`` in ``param`` from its default up to ``stop``.

    Writes ``PREFIX_eq.h5``, ``PREFIX_po_H1.h5``, ... (``prefix``: default the problem's name)
    and the figure (``figure``: a path, True for ``PREFIX_eq.png``, False for none). ``state``: the state whose cycle amplitude is quoted (default: the first
    with a length unit). ``progress(what, start, stop)``: a factory of progress reporters with
    ``on_point`` (contin.progress.Progress) — the CLI passes one."""
    from .curves import cycles as run_cycles
    from .curves import equilibria
    from .io import check_prefix
    from .problem import load_problem

    prob = load_problem(problem)
    prob = prob.with_params(**(params or {}))
    prob.check_param(param)
    prob.check_value(param, stop, "stop")
    amp_state = _length_state(prob, state)
    prefix = prefix or prob.name
    check_prefix(prefix)
    file = f"{prefix}_eq.h5"
    fig = figure if isinstance(figure, str) else (f"{prefix}_eq.png" if figure else None)
    if fig:
        from .io import FIGURE_EXTENSIONS, check_output

        check_output(fig, FIGURE_EXTENSIONS, option="--figure", what="figure")
    v0 = prob.params[param]
    report = progress or (lambda *a: _Silent())
    with report("analyze: equilibria", v0, stop) as prog:
        eq = equilibria(prob, param, stop, on_point=prog.on_point, output=file)
    result = Analysis(prob.name, param, stop, dict(prob.units), eq, [], [], None, None, [file],
                      fig, amp_state)
    if eq.status == "interrupted":
        return result
    lo, hi = min(v0, stop), max(v0, stop)
    for h in eq.special("H"):
        d = h.data
        r = {"label": h.label, param: h.params[param], "omega": d.get("omega"),
             "frequency_hz": d.get("frequency_hz"), "l1": d.get("l1"),
             "re_c1": None if d.get("c1") is None else d["c1"][0], "type": d.get("hopf_type"),
             "converged": h.converged, "file": file, "lpc": []}
        result.hopf.append(r)
        if not cycles:
            continue
        # subcritical: unstable cycles below the Hopf speed, turning at the LPC; supercritical:
        # stable cycles above it. Either way the analysis window [start, stop] bounds the branch.
        target = lo if r["type"] == "subcritical" else hi
        if target == h.params[param]:
            continue
        cfile = f"{prefix}_po_{h.label}.h5"
        with report(f"analyze: cycles from {h.label}", h.params[param], target) as prog:
            po = run_cycles(h, target, store_orbits=8, on_point=prog.on_point, output=cfile,
                            window=(lo, hi))
        result.cycles.append(po)
        result.files.append(cfile)
        r["cycles_file"], r["cycles_status"] = cfile, po.status
        k = po.state_names.index(amp_state)
        r["lpc"] = [{"label": sp.label, param: sp.params[param], "period": sp.data["period"],
                     "frequency_hz": 1.0 / sp.data["period"],
                     "amplitude": {amp_state: float(po.amplitude[sp.index][k])}}
                    for sp in po.special("LPC")]
        r["other_cycle_bifurcations"] = [sp.label for sp in po.special_points
                                         if sp.type in ("PD", "NS", "BPC")]
        r["grazing"] = [{"label": sp.label, param: sp.params[param],
                         "surface": sp.data.get("surface")} for sp in po.special("GR")]
        start = po.special_points[0].data
        if r["type"] not in ("subcritical", "supercritical") and start.get("hopf_type"):
            # l1 undefined (a field only C1 at the Hopf point): the cycles decide
            r["type"] = start["hopf_type"]
            r["type_from"] = start.get("hopf_type_from")
        if po.status == "interrupted":
            break
    if result.hopf:
        h = result.hopf[0]
        result.linear = CriticalSpeed("linear", h[param], h["label"], file, "first Hopf point "
                                      "of the equilibrium branch", h["frequency_hz"])
        if h["type"] == "supercritical":
            result.nonlinear = CriticalSpeed("nonlinear", h[param], h["label"], file,
                                             "supercritical Hopf: the Hopf speed itself",
                                             h["frequency_hz"])
        elif h["lpc"] and result.cycles:
            result.nonlinear = _lowest_stable_fold(result.cycles[0], h, param)
    if fig and result.status != "interrupted":
        from .plot import plot_branch

        plot_branch([eq] + result.cycles, fig, title=f"{prob.name}: hunting analysis in {param}")
    return result


def _lowest_stable_fold(po, h: dict, param: str):
    """The nonlinear critical speed: the lowest speed where the cycle branch born at the Hopf
    point has a stable cycle — where it ends at a fold of cycles, that LPC (None when the
    branch has no stable cycle, or its lowest stable cycle is not at a fold)."""
    stable = np.asarray(po.stable, dtype=bool)
    if not stable.any():
        return None
    v_min = float(po.values[stable].min())
    lpc = min(h["lpc"], key=lambda x: abs(x[param] - v_min))
    span = float(np.ptp(po.values)) or 1.0
    if abs(lpc[param] - v_min) > 1e-3 * span:
        return None
    return CriticalSpeed("nonlinear", lpc[param], lpc["label"], h["cycles_file"],
                         "the lowest speed with a stable cycle on the branch born at the first "
                         "Hopf point: a fold of cycles", lpc["frequency_hz"], lpc["amplitude"])


class _Silent:
    """A progress reporter that reports nothing (the Python default)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def on_point(self, i, pt):
        pass


@dataclass
class HopfTypeStudy:
    """The Hopf type across a second parameter: the Hopf curves (with l1 along them) and the LPC
    curves over the subcritical stretch (``curves``), their GH points (``gh``), the limits of the
    second parameter where the Hopf speed grows without bound (``hopf_limit``), a ``table`` of
    rows (the second parameter, the Hopf speed, l1, the type, the LPC speed where there is one),
    the ``files`` and the ``figure`` written. ``to_dict()`` is the CLI's ``--json``."""

    problem: str
    param: str
    over: str
    range: list
    gh: list
    hopf_limit: list
    table: list
    files: list
    figure: str
    units: dict
    curves: list = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        return {"problem": self.problem, "param": self.param, "over": self.over,
                "range": list(self.range), "gh": [sp.to_dict() for sp in self.gh],
                "hopf_limit": list(self.hopf_limit), "table": list(self.table),
                "files": list(self.files), "figure": self.figure, "units": dict(self.units)}


def hopf_type(problem, over: tuple, param: str = "v", stop: float = 400.0, *,
              params: dict | None = None, prefix: str | None = None,
              figure: str | None = None) -> HopfTypeStudy:
    """Sub- vs supercritical hunting across a second parameter ``over = (name, lo, hi)``: the
    Hopf curves to ``lo`` and ``hi`` with l1 along them, their GH points, the LPC curves over the
    subcritical stretch. Returns a :class:`HopfTypeStudy`."""
    from .curves import cycles, equilibria, hopf_curve, lpc_curve
    from .io import check_prefix
    from .plot import plot_curves
    from .problem import load_problem

    prob = load_problem(problem)
    prob = prob.with_params(**(params or {}))
    name, lo, hi = over
    prob.check_param(name)
    prob.check_param(param)
    if name == param:
        raise InputError(f"--over must name a parameter other than {param!r}")
    for v in (lo, hi):
        prob.check_value(name, v, "--over")
    prob.check_value(param, stop, "--stop")
    prefix = prefix or f"{prob.name}_{name}"
    check_prefix(prefix)
    fig = figure or f"{prefix}.png"
    from .io import FIGURE_EXTENSIONS, check_output

    check_output(fig, FIGURE_EXTENSIONS, option="--figure", what="figure")
    eq = equilibria(prob, param, stop)
    hs = eq.special("H")
    if not hs:
        raise NumericalError(f"no Hopf point of {prob.name} up to {param}={stop:g} at "
                             f"{name}={prob.params[name]:g}; raise --stop or change {name}")
    h = hs[0]
    curves = [hopf_curve(h, name, target) for target in (lo, hi)
              if target != prob.params[name]]
    gh = [sp for c in curves for sp in c.special("GH")]
    limits = [c.special_points[-1].data["limit"] for c in curves
              if "limit" in c.special_points[-1].data]
    lpcs = []
    if h.data.get("hopf_type") == "subcritical":
        po = cycles(h, eq.values[0], window=(eq.values[0], stop))
        if po.special("LPC"):
            lpcs = [lpc_curve(po.special("LPC", 1), name, target) for target in (lo, hi)
                    if target != prob.params[name]]
    files = []
    for i, c in enumerate(curves + lpcs):
        f = f"{prefix}_{c.kind}_{i + 1}.h5"
        c.save(f)
        files.append(f)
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
    return HopfTypeStudy(prob.name, param, name, [lo, hi], gh, limits, rows, files, fig,
                         dict(prob.units), curves + lpcs)
