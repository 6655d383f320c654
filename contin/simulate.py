"""Brute-force simulation: trajectories, their Poincaré sections and the impacts on switching
surfaces (``contin simulate``, docs/simulation.md).  What motion a trajectory settles on is
:mod:`contin.classify`; sweeps of one parameter are :mod:`contin.sweep`; trajectory files are
:mod:`contin.trajectory_files`.

One mechanism records everything: the problem's switching surfaces and the Poincaré section
``h(x, p) = 0`` are stacked into one surface function, and the integrator
(:func:`contin.integrate.solve`, adaptive DOPRI5, or :func:`contin.integrate.trajectory`, fixed-step
RK4 as in the seeds) steps exactly onto each of their zero sets and records the crossing (time,
state, direction).  Stepping onto a section that is not a non-smoothness is harmless.

>>> import contin
>>> from contin.simulate import simulate
>>> traj = simulate(contin.load_problem("lorenz"), 60.0, params={"r": 28.0},
...                 x0=[1.0, 1.0, 20.0], transient=20.0)            # doctest: +SKIP
>>> traj.status, traj.section_points.shape[1]                       # doctest: +SKIP
('completed', 3)

Compilation: one compiled integrator per problem and settings (method, number of recorded
events, number of output samples, section), cached on the problem (``Problem.cached``) and shared
by its ``with_params`` copies.  Parameter values, times, tolerances and the initial state are
traced inputs: a new parameter value or a new ``t_end`` never recompiles (fixed-step RK4 runs in
chunks of a fixed number of steps for the same reason).
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InputError
from .integrate import solve, trajectory, trajectory_batched
from .problem import Problem, load_problem
from .simulation_inputs import check_settings, check_times, initial_state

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
    x0 = initial_state(problem, x0)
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
        X0.append(initial_state(pr, x0))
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


def flow_map(traj: Trajectory, interval: float) -> Callable:
    """``z -> φ(z, interval)``: the state ``interval`` time units on from ``z`` (an ``(n,)``
    array), by the compiled integrator and settings of ``traj`` (through the switching
    surfaces), at ``traj``'s parameters.  :func:`contin.classify.lyapunov` advances its two
    trajectories with it."""
    ctx, settings = traj._ctx, traj.settings
    fns, pvec = ctx["fns"], ctx["pvec"]
    if settings["method"] == "dopri5":
        ts = jnp.asarray(np.linspace(0.0, interval, ctx["n_out"]))
        tol = (jnp.asarray(settings["rtol"]), jnp.asarray(settings["atol"]),
               jnp.asarray(settings["max_steps"]))
        return lambda z: np.asarray(fns["run"](jnp.asarray(z), jnp.asarray(interval), pvec, ts,
                                               *tol)[0].x)
    nch = max(1, int(math.ceil(interval / (RK4_CHUNK * settings["dt"]))))
    hs = jnp.asarray(interval / (nch * RK4_CHUNK))

    def adv(z):
        z = jnp.asarray(z)
        for _ in range(nch):
            z = fns["run"](z, hs, pvec)[0][-1]
        return np.asarray(z)
    return adv
