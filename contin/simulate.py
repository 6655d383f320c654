"""Brute-force simulation: trajectories, Poincaré sections, impacts on switching surfaces, and the
classification of the motion they settle on (design.md, ``contin simulate``).

One mechanism records everything: the problem's switching surfaces and the Poincaré section
``h(x, p) = 0`` are stacked into one surface function, and the integrator
(:func:`contin.integrate.solve`, adaptive DOPRI5, or :func:`contin.integrate.trajectory`, fixed-step
RK4 as in the seeds) steps exactly onto each of their zero sets and records the crossing (time,
state, direction).  Stepping onto a section that is not a non-smoothness is harmless.

>>> import contin
>>> from contin.simulate import simulate, classify
>>> traj = simulate(contin.load_problem("lorenz"), 60.0, params={"r": 28.0},
...                 x0=[1.0, 1.0, 20.0], transient=20.0)            # doctest: +SKIP
>>> classify(traj).to_dict()                                        # doctest: +SKIP
{'type': 'unidentified', 'n': None, 'period': None, 'impacts': {}, 'hint': 'chaotic', ...}

Compilation: one compiled integrator per problem and settings (method, number of recorded
events, number of output samples, section), cached on the problem (``Problem.cached``) and shared
by its ``with_params`` copies.  Parameter values, times, tolerances and the initial state are
traced inputs: a new parameter value or a new ``t_end`` never recompiles (fixed-step RK4 runs in
chunks of a fixed number of steps for the same reason).
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
from typing import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InputError, NumericalError
from .integrate import solve, trajectory, trajectory_batched
from .io import dataset, json_list, str_attr
from .problem import Problem, load_problem

#: traces of the compiled integrators, per problem name (tests count recompilations with it)
TRACES: collections.Counter = collections.Counter()

RK4_CHUNK = 512  # fixed-step RK4 runs in chunks of this many steps (one compiled scan)
#: batched RK4 (:func:`simulate_batch`): lanes whose step crosses a surface are re-stepped this
#: many at a time (1: each by event_step itself, without vmap; fastest for the bogie)
BATCH_GROUP = 1


# -- results -----------------------------------------------------------------------------------

@dataclasses.dataclass
class Impacts:
    """Entering crossings (into ``g > 0``) of one switching surface.

    ``t`` (time units), ``x`` (states on the surface, ``(m, n)``), ``velocity``: the surface's
    rate ``ġ = ∇g·f`` at the crossing (units of g per time unit; > 0), ``direction`` (+1)."""

    t: np.ndarray
    x: np.ndarray
    velocity: np.ndarray
    direction: np.ndarray


@dataclasses.dataclass
class Trajectory:
    """Result of :func:`simulate`.

    ``t``, ``x``: samples on a regular grid over ``[transient, t_end]`` (``x`` NaN past a
    failure); ``section_times``, ``section_points``: crossings of the Poincaré section in its
    direction after the transient; ``impacts``: per surface name, the entering crossings after the
    transient; ``crossings``: every recorded crossing after the transient (``t``, ``surface``
    index — the section is index ``len(surface_names)`` —, ``direction``, ``x``, ``rate``);
    ``status``: ``"completed"``, ``"diverged"`` (the state or the field became non-finite),
    ``"max_steps"`` or ``"max_events"`` (the run stopped recording), ``"interrupted"``
    (stopped on request at ``t_reached``: ``x`` NaN past it; only with ``on_progress``);
    ``message`` says what happened; ``stats``: work counters."""

    problem: Problem
    params: dict
    t: np.ndarray
    x: np.ndarray
    section_times: np.ndarray
    section_points: np.ndarray
    impacts: dict
    crossings: dict
    status: str
    message: str
    t_end: float
    transient: float
    t_reached: float
    x_end: np.ndarray
    x0: np.ndarray
    stats: dict
    settings: dict
    _ctx: dict = dataclasses.field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """The run reached ``t_end`` with every crossing recorded (``status == "completed"``)."""
        return self.status == "completed"


@dataclasses.dataclass
class Motion:
    """Result of :func:`classify`.

    ``type``: ``"equilibrium"``, ``"periodic"`` or ``"unidentified"``; ``n``: period count on the
    section (periodic only); ``period``: time of ``n`` returns; ``impacts``: {surface: entering
    crossings per ``n`` periods} (per the last window for the other types: crossings per unit time
    are in ``data``); ``label``: the problem's own notation (``Problem.motion_label``, e.g. the
    bogie's n-p-q per wheelset); ``hint``: for unidentified motion, ``"chaotic"``,
    ``"quasi-periodic"``, ``"converging"`` (still approaching an attractor: lengthen the
    transient), ``"transient"`` (not settled: a planar motion that is neither an equilibrium nor a
    cycle, or one whose extent still drifts), ``"no-returns"`` (the trajectory does not cross the
    section), ``"too-short"`` (fewer than ``min_returns`` returns: lengthen ``t_end``) or
    ``"failed"`` (the run did not finish); ``lyapunov``: the largest Lyapunov exponent estimate
    (1/time unit) where computed; ``suggestion``: what to change for a motion that has not settled
    or is too short to tell (hints ``"transient"``, ``"converging"``, ``"too-short"``), one line in
    the CLI's option names; ``data``: residuals and the
    like."""

    type: str
    n: int | None = None
    period: float | None = None
    impacts: dict = dataclasses.field(default_factory=dict)
    label: dict | None = None
    hint: str | None = None
    lyapunov: float | None = None
    data: dict = dataclasses.field(default_factory=dict)
    suggestion: str | None = None

    def to_dict(self) -> dict:
        """The ``"motion"`` object of ``contin simulate --json`` (design.md, contract 3)."""
        d = {"type": self.type, "n": self.n, "period": self.period, "impacts": dict(self.impacts)}
        if self.label is not None:
            d["label"] = dict(self.label)
        if self.hint is not None:
            d["hint"] = self.hint
        if self.lyapunov is not None:
            d["lyapunov"] = self.lyapunov
        if self.suggestion is not None:
            d["suggestion"] = self.suggestion
        return d


# -- compiled integrators ----------------------------------------------------------------------

def _default_section(problem: Problem):
    """The problem's section, else the maxima of the first state (``ẋ_0 = 0`` crossed downwards)."""
    if problem.section is not None:
        return problem.section
    vf = problem.vector_field
    # one function object per problem (it keys the compiled integrator)
    return problem.cached("simulate_default_section", lambda: (lambda x, p: vf(x, p)[0], -1))


def _surfaces_fn(problem: Problem, h: Callable):
    """Problem surfaces and the section stacked: ``G(x, pvec) -> (k + 1,)``."""
    def G(x, pvec):
        hs = jnp.asarray(h(x, problem.param_dict(pvec)), dtype=jnp.float64).reshape(1)
        if not problem.surfaces:
            return hs
        return jnp.concatenate([problem.g(x, pvec), hs])
    return G


