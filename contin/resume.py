"""Resuming and checkpointing branches: the engine hooks that write a growing branch to its partial
file (:func:`recorder`), the checks that a saved branch can be continued (:func:`resumable`,
:func:`resume_source`), its settings (:func:`resumed_settings`) and the old and new parts joined
into one branch (:func:`joined`). Used by every curve's front function and the CLI's --resume.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from .branch import Branch, load, relabel
from .errors import InputError
from .status import status_of


def recorder(out, old, partial, on_point=None):
    """The engine's callbacks for a run written as it grows: ``(on_point, on_hit)``.

    ``on_point`` forwards to the caller's (its index shifted past a resumed branch's points)
    and, when ``out`` (a :class:`contin.io.RunOutput`) is due, writes ``partial(points, hits)``
    — joined to ``old`` when resuming — to the partial file."""
    store, found = [], []
    shift = len(old) - 1 if old is not None else 0

    def on_pt(i, pt):
        store.append(pt)
        if on_point:
            on_point(i + shift, pt)
        if out is not None and out.due():
            b = partial(list(store), list(found))
            out.checkpoint((joined(old, b) if old is not None else b).save)

    return on_pt, lambda i, h: found.append((i, h))


def joined(old: Branch, new: Branch) -> Branch:
    """A resumed branch: ``old`` without its last point (where ``new`` starts, re-converged) and
    its final EP, then ``new`` without its first EP; labels renumbered along the branch."""
    k = len(old) - 1
    arrays = {}
    for key, b in new.arrays.items():
        if key in ("orbits", "orbit_index"):
            continue
        a = old.arrays.get(key)
        if a is None or a.ndim != b.ndim:
            raise InputError(f"cannot resume: the saved branch has no matching {key!r} data")
        a = a[:k]
        if a.ndim == 2 and a.shape[1] != b.shape[1]:  # e.g. padded multipliers
            w = max(a.shape[1], b.shape[1])
            pad = lambda z: np.concatenate([z, np.full((len(z), w - z.shape[1]), np.nan,
                                                       dtype=np.result_type(a, b))], axis=1)
            a, b = pad(a), pad(b)
        arrays[key] = np.concatenate([a, b])
    if "orbit_index" in new.arrays:
        keep = old.arrays.get("orbit_index", np.zeros(0, int)) < k
        parts_i = [old.arrays["orbit_index"][keep]] if keep.any() else []
        parts_o = [old.arrays["orbits"][keep]] if keep.any() else []
        arrays["orbit_index"] = np.concatenate(parts_i + [new.arrays["orbit_index"] + k])
        arrays["orbits"] = np.concatenate(parts_o + [new.arrays["orbits"]])
    sps = [sp for sp in old.special_points if sp.index < k]
    for sp in new.special_points:
        if sp.type == "EP" and sp.index == 0:
            continue
        sp.index += k
        sps.append(sp)
    relabel(sps)
    stats = dict(new.stats)
    for key in ("corrector_calls", "rejected_steps", "seconds"):   # counts of the whole branch
        a, b = old.stats.get(key), new.stats.get(key)
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            stats[key] = a + b
    stats["points"] = k + len(new)
    stats["resumed_at_point"] = k
    return Branch(new.kind, new.param, arrays, sps, problem=new._problem,
                  problem_name=new.problem_name, identity=new.identity, params=new.params,
                  state_names=new.state_names, varying=new.varying, settings=new.settings,
                  status=new.status, message=new.message, stats=stats, units=new.units)


def resume_source(path) -> str:
    """The file a resume of ``-o NAME.h5`` reads: ``NAME.partial.h5`` (an interrupted run) when
    there is one, else ``NAME.h5`` (a run that failed or hit max_steps)."""
    from .io import partial_path

    path = os.fspath(path)
    part = path if path.endswith(".partial.h5") else partial_path(path)
    for p in (part, path):
        if os.path.exists(p):
            return p
    raise InputError(f"nothing to resume: neither {part} nor {path} exists")


def resumable(resume, kind: str, problem_name: str, param: str, problem=None) -> Branch:
    """The branch an interrupted or unfinished run left (a :class:`Branch`, its file, or
    ``NAME.h5`` whose ``NAME.partial.h5`` exists), checked to be of this kind, problem and
    parameter and not already at its stop value."""
    if not isinstance(resume, Branch):
        resume = load(resume_source(resume), problem=problem)
    old = resume
    if old.kind != kind or old.param != param or old.problem_name != problem_name:
        raise InputError(
            f"cannot resume: the file holds a {old.kind} branch of {old.problem_name!r} in "
            f"{old.param!r}, not a {kind} branch of {problem_name!r} in {param!r}")
    if not status_of(old.status).resumable:
        raise InputError(f"nothing to resume: the branch already ended ({old.status}: "
                         f"{old.message})")
    if "u" not in old.arrays and kind != "equilibria":
        raise InputError("cannot resume: the file was written by an older contin without the "
                         "continuation vectors (points/u); run it again")
    return old


def resumed_settings(old: Branch, settings):
    """The settings of the run being resumed (its resolved step sizes; not its max_steps), with
    any given explicitly in ``settings`` (a Settings or dict; None keeps all) taking precedence."""
    from .continuation import Settings

    names = {f.name for f in dataclasses.fields(Settings)}
    # the step sizes and tolerances carry over; the step budget starts afresh
    base = {k: v for k, v in old.settings.items() if k in names and k != "max_steps"}
    if settings is None:
        given = {}
    elif isinstance(settings, dict):
        given = settings
    else:
        default = Settings()
        given = {k: getattr(settings, k) for k in names
                 if getattr(settings, k) != getattr(default, k)}
    return Settings(**{**base, **given})
