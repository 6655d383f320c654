"""What motion a simulated trajectory settles on: :func:`classify` (equilibrium, a cycle of ``n``
section returns, or unidentified with a hint: chaotic, quasi-periodic, transient, ...), the
largest Lyapunov exponent it uses (:func:`lyapunov`), and :func:`periodic_orbit`, which reads a
cycle off a simulation as the start of a periodic branch.

>>> import contin
>>> from contin.simulate import simulate
>>> from contin.classify import classify
>>> traj = simulate(contin.load_problem("lorenz"), 60.0, params={"r": 28.0},
...                 x0=[1.0, 1.0, 20.0], transient=20.0)            # doctest: +SKIP
>>> classify(traj).to_dict()                                        # doctest: +SKIP
{'type': 'unidentified', 'n': None, 'period': None, 'impacts': {}, 'hint': 'chaotic', ...}

The problem's own labels of a cycle (the bogie's n-p-q per wheelset) come from its
``Problem.motion_label`` hook: nothing here knows a model.  Classification takes a
:class:`contin.simulate.Trajectory`; the simulation never needs the classification.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping

import numpy as np

from .errors import InputError, NumericalError
from .problem import Problem
from .simulate import Trajectory, flow_map


# -- classification ----------------------------------------------------------------------------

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
        """The ``"motion"`` object of ``contin simulate --json`` (docs/simulation.md)."""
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



def as_count(v):
    """A count per period as an int when it is whole (to 1e-9), else as a float."""
    r = round(float(v))
    return int(r) if abs(v - r) < 1e-9 else float(v)


def lyapunov(traj: Trajectory, *, time: float | None = None, interval: float | None = None,
             d0: float = 1e-6, discard: float = 0.25) -> float:
    """The largest Lyapunov exponent (1/time unit), Benettin's two-trajectory method from the end
    of ``traj``: a neighbour at distance ``d0`` relative to the state's size (the larger of ``‖x‖``
    and the trajectory's extent; well above the integration error), both integrated with the same
    compiled integrator (through the switching surfaces) over ``interval`` (default: the mean
    section return time, else ``time / 100``; :func:`contin.simulate.flow_map`), the separation
    renormalised after each; the mean log growth rate over ``time`` (default: the recorded time
    ``t_end - transient``, up to ``t_reached`` for an interrupted run; at most 400 intervals) is
    the estimate, after a further ``discard × time`` in which the separation aligns with the most
    unstable direction (without it the projection of a random start biases short runs by ``ln κ /
    time``)."""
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
    adv = flow_map(traj, interval)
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
                counts[name] = as_count(np.sum((it >= t0) & (it < t1)) / cycles)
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


# -- a cycle read off a simulation ---------------------------------------------------------------

@dataclasses.dataclass(frozen=True, eq=False)
class OrbitGuess:
    """A periodic orbit read off a simulation (:func:`periodic_orbit`): a start for a periodic
    branch.

    ``x0``: a state on the orbit (``(n,)`` float array, read-only), away from the switching
    surfaces; ``period``: the time (time units) in which the orbit closes, ``n`` section returns;
    ``params``: every parameter value of the run; ``n``: section returns per period (from the
    classification); ``problem``: the :class:`Problem` (``None`` for a file read without one);
    ``reason``: one sentence saying where the guess comes from.  Compare two guesses field by
    field (``x0`` is an array)."""

    x0: np.ndarray
    period: float
    params: dict
    n: int
    problem: Problem | None = None
    reason: str = ""


def _refusal(m: Mapping, message: str) -> str:
    """Why the motion ``m`` (:meth:`Motion.to_dict`) is not a cycle, and what to do."""
    kind, hint = m.get("type"), m.get("hint")
    if kind == "equilibrium":
        return ("the simulation settled on an equilibrium, not a cycle; a periodic branch needs "
                "a periodic orbit; simulate at other parameters (past a Hopf point), or start "
                "the cycles from a Hopf point with contin.cycles")
    lam = m.get("lyapunov")
    what, todo = {
        "chaotic": ("the motion is chaotic" + (f" (largest Lyapunov exponent {lam:.3g} > 0)"
                                               if lam is not None else ""),
                    "simulate at other parameters"),
        "quasi-periodic": ("the motion is quasi-periodic (a torus, or a cycle of more section "
                           "returns than classify's max_period)", "simulate longer or at other "
                                                                  "parameters"),
        "converging": ("the motion is still approaching an attractor",
                       "simulate longer (raise t_end and the transient)"),
        "transient": ("the motion has not settled (it still drifts)",
                      "simulate longer (raise t_end and the transient)"),
        "too-short": ("too few returns to the section to tell a cycle", "raise t_end"),
        "no-returns": ("the trajectory does not cross the Poincaré section",
                       "give a section it crosses, or simulate at other parameters"),
        "failed": (f"the simulation failed ({message or 'no result'})",
                   "try other initial values or parameters"),
    }.get(hint, (f"the motion is {kind or 'unknown'}" + (f" ({hint})" if hint else ""),
                 "simulate longer or at other parameters"))
    return f"the simulation did not settle on a cycle: {what}; a periodic branch needs a " \
           f"periodic orbit; {todo}"


def _away_from_surfaces(problem: Problem, params: dict, t, X, tc: float, xc, period: float,
                        margin: float):
    """``(time, state, surfaces near the crossing, moved)``: the section crossing ``(tc, xc)``
    when every ``|g_j(xc, p)|`` is at least ``margin`` times ``r_j``, the largest ``|g_j|`` over
    the recorded samples within one period of it; else (``moved``) the sample nearest in time
    there with every ``|g_j| >= 10 margin r_j``, failing that one with every ``|g_j| >= margin
    r_j``; or the crossing itself when no sample is clear."""
    import jax
    import jax.numpy as jnp

    pr = problem.with_params(**params)
    g = problem.cached("classify_surface_values",
                       lambda: jax.jit(jax.vmap(problem.g, in_axes=(0, None))))
    pvec = jnp.asarray(pr.param_vector(), dtype=jnp.float64)
    ok = np.all(np.isfinite(X), axis=1) & (np.abs(t - tc) <= period)
    t, X = t[ok], X[ok]
    if not len(t):
        return tc, xc, [], False
    G = np.abs(np.asarray(g(jnp.asarray(X), pvec)))               # (samples, k)
    floor = margin * G.max(axis=0)
    gc = np.abs(np.asarray(g(jnp.asarray(xc)[None], pvec))[0])
    near = [name for name, a, b in zip(problem.surface_names, gc, floor) if a < b]
    if near:
        for f in (10 * floor, floor):         # comfortably away, else just away
            clear = np.all(G >= f, axis=1)
            if clear.any():
                k = int(np.argmin(np.where(clear, np.abs(t - tc), np.inf)))
                return float(t[k]), X[k], near, True
    return tc, xc, near, False


def periodic_orbit(traj, motion=None, *, problem: Problem | None = None,
                   margin: float = 1e-3) -> OrbitGuess:
    """The cycle a simulation settled on, as an :class:`OrbitGuess` (a start for a periodic
    branch).

    ``traj``: a :class:`contin.simulate.Trajectory`, or the dict of
    :func:`contin.trajectory_files.load_trajectory`; ``motion``: its classification (a
    :class:`Motion` or its ``to_dict()``; default :func:`classify` of a Trajectory, the motion a
    file recorded).  ``problem``: for a file, the problem to check the switching surfaces with
    (matched against the file's recorded identity, :func:`contin.problem.problem_for_file`; a
    built-in problem is found by its name; for any other one without ``problem`` the surfaces
    are not checked, and ``reason`` says so).

    ``n`` comes from the classification and ``period`` is its time of ``n`` returns (``n`` × the
    mean return time over the checked window).  ``x0`` is the state at the last section crossing,
    unless a switching surface is near it: some ``|g_j(x, p)|`` below ``margin`` times the largest
    ``|g_j|`` over the recorded samples within one period.  Then the recorded sample nearest in
    time (within one period) where every ``|g_j|`` is ten times above that is taken instead
    (failing that, just above it) — a state on the same orbit, so the period is unchanged (dense
    output after DOPRI5; after RK4 the samples interpolate the step points linearly, off the orbit
    by ``O(dt²)``).  The margin is small because a cycle may cross many surfaces whose ``|g|`` is
    spiky (the bogie's flanges and creep saturations: at ``margin = 0.05`` no sample of its hunting
    cycle at v = 100 m/s clears all six).  Both sources give the same guess: a file holds the same
    samples, crossings
    and classification.

    A motion that is not a cycle raises :class:`InputError` with one line saying why and what
    to do: an equilibrium, chaotic, quasi-periodic, converging or drifting (``"transient"``)
    motion, too few section returns, no returns, or a failed run."""
    if not (isinstance(margin, (int, float)) and 0 <= margin < 1):
        raise InputError(f"periodic_orbit: margin must be a number in [0, 1), got {margin!r}")
    if isinstance(traj, Trajectory):
        prob, params = traj.problem, dict(traj.params)
        t, X, tP, P = traj.t, traj.x, traj.section_times, traj.section_points
        message, source = traj.message, f"the simulation of {traj.problem.name}"
        units = dict(prob.units)
        if motion is None:
            motion = classify(traj)
    elif isinstance(traj, Mapping) and "section_points" in traj:
        path = traj.get("path") or "(a trajectory file)"
        params = {k: float(v) for k, v in traj["params"].items()}
        t, X = np.asarray(traj["t"], float), np.asarray(traj["x"], float)
        tP, P = np.asarray(traj["section_times"], float), np.asarray(traj["section_points"], float)
        message, source, units = traj.get("message", ""), f"the simulation {path}", dict(
            traj.get("units") or {})
        identity = dict(traj.get("problem_identity") or {"name": traj.get("problem")})
        prob = None
        if problem is not None or identity.get("kind") == "builtin":
            from .problem import problem_for_file

            prob = problem_for_file(identity, path, problem)
        if motion is None:
            motion = traj.get("motion")
            if motion is None:
                raise InputError(f"periodic_orbit: {path} holds no classification of its "
                                 "motion; save it with save_trajectory(traj, path, "
                                 "classify(traj)), or pass motion=")
    else:
        raise InputError("periodic_orbit: give a Trajectory (contin.simulate.simulate) or the "
                         "dict of contin.trajectory_files.load_trajectory, got "
                         f"{type(traj).__name__}")
    m = motion.to_dict() if isinstance(motion, Motion) else dict(motion)
    if m.get("type") != "periodic":
        raise InputError(f"periodic_orbit: {_refusal(m, message)}")
    n, period = int(m["n"]), float(m["period"])
    if len(tP) < n + 1 or not (math.isfinite(period) and period > 0):
        raise InputError(f"periodic_orbit: the classification says period-{n}, but the record "
                         f"has {len(tP)} section returns; classify this trajectory again")
    tc, xc = float(tP[-1]), np.asarray(P[-1], float)
    t0, near, moved = tc, [], False
    if prob is not None and prob.surfaces:
        t0, xc, near, moved = _away_from_surfaces(prob, params, t, X, tc, xc, period, margin)
    tu = f" {units['t']}" if units.get("t") else ""
    reason = (f"period-{n} cycle of {source}: {n} return{'s' if n != 1 else ''} to the section, "
              f"period {period:.4g}{tu}")
    surfaces = f"switching surface{'s' if len(near) > 1 else ''} {', '.join(near)}"
    if moved:
        reason += (f"; x0 taken {t0 - tc:+.3g}{tu} along the orbit from the section crossing, "
                   f"away from the {surfaces}")
    elif near:
        reason += (f"; x0 is the section crossing, near the {surfaces}: no sample within a "
                   f"period is clear of every surface by {margin:g} of its largest |g|")
    elif prob is None:
        reason += "; switching surfaces not checked (no problem given)"
    x0 = np.array(xc, dtype=float)
    x0.flags.writeable = False
    if prob is not None and not isinstance(traj, Trajectory):
        prob = prob.with_params(**params)
    return OrbitGuess(x0=x0, period=period, params=params, n=n, problem=prob, reason=reason)
