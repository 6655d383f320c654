"""The scan file (HDF5, ``kind = "scan"``): :func:`save_scan` writes a
:class:`contin.scan_result.ScanResult`, :func:`load_scan` reads one back checked (nothing in it
is imported or run), and the checks before :func:`contin.scan.scan` resumes a file: the same
definition (:func:`definition_mismatch`) and the same problem source (:func:`check_source`).
Kept apart from the running of a scan so that the format reads in one place.

File schema (``kind = "scan"``): attributes ``contin_version``, ``kind``, ``format_version``
(:data:`SCAN_FORMAT`), ``problem_identity`` (JSON: which problem, never its code), ``definition``
(JSON: problem, params, x, y, mode, direction, t_end, transient, x0, simulate, classify, kick), and
``surfaces`` and ``impact_surfaces`` (JSON lists; the latter are the impact maps' surfaces,
``Problem.impact_surface_names``); datasets (shape ``(ny, nx)`` unless noted) ``x_values (nx,)``,
``y_values (ny,)``, ``done`` (bool), ``type_code`` (int8, :data:`contin.scan_result.TYPE_CODES`),
``n`` (int, 0 when not periodic), ``period`` (float, NaN when not periodic), ``impacts (ny, nx,
k)`` (entering crossings per ``n`` periods, NaN when not periodic or equilibrium),
``max_impact_velocity (ny, nx, k)`` (0 without impacts, NaN for failed/pending cells), ``label``,
``hint``, ``status``, ``reason`` (UTF-8 strings; ``label`` is the JSON of the problem's label dict
or ""). Format 2 (this contin) added ``format_version`` and ``problem_identity`` and calls a
finished cell's status ``"completed"`` (format 1: ``"ok"``, read as ``"completed"``).
"""

from __future__ import annotations

import json

import numpy as np

from .errors import InputError
from .io import atomic_h5, dataset, json_list, open_h5, reading, str_attr
from .problem import Problem
from .scan_result import TYPE_NAMES, ScanResult, empty_result

#: ``format_version`` of the scan files this contin writes (and the newest it reads)
SCAN_FORMAT = 2

#: the fields of a scan's definition: a file records them, a resume compares them
FIELDS = ("problem", "params", "x", "y", "mode", "direction", "t_end", "transient", "x0",
          "simulate", "classify", "kick")


def save_scan(res: ScanResult, path: str) -> str:
    """Write ``res`` to HDF5 atomically (:func:`contin.io.atomic_h5`)."""
    import h5py

    from ._version import __version__

    st = h5py.string_dtype()

    def fill(h):
        h.attrs["contin_version"] = __version__
        h.attrs["kind"] = "scan"
        h.attrs["format_version"] = SCAN_FORMAT
        h.attrs["problem"] = str(res.definition.get("problem", ""))
        h.attrs["problem_identity"] = res.problem_identity or json.dumps(
            {"kind": "python", "name": str(res.definition.get("problem", ""))})
        h.attrs["definition"] = json.dumps(res.definition, sort_keys=True)
        h.attrs["surfaces"] = json.dumps(res.surfaces)
        h.attrs["impact_surfaces"] = json.dumps(res.impact_surfaces)
        h.attrs["units"] = json.dumps(res.units)
        for k in ("x_values", "y_values", "done", "type_code", "n", "period", "impacts",
                  "max_impact_velocity"):
            h.create_dataset(k, data=getattr(res, k))
        for k in ("label", "hint", "status", "reason"):
            h.create_dataset(k, data=np.asarray(getattr(res, k), dtype=object).astype(str)
                             .astype(object), dtype=st)

    return atomic_h5(path, fill)


def _definition(d, path: str) -> dict:
    """A scan definition read from a file, checked for the fields the scan and the maps use."""
    bad = lambda what: InputError(f"{path}: damaged scan file (definition: {what})")
    if not isinstance(d, dict):
        raise bad("not a JSON object")
    missing = [k for k in FIELDS if k not in d]
    if missing:
        raise bad(f"{', '.join(missing)} missing")
    for k in ("x", "y"):
        a = d[k]
        if not (isinstance(a, list) and len(a) == 4 and isinstance(a[0], str)
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in a[1:])
                and float(a[3]).is_integer() and a[3] >= 1):
            raise bad(f"{k} is not [parameter, lo, hi, count]")
    if d["mode"] not in ("rows", "cells") or d["direction"] not in ("up", "down"):
        raise bad(f"mode {d['mode']!r} / direction {d['direction']!r}")
    for k in ("params", "simulate", "classify"):
        if not isinstance(d[k], dict):
            raise bad(f"{k} is not a JSON object")
    if not isinstance(d["x0"], list):
        raise bad("x0 is not a list")
    return d