#: where a compiled DOPRI5 run with progress reports the time it reached (host side): the
#: compiled code calls `_report`, which forwards to the callback of the run in progress
_REPORT_TO: list = [None]


def _report(t) -> None:
    target = _REPORT_TO[0]
    if target is not None:
        target(float(t))


def _compiled(problem: Problem, method: str, K: int, n_out: int, h: Callable,
              progress: bool = False):
    key = ("simulate", method, K, n_out, h) + (("progress",) if progress else ())

    def build():
        f, G, name = problem.f, _surfaces_fn(problem, h), problem.name

        def rates(xs, pvec):
            return jax.vmap(lambda x: jax.jvp(lambda z: G(z, pvec), (x,), (f(x, pvec),))[1])(xs)

        if method == "dopri5":
            def run(x0, T, pvec, ts, rtol, atol, max_steps):
                TRACES[name] += 1
                # a field that is not finite at x0 would give solve a NaN first step: don't start
                ok0 = jnp.all(jnp.isfinite(f(x0, pvec)))
                s = solve(f, x0, jnp.where(ok0, T, 0.0), pvec, ts=ts, rtol=rtol, atol=atol,
                          max_steps=max_steps, surfaces=G, max_crossings=K,
                          report=_report if progress else None)
                s = s._replace(status=jnp.where(ok0, s.status, 2))
                return s, rates(s.crossings.x, pvec)
        else:
            def run(x0, hstep, pvec):
                TRACES[name] += 1
                xs, rec = trajectory(f, x0, RK4_CHUNK * hstep, pvec, RK4_CHUNK, "rk4", G,
                                     crossings=True)
                return xs, rec

            def run_batch(X0, hstep, P):
                TRACES[name] += 1
                return trajectory_batched(f, X0, RK4_CHUNK * hstep, P, RK4_CHUNK, "rk4", G,
                                          group=BATCH_GROUP)
            return {"run": jax.jit(run), "run_batch": jax.jit(run_batch),
                    "rates": jax.jit(rates), "f": jax.jit(f)}
        return {"run": jax.jit(run), "rates": jax.jit(rates), "f": jax.jit(f)}

    return problem.cached(key, build)


# -- simulate ----------------------------------------------------------------------------------

def _initial_state(problem: Problem, x0) -> np.ndarray:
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


def _positive(value, name: str, who: str = "", what: str = "number") -> float:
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
    """The integration settings of :func:`simulate` checked (an InputError naming the first
    bad one): ``method`` ``"dopri5"`` or ``"rk4"``; ``dt`` a finite step > 0, required by
    ``"rk4"`` (and checked whenever given); ``rtol``, ``atol`` finite and > 0; ``max_events``,
    ``max_steps`` >= 1 and ``n_samples`` >= 2 whole numbers.  Returns them normalised.
    Called before any work by :func:`simulate`, :func:`sweep` and :func:`contin.scan.scan`."""
    if method not in ("dopri5", "rk4"):
        raise InputError(f"{who}method must be 'dopri5' (adaptive) or 'rk4' (fixed step dt), "
                         f"got {method!r}")
    if dt is not None:
        dt = _positive(dt, "dt (the RK4 step)", who, "time step")
    elif method == "rk4":
        raise InputError(f"{who}method 'rk4' needs a fixed step: give dt > 0 (--dt)")
    rtol, atol = _positive(rtol, "rtol", who), _positive(atol, "atol", who)
    return dict(method=method, dt=dt, rtol=rtol, atol=atol,
                max_events=_whole(max_events, "max_events", 1, who),
                n_samples=_whole(n_samples, "n_samples", 2, who),
                max_steps=_whole(max_steps, "max_steps", 1, who))


def _setup(problem, t_end, transient, method, dt, rtol, atol, section, max_events, n_samples,
           max_steps) -> dict:
    """Validate the settings shared by :func:`simulate` and :func:`simulate_batch`."""
    t_end, transient = check_times(t_end, transient)
    c = check_settings(method, dt, rtol, atol, max_events, n_samples, max_steps)
    dt, rtol, atol = c["dt"], c["rtol"], c["atol"]
    sec = _default_section(problem) if section is None else section
    if (not isinstance(sec, tuple) or len(sec) != 2 or not callable(sec[0])
            or sec[1] not in (-1, 0, 1)):
        raise InputError("section must be a tuple (h(x, p), direction) with direction +1, -1 "
                         "or 0 (both)")
    h, sdir = sec
    K, n_out = int(max_events), int(n_samples)
    settings = dict(method=method, dt=dt, rtol=rtol, atol=atol, max_events=K, n_samples=n_out,
                    max_steps=int(max_steps), section_direction=int(sdir))
    return dict(t_end=t_end, transient=transient, h=h, sdir=sdir, K=K, n_out=n_out,
                fns=_compiled(problem, method, K, n_out, h), settings=settings,
                ts=np.linspace(0.0, t_end - transient, n_out))


