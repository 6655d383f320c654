"""The result of a two-parameter scan (:func:`contin.scan.scan`): :class:`ScanResult`, the
per-cell arrays of motion type, period count, impacts and labels with their pattern maps, and
:func:`scan_summary`, the ``contin scan --json`` object.  Kept apart from the running of a scan
because the file (:mod:`contin.scan_files`), the maps (:mod:`contin.plot_scan`) and the CLI use
it too."""

from __future__ import annotations

import collections
import dataclasses
import json
import math

import numpy as np

from .classify import as_count

#: motion type -> code in ``ScanResult.type_code``
TYPE_CODES = {"pending": -1, "equilibrium": 0, "periodic": 1, "unidentified": 2, "failed": 3}
TYPE_NAMES = {v: k for k, v in TYPE_CODES.items()}


@dataclasses.dataclass
class ScanResult:
    """Per-cell arrays of a two-parameter scan, indexed ``[iy, ix]`` (row: a value of ``y``).

    ``type_code``: :data:`TYPE_CODES` (``-1`` pending, ``3`` failed); ``n``: period count (0
    unless periodic); ``period``; ``impacts[..., j]``: entering crossings of surface
    ``surfaces[j]`` per ``n`` periods; ``max_impact_velocity[..., j]``: the largest entering rate
    ``ġ`` on that surface after the transient (0 without impacts); ``label``: the problem's label
    as JSON (the bogie's n-p-q per wheelset) or ""; ``hint``: classify's hint for unidentified
    motion; ``status``: ``"pending"``, ``"completed"``, ``"max_events"`` (classified, but crossings were
    truncated) or a failure (``"diverged"``, ``"max_steps"``, ``"error"``); ``reason``: the
    failure's message; ``done``: finished cells; ``definition``: what was scanned;
    ``interrupted``: the run stopped early on a stop request (``path`` is then the partial
    file that holds the cells done)."""

    definition: dict
    x_param: str
    y_param: str
    x_values: np.ndarray
    y_values: np.ndarray
    surfaces: list
    done: np.ndarray
    type_code: np.ndarray
    n: np.ndarray
    period: np.ndarray
    impacts: np.ndarray
    max_impact_velocity: np.ndarray
    label: np.ndarray
    hint: np.ndarray
    status: np.ndarray
    reason: np.ndarray
    path: str | None = None
    #: the surfaces that are impacts (``Problem.impact_surface_names``): the maps draw these
    impact_surfaces: list = dataclasses.field(default_factory=list)
    interrupted: bool = False
    #: JSON of the problem's identity (``Problem.identity``), recorded in the file
    problem_identity: str | None = None
    #: ``{name: unit}`` of the problem's parameters and states (contin.units)
    units: dict = dataclasses.field(default_factory=dict)

    @property
    def shape(self):
        return self.done.shape

    @property
    def type(self) -> np.ndarray:
        """Motion type names per cell (``"failed"``, ``"pending"`` included)."""
        return np.vectorize(TYPE_NAMES.get, otypes=[object])(self.type_code)

    @property
    def failed(self) -> np.ndarray:
        return self.type_code == TYPE_CODES["failed"]

    @property
    def complete(self) -> bool:
        return bool(self.done.all())

    def labels(self, iy: int, ix: int) -> dict | None:
        s = str(self.label[iy, ix])
        return json.loads(s) if s else None

    def cell(self, iy: int, ix: int) -> dict:
        """One cell as a plain dict (JSON-ready)."""
        k = {s: _f(self.impacts[iy, ix, j]) for j, s in enumerate(self.surfaces)}
        v = {s: _f(self.max_impact_velocity[iy, ix, j]) for j, s in enumerate(self.surfaces)}
        return {self.x_param: float(self.x_values[ix]), self.y_param: float(self.y_values[iy]),
                "type": TYPE_NAMES[int(self.type_code[iy, ix])],
                "n": int(self.n[iy, ix]) or None, "period": _f(self.period[iy, ix]),
                "impacts": k, "max_impact_velocity": v, "label": self.labels(iy, ix),
                "hint": str(self.hint[iy, ix]) or None, "status": str(self.status[iy, ix]),
                "reason": str(self.reason[iy, ix])}

    def equal(self, other: "ScanResult") -> bool:
        """Same grid and identical per-cell results (NaN equal to NaN)."""
        for name in ("x_values", "y_values", "done", "type_code", "n", "period", "impacts",
                     "max_impact_velocity"):
            if not np.array_equal(getattr(self, name), getattr(other, name), equal_nan=True):
                return False
        return all(np.array_equal(getattr(self, k).astype(str), getattr(other, k).astype(str))
                   for k in ("label", "hint", "status", "reason"))


    def patterns(self) -> dict:
        """The pattern map(s): {key: (ny, nx) array of class names}.  With the problem's labels
        (the bogie: one key per wheelset, classes its n-p-q) one map per label key, else one map
        ``"motion"`` with periodic classes ``"P<n>"`` and their impacts per surface.  Every map
        also has ``"SHM"`` (the motion settles on the equilibrium — the seed's "stable hunting
        motion"), ``"unidentified"``, ``"failed"`` and ``"pending"``."""
        keys = []
        for lab in self.label.ravel():
            if lab:
                keys = sorted(json.loads(lab))
                break
        keys = keys or ["motion"]
        out = {k: np.full(self.shape, "pending", dtype=object) for k in keys}
        for iy, ix in np.ndindex(*self.shape):
            t = TYPE_NAMES[int(self.type_code[iy, ix])]
            lab = self.labels(iy, ix)
            for k in keys:
                if t == "equilibrium":
                    c = "SHM"
                elif t == "periodic":
                    if lab is not None and k in lab:
                        c = str(lab[k])
                    else:
                        imp = [f"{s} {as_count(self.impacts[iy, ix, j])}"
                               for j, s in enumerate(self.surfaces)
                               if self.impacts[iy, ix, j] > 0]
                        c = f"P{int(self.n[iy, ix])}" + (f" ({', '.join(imp)})" if imp else "")
                else:
                    c = t
                out[k][iy, ix] = c
        return out


