"""`Branch` and `SpecialPoint`: a computed curve as a columnar table plus its special points, with
lossless HDF5 files (schema in ``docs/branch-files.md``).

Files are self-describing and never use pickle: scalars and small dicts are JSON attributes,
per-point arrays are datasets.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InputError
from .status import status_of

#: 2: the problem's identity (``problem_identity``) replaces ``problem_source`` (trust model)
FORMAT_VERSION = 2


def _version() -> str:
    from ._version import __version__

    return __version__


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return [float(obj.real), float(obj.imag)]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


@dataclass
class SpecialPoint:
    """A special point of a branch: its ``type`` (``"H"``, ``"LP"``, ...), ``label`` (``"H1"``),
    ``index`` into the branch's arrays, all parameter values, the state ``x``, type-specific
    ``data`` (listed in ``docs/branch-files.md``), and whether its localisation ``converged``."""

    type: str
    label: str
    index: int
    params: dict
    x: np.ndarray
    data: dict = field(default_factory=dict)
    converged: bool = True
    tangent: np.ndarray | None = None
    branch_kind: str = "equilibria"
    param: str = ""
    problem: Any = None
    varying: list | None = None  # both parameters, for points of two-parameter curves

    def resolved_problem(self):
        """The problem this point belongs to, resolved through its branch when it was loaded
        from a file (a built-in name; a user's problem only when given): raises the trust
        model's :class:`InputError` when it cannot be."""
        if self.problem is None and getattr(self, "_branch", None) is not None:
            self.problem = self._branch.problem
        return self.problem

    def to_dict(self) -> dict:
        """The JSON form used by ``--json`` (``docs/branch-files.md``)."""
        return {"type": self.type, "label": self.label, "index": int(self.index),
                "params": _jsonable(self.params), "x": _jsonable(np.asarray(self.x)),
                "data": _jsonable(self.data), "converged": bool(self.converged)}

    def __repr__(self):
        keys = ", ".join(f"{k}={v:.6g}" for k, v in self.data.items() if isinstance(v, float))
        return (f"SpecialPoint({self.label}, {self.param}={self.params.get(self.param, float('nan')):.10g}"
                + (f", {keys}" if keys else "") + ")")


class Branch:
    """A continued curve: per-point arrays (``values``, ``x``, ``stable``, ...) and special points.

    Any per-point array is also an attribute (``branch.eigenvalues``, ``branch.n_unstable``,
    ``branch.newton_iterations``, ``branch.step_size``; for cycles ``period``, ``multipliers``,
    ``amplitude``).
    """

    def __init__(self, kind: str, param: str, arrays: dict, special_points: list, *,
                 problem=None, problem_name: str = "", identity: dict | None = None,
                 params: dict | None = None, state_names=(), varying=None, settings=None,
                 status: str = "completed", message: str = "", stats=None, version=None,
                 units=None):
        self.kind = kind
        self.param = param
        self.arrays = {k: np.asarray(v) for k, v in arrays.items()}
        self.special_points = list(special_points)
        self._problem = problem
        self.problem_name = problem_name
        #: what the file records of the problem (never code): docs/reliability.md
        self.identity = dict(identity or (problem.identity if problem is not None else
                                          {"kind": "python", "name": problem_name}))
        self.file: str | None = None  # the file it was loaded from
        self._given = None            # a problem the user gave for it (load(problem=...))
        self._trust = False
        self.params = dict(params or {})
        self.state_names = tuple(state_names)
        #: ``{name: unit}`` of the problem's parameters, states and ``"t"`` (contin.units)
        self.units = dict(units if units is not None else
                          getattr(problem, "units", None) or {})
        self.varying = list(varying or [param])
        self.settings = dict(settings or {})
        self.status = status_of(status)  # a contin.Status (a str)
        self.message = message
        self.stats = dict(stats or {})
        self.contin_version = version or _version()
        for sp in self.special_points:
            sp.problem = problem if problem is not None else sp.problem
            sp._branch = self

    # -- table access -----------------------------------------------------------------------
    def __getattr__(self, name):
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"Branch has no attribute or per-point array {name!r}")

    def __len__(self):
        return len(self.arrays["values"])

    @property
    def problem(self):
        """The problem, for a loaded branch resolved by the trust model: a built-in name from
        ``problems/``, a user's problem only when given to :func:`load` (``problem=``)."""
        if self._problem is None:
            from .problem import problem_for_file

            base = problem_for_file(self.identity, self.file or "the branch", self._given,
                                    self._trust)
            known = {k: v for k, v in self.params.items() if k in base.params}
            self._problem = base.with_params(**known)
            for sp in self.special_points:
                sp.problem = self._problem
        return self._problem

    def special(self, type: str, k: int | None = None):
        """All special points of a type, or the k-th (1-based): ``eq.special("H", 1)``."""
        pts = [sp for sp in self.special_points if sp.type == type]
        if k is None:
            return pts
        if not 1 <= k <= len(pts):
            raise InputError(f"the branch has {len(pts)} special point(s) of type {type!r}; "
                             f"no {type}{k}. Labels: {', '.join(self.labels()) or 'none'}")
        return pts[k - 1]

    def labels(self) -> list[str]:
        return [sp.label for sp in self.special_points]

    def point(self, label: str) -> SpecialPoint:
        """The special point with this label (e.g. ``"H1"``), for restarts."""
        for sp in self.special_points:
            if sp.label.lower() == str(label).lower():
                if self._problem is None and (self.identity.get("kind") == "builtin"
                                              or self._given is not None):
                    _ = self.problem  # attach it (a user's problem only when given)
                return sp
        where = f" of {self.file}" if self.file else ""
        raise InputError(f"no special point labelled {label!r} on this branch{where}; its labels "
                         f"are: {', '.join(self.labels()) or 'none'}")

    def to_dataframe(self):
        """A pandas table: one column per varying parameter, per state, and the diagnostics."""
        import pandas as pd

        cols: dict = {}
        pv = self.arrays.get("param_values")
        if pv is not None and pv.ndim == 2:
            for j, name in enumerate(self.varying):
                cols[name] = pv[:, j]
        else:
            cols[self.param] = self.values
        x = self.x
        names = self.state_names or tuple(f"x{i}" for i in range(x.shape[1]))
        for i, name in enumerate(names):
            cols[name] = x[:, i]
        for key, arr in self.arrays.items():
            if key in ("values", "x", "param_values", "tangent", "eigenvalues", "multipliers"):
                continue
            if len(arr) != len(self):  # not per point (e.g. the stored orbits)
                continue
            if arr.ndim == 1:
                cols[key] = arr
            elif key == "amplitude" and arr.ndim == 2:
                for i, name in enumerate(names):
                    cols[f"amplitude_{name}"] = arr[:, i]
        label = np.array([""] * len(self), dtype=object)
        for sp in self.special_points:
            label[sp.index] = sp.label if not label[sp.index] else label[sp.index] + "," + sp.label
        cols["special"] = label
        return pd.DataFrame(cols)

    def table(self, columns=None, points: str = "special"):
        """``(headers, rows)``: the special points (``points="all"``: every point) in named
        columns with units — what the CLI prints (:mod:`contin.tables`; ``columns`` as for
        ``--columns``, e.g. ``["label", "v", "period", "amplitude:y", "multipliers"]``)."""
        from .tables import table

        return table(self, columns, points)

    def to_dict(self, file: str | None = None) -> dict:
        """The ``--json`` summary (``docs/branch-files.md``)."""
        return {"kind": self.kind, "problem": self.problem_name, "param": self.param,
                "n_points": len(self), "file": file, "status": self.status,
                "message": self.message, "problem_identity": _jsonable(self.identity),
                "units": dict(self.units),
                "special_points": [sp.to_dict() for sp in self.special_points]}

    def __repr__(self):
        return (f"Branch(kind={self.kind!r}, param={self.param!r}, n_points={len(self)}, "
                f"special={self.labels()}, status={str(self.status)!r})")

    # -- files --------------------------------------------------------------------------------
    def save(self, path: str) -> str:
        """Write the branch to an HDF5 file, atomically (contin.io: a crash never leaves half a
        file)."""
        import h5py

        from .io import atomic_h5

        def fill(f):
            a = f.attrs
            a["contin_version"] = self.contin_version
            a["format_version"] = FORMAT_VERSION
            a["kind"] = self.kind
            a["param"] = self.param
            a["problem_name"] = self.problem_name
            a["problem_identity"] = json.dumps(_jsonable(self.identity))
            a["params"] = json.dumps(_jsonable(self.params))
            a["state_names"] = json.dumps(list(self.state_names))
            a["units"] = json.dumps(dict(self.units))
            a["varying"] = json.dumps(self.varying)
            a["settings"] = json.dumps(_jsonable(self.settings))
            a["status"] = str(self.status)
            a["message"] = self.message
            a["stats"] = json.dumps(_jsonable(self.stats))
            g = f.create_group("points")
            for key, arr in self.arrays.items():
                g.create_dataset(key, data=np.asarray(arr))
            s = f.create_group("special_points")
            dt = np.dtype([("label", h5py.string_dtype()), ("type", h5py.string_dtype()),
                           ("index", "i8"), ("converged", "?")])
            table = np.array([(sp.label, sp.type, sp.index, sp.converged)
                              for sp in self.special_points], dtype=dt)
            s.create_dataset("table", data=table, dtype=dt)
            for i, sp in enumerate(self.special_points):
                h = s.create_group(f"{i:04d}_{sp.label}")
                h.attrs["type"] = sp.type
                h.attrs["label"] = sp.label
                h.attrs["index"] = int(sp.index)
                h.attrs["converged"] = bool(sp.converged)
                h.attrs["param"] = sp.param
                h.attrs["branch_kind"] = sp.branch_kind
                h.attrs["params"] = json.dumps(_jsonable(sp.params))
                if sp.varying:
                    h.attrs["varying"] = json.dumps(list(sp.varying))
                h.attrs["data"] = json.dumps(_jsonable(sp.data))
                h.create_dataset("x", data=np.asarray(sp.x, dtype=float))
                if sp.tangent is not None:
                    h.create_dataset("tangent", data=np.asarray(sp.tangent, dtype=float))

        return atomic_h5(os.fspath(path), fill)