def simulate(problem, t_end: float, *, params: Mapping[str, float] | None = None, x0=None,
             transient: float = 0.0, method: str = "dopri5", dt: float | None = None,
             rtol: float = 1e-9, atol: float = 1e-12, section=None, max_events: int = 4096,
             n_samples: int = 2001, max_steps: int = 1_000_000,
             on_progress: Callable | None = None) -> Trajectory:
    """Integrate ``problem`` from ``t = 0`` to ``t_end`` (time units of the problem) and record
    the Poincaré section and the switching-surface crossings after ``transient``.

    ``params``: overrides of the parameter defaults; ``x0``: initial state (an ``(n,)`` list, or a
    dict {state name: value} over the problem's ``x0``; default the problem's ``x0`` — an
    equilibrium, which stays put); ``method``: ``"dopri5"`` (adaptive, ``rtol``/``atol``) or
    ``"rk4"`` (fixed step ``dt``, the seeds' method); ``section``: ``(h(x, p), direction)``,
    default the problem's, else the maxima of the first state; ``max_events``: crossings
    recorded after the transient (surfaces and section together); ``n_samples``: output grid
    size; ``max_steps``: adaptive steps per run.  Raises :class:`InputError` on bad input; a
    failing run returns with ``status`` and ``message`` set (it does not raise).

    ``on_progress(t_done, t_end)`` (times in time units from t = 0), for progress displays:
    with ``"rk4"`` called after each compiled chunk of :data:`RK4_CHUNK` steps (the default
    path runs the same chunks, so the trajectory is the same); with ``"dopri5"`` only after the
    transient and at the end, because :func:`contin.integrate.solve` neither returns nor
    accepts its adaptive step size and surface sides, so a run split into more calls would take
    other steps than one call.  With a callback :func:`contin.interrupt.stop_requested` is
    polled at those points: on a request the run stops with ``status = "interrupted"``,
    keeping the trajectory up to there.
    """
    from . import interrupt

    problem = load_problem(problem)
    if params:
        problem = problem.with_params(**dict(params))
    st = _setup(problem, t_end, transient, method, dt, rtol, atol, section, max_events,
                n_samples, max_steps)
    t_end, transient, fns, K, n_out, ts = (st[k] for k in ("t_end", "transient", "fns", "K",
                                                          "n_out", "ts"))
    x0 = _initial_state(problem, x0)
    pvec = jnp.asarray(problem.param_vector(), dtype=jnp.float64)
    k_sec = len(problem.surface_names)
    T_main = t_end - transient

    if method == "dopri5":
        args = (pvec, jnp.asarray(ts), jnp.asarray(rtol), jnp.asarray(atol),
                jnp.asarray(int(max_steps)))
        status, stats = 0, {"n_steps": 0, "n_rejected": 0, "nfev": 0}
        x_start, t_reached = jnp.asarray(x0), 0.0
        run = fns["run"]
        if on_progress is not None:  # the variant that reports from inside its loop
            run = _compiled(problem, method, K, n_out, st["h"], progress=True)["run"]

        def phase(offset, *a):
            _REPORT_TO[0] = (None if on_progress is None else
                             lambda t: on_progress(offset + t, t_end))
            try:
                return run(*a)
            finally:
                _REPORT_TO[0] = None

        if transient > 0:
            s, _ = phase(0.0, x_start, jnp.asarray(transient), pvec, jnp.asarray(
                np.linspace(0.0, transient, n_out)), *args[2:])
            status, x_start, t_reached = int(s.status), s.x, float(s.t)
            for k in stats:
                stats[k] += int(getattr(s, k))
        if on_progress is not None and status == 0:
            on_progress(t_reached, t_end)
            if interrupt.stop_requested():
                status = 3
        if status == 0:
            s, rates = phase(transient, x_start, jnp.asarray(T_main), *args)
            status, t_reached = int(s.status), transient + float(s.t)
            for k in stats:
                stats[k] += int(getattr(s, k))
            xs = np.asarray(s.xs)
            m = int(s.n_crossings)
            rec = s.crossings
            cr = {"t": transient + np.asarray(rec.dt)[:min(m, K)],
                  "surface": np.asarray(rec.surface)[:min(m, K)],
                  "direction": np.asarray(rec.direction)[:min(m, K)],
                  "x": np.asarray(rec.x)[:min(m, K)],
                  "rate": np.asarray(rates)[:min(m, K)]}
            x_end = np.asarray(s.x)
        else:
            xs = np.full((n_out, problem.n), np.nan)
            m, x_end = 0, np.asarray(x_start)
            cr = _empty_crossings(problem.n, k_sec + 1)
        truncated = m > K
        stat = {0: "completed", 1: "max_steps", 2: "diverged", 3: "interrupted"}[status]
        stats["n_crossings"] = m
        lane = (xs, cr, x_end, t_reached, stat, stats, truncated)
        if on_progress is not None and status != 3:
            on_progress(t_reached, t_end)
    else:
        hstep, n_steps = _rk4_grid(t_end, float(dt))
        one = lambda X, hs, P: jax.tree_util.tree_map(lambda a: a[None],
                                                      fns["run"](X[0], hs, P[0]))
        stopped = []

        def between(done):
            on_progress(t_end if done >= n_steps else done * hstep, t_end)
            if done < n_steps and interrupt.stop_requested():
                stopped.append(done)
                return True
            return False

        X, recs, done = _rk4_lanes(one, np.asarray(x0)[None], hstep, pvec[None], n_steps,
                                   None if on_progress is None else between)
        lane = _rk4_lane(fns, problem, X[0], [r[0] for r in recs], done, n_steps, hstep,
                         transient, t_end, ts, K, pvec, stopped=bool(stopped))
    return _assemble(problem, st, x0, pvec, *lane)


def simulate_batch(problem, t_end: float, cells, *, transient: float = 0.0, dt: float,
                   section=None, max_events: int = 4096, n_samples: int = 2001,
                   batch: int | None = None, method: str = "rk4", rtol: float = 1e-9,
                   atol: float = 1e-12, max_steps: int = 1_000_000) -> list:
    """:func:`simulate` with fixed-step RK4 for many cells at once: ``cells`` is a list of
    ``(params, x0)`` (``params`` a dict of overrides, ``x0`` as in :func:`simulate`).

    The cells are integrated together with :func:`contin.integrate.trajectory_batched` (one
    ``vmap``-style batch; lanes that cross a surface are re-stepped exactly as alone), in batches
    of ``batch`` cells (default: all; a short last batch is padded so it does not recompile).
    Returns one :class:`Trajectory` per cell, the same as :func:`simulate` with
    ``method="rk4"`` gives for it (to rounding; ``rtol``, ``atol``, ``max_steps`` are
    accepted for symmetry with :func:`simulate` and unused by fixed steps).  Only ``method="rk4"``: an adaptive
    ``while_loop`` under ``vmap`` runs every lane as long as the slowest and selects whole
    output buffers at every step (measured 12x slower than one cell at a time)."""
    if method != "rk4":
        raise InputError("simulate_batch integrates with fixed-step RK4 only (method='rk4'); "
                         "run adaptive cells one by one with simulate()")
    problem = load_problem(problem)
    cells = list(cells)
    if not cells:
        return []
    st = _setup(problem, t_end, transient, "rk4", dt, rtol, atol, section, max_events,
                n_samples, max_steps)
    t_end, transient, fns, K, ts = (st[k] for k in ("t_end", "transient", "fns", "K", "ts"))
    probs, X0, P = [], [], []
    for params, x0 in cells:
        pr = problem.with_params(**dict(params)) if params else problem
        probs.append(pr)
        X0.append(_initial_state(pr, x0))
        P.append(np.asarray(pr.param_vector(), dtype=float))
    X0, P = np.array(X0), np.array(P)
    B = len(cells) if batch is None else max(1, min(int(batch), len(cells)))
    hstep, n_steps = _rk4_grid(t_end, float(dt))
    out = []
    for i in range(0, len(cells), B):
        sl = slice(i, i + B)
        x0b, pb = X0[sl], P[sl]
        m = x0b.shape[0]
        if m < B:   # pad with copies of the last cell: the compiled shape stays the same
            x0b = np.concatenate([x0b, np.repeat(x0b[-1:], B - m, axis=0)])
            pb = np.concatenate([pb, np.repeat(pb[-1:], B - m, axis=0)])
        X, recs, done = _rk4_lanes(fns["run_batch"], x0b, hstep, jnp.asarray(pb), n_steps)
        for j in range(m):
            pv = jnp.asarray(pb[j])
            lane = _rk4_lane(fns, probs[i + j], X[j], [r[j] for r in recs], done, n_steps,
                             hstep, transient, t_end, ts, K, pv)
            out.append(_assemble(probs[i + j], st, X0[i + j], pv, *lane))
    return out


