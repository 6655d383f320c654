"""The checks of simulation inputs, shared by :func:`contin.simulate.simulate`,
:func:`contin.sweep.sweep`, :func:`contin.scan.scan` and the CLI commands that start them, so
that every bad setting is refused with one line before any work: times, integration settings, a
carried-over state's kick and the initial state."""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .errors import InputError
from .problem import Problem


def initial_state(problem: Problem, x0) -> np.ndarray:
    """The initial state ``x0`` of :func:`contin.simulate.simulate` checked: ``None`` (the
    problem's ``x0``), an ``(n,)`` list, or a dict {state name: value} over the problem's
    ``x0``; finite and inside the model's bounds."""
    base = np.array(problem.x0, dtype=float)
    if x0 is None:
        return base
    if isinstance(x0, Mapping):
        for k, v in x0.items():
            if k not in problem.state_names:
                raise InputError(f"x0: unknown state {k!r} for problem {problem.name!r}; its "
                                 f"states are: {', '.join(problem.state_names)}")
            base[problem.state_names.index(k)] = float(v)
        x = base
    else:
        try:
            x = np.asarray(x0, dtype=float).ravel()
        except (TypeError, ValueError):
            raise InputError(f"x0: {x0!r} is not a list of numbers") from None
    if x.shape != (problem.n,):
        raise InputError(f"x0 has {x.size} components; problem {problem.name!r} has "
                         f"{problem.n} states ({', '.join(problem.state_names)})")
    if not np.all(np.isfinite(x)):
        raise InputError(f"x0 contains non-finite values {x.tolist()}")
    bad = problem.outside_bounds(x, x)
    if bad:
        raise InputError(f"x0 is outside the range where {problem.name} is defined: {bad}")
    return x


def check_times(t_end, transient, who: str = "") -> tuple[float, float]:
    """``(t_end, transient)`` as floats, or an InputError: ``t_end > 0``, ``0 <= transient <
    t_end`` (``who`` prefixes the message, e.g. ``"scan: "``)."""
    try:
        t_end, transient = float(t_end), float(transient)
    except (TypeError, ValueError):
        raise InputError(f"{who}t_end and transient must be numbers") from None
    if not (math.isfinite(t_end) and t_end > 0):
        raise InputError(f"{who}t_end must be a finite time > 0, got {t_end}")
    if not (math.isfinite(transient) and 0 <= transient < t_end):
        raise InputError(f"{who}transient must be in [0, t_end) = [0, {t_end:g}), got "
                         f"{transient}")
    return t_end, transient


def positive(value, name: str, who: str = "", what: str = "number") -> float:
    """``value`` as a float if it is a finite number > 0, else an InputError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{who}{name} must be a {what} > 0, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{who}{name} must be a finite {what} > 0, got {v:g}")
    return v


def _whole(value, name: str, least: int, who: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise InputError(f"{who}{name} must be a whole number >= {least}, got {value!r}")
    return int(value)


def check_kick(kick, who: str = "") -> float:
    """The relative kick given to a carried-over state: a finite number >= 0."""
    try:
        kick = float(kick)
    except (TypeError, ValueError):
        raise InputError(f"{who}kick must be a number >= 0, got {kick!r}") from None
    if not (math.isfinite(kick) and kick >= 0):
        raise InputError(f"{who}kick must be a finite number >= 0, got {kick:g}")
    return kick


def check_settings(method: str = "dopri5", dt=None, rtol=1e-9, atol=1e-12, max_events=4096,
                   n_samples=2001, max_steps=1_000_000, who: str = "") -> dict:
    """The integration settings of :func:`contin.simulate.simulate` checked (an InputError naming
    the first bad one): ``method`` ``"dopri5"`` or ``"rk4"``; ``dt`` a finite step > 0, required by
    ``"rk4"`` (and checked whenever given); ``rtol``, ``atol`` finite and > 0; ``max_events``,
    ``max_steps`` >= 1 and ``n_samples`` >= 2 whole numbers.  Returns them normalised. Called
    before any work by :func:`contin.simulate.simulate`, :func:`contin.sweep.sweep` and
    :func:`contin.scan.scan`."""
    if method not in ("dopri5", "rk4"):
        raise InputError(f"{who}method must be 'dopri5' (adaptive) or 'rk4' (fixed step dt), "
                         f"got {method!r}")
    if dt is not None:
        dt = positive(dt, "dt (the RK4 step)", who, "time step")
    elif method == "rk4":
        raise InputError(f"{who}method 'rk4' needs a fixed step: give dt > 0 (--dt)")
    rtol, atol = positive(rtol, "rtol", who), positive(atol, "atol", who)
    return dict(method=method, dt=dt, rtol=rtol, atol=atol,
                max_events=_whole(max_events, "max_events", 1, who),
                n_samples=_whole(n_samples, "n_samples", 2, who),
                max_steps=_whole(max_steps, "max_steps", 1, who))
