"""Generic pseudo-arclength continuation (Keller) of a curve ``F(u) = 0``, ``u`` in R^(N+1).

The engine knows nothing about equilibria or cycles. A curve supplies

(the :class:`contin.curves.base.Curve` protocol)

* ``residual(u, args)``: a pure JAX function ``R^(N+1) -> R^N``; ``args`` is a pytree of arrays
  (parameter values, indices) that is *traced*, so one compiled corrector serves every parameter
  value, every continued parameter and every tolerance;
* ``describe(point)``: host-side data per point (eigenvalues, stability, ...);
* ``test_functions``: :class:`TestFunction` objects whose sign changes mark special points; each
  can ``confirm`` a located zero (and compute its normal-form data) or reject it;
* ``param_index``: the component of ``u`` that is the continued parameter.

One step is one call of a compiled function (predictor already applied): Newton's method on the
bordered system ``[F(u); t.(u - u_pred)] = 0`` followed by the new tangent from
``[F_u; t] tau = e_(N+1)``. Step size adapts to the Newton iteration count; rejected steps shrink
the step; below ``ds_min`` the branch ends with an ``EP`` whose reason says why. Zeros of test
functions are located by the Illinois (modified regula falsi) method in the arclength of the step,
each trial point corrected back onto the curve with the same compiled function.
"""

from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InputError
from .settings import Settings  # noqa: F401  (re-exported: contin.continuation.Settings)
from .status import Status

#: how often each compiled function was traced (compiled); tests assert a step never recompiles
trace_counts: collections.Counter = collections.Counter()


@dataclass
class Point:
    """A converged point of a curve: ``u``, its unit tangent ``t``, the Jacobian ``J = F_u``."""

    u: np.ndarray
    t: np.ndarray
    J: np.ndarray
    newton_iterations: int
    residual_norm: float
    ds: float
    info: dict = field(default_factory=dict)


@dataclass
class TestFunction:
    """A scalar function of a point whose sign change marks a special point of type ``name``.

    ``confirm(point)`` returns ``(data, converged)`` for a genuine special point or ``None`` to
    reject the zero (e.g. a neutral saddle for the Hopf test function).
    """

    __test__ = False  # not a pytest test class

    name: str
    value: Callable[[Point], float]
    confirm: Callable[[Point], "tuple[dict, bool] | None"] | None = None
    #: optional ``crossed(p0, p1) -> bool``: skip localisation when a sign change between two
    #: points cannot be this special point (e.g. no complex pair crossed: a neutral saddle)
    crossed: Callable[[Point, Point], bool] | None = None


@dataclass
class Hit:
    """A located special point: its type, point, data and whether localisation converged."""

    type: str
    point: Point
    data: dict
    converged: bool




@dataclass
class Run:
    """What the engine returns: points along the curve, special points (by point index), status."""

    points: list
    hits: list          # (index into points, Hit)
    status: Status

    message: str
    seconds: float
    stats: dict


