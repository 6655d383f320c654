"""Where a branch of cycles starts: at a Hopf point, by switching at a period doubling (PD) or a
branch point of cycles (BPC), from a user's orbit (an initial state and period, or a simulation
that settled on a cycle), or where an interrupted branch stopped (resume). Each start makes the
first point of a :class:`~contin.curves.cycle.CycleCurve`; :func:`_follow` runs it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .. import continuation as cont
from .._x64 import require_x64
from ..branch import Branch, SpecialPoint
from ..resume import joined, recorder, resumable, resumed_settings
from ..errors import InputError, NumericalError
from ..io import RunOutput
from ..orbits import OrbitMethod, Shooting, method_from_settings
from ..problem import Problem, load_problem
from .base import checked_request, finite_number
from .cycle import CycleCurve, build_branch, hopf_type_from_branch
from .detect import check_events


def _method(method, shooting) -> OrbitMethod:
    """The orbit method: ``method=`` (an OrbitMethod), or the older ``shooting=`` (same thing)."""
    if method is not None and shooting is not None:
        raise InputError("give the orbit method once: method=... (shooting= is its older name)")
    method = method if method is not None else shooting
    if method is None:
        return None  # cycles() picks: the branch's own method at PD/BPC, else Shooting()
    if not isinstance(method, OrbitMethod):
        raise InputError(f"method must be an orbit method such as contin.Shooting(...), not "
                         f"{type(method).__name__}")
    return method


def _dJ_along_branch(problem: Problem):
    """Compiled ``(x*, pvec, e_k, A, V) -> (dJ/dp) v`` for the rows ``v`` of ``V``: the
    derivative of the Jacobian along the equilibrium branch, ``x_p = −A⁻¹ f_p`` (one compiled
    call; evaluated op by op it cost a tenth of a second per branch)."""
    def build():
        f = problem.f

        def dJ(x, pv, e, A, V):
            xp = -jnp.linalg.solve(A, jax.jvp(lambda p: f(x, p), (pv,), (e,))[1])

            def one(v):
                g = lambda y, p: jax.jvp(lambda z: f(z, p), (y,), (v,))[1]
                return jax.jvp(g, (x, pv), (xp, e))[1]

            return jax.vmap(one)(V)

        return jax.jit(dJ)

    return problem.cached("hopf_start_dJ", build)


def _hopf_start(problem: Problem, sp: SpecialPoint, k: int, method: OrbitMethod):
    """Predictor and constraint direction of the first orbit near a Hopf point.

    The orbit is ``x(t) ≈ x* + 2ε Re(q e^{iωt})`` with the parameter shifted by
    ``δ = −Re(c1) ε² / Re λ'(p)`` (the normal form ``ż = (λ(p) + c1|z|²) z``, ``|z| = ε``). The
    first correction keeps the orbit's component along ``Re q`` fixed, so Newton cannot slide back
    onto the equilibrium.
    """
    fns = method.compiled(problem, "dense")
    pvec = problem.param_vector()
    x_star = np.asarray(sp.x, float)
    A = np.asarray(fns["jac"](jnp.asarray(x_star), jnp.asarray(pvec)))
    lam, V = np.linalg.eig(A)
    omega_saved = sp.data.get("omega")
    target = 1j * (omega_saved if omega_saved else np.max(np.abs(lam.imag)))
    i = int(np.argmin(np.abs(lam - target)))
    omega = float(abs(lam[i].imag))
    scale = max(1.0, float(np.max(np.abs(lam))))
    if omega <= 1e-8 * scale:
        raise InputError(f"{sp.label}: the Hopf frequency is ω = {omega:.3g} ≈ 0 (a "
                         "Bogdanov–Takens point?): no periodic orbit to start from it")
    q = V[:, i] / np.linalg.norm(V[:, i])
    if lam[i].imag < 0:
        q = np.conj(q)
    # transversality Re λ'(p) = Re <p, (dJ/dp) q> along the equilibrium branch (autodiff)
    _, Pv = np.linalg.eig(A.T)
    pl = Pv[:, int(np.argmin(np.abs(np.linalg.eigvals(A.T) - (-1j * omega))))]
    pl = pl / np.conj(np.vdot(pl, q))
    e_k = np.zeros_like(pvec)
    e_k[k] = 1.0
    dJ = np.asarray(_dJ_along_branch(problem)(jnp.asarray(x_star), jnp.asarray(pvec),
                                              jnp.asarray(e_k), jnp.asarray(A),
                                              jnp.asarray(np.stack([q.real, q.imag]))))
    dq = dJ[0] + 1j * dJ[1]
    alpha = float(np.vdot(pl, dq).real)
    c1 = sp.data.get("c1")
    re_c1 = float(c1[0]) if c1 else None
    p_h = float(pvec[k])
    qmax = float(np.max(np.abs(q)))
    if method.initial_amplitude is not None:
        eps = method.initial_amplitude / (2 * qmax)
    elif re_c1 and alpha and re_c1 * alpha != 0:
        delta = method.hopf_shift * max(abs(p_h), 1e-2)
        eps = math.sqrt(delta * abs(alpha / re_c1))
        # near a degenerate (l1 ≈ 0) Hopf point this grows without bound: keep the first orbit
        # below a tenth of the state's size (at least 0.1 units)
        eps = min(eps, 0.1 * max(1.0, float(np.max(np.abs(x_star)))) / (2 * qmax))
    else:
        eps = 1e-3 * max(1.0, float(np.max(np.abs(x_star)))) / (2 * qmax)
    shift = -re_c1 * eps**2 / alpha if (re_c1 is not None and alpha) else 0.0
    T = 2 * math.pi / omega
    y, direction = method.hopf_guess(x_star, q, eps, T)
    u_pred = np.concatenate([y, [p_h + shift]])
    t0 = np.append(direction, 0.0)
    t0 /= np.linalg.norm(t0)
    info = {"omega": omega, "transversality": alpha, "epsilon": eps, "parameter_shift": shift}
    return u_pred, t0, x_star + 2 * eps * q.real, T, info
def cycles(start: SpecialPoint, stop: float, settings=None, *, param: str | None = None,
           method: OrbitMethod | None = None, shooting: OrbitMethod | None = None,
           problem=None, store_orbits: int = 0, on_point=None, output: str | None = None,
           checkpoint_seconds: float = 2.0, window: tuple | None = None,
           resume: "Branch | str | None" = None, events: dict | None = None) -> Branch:
    """Continue periodic orbits from a Hopf point (``H``) of an equilibrium branch, or switch
    branches at a period doubling (``PD``: onto the doubled orbit) or a branch point of cycles
    (``BPC``) of a cycle branch.

    Parameters
    ----------
    start : the special point (``eq.special("H", 1)``, ``contin.load(f).point("PD1")``).
    stop : the parameter value where the branch ends.
    settings : continuation :class:`Settings`.
    param : the continued parameter (default: the one of the branch the point is on).
    method : the orbit method, e.g. ``contin.Shooting(segments=4, steps=800)`` (default: at a
        PD or BPC the method of the branch the point is on, doubled at PD; at H ``Shooting()``);
        ``shooting=`` is its older name.
    store_orbits : keep the full trajectories of this many orbits along the branch (evenly
        spaced, special points included) in ``branch.orbits``.
    window : ``(lo, hi)``: the branch also ends where the parameter leaves this interval
        (default: the start-stop interval widened by its length on both sides).
    output : the branch file ``NAME.h5`` (``NAME.partial.h5`` while running or interrupted;
        see :func:`contin.equilibria`).
    resume : a cycle branch (or its file) whose run was interrupted, failed or hit max_steps:
        continue from its last orbit with its orbit method, settings and window (``start``
        may then be None).
    events : user events ``{NAME: g}``, ``g(c, p) -> float`` with ``c.T`` the period, ``c.amplitude``
        the max ``|x_i|`` per state, ``c.x0`` the cycle's point on the problem's section, and
        ``p`` the parameter values by name (see :func:`contin.equilibria`).

    Returns a :class:`Branch` of kind ``"cycles"`` with ``period``, ``multipliers``,
    ``amplitude`` (max ``|x_i|`` over the orbit, per state), ``trivial_error`` per point.
    """
    require_x64()
    events = check_events(events)
    method = _method(method, shooting)
    if resume is not None:
        return _resume_cycles(resume, stop, settings, problem=problem, store_orbits=store_orbits,
                              on_point=on_point, output=output,
                              checkpoint_seconds=checkpoint_seconds, events=events)
    if store_orbits < 0:
        raise InputError(f"store_orbits must be >= 0, got {store_orbits}")
    if not isinstance(start, SpecialPoint):
        raise InputError("cycles: start must be a special point (H of an equilibrium branch, "
                         "PD or BPC of a cycle branch); to start from an orbit of your own use "
                         "contin.cycles_from_orbit")
    if start.type not in ("H", "PD", "BPC"):
        raise InputError(f"cannot start periodic orbits from {start.label} (type "
                         f"{start.type}); start from an H (Hopf) point of an equilibrium "
                         "branch, or a PD or BPC point of a cycle branch")
    if start.type == "H" and start.branch_kind != "equilibria":
        raise InputError(f"{start.label} is not on an equilibrium branch")
    if start.type in ("PD", "BPC") and start.branch_kind != "cycles":
        raise InputError(f"{start.label} is not on a cycle branch")
    if method is None:
        # switching at PD or BPC keeps the orbit method (and its discretisation) of the branch
        # the point was found on; from a Hopf point the default
        branch = getattr(start, "_branch", None)
        method = (method_from_settings(branch.settings)
                  if start.type in ("PD", "BPC") and branch is not None else Shooting())
    problem = problem if problem is not None else start.resolved_problem()
    if problem is None:
        raise InputError(f"{start.label}: the problem it belongs to is unknown; pass problem=")
    req = checked_request(problem, param or start.param, stop, at=start.params,
                          settings=settings)
    with (RunOutput(output, checkpoint_seconds) if output else contextlib.nullcontext()) as out:
        return _from_start(start, req, method, window, store_orbits, on_point, out, events)


def _from_start(start, req, method, window, store_orbits, on_point, out, events):
    """The first orbit of a cycle branch from its special point, then the run."""
    problem, param, k, stop, p0 = req.problem, req.param, req.k, req.stop, req.start_value
    n = problem.n
    settings = req.settings.resolved(abs(stop - p0))
    pvec = problem.param_vector()
    ignore: tuple = ()
    start_info: dict = {}

    if start.type == "H":
        u_pred, t0, xr, T0, start_info = _hopf_start(problem, start, k, method)
        reason = f"Hopf point {start.label}"
    else:
        fns = method.compiled(problem, method.linear_for(method.size(n) + 1))
        T_old = float(start.data["period"])
        u_old = np.append(method.unknowns(fns, start.x, T_old, pvec, n), p0)
        xr, T0 = np.asarray(start.x, float), T_old
        reason = f"branch switch at {start.label}"
    curve = CycleCurve(problem, k, method, xr, T0, events)
    correct = cont.Corrector(curve.fns["correct"], curve, settings)

    if start.type == "H":
        first = correct(u_pred, t0, 0.0)
        if first is None:
            raise NumericalError(
                f"Newton's method did not converge on the first orbit near {start.label} "
                f"({param}={p0:.10g}, amplitude {2 * start_info['epsilon']:.3g}); try a smaller "
                "or larger --initial-amplitude, more --steps per period, or more --segments (in "
                "Python Shooting(initial_amplitude=..., steps=..., segments=...))")
        first.info = curve.describe(first)
        ptp = float(np.max(first.info["extent"][1] - first.info["extent"][0]))
        if ptp < 1e-3 * start_info["epsilon"]:
            raise NumericalError(f"the first orbit near {start.label} collapsed onto the "
                                 "equilibrium; try a larger --initial-amplitude "
                                 "(Shooting(initial_amplitude=...))")
        curve.accept(first)
        if (first.u[-1] - p0) * (stop - p0) < 0:
            warnings.warn(f"the cycles from {start.label} start on the side {param} "
                          f"{'>' if first.u[-1] > p0 else '<'} {p0:.6g}, away from the stop value "
                          f"{stop:g}: the branch reaches it only if it turns at a fold of cycles "
                          "inside the window", RuntimeWarning, stacklevel=3)
    elif start.type == "PD":
        if curve.linear != "dense":
            raise InputError("switching at PD needs the dense path (Shooting(linear='dense') "
                             "or Collocation(linear='dense'))")
        pt = correct(u_old, np.eye(u_old.size)[-1], 0.0)
        if pt is None:
            raise NumericalError(f"Newton's method did not converge at {start.label}")
        lam, V = np.linalg.eig(method.monodromy(pt.J, n))
        w = np.real(V[:, int(np.argmin(np.abs(lam + 1.0)))])
        w /= np.linalg.norm(w)
        extent = curve.describe(pt)["extent"]
        eps = method.initial_amplitude or 1e-2 * float(np.max(extent[1] - extent[0]))
        # the doubled orbit: twice the period, pushed along the critical eigenvector
        method = method.doubled()
        curve = CycleCurve(problem, k, method, xr, 2 * T_old, events)
        correct = cont.Corrector(curve.fns["correct"], curve, settings)
        y2 = method.unknowns(curve.fns, start.x, 2 * T_old, pvec, n)
        push = method.push(w, n)
        u_pred = np.append(y2 + eps * push, p0)
        t0 = np.append(push, 0.0)
        t0 /= np.linalg.norm(t0)
        first = correct(u_pred, t0, 0.0)
        if first is None:
            raise NumericalError(f"Newton's method did not converge on the period-doubled orbit "
                                 f"at {start.label}; try another --initial-amplitude "
                                 "(Shooting(initial_amplitude=...))")
        first.info = curve.describe(first)
        curve.accept(first)
        ignore = ("PD",)
    else:  # BPC
        if curve.linear != "dense":
            raise InputError("switching at BPC needs the dense path (Shooting(linear='dense') "
                             "or Collocation(linear='dense'))")
        t_old = start.tangent if start.tangent is not None and start.tangent.size == u_old.size \
            else None
        first = cont.branch_switch(curve.fns["Bu"], curve.args, correct, u_old, t_old, start.label)
        if abs(first.t[-1]) > 1e-6:
            first.t = first.t * np.sign(first.t[-1]) * (1 if stop > p0 else -1)
        else:
            # a pitchfork of cycles: the largest state component of the tangent is positive for
            # direction +1 (the default), negative for -1
            big = first.t[np.argmax(np.abs(first.t[: curve.n_state]))]
            first.t = first.t * np.sign(big) * (settings.direction or 1)
        ignore = ("BPC", "LPC")

    span = abs(stop - p0)
    if window is None:
        window = (min(p0, stop) - settings.span_factor * span,
                  max(p0, stop) + settings.span_factor * span)
    branch = _follow(curve, first, correct, stop, window, ignore, reason, settings, start_info,
                     store_orbits, on_point, out)
    if start.type == "H":
        hopf_type_from_branch(branch, p0, start_info.get("transversality", 0.0), start)
    if out is not None:
        branch.file = out.finish(branch.save, branch.status == "interrupted")
    return branch


def cycles_from_orbit(problem, x0, period: float, param: str, stop: float, settings=None, *,
                      params: dict | None = None, method: OrbitMethod | None = None,
                      store_orbits: int = 0, on_point=None, output: str | None = None,
                      checkpoint_seconds: float = 2.0, window: tuple | None = None,
                      events: dict | None = None, reason: str | None = None) -> Branch:
    """Continue periodic orbits from an orbit of your own: an initial state ``x0`` on it and its
    ``period`` (time units) at the parameters ``params`` (the problem's defaults otherwise).

    Newton's method first corrects the guess onto a periodic orbit at the start value of
    ``param`` (the parameter held fixed); it must converge, else a clear error says how far the
    guess was from closing. A simulation that settled on a cycle gives such a guess:
    :func:`contin.classify.periodic_orbit` (CLI: ``contin po traj.h5 --param v --stop ...``).
    The other arguments are those of :func:`cycles`. Returns a :class:`Branch` of kind
    ``"cycles"``.
    """
    require_x64()
    events = check_events(events)
    method = _method(method, None) or Shooting()
    if store_orbits < 0:
        raise InputError(f"store_orbits must be >= 0, got {store_orbits}")
    req = checked_request(problem, param, stop, params=params, settings=settings)
    problem, k, p0 = req.problem, req.k, req.start_value
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.shape != (problem.n,) or not np.all(np.isfinite(x0)):
        raise InputError(f"the orbit's initial state must be {problem.n} finite numbers "
                         f"({', '.join(problem.state_names)}), got {x0.tolist()}")
    period = finite_number(period, "the period")
    if not period > 0:
        raise InputError(f"the period must be a positive number (time units), got {period}")
    n = problem.n
    settings = req.settings.resolved(abs(req.stop - p0))
    curve = CycleCurve(problem, k, method, x0, period, events)
    pvec = problem.param_vector()
    y = method.unknowns(curve.fns, x0, period, pvec, n)
    gap = float(np.max(np.abs(np.asarray(curve.fns["orbit"](
        jnp.asarray(x0), period, jnp.asarray(pvec)))[-1] - x0)))
    correct = cont.Corrector(curve.fns["correct"], curve, settings)
    e_p = np.zeros(y.size + 1)
    e_p[-1] = 1.0
    first = correct(np.append(y, p0), e_p, 0.0)   # bordered with e_p: the parameter held fixed
    if first is None:
        raise NumericalError(
            f"Newton's method did not converge onto a periodic orbit from the given state and "
            f"period T={period:.6g} at {param}={p0:.10g} (the guess misses closing by "
            f"|x(T) - x0| = {gap:.3g}); give a state on the cycle and its period more closely "
            "(e.g. from a longer simulation), or start from a Hopf point")
    first.info = curve.describe(first)
    ptp = float(np.max(first.info["extent"][1] - first.info["extent"][0]))
    if ptp < 1e-9 * max(1.0, float(np.max(np.abs(x0)))):
        raise NumericalError(f"Newton's method converged onto an equilibrium, not a cycle, from "
                             f"the given state and period at {param}={p0:.10g}: give a state on "
                             "the cycle")
    # the tangent's sense: Settings(direction=...), else towards the stop value
    sense = settings.direction if settings.direction is not None else (1 if req.stop > p0 else -1)
    first.t = first.t * (1 if sense * first.t[-1] >= 0 else -1)
    curve.accept(first)
    curve.period0 = float(first.info["period"])
    span = abs(req.stop - p0)
    if window is None:
        window = (min(p0, req.stop) - settings.span_factor * span,
                  max(p0, req.stop) + settings.span_factor * span)
    start_info = {"initial_gap": gap, "guess_period": period}
    reason = reason or (f"a given orbit (period {first.info['period']:.6g} after Newton, "
                        f"{period:.6g} guessed)")
    with (RunOutput(output, checkpoint_seconds) if output else contextlib.nullcontext()) as out:
        branch = _follow(curve, first, correct, req.stop, window, (), reason, settings, start_info,
                         store_orbits, on_point, out)
        if out is not None:
            branch.file = out.finish(branch.save, branch.status == "interrupted")
        return branch


def _follow(curve, first, correct, stop, window, ignore, reason, settings, start_info,
            store_orbits, on_point, out, old: Branch | None = None) -> Branch:
    """Run the engine from ``first``: checkpoints to ``out``'s partial file, the branch built
    (joined to ``old`` when resuming), the window recorded for a resume. Where the orbit method
    needs a new layout of its unknowns (collocation on switching surfaces, after a GR point:
    :meth:`OrbitMethod.relaid`) the run ends there and the branch goes on from the same orbit on
    the new layout, the parts joined into one branch."""
    problem, param = curve.problem, curve.param_name
    window, bounds = problem.param_window(param, tuple(window))
    nxt = curve.relayout(first)
    if nxt is not None:     # the first orbit already crosses surfaces its layout does not hold
        curve, correct, first = _relaid(curve, first, nxt, settings, ignore)
    branch = old
    while True:
        def built(pts, hits, status, message, stats, orbits, curve=curve):
            b = build_branch(pts, hits, status, message, reason, stats, curve, orbits,
                             settings=settings, start_info=start_info)
            b.settings["window"] = list(window)
            return b

        on_pt, on_hit = recorder(out, branch, lambda pts, hits, built=built: built(
            pts, hits, "interrupted", "partial branch (still running)", {}, 0), on_point)
        left = settings.max_steps - (len(branch) - 1 if branch is not None else 0)
        run_settings = dataclasses.replace(settings, max_steps=max(left, 2))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            result = cont.run(curve, first, correct, run_settings, stop, window,
                              ignore_at_start=ignore, on_point=on_pt, on_hit=on_hit,
                              first_ds=float(branch.step_size[-1]) if branch is not None
                              else None, bounds=bounds)
        part = built(result.points, result.hits, result.status, result.message, result.stats,
                     store_orbits)
        branch = part if branch is None else joined(branch, part)
        if curve.pending is None:
            break
        nxt = curve.pending
        curve, correct, first = _relaid(curve, result.points[-1], nxt, settings, ())
        ignore = ()
    worst = float(np.max(branch.trivial_error))
    if worst > 1e-5:
        warnings.warn(f"the trivial Floquet multiplier is up to {worst:.2e} away from 1 on this "
                      f"branch: the multipliers are inaccurate ({curve.method.refine_hint})",
                      RuntimeWarning, stacklevel=4)
    return branch


def _relaid(curve, pt, nxt, settings, ignore):
    """The cycle curve on the new layout ``nxt = (method, origin)``, its corrector, and the
    orbit ``pt`` carried onto it and re-converged (tangent by central differences of the map,
    oriented as the old one)."""
    method, origin = nxt
    old = curve.method
    n = curve.n
    pvec = curve.pvec_at(pt.u)
    carry = lambda u: method.carried(old, u, origin, curve.fns, pvec, n)
    u_new = carry(pt.u)
    eps = 1e-6
    t_new = (carry(pt.u + eps * pt.t) - carry(pt.u - eps * pt.t)) / (2 * eps)
    t_new /= np.linalg.norm(t_new)
    new = CycleCurve(curve.problem, curve.k, method, method.start_point(u_new[:-1], n),
                     curve.period0, curve.events, y_ref=u_new[:-1])
    new.ptp_max, new._collapse = curve.ptp_max, curve._collapse
    correct = cont.Corrector(new.fns["correct"], new, settings)
    first = correct(u_new, t_new, 0.0)
    if first is None:
        raise NumericalError(
            f"collocation: Newton's method did not converge on the new layout of the mesh at "
            f"{curve.param_name}={pt.u[-1]:.10g}, where the orbit's crossings of the switching "
            f"surfaces changed; try more intervals ({old.refine_hint}) or Shooting")
    # the sense of travel: the period's and the parameter's parts of the tangent mean the same
    # on both layouts (a map that is not smooth at this orbit could turn the carried tangent)
    sense = (old.period(pt.t[:-1], n) * method.period(first.t[:-1], n)
             + float(pt.t[-1]) * float(first.t[-1]))
    if sense < 0:
        first.t = -first.t
    first.info = new.describe(first)
    new.accept(first)
    return new, correct, first


def _resume_cycles(resume, stop, settings, *, problem, store_orbits, on_point, output,
                   checkpoint_seconds, events) -> Branch:
    """Continue an interrupted or unfinished cycle branch from its last orbit."""
    if isinstance(resume, Branch):
        old = resume
        problem = load_problem(problem) if problem is not None else old.problem
    else:
        from ..branch import load
        from ..resume import resume_source

        old = load(resume_source(resume), problem=problem)
        problem = old.problem
    old = resumable(old, "cycles", problem.name, old.param)
    param = old.param
    at = {k: v for k, v in old.params.items() if k != param}
    at[param] = float(old.values[-1])
    req = checked_request(problem, param, stop, at=at, allow_same=True)
    problem, stop = req.problem, req.stop
    settings = resumed_settings(old, settings)
    method = method_from_settings(old.settings)
    window = tuple(old.settings.get("window") or (min(old.values.min(), stop),
                                                  max(old.values.max(), stop)))
    window = (min(window[0], stop), max(window[1], stop))
    ep = old.special_points[0]
    reason = ep.data.get("reason", "resumed")
    start_info = {k: v for k, v in ep.data.items()
                  if k in ("omega", "transversality", "epsilon", "parameter_shift")}
    with (RunOutput(output, checkpoint_seconds, resuming=True) if output
          else contextlib.nullcontext()) as out:
        # the last orbit's unknowns (a branch whose layout changed holds rows padded with NaN)
        m = method.size(problem.n) + 1
        u_last = np.asarray(old.u[-1], float)[:m]
        t_last = np.asarray(old.tangent[-1], float)[:m]
        curve = CycleCurve(problem, req.k, method, np.asarray(old.x[-1], float),
                           float(old.period[0]), events, y_ref=u_last[:-1])
        correct = cont.Corrector(curve.fns["correct"], curve, settings)
        first = correct(u_last, t_last, 0.0)
        if first is None:
            raise NumericalError("cannot resume: Newton's method does not converge on the last "
                                 "orbit of the saved branch")
        first.info = curve.describe(first)
        curve.accept(first)
        if (stop - float(old.values[-1])) * first.t[-1] < 0 and abs(first.t[-1]) > 1e-12:
            warnings.warn(f"the saved branch was heading away from the stop value {stop:g}",
                          RuntimeWarning, stacklevel=3)
        branch = _follow(curve, first, correct, stop, window, (), reason, settings, start_info,
                         store_orbits, on_point, out, old=old)
        branch.special_points[0].data.update(ep.data)
        if out is not None:
            branch.file = out.finish(branch.save, branch.status == "interrupted")
        return branch