def _assemble(problem, st, x0, pvec, xs, cr, x_end, t_reached, stat, stats, truncated):
    """The :class:`Trajectory` of one run from its integration results."""
    K, sdir, transient, t_end = st["K"], st["sdir"], st["transient"], st["t_end"]
    k_sec = len(problem.surface_names)
    stat = "max_events" if (stat == "completed" and truncated) else stat
    message = _message(problem, stat, t_reached, x_end, xs, K, st["settings"])
    # exclude the section crossings in the wrong direction and any non-finite record
    good = np.all(np.isfinite(cr["x"]), axis=1) if len(cr["t"]) else np.zeros(0, bool)
    cr = {k: v[good] for k, v in cr.items()}
    on_sec = cr["surface"] == k_sec
    if sdir != 0:
        on_sec &= cr["direction"] == sdir
    impacts = {}
    for j, name in enumerate(problem.surface_names):
        sel = (cr["surface"] == j) & (cr["direction"] > 0)
        impacts[name] = Impacts(cr["t"][sel], cr["x"][sel], cr["rate"][sel, j],
                                cr["direction"][sel])
    return Trajectory(
        problem=problem, params=dict(problem.params), t=transient + st["ts"], x=xs,
        section_times=cr["t"][on_sec], section_points=cr["x"][on_sec], impacts=impacts,
        crossings=cr, status=stat, message=message, t_end=t_end, transient=transient,
        t_reached=t_reached, x_end=x_end, x0=x0, stats=stats, settings=st["settings"],
        _ctx={"fns": st["fns"], "pvec": pvec, "h": st["h"], "K": K, "n_out": st["n_out"]})


def _empty_crossings(n, k):
    return {"t": np.zeros(0), "surface": np.zeros(0, int), "direction": np.zeros(0),
            "x": np.zeros((0, n)), "rate": np.zeros((0, k))}


def _rk4_grid(t_end, dt):
    """Steps of size ``h <= dt`` that end exactly on ``t_end``: ``(h, n_steps)``."""
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    return t_end / n_steps, n_steps


def _rk4_lanes(run, X0, hstep, P, n_steps, between=None):
    """Fixed-step RK4 of a batch of lanes in chunks of :data:`RK4_CHUNK` steps (``run``: the
    batched chunk; the last chunk runs past the end, its extra steps are dropped).  Returns the
    step points ``(B, steps + 1, n)``, the crossing records (time from t = 0, surface,
    direction, state; leading axes ``(B, steps)``) and the steps done.  ``between(steps
    done)``: called after each chunk; True stops the run there."""
    x = jnp.asarray(X0)
    X, recs, done = [np.asarray(X0)[:, None]], [], 0
    while done < n_steps:
        xs, rec = run(x, jnp.asarray(hstep), P)
        xs = np.asarray(xs)
        take = min(RK4_CHUNK, n_steps - done)
        X.append(xs[:, 1:take + 1])
        r = [np.asarray(a)[:, :take] for a in rec]
        r[0] = r[0] + (done + np.arange(take))[None, :, None] * hstep   # step start + dt
        recs.append(r)
        done += take
        x = jnp.asarray(xs[:, take])
        if not np.any(np.all(np.isfinite(xs[:, take]), axis=1)):
            break
        if between is not None and between(done):
            break
    return (np.concatenate(X, axis=1), [np.concatenate([r[i] for r in recs], axis=1)
                                        for i in range(4)], done)


def _rk4_lane(fns, problem, X, rec, done, n_steps, hstep, transient, t_end, ts, K, pvec,
              stopped=False):
    """One lane of :func:`_rk4_lanes` as simulate's results: states on the output grid (linear
    interpolation of the step points, dense enough for plots), the crossings after the
    transient, the final state, the time reached and the status (``stopped``: the run was
    stopped on request before ``n_steps``)."""
    finite = np.all(np.isfinite(X), axis=1)
    last = int(np.argmin(finite)) - 1 if not finite.all() else X.shape[0] - 1
    stat = "completed" if (finite.all() and done >= n_steps) else "diverged"
    if stopped and finite.all():
        stat = "interrupted"
    tgrid = np.arange(X.shape[0]) * hstep
    t_reached = float(tgrid[max(last, 0)])
    Xg = np.stack([np.interp(transient + ts, tgrid, X[:, i], right=np.nan)
                   for i in range(X.shape[1])], axis=1)
    Xg[transient + ts > t_reached + 1e-12 * max(1.0, t_end)] = np.nan
    dtc, sur, dirn = (np.asarray(a).ravel() for a in rec[:3])
    xc = np.asarray(rec[3]).reshape(-1, problem.n)
    keep = (sur >= 0) & (dtc >= transient) & np.all(np.isfinite(xc), axis=1)
    order = np.argsort(dtc[keep], kind="stable")
    dtc, sur, dirn, xc = dtc[keep][order], sur[keep][order], dirn[keep][order], xc[keep][order]
    m = len(dtc)
    truncated = m > K
    dtc, sur, dirn, xc = dtc[:K], sur[:K], dirn[:K], xc[:K]
    # padded to K rows: one compiled shape whatever the number of crossings
    pad = np.zeros((K, problem.n))
    pad[:len(xc)] = xc
    rates = np.asarray(fns["rates"](jnp.asarray(pad), pvec))[:len(xc)]
    cr = {"t": dtc, "surface": sur.astype(int), "direction": dirn, "x": xc, "rate": rates}
    stats = {"n_steps": done if finite.all() else max(last, 0), "step": hstep,
             "n_crossings": m}
    return Xg, cr, X[max(last, 0)], t_reached, stat, stats, truncated


def _message(problem, stat, t_reached, x_end, xs, K, settings) -> str:
    if stat == "completed":
        return f"completed: t = {t_reached:.6g} reached"
    if stat == "max_steps":
        return (f"stopped at t = {t_reached:.6g}: {settings['max_steps']} steps reached; raise "
                "max_steps or loosen rtol/atol")
    if stat == "interrupted":
        return (f"interrupted at t = {t_reached:.6g} on request (SIGINT/SIGTERM): the "
                "trajectory up to there is kept")
    if stat == "max_events":
        return (f"more than {K} crossings after the transient: only the first {K} were recorded "
                "(shorten --t-end; in Python raise max_events=)")
    fin = xs[np.all(np.isfinite(xs), axis=1)]
    where = ""
    if t_reached == 0.0:
        note = problem.outside_bounds(x_end, x_end)
        return ("the vector field is not finite at the initial state"
                + (f": {note}" if note else "") + "; choose another x0")
    if len(fin):
        lo, hi = fin.min(axis=0), fin.max(axis=0)
        note = problem.outside_bounds(lo, hi, margin=0.0) or problem.outside_bounds(
            np.minimum(lo, x_end), np.maximum(hi, x_end))
        if note:
            where = f": {note}"
        elif problem.bounds:
            where = (" near the edge of the model's domain" + (f" ({problem.bounds_note})"
                                                              if problem.bounds_note else ""))
    return (f"diverged at t = {t_reached:.6g}: the state or the vector field became non-finite"
            f"{where}; the motion left the model (try other initial values or parameters)")