def make_corrector(residual: Callable, label: str, linear: str = "dense", *,
                   krylov_rtol: float = 1e-11, krylov_max_steps: int = 20,
                   krylov_restart: int = 60) -> Callable:
    """Compile Newton's method on the bordered system plus the new tangent, for one residual.

    ``linear="dense"`` forms ``F_u`` by ``jax.jacfwd`` and solves by LU; ``linear="gmres"`` is
    matrix-free (lineax GMRES on JVPs, :mod:`contin.linalg`). Returns ``correct(u_pred, t, args,
    tol, max_iter)``, one packed vector ``[u, tau, vec(F_u) (dense only), iterations, converged,
    residual_norm, linear_residual]`` (one transfer per step; unpacked by :class:`Corrector`).
    ``tol`` and ``max_iter`` are traced: changing them never recompiles.
    """
    if linear not in ("dense", "gmres"):
        raise InputError(f"linear solver must be 'dense' or 'gmres', not {linear!r}")
    if linear == "gmres":
        from . import linalg  # lineax (and equinox): 0.4 s of import, only for matrix-free work
    # F and F_u from one trace of the residual (jacfwd's aux output is the primal value): the
    # dense corrector traces the residual twice (loop body, final point), not five times
    value_and_jac = jax.jacfwd(lambda u, args: (residual(u, args),) * 2, has_aux=True)

    def linearised(u, args):
        """``(F(u), F_u(u))``; ``F_u`` is None on the matrix-free path."""
        if linear == "dense":
            J, F = value_and_jac(u, args)
            return F, J
        return residual(u, args), None

    def solve(u, args, t, g, J):
        if linear == "dense":
            return jnp.linalg.solve(jnp.vstack([J, t[None, :]]), g), jnp.asarray(0.0)
        op = linalg.bordered_operator(residual, u, args, t)
        x, res, _ = linalg.gmres_solve(op, g, krylov_rtol, krylov_max_steps, krylov_restart)
        return x, res

    def newton(u_pred, t, args, tol, max_iter):
        """Matrix-free: Newton's loop, then ``F`` and the tangent at the converged point."""

        def cond(state):
            u, it, done, ok, lres = state
            return (~done) & ok & (it < max_iter)

        def body(state):
            u, it, done, ok, lres = state
            F, J = linearised(u, args)
            g = jnp.concatenate([F, (t @ (u - u_pred))[None]])
            du, res = solve(u, args, t, g, J)
            u_new = u - du
            finite = jnp.all(jnp.isfinite(u_new))
            small = jnp.max(jnp.abs(du)) <= tol * (1.0 + jnp.max(jnp.abs(u_new)))
            return u_new, it + 1, small & finite, finite, jnp.maximum(lres, res)

        u, it, done, ok, lres = jax.lax.while_loop(
            cond, body, (u_pred, jnp.asarray(0), jnp.asarray(False), jnp.asarray(True),
                         jnp.asarray(0.0)))
        F, J = linearised(u, args)
        e = jnp.zeros_like(u).at[-1].set(1.0)
        tau, res = solve(u, args, t, e, J)
        tau = tau / jnp.linalg.norm(tau)
        tau = jnp.where(tau @ t < 0, -tau, tau)
        fnorm = jnp.where(jnp.all(jnp.isfinite(F)), jnp.max(jnp.abs(F)), jnp.inf)
        return u, it, done, ok, jnp.maximum(lres, res), fnorm, J, tau

    def newton_dense(u_pred, t, args, tol, max_iter):
        """Dense: the tangent and ``F_u`` at the converged point come from one more pass of the
        same loop (one LU, two right-hand sides), not from code after it: XLA on the CPU runs
        the Jacobian after a while loop 3-5 times slower than inside it (benchmarks)."""
        e = jnp.zeros_like(u_pred).at[-1].set(1.0)

        def body(state):
            u, it, done, ok, _, _, _, _ = state
            F, J = linearised(u, args)
            g = jnp.concatenate([F, (t @ (u - u_pred))[None]])
            X = jnp.linalg.solve(jnp.vstack([J, t[None, :]]), jnp.stack([g, e], axis=1))
            last = done | ~ok | (it >= max_iter)  # this pass only evaluates F, F_u, the tangent
            du = X[:, 0]
            u_new = jnp.where(last, u, u - du)
            finite = jnp.all(jnp.isfinite(u_new))
            small = jnp.max(jnp.abs(du)) <= tol * (1.0 + jnp.max(jnp.abs(u_new)))
            # F's size and finiteness are taken here too: any use of the loop's outputs after it
            # but the plain copy out is slow on the CPU
            fnorm = jnp.where(jnp.all(jnp.isfinite(F)), jnp.max(jnp.abs(F)), jnp.inf)
            tau = X[:, 1] / jnp.linalg.norm(X[:, 1])
            tau = jnp.where(tau @ t < 0, -tau, tau)
            return (u_new, jnp.where(last, it, it + 1), jnp.where(last, done, small & finite),
                    jnp.where(last, ok, finite), last, fnorm, J, tau)

        m = u_pred.size
        u, it, done, ok, _, fnorm, J, tau = jax.lax.while_loop(
            lambda state: ~state[4], body,
            (u_pred, jnp.asarray(0), jnp.asarray(False), jnp.asarray(True), jnp.asarray(False),
             jnp.asarray(0.0, u_pred.dtype), jnp.zeros((m - 1, m), u_pred.dtype), e))
        return u, it, done, ok, jnp.asarray(0.0), fnorm, J, tau

    def correct(u_pred, t, args, tol, max_iter):
        trace_counts[label] += 1
        u, it, done, ok, lres, fnorm, J, tau = (newton_dense if linear == "dense" else newton)(
            u_pred, t, args, tol, max_iter)
        converged = done & ok & jnp.isfinite(fnorm) & jnp.all(jnp.isfinite(tau)) & (lres < 1e-6)
        parts = [u, tau]
        if linear == "dense":
            parts.append(J.ravel())
        parts.append(jnp.stack([it.astype(u.dtype), converged.astype(u.dtype), fnorm, lres]))
        return jnp.concatenate(parts)

    compiled = jax.jit(correct)
    compiled.dense = linear == "dense"
    return compiled


