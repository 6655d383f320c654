"""Trajectory files (HDF5, ``kind = "trajectory"``): :func:`save_trajectory` writes a
:class:`contin.simulate.Trajectory` with its classification, :func:`load_trajectory` reads one
back as plain data, checked.  The header every simulation file carries (version, kind, problem
identity, units; :func:`write_header`) and its checked readers are here too: the sweep files of
:mod:`contin.sweep` share them."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Mapping

import numpy as np

from .errors import InputError
from .io import dataset, json_list, str_attr
from .problem import Problem

if TYPE_CHECKING:       # annotations only: the classes are never needed at run time here
    from .classify import Motion
    from .simulate import Trajectory


#: ``format_version`` of the trajectory files this contin writes (and the newest it reads).
#: 2: ``problem_identity`` replaces ``problem_source``; status ``"completed"`` (was ``"ok"``).
TRAJECTORY_FORMAT = 2


def problem_identity(problem: Problem) -> str:
    """The JSON that a file records of the problem it was computed with: ``Problem.identity``
    (which problem, never its code), else ``{"kind": "python", "name": ...}``."""
    ident = getattr(problem, "identity", None)
    if not isinstance(ident, Mapping):
        ident = {"kind": "python", "name": problem.name}
    return json.dumps(dict(ident), sort_keys=True, default=str)


def write_header(h, kind: str, version: int, problem: Problem) -> None:
    """The attributes every simulation file starts with: ``contin_version``, ``kind``,
    ``format_version``, ``problem``, ``problem_identity`` (JSON) and ``units`` (JSON)."""
    from ._version import __version__

    h.attrs["contin_version"] = __version__
    h.attrs["kind"] = kind
    h.attrs["format_version"] = int(version)
    h.attrs["problem"] = problem.name
    h.attrs["problem_identity"] = problem_identity(problem)
    h.attrs["units"] = json.dumps(dict(problem.units))


def save_trajectory(traj: Trajectory, path: str, motion: Motion | None = None) -> str:
    """Write a trajectory (and its classification) to HDF5 atomically
    (:func:`contin.io.atomic_h5`: a complete file or none): datasets ``t``, ``x``,
    ``section_times``, ``section_points``, ``x0``, ``x_end`` and per surface
    ``impacts/<name>/{t, x, velocity}``; attributes ``kind = "trajectory"``, ``format_version``
    (:data:`TRAJECTORY_FORMAT`), ``problem``, ``problem_identity`` (JSON), ``params``,
    ``state_names`` (JSON), ``status``, ``message``, ``t_end``, ``transient``, ``motion``
    (JSON).  Read back with :func:`load_trajectory`."""
    from .io import atomic_h5

    def fill(h):
        write_header(h, "trajectory", TRAJECTORY_FORMAT, traj.problem)
        h.attrs["params"] = json.dumps({k: float(v) for k, v in traj.params.items()})
        h.attrs["state_names"] = json.dumps(list(traj.problem.state_names))
        h.attrs["status"] = traj.status
        h.attrs["message"] = traj.message
        h.attrs["t_end"], h.attrs["transient"] = traj.t_end, traj.transient
        if motion is not None:
            h.attrs["motion"] = json.dumps(motion.to_dict())
        n = traj.problem.n
        for name in ("t", "x", "section_times", "section_points", "x0", "x_end"):
            a = np.asarray(getattr(traj, name), dtype=float)
            if name == "section_points":
                a = a.reshape(-1, n)
            h.create_dataset(name, data=a)
        g = h.create_group("impacts")
        for name, imp in traj.impacts.items():
            s = g.create_group(name)
            s.create_dataset("t", data=np.asarray(imp.t, dtype=float))
            s.create_dataset("x", data=np.asarray(imp.x, dtype=float).reshape(-1, n))
            s.create_dataset("velocity", data=np.asarray(imp.velocity, dtype=float))

    return atomic_h5(path, fill)


def read_state_names(h, path: str) -> list:
    """The ``state_names`` attribute, checked (a list of names), or one InputError line."""
    names = json_list(h, "state_names", path)
    if not names or not all(isinstance(n, str) for n in names):
        raise InputError(f"{path}: damaged contin file (attribute 'state_names' is not a list "
                         "of names)")
    return names


def read_identity(h, path: str) -> dict:
    """The recorded problem identity (data only: nothing is loaded or executed from it)."""
    from .io import json_attr

    if "problem_identity" in h.attrs:
        ident = json_attr(h, "problem_identity", path)
        if isinstance(ident, dict):
            return ident
    return {"kind": "unknown", "name": str_attr(h, "problem", path)}


def load_trajectory(path: str) -> dict:
    """Read a trajectory file written by :func:`save_trajectory`, checked: a file that is not
    HDF5, damaged or truncated, of another kind, of a newer format, or with missing or
    misshapen datasets raises one :class:`InputError` line naming the file.  Returns plain data
    (the problem is named, never loaded): ``{"path", "problem", "problem_identity", "params",
    "state_names", "status", "message", "t_end", "transient", "motion" (dict or None), "t",
    "x", "section_times", "section_points", "x0", "x_end", "impacts": {surface: {"t", "x",
    "velocity"}}}``."""
    from .io import json_attr, open_h5, reading

    with reading(path), open_h5(path, ("trajectory",), newest=TRAJECTORY_FORMAT,
                                what="trajectory file") as h:
        names = read_state_names(h, path)
        n = len(names)
        params = json_attr(h, "params", path)
        if not isinstance(params, dict):
            raise InputError(f"{path}: damaged contin file (attribute 'params' is not a dict)")
        motion = json_attr(h, "motion", path) if "motion" in h.attrs else None
        t = dataset(h, "t", path, (None,))
        st = dataset(h, "section_times", path, (None,))
        out = {"path": path, "problem": str_attr(h, "problem", path),
               "problem_identity": read_identity(h, path), "params": params,
               "state_names": names, "status": str_attr(h, "status", path),
               "message": str_attr(h, "message", path, ""),
               "units": json_attr(h, "units", path, default={}),
               "t_end": float(h.attrs["t_end"]), "transient": float(h.attrs["transient"]),
               "motion": motion, "t": t, "x": dataset(h, "x", path, (len(t), n)),
               "section_times": st,
               "section_points": dataset(h, "section_points", path, (len(st), n)),
               "x0": dataset(h, "x0", path, (n,)), "x_end": dataset(h, "x_end", path, (n,)),
               "impacts": {}}
        if out["status"] == "ok":      # format 1
            out["status"] = "completed"
        for name in (h["impacts"] if "impacts" in h else ()):
            pre = f"impacts/{name}/"
            it = dataset(h, pre + "t", path, (None,))
            out["impacts"][name] = {
                "t": it, "x": dataset(h, pre + "x", path, (len(it), n)),
                "velocity": dataset(h, pre + "velocity", path, (len(it),))}
    return out