# -- classification ----------------------------------------------------------------------------

def _num(v):
    r = round(float(v))
    return int(r) if abs(v - r) < 1e-9 else float(v)


def lyapunov(traj: Trajectory, *, time: float | None = None, interval: float | None = None,
             d0: float = 1e-6, discard: float = 0.25) -> float:
    """The largest Lyapunov exponent (1/time unit), Benettin's two-trajectory method from the
    end of ``traj``: a neighbour at distance ``d0`` relative to the state's size (the larger of
    ``‖x‖`` and the trajectory's extent; well above the integration error), both integrated
    with the same compiled integrator (through the switching surfaces) over ``interval``
    (default: the mean section return time, else ``time / 100``), the separation renormalised after each; the mean log growth rate over
    ``time`` (default: the recorded time ``t_end - transient``, up to ``t_reached`` for an
    interrupted run; at most 400 intervals) is the estimate, after a
    further ``discard × time`` in which the separation aligns with the most unstable direction
    (without it the projection of a random start biases short runs by ``ln κ / time``)."""
    ctx, settings = traj._ctx, traj.settings
    end = traj.t_reached if traj.status == "interrupted" else traj.t_end
    T = float(time) if time is not None else end - traj.transient
    if interval is None:
        st = traj.section_times
        interval = float(np.mean(np.diff(st))) if len(st) > 2 else T / 100
    n_int = max(1, min(400, int(round(T / interval))))
    x = np.asarray(traj.x_end, dtype=float)
    rng = np.random.default_rng(0)
    v = rng.standard_normal(x.shape)
    X = traj.x[np.all(np.isfinite(traj.x), axis=1)]
    size = max(float(np.linalg.norm(x)),
               float(np.linalg.norm(X.max(axis=0) - X.min(axis=0))) if len(X) else 0.0)
    scale = d0 * (size if size > 0 else 1.0)
    if not np.all(np.isfinite(x)):
        raise NumericalError("lyapunov: the trajectory did not finish; nothing to start from")
    y = x + scale * v / np.linalg.norm(v)
    fns, pvec = ctx["fns"], ctx["pvec"]
    if settings["method"] == "dopri5":
        ts = jnp.asarray(np.linspace(0.0, interval, ctx["n_out"]))
        tol = (jnp.asarray(settings["rtol"]), jnp.asarray(settings["atol"]),
               jnp.asarray(settings["max_steps"]))
        adv = lambda z: np.asarray(fns["run"](jnp.asarray(z), jnp.asarray(interval), pvec, ts,
                                              *tol)[0].x)
    else:
        nch = max(1, int(math.ceil(interval / (RK4_CHUNK * settings["dt"]))))
        hs = jnp.asarray(interval / (nch * RK4_CHUNK))

        def adv(z):
            z = jnp.asarray(z)
            for _ in range(nch):
                z = fns["run"](z, hs, pvec)[0][-1]
            return np.asarray(z)
    total, n_skip = 0.0, int(discard * n_int)
    for i in range(n_int + n_skip):
        x1, y1 = adv(x), adv(y)
        d = float(np.linalg.norm(y1 - x1))
        if not (np.isfinite(d) and d > 0):
            raise NumericalError("lyapunov: the neighbouring trajectory failed (non-finite)")
        if i >= n_skip:
            total += math.log(d / scale)
        x, y = x1, x1 + (y1 - x1) * (scale / d)
    return total / (n_int * interval)