class Corrector:
    """Host-side wrapper of a compiled corrector: numpy in, :class:`Point` out.

    ``holder.args`` is read at every call, so a curve may update its traced arguments between
    steps (e.g. the phase condition of periodic orbits) without recompiling.
    """

    def __init__(self, compiled: Callable, holder: Any, settings: Settings):
        self.compiled = compiled
        self.holder = holder
        self.dense = getattr(compiled, "dense", True)
        self.tol = jnp.asarray(settings.newton_tol)
        self.max_iter = jnp.asarray(settings.max_newton_iter)
        self.calls = 0
        self.last_linear_residual = 0.0

    def __call__(self, u_pred, t, ds: float = 0.0) -> "Point | None":
        self.calls += 1
        out = np.asarray(self.compiled(np.asarray(u_pred, dtype=float), np.asarray(t, dtype=float),
                                       self.holder.args, self.tol, self.max_iter))
        m = len(u_pred)
        it, ok, fnorm, lres = out[-4:]
        self.last_linear_residual = float(lres)
        if not ok:
            return None
        J = out[2 * m: 2 * m + (m - 1) * m].reshape(m - 1, m) if self.dense else None
        return Point(out[:m].copy(), out[m:2 * m].copy(), J, int(it), float(fnorm), ds)


def _locate(correct: Corrector, p0: Point, p1: Point, sigma1: float, test: TestFunction,
            describe: Callable, settings: Settings) -> "tuple[Point, bool]":
    """Zero of ``test.value`` between two points, by Illinois in the arclength from ``p0``."""
    lo, flo = 0.0, test.value(p0)
    hi, fhi = sigma1, test.value(p1)
    best, side = p1, 0
    tol = settings.locate_tol * max(sigma1, 1e-300)
    for _ in range(settings.max_locate_iter):
        c = (lo * fhi - hi * flo) / (fhi - flo)
        if not (lo < c < hi):
            c = 0.5 * (lo + hi)
        pc = correct(p0.u + c * p0.t, p0.t, c)
        for nudge in (1e-9, -1e-9, 1e-6, -1e-6):
            # exactly at a branch point the bordered matrix is singular (no tangent there):
            # step a hair aside
            if pc is not None:
                break
            c2 = c + nudge * (hi - lo)
            if lo < c2 < hi:
                c = c2
                pc = correct(p0.u + c * p0.t, p0.t, c)
        if pc is None:
            # the corrector fails right at a branch point (singular bordered system): accept the
            # best point when the bracket already pins the parameter to 1e-8 (relative)
            k = len(p0.u) - 1
            return best, bool((hi - lo) <= 1e-8 * max(1.0, abs(float(best.u[k]))))
        pc.info = describe(pc)
        fc = test.value(pc)
        best = pc
        if fc == 0.0:
            return pc, True
        if fc * fhi > 0:
            hi, fhi = c, fc
            if side == -1:
                flo *= 0.5
            side = -1
        else:
            lo, flo = c, fc
            if side == +1:
                fhi *= 0.5
            side = +1
        if hi - lo <= tol:
            return pc, True
    return best, False