def _legacy_identity(source: str, name: str) -> dict:
    """The identity of a format-1 file from its ``problem_source`` (read as text, never loaded):
    a built-in name stays one; anything else is a user's problem without a SHA-256."""
    from .problem import builtin_problems

    if source and source.isidentifier() and source in builtin_problems():
        return {"kind": "builtin", "name": source}
    return {"kind": "legacy", "name": name, "source": source}


def read_header(path: str) -> dict:
    """A branch file's attributes (kind, problem identity, status, ...) after validation,
    without its arrays and without resolving its problem (``contin info``)."""
    from .io import BRANCH_KINDS, open_h5, reading

    with open_h5(path, BRANCH_KINDS, newest=FORMAT_VERSION, what="branch file") as f, \
            reading(path):
        return _header(f, path)


def _header(f, path: str) -> dict:
    from .io import _attr, json_attr

    for key in ("param", "problem_name", "status"):
        if key not in f.attrs:
            raise InputError(f"{path}: damaged branch file (attribute {key!r} is missing)")
    version = int(f.attrs.get("format_version", 1))
    name = str(_attr(f, "problem_name"))
    if version >= 2:
        identity = json_attr(f, "problem_identity", path)
        if not isinstance(identity, dict) or "kind" not in identity:
            raise InputError(f"{path}: damaged branch file (problem_identity is not an "
                             "identity record)")
    else:
        identity = _legacy_identity(str(_attr(f, "problem_source", "")), name)
    return {"kind": str(_attr(f, "kind")), "format_version": version,
            "contin_version": str(_attr(f, "contin_version", "?")),
            "param": str(_attr(f, "param")), "problem_name": name, "identity": identity,
            "status": str(_attr(f, "status")), "message": str(_attr(f, "message", "")),
            "params": json_attr(f, "params", path), "state_names": json_attr(f, "state_names",
                                                                             path),
            "varying": json_attr(f, "varying", path, default=[str(_attr(f, "param"))]),
            "settings": json_attr(f, "settings", path, default={}),
            "stats": json_attr(f, "stats", path, default={}),
            "units": json_attr(f, "units", path, default={})}