def classify(traj: Trajectory, *, tol: float | None = None, max_period: int = 32,
             repeats: int = 3,
             eq_tol: float = 1e-5, eq_atol: float = 1e-9, lyap: bool = True,
             lyap_tol: float = 0.1,
             lyap_time: float | None = None, min_returns: int = 10,
             drift_tol: float = 0.2) -> Motion:
    """The motion ``traj`` settles on, from its section points after the transient.

    * ``"equilibrium"``: the trajectory's extent (max − min over the last quarter of the output
      grid, 2-norm over states) is at most ``eq_tol`` times its extent over the whole run, or at
      most ``eq_atol`` (state units) — a motion that has died out.
    * ``"periodic"`` with ``n``: the smallest ``n <= max_period`` with ``‖P_{k+n} − P_k‖ <= tol ·
      A`` for the last ``max(n, repeats)`` section points (``A``: the trajectory's extent over
      the last quarter of the output grid; ``tol`` defaults to 1e-6 after adaptive DOPRI5 and
      to 1e-4 after fixed-step RK4, whose section points of a cycle wobble at the
      discretisation error because the step grid drifts along the orbit — 3e-6 of the extent
      for the bogie at dt = 5e-4 s, which a 1e-6 tolerance takes for a subharmonic),
      ``period`` = mean time of ``n`` returns,
      ``impacts`` = entering crossings per ``n`` returns over the checked window.
    * else ``"unidentified"`` with a ``hint`` from the largest Lyapunov exponent ``λ`` (see
      :func:`lyapunov`, skipped with ``lyap=False``) in units of the mean return time ``T_r``:
      ``λ T_r > lyap_tol``: ``"chaotic"``; else section residuals ``‖P_{k+n} − P_k‖`` of some
      period count ``n`` still falling (median of the second half < 0.1 × the first half) or
      ``λ T_r < −lyap_tol``: ``"converging"``; else ``"quasi-periodic"``
      (a closed curve of section points, or a cycle of period count > ``max_period``).
    * ``"transient"`` replaces a chaotic or quasi-periodic hint where the motion has not
      settled: always for a planar problem (``n == 2``: every contin problem is an autonomous
      flow without resets, so by Poincaré–Bendixson a bounded planar motion settles on an
      equilibrium or a cycle, or a set of them — neither chaos nor a torus), and for ``n > 2``
      where the extent drifts (:func:`_drift`): the extents of four consecutive quarters of the
      recorded samples change monotonically, by a factor over ``1 + drift_tol`` from the first
      quarter to the last, at a rate at least half a positive ``λ`` (the exponent is then the
      drift's, e.g. a slowly growing oscillation, not a sign of chaos).
    A ``"transient"``, ``"converging"`` or ``"too-short"`` motion carries a ``suggestion``.
    An interrupted run is classified on the part it recorded, as a shorter ``t_end`` would be.
    """
    if tol is None:
        tol = 1e-4 if traj.settings.get("method") == "rk4" else 1e-6
    problem = traj.problem
    names = problem.surface_names
    P, tP = traj.section_points, traj.section_times
    X = traj.x[np.all(np.isfinite(traj.x), axis=1)]
    if traj.status == "diverged" or len(X) < 4:
        return Motion("unidentified", hint="failed", data={"message": traj.message})
    q = X[-max(2, len(X) // 4):]
    ext = lambda a: float(np.linalg.norm(a.max(axis=0) - a.min(axis=0)))
    amp_end = ext(q)
    amp_all = ext(np.vstack([X, traj.x0[None]]))
    data = {"extent_end": amp_end, "extent": amp_all, "n_returns": int(len(P))}
    if amp_end <= eq_tol * amp_all or amp_all == 0.0 or amp_end <= eq_atol:
        return Motion("equilibrium", impacts={k: 0 for k in names}, data=data)
    M = len(P)
    A = amp_end        # the orbit's size now (a decaying spiral's section points converge too)
    best = (np.inf, None)
    trend = {}
    for n in range(1, max_period + 1):
        m = max(n, repeats)
        if M < n + m:
            break
        d = np.linalg.norm(P[n:] - P[:-n], axis=1) / A
        r = float(d[-m:].max())
        half = len(d) // 2
        if half >= m:
            trend[n] = float(np.median(d[half:]) / max(np.median(d[:half]), 1e-300))
        if r < best[0]:
            best = (r, n)
        if r <= tol:
            k1 = M - 1
            cycles = (m + n - 1) // n          # whole cycles in the checked window
            k0 = k1 - cycles * n
            t0, t1 = float(tP[k0]), float(tP[k1])
            period = (t1 - t0) / cycles
            counts = {}
            for j, name in enumerate(names):
                it = traj.impacts[name].t
                counts[name] = _num(np.sum((it >= t0) & (it < t1)) / cycles)
            data.update(residual=r, window=(t0, t1), cycles=cycles)
            mo = Motion("periodic", n=n, period=period, impacts=counts, data=data)
            label_fn = getattr(problem, "motion_label", None)   # Problem(motion_label=...)
            if label_fn is not None:
                mo.label = label_fn(mo, traj)
            return mo
    data["best_residual"], data["best_n"] = best
    # not periodic: rates of impacts per unit time over the post-transient run
    span = traj.t_reached - traj.transient
    data["impact_rates"] = {k: len(traj.impacts[k].t) / span for k in names} if span > 0 else {}
    if M < 2:
        return Motion("unidentified", hint="no-returns", data=data)
    if M < min_returns:
        return Motion("unidentified", hint="too-short", data=data, suggestion=(
            f"{M} section returns recorded, fewer than the {min_returns} needed to tell the "
            "motion: raise --t-end"))
    Tr = float(np.mean(np.diff(tP)))
    data["return_time"] = Tr
    lam = None
    if lyap:
        lam = lyapunov(traj, time=lyap_time)
    falling = [n for n, v in trend.items() if v < 0.1]
    if lam is not None and lam * Tr > lyap_tol:
        # a clearly positive exponent wins over section residuals that happen to fall for
        # some n (a trajectory settling on a cycle has an exponent <= 0)
        hint = "chaotic"
    elif falling or (lam is not None and lam * Tr < -lyap_tol):
        hint = "converging"
        if falling:
            data["converging_n"] = falling[0]
    else:
        hint = "quasi-periodic"
    why = None
    if hint == "converging":
        why = "it is still approaching an attractor"
    elif problem.n == 2:
        # Poincaré–Bendixson: no chaos, no torus in a planar autonomous flow
        hint, why = "transient", ("by Poincaré–Bendixson a planar autonomous system settles "
                                  "on an equilibrium or a cycle, and this one is on neither "
                                  "yet")
    else:
        drift = _drift(traj, lam, drift_tol)
        if drift is not None:
            data["drift"] = drift
            if drift["drifting"]:
                hint = "transient"
                why = (f"its extent still {'grows' if drift['rate'] > 0 else 'shrinks'} "
                       f"steadily, at {drift['rate']:.3g} per time unit")
    suggestion = (None if why is None else
                  f"the motion has not settled: raise --t-end or --transient ({why})")
    return Motion("unidentified", hint=hint, lyapunov=lam, data=data, suggestion=suggestion)


def _drift(traj: Trajectory, lam: float | None, drift_tol: float, windows: int = 4):
    """Whether the recorded motion still drifts: the extents ``e_k`` (2-norm of max − min over
    the states, state units) of ``windows`` consecutive equal parts of the recorded samples
    change strictly monotonically, ``|ln(e_last / e_first)| >= ln(1 + drift_tol)``, and their
    growth rate ``ln(e_last / e_first) / Δt`` (1/time unit, Δt between the parts' mean times) is
    at least half of a positive Lyapunov estimate ``lam``.  A settled attractor's extent
    fluctuates (Lorenz, the bogie) or stays (a torus); chaotic Rössler (c = 5.7) shrinks by
    13 % over four quarters, at a rate 0.02 λ.  Returns ``{"extents", "rate", "drifting"}``,
    or None with too few samples."""
    ok = np.all(np.isfinite(traj.x), axis=1)
    X, t = traj.x[ok], traj.t[ok]
    if len(X) < 2 * windows:
        return None
    parts = np.array_split(np.arange(len(X)), windows)
    e = np.array([np.linalg.norm(X[i].max(axis=0) - X[i].min(axis=0)) for i in parts])
    tm = np.array([t[i].mean() for i in parts])
    if not (np.all(e > 0) and tm[-1] > tm[0]):
        return None
    change = math.log(e[-1] / e[0])
    rate = change / (tm[-1] - tm[0])
    steady = bool(np.all(np.diff(e) > 0) or np.all(np.diff(e) < 0))
    drifting = (steady and abs(change) >= math.log1p(drift_tol)
                and (lam is None or lam <= 0 or abs(rate) >= 0.5 * lam))
    return {"extents": [float(v) for v in e], "rate": float(rate), "drifting": bool(drifting)}


#: ``format_version`` of the trajectory and sweep files this contin writes (and the newest it
#: reads).  2: ``problem_identity`` replaces ``problem_source``; status ``"completed"`` (was
#: ``"ok"``); sweep files carry a run ``status``.
TRAJECTORY_FORMAT = 2
SWEEP_FORMAT = 2


def problem_identity(problem: Problem) -> str:
    """The JSON that a file records of the problem it was computed with: ``Problem.identity``
    (which problem, never its code), else ``{"kind": "python", "name": ...}``."""
    ident = getattr(problem, "identity", None)
    if not isinstance(ident, Mapping):
        ident = {"kind": "python", "name": problem.name}
    return json.dumps(dict(ident), sort_keys=True, default=str)


def _common_attrs(h, kind: str, version: int, problem: Problem) -> None:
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
        _common_attrs(h, "trajectory", TRAJECTORY_FORMAT, traj.problem)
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


def _state_names(h, path: str) -> list:
    names = json_list(h, "state_names", path)
    if not names or not all(isinstance(n, str) for n in names):
        raise InputError(f"{path}: damaged contin file (attribute 'state_names' is not a list "
                         "of names)")
    return names


def _identity(h, path: str) -> dict:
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
    (the problem is named, never loaded): ``{"problem", "problem_identity", "params",
    "state_names", "status", "message", "t_end", "transient", "motion" (dict or None), "t",
    "x", "section_times", "section_points", "x0", "x_end", "impacts": {surface: {"t", "x",
    "velocity"}}}``."""
    from .io import json_attr, open_h5, reading

    with reading(path), open_h5(path, ("trajectory",), newest=TRAJECTORY_FORMAT,
                                what="trajectory file") as h:
        names = _state_names(h, path)
        n = len(names)
        params = json_attr(h, "params", path)
        if not isinstance(params, dict):
            raise InputError(f"{path}: damaged contin file (attribute 'params' is not a dict)")
        motion = json_attr(h, "motion", path) if "motion" in h.attrs else None
        t = dataset(h, "t", path, (None,))
        st = dataset(h, "section_times", path, (None,))
        out = {"problem": str_attr(h, "problem", path), "problem_identity": _identity(h, path),
               "params": params, "state_names": names, "status": str_attr(h, "status", path),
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


# -- one-parameter sweeps by simulation ----------------------------------------------------------

@dataclasses.dataclass
class Sweep:
    """A brute-force bifurcation diagram: at each value of ``param`` (in the order swept), the
    motion after the transient, started from the final state at the previous value.

    ``amplitude``: max |x_i| over the recorded part, per value and state; ``section``: the
    section points per value; ``impact_velocity``: per surface, the entering velocities per
    value; ``motions``: :class:`Motion` per value; ``status``: the run's status per value."""

    param: str
    values: np.ndarray
    direction: str
    motions: list
    amplitude: np.ndarray
    section: list
    impact_velocity: dict
    status: list
    x_end: np.ndarray | None = None  # the state the sweep ended in (a return sweep starts there)
    #: per surface, per value: ±1 per impact, the sign of the state the surface depends on most
    #: (``|y_w| − η``: +1 the flange on the y_w > 0 side, −1 the other one)
    impact_side: dict = dataclasses.field(default_factory=dict)
    #: the sweep stopped early on a stop request (SIGINT/SIGTERM): ``values`` are those done
    interrupted: bool = False

    def summary(self) -> list:
        return [dict(m.to_dict(), **{self.param: float(v)})
                for v, m in zip(self.values, self.motions)]


def sweep(problem, param: str, values, t_end: float, *, transient: float = 0.0, x0=None,
          params=None, kick: float = 1e-6, on_value: Callable | None = None,
          **simulate_kw) -> Sweep:
    """Simulate at each of ``values`` of ``param`` in turn, carrying the final state over (the
    seed's speed sweeps v_Z up and v_b down: pass the values increasing or decreasing).

    ``kick``: a relative perturbation of the carried-over state (first component), so that an
    equilibrium that has lost stability is left, as any real disturbance would.  Each value runs
    ``t_end`` time units, the first ``transient`` of them unrecorded.  One compiled integrator
    serves every value (the parameter is traced).

    Every setting is checked before the first value runs.  Between values the sweep polls
    :func:`contin.interrupt.stop_requested` (SIGINT/SIGTERM under the CLI): on a request it
    returns the values done so far with ``interrupted = True``.  ``on_value(i, value, motion)``
    (progress displays): called after each value is done, ``i`` 0-based in the sweep's order,
    ``motion`` its :class:`Motion` (classified as by :func:`classify`, so a planar motion is
    never chaotic or quasi-periodic).  An ``on_progress`` in ``simulate_kw`` goes to each
    :func:`simulate`; a value it interrupts is kept (status ``"interrupted"``) and the sweep
    stops there."""
    from . import interrupt

    problem = load_problem(problem)
    problem.check_param(param)
    try:
        vals = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"sweep: the values of {param!r} must be numbers") from None
    if vals.size == 0 or not np.all(np.isfinite(vals)):
        raise InputError(f"sweep: give finite values of {param!r}")
    check_times(t_end, transient, "sweep: ")
    allowed = {"method", "dt", "rtol", "atol", "max_events", "n_samples", "max_steps"}
    check_settings(**{k: v for k, v in simulate_kw.items() if k in allowed}, who="sweep: ")
    kick = check_kick(kick, "sweep: ")
    base = dict(params or {})
    if param in base:
        raise InputError(f"sweep: params sets {param!r}, which the sweep varies")
    checked = problem.with_params(**base) if base else problem
    for v in (vals.min(), vals.max()):
        problem.check_value(param, float(v))
    state = None if x0 is None else _initial_state(checked, x0)
    motions, amps, secs, status = [], [], [], []
    vel = {k: [] for k in problem.surface_names}
    side = {k: [] for k in problem.surface_names}
    stopped = False
    for i, v in enumerate(vals):
        if interrupt.stop_requested():
            stopped = True
            break
        p = dict(base)
        p[param] = float(v)
        traj = simulate(problem, t_end, params=p, x0=state, transient=transient, **simulate_kw)
        m = classify(traj)
        motions.append(m)
        status.append(traj.status)
        X = traj.x[np.all(np.isfinite(traj.x), axis=1)]
        amps.append(np.max(np.abs(X), axis=0) if len(X) else np.full(problem.n, np.nan))
        secs.append(np.asarray(traj.section_points))
        for k in vel:
            vel[k].append(np.asarray(traj.impacts[k].velocity) if k in traj.impacts
                          else np.zeros(0))
            side[k].append(impact_side(problem, k, traj.impacts[k].x, traj._ctx["pvec"])
                           if k in traj.impacts else np.zeros(0))
        if on_value is not None:
            on_value(i, float(v), m)
        if traj.status == "interrupted":
            stopped = True      # x_end: the state this value started from
            break
        if not traj.ok:
            state = None  # restart from the problem's x0 after a failed run
            continue
        state = np.asarray(traj.x_end, float).copy()
        state[0] += kick * max(1.0, float(np.max(np.abs(state))))
    direction = "up" if vals.size < 2 or vals[-1] >= vals[0] else "down"
    amps = np.array(amps) if amps else np.zeros((0, problem.n))
    return Sweep(param, vals[:len(motions)], direction, motions, amps, secs, vel, status,
                 None if state is None else np.asarray(state, float), side, stopped)


def impact_side(problem: Problem, surface: str, xs, pvec) -> np.ndarray:
    """±1 per impact state ``xs (m, n)`` on ``surface``: the sign of the state ``x_i`` the
    surface depends on most (largest ``|∂g/∂x_i|``) — for ``|y| − η`` which wall was hit."""
    xs = np.asarray(xs, float).reshape(-1, problem.n)
    if not len(xs):
        return np.zeros(0)
    j = problem.surface_names.index(surface)
    grad = problem.cached("simulate_surface_grad", lambda: jax.jit(jax.vmap(
        jax.jacfwd(problem.g), in_axes=(0, None))))
    G = np.asarray(grad(jnp.asarray(xs), pvec))[:, j, :]      # (m, n)
    i = np.argmax(np.abs(G), axis=1)
    r = np.arange(len(xs))
    return np.where(xs[r, i] != 0, np.sign(xs[r, i]), 1.0)


def save_sweeps(path: str, problem: Problem, runs: Mapping[str, Sweep], flags=None) -> str:
    """Write sweeps (``{"up": Sweep, "down": Sweep}``) to HDF5 (``kind = "sweep"``) atomically
    (:func:`contin.io.atomic_h5`).

    Schema: attributes ``contin_version``, ``kind``, ``format_version`` (:data:`SWEEP_FORMAT`),
    ``problem``, ``problem_identity`` (JSON), ``param``, ``params`` (JSON), ``state_names``,
    ``impact_surfaces`` (JSON), ``status`` (``"completed"``, or ``"interrupted"`` when a run
    stopped early: its values are those done); a group per run with ``values``, ``amplitude``
    (values × states), attributes ``motions`` (JSON list of :meth:`Motion.to_dict`), ``status``
    (JSON list, per value) and ``interrupted``, and groups ``section/<i>`` (points × states),
    ``impact_velocity/<surface>/<i>``, ``impact_side/<surface>/<i>`` (per value ``i``, 5
    digits); ``coexistence`` (bool per value of the first run) when both directions ran."""
    from .io import atomic_h5

    runs = dict(runs)
    if not runs:
        raise InputError("save_sweeps: no sweep to write")
    n = problem.n

    def fill(h):
        _common_attrs(h, "sweep", SWEEP_FORMAT, problem)
        h.attrs["param"] = next(iter(runs.values())).param
        h.attrs["params"] = json.dumps(problem.params)
        h.attrs["state_names"] = json.dumps(list(problem.state_names))
        h.attrs["impact_surfaces"] = json.dumps(list(problem.impact_surface_names))
        h.attrs["status"] = ("interrupted" if any(r.interrupted for r in runs.values())
                             else "completed")
        for k, r in runs.items():
            g = h.create_group(k)
            g.create_dataset("values", data=np.asarray(r.values, float))
            g.create_dataset("amplitude", data=np.asarray(r.amplitude, float).reshape(-1, n))
            g.attrs["motions"] = json.dumps([m.to_dict() for m in r.motions])
            g.attrs["status"] = json.dumps(list(r.status))
            g.attrs["interrupted"] = bool(r.interrupted)
            for i, P in enumerate(r.section):
                g.create_dataset(f"section/{i:05d}", data=np.asarray(P, float).reshape(-1, n))
            for name, per in (("impact_velocity", r.impact_velocity),
                              ("impact_side", r.impact_side)):
                for surf, vs in per.items():
                    for i, v in enumerate(vs):
                        g.create_dataset(f"{name}/{surf}/{i:05d}", data=np.asarray(v, float))
        if flags is not None:
            h.create_dataset("coexistence", data=np.asarray(flags, dtype=bool))

    return atomic_h5(path, fill)


def load_sweeps(path: str) -> dict:
    """Read a sweep file, checked (one :class:`InputError` line naming the file for a file that
    is not HDF5, damaged or truncated, of another kind or a newer format, or whose datasets are
    missing or misshapen): ``{"problem", "problem_identity", "param", "params",
    "state_names", "impact_surfaces", "status", "runs": {name: {"values", "amplitude",
    "motions", "status", "interrupted", "section" (list), "impact_velocity" / "impact_side"
    ({surface: list})}}, "coexistence"}``.  Nothing in the file is imported or executed."""
    from .io import json_attr, open_h5, reading

    with reading(path), open_h5(path, ("sweep",), newest=SWEEP_FORMAT, what="sweep file") as h:
        names = _state_names(h, path)
        ns = len(names)
        params = json_attr(h, "params", path)
        if not isinstance(params, dict):
            raise InputError(f"{path}: damaged contin file (attribute 'params' is not a dict)")
        out = {"problem": str_attr(h, "problem", path), "problem_identity": _identity(h, path),
               "param": str_attr(h, "param", path), "params": params, "state_names": names,
               "units": json_attr(h, "units", path, default={}),
               "impact_surfaces": json_list(h, "impact_surfaces", path, default=[]),
               "status": str_attr(h, "status", path, "completed"), "coexistence": None,
               "runs": {}}
        for k in ("up", "down"):
            if k not in h:
                continue
            values = dataset(h, f"{k}/values", path, (None,))
            n = len(values)
            g = h[k]

            def series(name):
                if name not in g:
                    return {}
                return {s: [dataset(h, f"{k}/{name}/{s}/{i:05d}", path, (None,))
                            for i in range(n)] for s in g[name]}

            status = json_list(g, "status", path, default=[])
            if status and len(status) != n:
                raise InputError(f"{path}: damaged contin file ({k}/status has {len(status)} "
                                 f"entries for {n} values)")
            out["runs"][k] = {
                "values": values, "amplitude": dataset(h, f"{k}/amplitude", path, (n, ns)),
                "motions": json_list(g, "motions", path, n),
                "status": ["completed" if s == "ok" else s for s in status],
                "interrupted": bool(g.attrs.get("interrupted", False)),
                "section": [dataset(h, f"{k}/section/{i:05d}", path, (None, ns))
                            for i in range(n)],
                "impact_velocity": series("impact_velocity"),
                "impact_side": series("impact_side")}
        if not out["runs"]:
            raise InputError(f"{path}: damaged contin file (no sweep run 'up' or 'down' in it)")
        if "coexistence" in h:
            first = next(iter(out["runs"].values()))
            out["coexistence"] = dataset(h, "coexistence", path, (len(first["values"]),),
                                          dtype=bool)
    return out


def coexistence(up: Sweep, down: Sweep, rel: float = 1e-2, atol: float = 1e-6) -> np.ndarray:
    """Per value of ``up.values``: whether the up and down sweeps settled on different motions
    there (another type or period count, or amplitudes that differ by more than ``rel`` of their
    size and more than ``atol``)."""
    order = np.argsort(down.values)
    dv = down.values[order]
    out = np.zeros(up.values.size, dtype=bool)
    for i, v in enumerate(up.values):
        j = int(order[np.argmin(np.abs(dv - v))])
        if abs(down.values[j] - v) > 1e-12 * max(1.0, abs(v)):
            continue
        a, b = up.motions[i], down.motions[j]
        if (a.type, a.n) != (b.type, b.n):
            out[i] = True
            continue
        sa, sb = up.amplitude[i], down.amplitude[j]
        scale = max(float(np.max(np.abs(sa))), float(np.max(np.abs(sb))), 1e-300)
        diff = float(np.max(np.abs(sa - sb)))
        out[i] = bool(diff > rel * scale and diff > atol)
    return out