def run(curve, start: Point, correct: Corrector, settings: Settings, stop: float,
        window: tuple[float, float], *, ignore_at_start: Sequence[str] = (),
        on_point: Callable | None = None, first_ds: float | None = None,
        on_hit: Callable | None = None, bounds: tuple = (None, None)) -> Run:
    """Follow ``curve`` (a :class:`contin.curves.base.Curve`) from ``start`` (whose tangent sets
    the direction) until ``stop``.

    ``stop`` is a value of ``u[curve.param_index]``; the branch also ends when it leaves
    ``window`` (a parameter interval; ``bounds`` = (lo, hi) say which of its edges are the
    parameter's domain, each None or the text of the bound), when ``max_steps`` is reached, when
    the state exceeds ``x_bound`` or becomes non-finite, when the corrector fails at ``ds_min``,
    or when an interrupt is requested (:mod:`contin.interrupt`). The status says which
    (:class:`contin.status.Status`). ``on_point(index, point)`` is called for every stored point (progress,
    files written as the branch grows), ``on_hit(index, hit)`` for every special point.
    """
    from .interrupt import stop_requested

    t_start = time.perf_counter()
    k = curve.param_index
    start.info = curve.describe(start)
    points = [start]
    hits: list = []
    tests = list(curve.test_functions) if settings.detect else []
    stop_test = TestFunction("EP", lambda pt: float(pt.u[k] - stop))
    values = {i: tf.value(start) for i, tf in enumerate(tests)}  # several tests may share a name
    ignore = set(ignore_at_start)
    ds = first_ds or settings.ds
    rejected = 0
    status = "max_steps"
    message = (f"reached the maximum number of steps (max_steps={settings.max_steps}); raise "
               "max_steps (--max-steps) to go on")
    if on_point:
        on_point(0, start)
    cur = start
    try:
        while len(points) < settings.max_steps:
            if stop_requested():
                status, message = "interrupted", "interrupted by a signal"
                break
            # --- one accepted step -----------------------------------------------------------
            # do not predict far beyond the window's edge (a parameter outside it may be
            # inadmissible, e.g. a speed <= 0): aim a hair past the edge instead
            tk = float(cur.t[k])
            if tk != 0.0:
                edge = window[1] if tk > 0 else window[0]
                reach = (edge - float(cur.u[k])) / tk
                if 0 < reach < ds:
                    ds = max(reach * (1 + 1e-3), settings.ds_min)
            while True:
                pred = cur.u + ds * cur.t
                new = correct(pred, cur.t, ds)
                if new is not None:
                    turn = math.acos(max(-1.0, min(1.0, float(new.t @ cur.t))))
                    # a corrected point far from its prediction has jumped to another curve
                    jump = float(np.linalg.norm(new.u - pred)) > settings.max_jump * ds
                    if turn <= settings.max_turn and not jump:
                        break
                rejected += 1
                ds *= settings.shrink
                if ds < settings.ds_min:
                    status = "newton_failed"
                    lres = correct.last_linear_residual
                    message = (
                        f"Newton's method failed at the minimum step ds_min={settings.ds_min:.3g} "
                        f"near {curve.param_name}={curve.shown(cur.u[k]):.10g}"
                        + (f" (GMRES relative residual {lres:.2e})" if not correct.dense else "")
                        + "; try a smaller --ds-min, a smaller --ds-max (Settings(ds_min=..., "
                        "ds_max=...)), or more Newton iterations (Settings(max_newton_iter=...))"
                    )
                    break
            if status == "newton_failed":
                break
            new.info = curve.describe(new)
            curve.accept(new)
            step = ds
            if new.newton_iterations <= settings.fast_newton_iter:
                ds = min(ds * settings.grow, settings.ds_max)
            elif new.newton_iterations >= settings.max_newton_iter - 1:
                ds = max(ds * settings.shrink, settings.ds_min)

            # --- special points in this step, in the order of their arclength -------------------
            found = []
            for i_tf, tf in enumerate(tests):
                v = tf.value(new)
                v0 = values[i_tf]
                values[i_tf] = v
                if tf.name in ignore or not (v0 * v < 0 or (v == 0.0 and v0 != 0.0)):
                    continue
                if tf.crossed is not None and not tf.crossed(cur, new):
                    continue
                pt, ok = _locate(correct, cur, new, step, tf, curve.describe, settings)
                verdict = tf.confirm(pt) if tf.confirm else ({}, True)
                if verdict is None:
                    continue
                data, conv = verdict
                found.append((float((pt.u - cur.u) @ cur.t), Hit(tf.name, pt, data, ok and conv)))
            ignore = set()
            finished = False
            s0, s1 = stop_test.value(cur), stop_test.value(new)
            if s1 == 0.0 or s0 * s1 < 0:
                if s1 != 0.0:
                    new, _ = _locate(correct, cur, new, step, stop_test, curve.describe, settings)
                pt = new
                found = [f for f in found if f[0] <= float((pt.u - cur.u) @ cur.t)]
                finished = True
                status = "completed"
                message = f"reached the stop value {curve.param_name}={curve.shown(stop):.10g}"
            elif not (window[0] <= new.u[k] <= window[1]):
                # end exactly on the window's edge; special points beyond it are dropped
                edge = window[0] if new.u[k] < window[0] else window[1]
                edge_test = TestFunction("EP", lambda pt, e=edge: float(pt.u[k] - e))
                if edge_test.value(cur) * edge_test.value(new) < 0:
                    new, _ = _locate(correct, cur, new, step, edge_test, curve.describe, settings)
                found = [f for f in found if f[0] <= float((new.u - cur.u) @ cur.t)]
                finished = True
                status, message = _window_end(curve, window, bounds, edge, new.u[k])
            for _, hit in sorted(found, key=lambda f: f[0]):
                points.append(hit.point)
                hits.append((len(points) - 1, hit))
                if on_hit:
                    on_hit(len(points) - 1, hit)
                if on_point:
                    on_point(len(points) - 1, hit.point)
            points.append(new)
            if on_point:
                on_point(len(points) - 1, new)
            cur = new
            if finished:
                break
            xmax = float(np.max(np.abs(new.u[: curve.n_state]))) if curve.n_state else 0.0
            if not math.isfinite(xmax) or xmax > settings.x_bound:
                status = "diverged"
                message = (("the state became non-finite at " if not math.isfinite(xmax) else
                            f"the branch left the state range |x| <= {settings.x_bound:.3g} "
                            "(it grows without bound) at ")
                           + f"{curve.param_name}={curve.shown(new.u[k]):.10g}"
                           + ("" if not math.isfinite(xmax) else
                              "; raise Settings(x_bound=...) if this is expected"))
                break
            end = curve.check(new)
            if end is not None:
                status, message = end
                break
            if not (window[0] <= new.u[k] <= window[1]):
                edge = window[0] if new.u[k] < window[0] else window[1]
                status, message = _window_end(curve, window, bounds, edge, new.u[k])
                break
    except KeyboardInterrupt:
        status, message = "interrupted", "interrupted by the user"
    seconds = time.perf_counter() - t_start
    stats = {"corrector_calls": correct.calls, "rejected_steps": rejected,
             "points": len(points), "seconds": seconds}
    return Run(points, hits, Status(status), message, seconds, stats)


