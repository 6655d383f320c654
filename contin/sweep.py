"""One-parameter sweeps by simulation, the seed's speed sweeps: :func:`sweep` simulates at each
value in turn from the previous final state, :func:`coexistence` flags where an up and a down
sweep settled on different motions, and :func:`save_sweeps` / :func:`load_sweeps` are their file
(HDF5, ``kind = "sweep"``).

>>> from contin.sweep import coexistence, sweep
>>> kw = dict(t_end=150.0, transient=80.0, x0=[0.001, 0.0], kick=1e-3)
>>> up = sweep("bautin", "beta1", [-0.4, -0.2, 0.1], **kw)                     # doctest: +SKIP
>>> down = sweep("bautin", "beta1", [0.1, -0.2, -0.4], **kw)                   # doctest: +SKIP
>>> coexistence(up, down)                                                     # doctest: +SKIP
array([False,  True, False])
"""

from __future__ import annotations

import dataclasses
import json
from typing import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .classify import classify
from .errors import InputError
from .io import dataset, json_list, str_attr
from .problem import Problem, load_problem
from .simulate import simulate
from .simulation_inputs import check_kick, check_settings, check_times, initial_state
from .trajectory_files import read_identity, read_state_names, write_header

#: ``format_version`` of the sweep files this contin writes (and the newest it reads).  2:
#: ``problem_identity`` replaces ``problem_source``; status ``"completed"`` (was ``"ok"``); a run
#: ``status`` per value.
SWEEP_FORMAT = 2


@dataclasses.dataclass
class Sweep:
    """A brute-force bifurcation diagram: at each value of ``param`` (in the order swept), the
    motion after the transient, started from the final state at the previous value.

    ``amplitude``: max |x_i| over the recorded part, per value and state; ``section``: the section
    points per value; ``impact_velocity``: per surface, the entering velocities per value;
    ``motions``: :class:`contin.classify.Motion` per value; ``status``: the run's status per
    value."""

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
    :func:`contin.interrupt.stop_requested` (SIGINT/SIGTERM under the CLI): on a request it returns
    the values done so far with ``interrupted = True``.  ``on_value(i, value, motion)`` (progress
    displays): called after each value is done, ``i`` 0-based in the sweep's order, ``motion`` its
    :class:`contin.classify.Motion` (classified as by :func:`classify`, so a planar motion is never
    chaotic or quasi-periodic).  An ``on_progress`` in ``simulate_kw`` goes to each
    :func:`simulate`; a value it interrupts is kept (status ``"interrupted"``) and the sweep stops
    there."""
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
    state = None if x0 is None else initial_state(checked, x0)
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
    (values × states), attributes ``motions`` (JSON list of
    :meth:`contin.classify.Motion.to_dict`), ``status`` (JSON list, per value) and ``interrupted``,
    and groups ``section/<i>`` (points × states), ``impact_velocity/<surface>/<i>``,
    ``impact_side/<surface>/<i>`` (per value ``i``, 5 digits); ``coexistence`` (bool per value of
    the first run) when both directions ran."""
    from .io import atomic_h5

    runs = dict(runs)
    if not runs:
        raise InputError("save_sweeps: no sweep to write")
    n = problem.n

    def fill(h):
        write_header(h, "sweep", SWEEP_FORMAT, problem)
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
        names = read_state_names(h, path)
        ns = len(names)
        params = json_attr(h, "params", path)
        if not isinstance(params, dict):
            raise InputError(f"{path}: damaged contin file (attribute 'params' is not a dict)")
        out = {"problem": str_attr(h, "problem", path), "problem_identity": read_identity(h, path),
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