def load_scan(path: str) -> ScanResult:
    """Read a scan file written by :func:`contin.scan.scan` (finished or partial), checked: a file
    that is not HDF5, damaged or truncated, of another kind, of a newer format, or whose datasets
    are missing or misshapen raises one :class:`InputError` line naming the file.  Nothing in the
    file is imported or executed (the problem is only named)."""
    from .io import json_attr

    with reading(path), open_h5(path, ("scan",), newest=SCAN_FORMAT, what="scan file") as h:
        d = _definition(json_attr(h, "definition", path), path)
        nx, ny = int(d["x"][3]), int(d["y"][3])
        surfaces = json_list(h, "surfaces", path)
        k = len(surfaces)
        xv = dataset(h, "x_values", path, (nx,))
        yv = dataset(h, "y_values", path, (ny,))
        res = empty_result(d, xv, yv, surfaces)
        res.impact_surfaces = json_list(h, "impact_surfaces", path, default=surfaces)
        res.problem_identity = str_attr(h, "problem_identity", path, "") or None
        res.units = json_attr(h, "units", path, default={})
        done = dataset(h, "done", path, (ny, nx), dtype=None)
        if done.dtype != bool:
            raise InputError(f"{path}: damaged scan file (dataset 'done' is not boolean)")
        res.done = done
        tc = dataset(h, "type_code", path, (ny, nx), dtype=None)
        if tc.dtype.kind not in "iu" or not np.isin(tc, list(TYPE_NAMES)).all():
            raise InputError(f"{path}: damaged scan file (dataset 'type_code' holds codes "
                             f"other than {sorted(TYPE_NAMES)})")
        res.type_code = tc.astype(np.int8)
        n = dataset(h, "n", path, (ny, nx), dtype=None)
        if n.dtype.kind not in "iu":
            raise InputError(f"{path}: damaged scan file (dataset 'n' is not integer)")
        res.n = n.astype(np.int64)
        res.period = dataset(h, "period", path, (ny, nx))
        res.impacts = dataset(h, "impacts", path, (ny, nx, k))
        res.max_impact_velocity = dataset(h, "max_impact_velocity", path, (ny, nx, k))
        for key in ("label", "hint", "status", "reason"):
            if key not in h:
                raise InputError(f"{path}: damaged scan file (dataset {key!r} is missing)")
            if h[key].shape != (ny, nx) or h[key].dtype.kind not in "OSU":
                raise InputError(f"{path}: damaged scan file (dataset {key!r} has shape "
                                 f"{h[key].shape}, expected ({ny}, {nx}) strings)")
            setattr(res, key, np.asarray(h[key].asstr()[()], dtype=object))
    for lab in set(res.label.ravel()) - {""}:
        try:
            ok = isinstance(json.loads(lab), dict)
        except ValueError:
            ok = False
        if not ok:
            raise InputError(f"{path}: damaged scan file (a cell label is not a JSON object: "
                             f"{lab[:40]!r})")
    res.status[res.status == "ok"] = "completed"      # format 1
    res.path = path
    return res


def definition_mismatch(old: dict, new: dict) -> str | None:
    """The first field in which two scan definitions differ, in words, or None: a partial file
    is resumed only by the same scan."""
    for k in FIELDS:
        if json.dumps(old.get(k), sort_keys=True) != json.dumps(new.get(k), sort_keys=True):
            return f"{k}: file has {old.get(k)!r}, this scan has {new.get(k)!r}"
    return None


def check_source(old: ScanResult, problem: Problem, path: str, trust: bool) -> None:
    """A scan is resumed only with the problem it was computed with: when both sides have a
    SHA-256 of the problem's source, they must agree (unless ``trust``)."""
    try:
        recorded = json.loads(old.problem_identity or "{}").get("sha256")
    except ValueError:
        recorded = None
    now = getattr(problem, "identity", {}).get("sha256")
    if recorded and now and recorded != now and not trust:
        raise InputError(f"scan: {path} was computed with a problem whose source had SHA-256 "
                         f"{recorded[:12]}…, but {problem.name}'s source now has {now[:12]}…; "
                         "its cells would mix two models: add --trust-changed-problem if the "
                         "change does not matter, or remove the file")