def scan_summary(res: ScanResult) -> dict:
    """The ``contin scan --json`` object: the grid, counts per motion type and per pattern
    class (per map), hints, the largest impact velocity per surface and the first failure."""
    d = res.definition
    axis = lambda a: {"param": a[0], "lo": a[1], "hi": a[2], "count": a[3]}
    types = collections.Counter(str(t) for t in res.type.ravel())
    pats = {k: dict(collections.Counter(v.ravel().tolist()).most_common())
            for k, v in res.patterns().items()}
    hints = collections.Counter(str(h) for h in res.hint[res.type_code == TYPE_CODES[
        "unidentified"]].ravel())
    vmax = {}
    for j, s in enumerate(res.surfaces):
        if s not in res.impact_surfaces:
            continue
        v = res.max_impact_velocity[..., j]
        vmax[s] = float(np.nanmax(v)) if np.any(np.isfinite(v)) else None
    bad = np.argwhere(res.failed)
    first = None
    if len(bad):
        iy, ix = bad[0]
        first = (f"{res.x_param}={res.x_values[ix]:.6g}, {res.y_param}={res.y_values[iy]:.6g}: "
                 f"{res.status[iy, ix]}: {res.reason[iy, ix]}")
    return {"kind": "scan", "problem": d["problem"], "x": axis(d["x"]), "y": axis(d["y"]),
            "mode": d["mode"], "direction": d["direction"], "cells": int(res.done.size),
            "done": int(res.done.sum()), "failed": int(res.failed.sum()), "types": dict(types),
            "patterns": pats, "hints": dict(hints), "max_impact_velocity": vmax,
            "first_failure": first, "units": dict(res.units)}


def _f(v):
    v = float(v)
    return None if math.isnan(v) else v


def empty_result(definition, xv, yv, surfaces) -> ScanResult:
    """A scan of ``definition`` on the grid ``xv × yv`` with every cell pending."""
    ny, nx, k = len(yv), len(xv), len(surfaces)
    s = lambda fill: np.full((ny, nx), fill, dtype=object)
    return ScanResult(
        definition=definition, x_param=definition["x"][0], y_param=definition["y"][0],
        x_values=xv, y_values=yv, surfaces=list(surfaces), done=np.zeros((ny, nx), bool),
        type_code=np.full((ny, nx), -1, np.int8), n=np.zeros((ny, nx), np.int64),
        period=np.full((ny, nx), np.nan), impacts=np.full((ny, nx, k), np.nan),
        max_impact_velocity=np.full((ny, nx, k), np.nan), label=s(""), hint=s(""),
        status=s("pending"), reason=s(""))