def _window_end(curve, window, bounds, edge, value) -> tuple[str, str]:
    """The status and message of a branch that ended on an edge of its parameter window: the
    parameter's domain (``"bound"``) or the window asked for (``"left_window"``)."""
    side = 0 if edge == window[0] else 1
    where = f"{curve.param_name}={curve.shown(value):.10g}"
    if bounds[side]:
        return "bound", f"reached the edge of the domain of {bounds[side]} at {where}"
    return "left_window", (f"the branch left the parameter window [{curve.shown(window[0]):.6g}, "
                           f"{curve.shown(window[1]):.6g}] at {where}")


def branch_switch(Bu: Callable, args, correct: "Corrector", u_bp, t_old, label: str) -> Point:
    """The branch point re-converged, with the tangent of the *other* branch through it, from the
    algebraic branching equation.

    With ``F_u`` of rank N-1, ``φ1, φ2`` spanning its null space and ``ψ`` its left null vector,
    the tangents ``αφ1 + βφ2`` of the branches through the BP solve
    ``a11 α² + 2 a12 αβ + a22 β² = 0`` with ``a_ij = ψ·F_uu(φ_i, φ_j)`` (``Bu``: the batched
    second derivative of the residual, by nested ``jax.jvp``). The root that is not the known
    branch's tangent ``t_old`` starts the new branch. Needs the dense corrector.
    """
    from .errors import NumericalError

    u_bp = np.asarray(u_bp, dtype=float)
    t_old = np.asarray(t_old if t_old is not None else np.eye(u_bp.size)[-1], float)
    pt = correct(u_bp, t_old, 0.0)
    if pt is None:
        raise NumericalError(f"Newton's method did not converge at {label}; the saved point "
                             "is not a branch point of this problem with these parameters")
    U, s, Vt = np.linalg.svd(pt.J)
    phi = Vt[-2:]
    psi = U[:, -1]
    pairs_u = jnp.asarray(np.stack([phi[0], phi[0], phi[1]]))
    pairs_v = jnp.asarray(np.stack([phi[0], phi[1], phi[1]]))
    a11, a12, a22 = psi @ np.asarray(Bu(jnp.asarray(pt.u), args, pairs_u, pairs_v)).T
    mu, R = np.linalg.eigh(np.array([[a11, a12], [a12, a22]]))
    scale = float(np.max(np.abs(mu)))
    if scale > 1e-12 * max(1.0, float(np.max(np.abs(pt.J)))):
        if mu[0] * mu[1] > 1e-12 * scale * scale:
            raise NumericalError(f"{label} is not a simple branch point (the branching "
                                 "equation has no real roots): no second branch to switch to")
        lo, hi = math.sqrt(abs(mu[0])), math.sqrt(abs(mu[1]))
        # mu0 xi^2 + mu1 eta^2 = 0  =>  (xi, eta) = (sqrt|mu1|, +-sqrt|mu0|)
        tangents = [(R @ np.array([hi, sgn * lo])) @ phi for sgn in (1.0, -1.0)]
    else:
        # degenerate branching equation: take the null direction orthogonal to the old tangent
        c = phi @ t_old
        tangents = [np.array([-c[1], c[0]]) @ phi]
    tangents = [t / np.linalg.norm(t) for t in tangents]
    pt.t = min(tangents, key=lambda t: abs(t @ t_old))
    return pt