def load(path: str, problem=None, trust_changed_problem: bool = False) -> Branch:
    """Read and validate a branch written by :meth:`Branch.save`.

    ``problem``: the problem to restart with when the file was computed with a user's problem
    (a path, ``module:attr`` or a :class:`Problem`); checked against the recorded SHA-256 of its
    source, refused on a mismatch unless ``trust_changed_problem``.  Built-in problems need
    nothing.  Nothing named inside the file is ever imported or executed.  A damaged, foreign or
    newer file raises one :class:`InputError` line."""
    from .io import BRANCH_KINDS, open_h5, reading

    path = os.fspath(path)
    with open_h5(path, BRANCH_KINDS, newest=FORMAT_VERSION, what="branch file") as f, \
            reading(path):
        head = _header(f, path)
        if "points" not in f or "values" not in f["points"] or "x" not in f["points"]:
            raise InputError(f"{path}: damaged branch file (no points/values or points/x)")
        arrays = {k: f["points"][k][()] for k in f["points"]}
        n_pts = len(arrays["values"])
        if n_pts < 1 or arrays["values"].ndim != 1 or arrays["values"].dtype.kind != "f":
            raise InputError(f"{path}: damaged branch file (points/values must be a non-empty "
                             "float array)")
        n = len(head["state_names"]) or arrays["x"].shape[-1]
        if arrays["x"].shape != (n_pts, n):
            raise InputError(f"{path}: damaged branch file (points/x has shape "
                             f"{arrays['x'].shape}, expected ({n_pts}, {n}))")
        for key, arr in arrays.items():
            if key not in ("orbits", "orbit_index") and (arr.ndim == 0 or len(arr) != n_pts):
                raise InputError(f"{path}: damaged branch file (points/{key} has "
                                 f"{arr.shape[0] if arr.ndim else 0} rows for {n_pts} points)")
        if "special_points" not in f:
            raise InputError(f"{path}: damaged branch file (no special_points group)")
        sps = []
        for name in sorted(k for k in f["special_points"] if k != "table"):
            h = f["special_points"][name]
            sp = SpecialPoint(
                type=str(h.attrs["type"]), label=str(h.attrs["label"]),
                index=int(h.attrs["index"]), params=json.loads(h.attrs["params"]),
                x=h["x"][()], data=json.loads(h.attrs["data"]),
                converged=bool(h.attrs["converged"]),
                tangent=h["tangent"][()] if "tangent" in h else None,
                branch_kind=str(h.attrs["branch_kind"]), param=str(h.attrs["param"]),
                varying=json.loads(h.attrs["varying"]) if "varying" in h.attrs else None)
            if not 0 <= sp.index < n_pts or np.shape(sp.x) != (n,):
                raise InputError(f"{path}: damaged branch file (special point {sp.label} has "
                                 f"index {sp.index} of {n_pts} points, or a state of shape "
                                 f"{np.shape(sp.x)})")
            sps.append(sp)
        if len({sp.label for sp in sps}) != len(sps):
            raise InputError(f"{path}: damaged branch file (special point labels repeat)")
    b = Branch(head["kind"], head["param"], arrays, sps, problem_name=head["problem_name"],
               identity=head["identity"], params=head["params"],
               state_names=head["state_names"], varying=head["varying"],
               settings=head["settings"], status=head["status"], message=head["message"],
               stats=head["stats"], version=head["contin_version"], units=head["units"])
    b.file = path
    if problem is not None:
        b._given, b._trust = problem, bool(trust_changed_problem)
        _ = b.problem  # check it now: a mismatch is the user's to see at once
    return b


def parse_file_label(spec: str) -> tuple[str, str]:
    """Split ``FILE:LABEL`` (the label after the last colon; labels are case-insensitive)."""
    if ":" not in spec:
        raise InputError(f"{spec!r}: expected FILE:LABEL, e.g. eq.h5:H1")
    file, label = spec.rsplit(":", 1)
    if not file or not label:
        raise InputError(f"{spec!r}: expected FILE:LABEL, e.g. eq.h5:H1")
    return file, label


def relabel(sps: list) -> list:
    """Sort special points along the branch and number them per type: EP1, H1, EP2, ..."""
    sps.sort(key=lambda sp: sp.index)
    counter: dict = {}
    for sp in sps:
        counter[sp.type] = counter.get(sp.type, 0) + 1
        sp.label = f"{sp.type}{counter[sp.type]}"
    return sps
