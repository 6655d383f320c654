"""Shooting (:class:`Shooting`, an :class:`~contin.orbits.base.OrbitMethod`): residuals for
periodic orbits of autonomous systems, with the period as an unknown.

Single shooting (``m = 1``): unknowns ``u = (x0, T, p)``,

    R(u) = [ φ(x0, T; p) − x0 ;  (x0 − x_ref)·f(x_ref) ] = 0,

multiple shooting with ``m`` segments: ``u = (X_0, ..., X_{m-1}, T, p)``,

    R(u) = [ φ(X_i, T/m; p) − X_{(i+1) mod m}  (i = 0..m-1) ;  (X_0 − x_ref)·f(x_ref) ] = 0.

The phase condition pins the orbit to the hyperplane through the previous orbit's initial point
``x_ref`` orthogonal to the flow there; ``x_ref`` and ``f(x_ref)`` are traced arguments, updated
after every accepted continuation step without recompiling. ``φ`` is the fixed-step flow map of
:mod:`contin.integrate`, smooth in ``(x0, T, p)``, so Newton's method works on exact derivatives
(a dense Jacobian for small systems, JVPs inside GMRES for large ones).

The dense path has its own corrector (:func:`make_dense_corrector`, the engine's call and packed
output): the Jacobian's orbit columns are JVPs at a fixed parameter vector (no tangent for every
parameter through every stage), the residual is their primal, the JVP code is written once in
the compiled loop, and ``f(x0)`` and the orbit's extent come out of the same call, so that a
cycle point costs one compiled call and no further integration (issue 14).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import InputError
from ..integrate import METHODS, flow, trajectory
from . import floquet
from .base import OrbitMethod


def _segments(f, X, T, pvec, m, seg_steps, method, surfaces):
    """Each segment's end.  With switching surfaces the segments run one after another
    (``lax.map``): under ``vmap`` the crossing branch of every step would be evaluated always."""
    one = lambda x: flow(f, x, T / m, pvec, seg_steps, method, surfaces)
    if m == 1:
        return one(X[0])[None]
    return jax.lax.map(one, X) if surfaces is not None else jax.vmap(one)(X)


def _core(f, n: int, m: int, seg_steps: int, method: str, surfaces):
    """``R(y, pvec, args)``: the shooting residual at the parameter vector ``pvec``."""

    def core(y, pvec, args):
        X, T = y[: m * n].reshape(m, n), y[m * n]
        ends = _segments(f, X, T, pvec, m, seg_steps, method, surfaces)
        gaps = (ends - jnp.roll(X, -1, axis=0)).ravel()
        return jnp.concatenate([gaps, ((X[0] - args["xr"]) @ args["fr"])[None]])

    return core


def make_residual(f, n: int, m: int, n_steps: int, method: str, surfaces=None):
    """The shooting residual ``R(u, args)`` with ``args = {p, k, xr, fr}``.

    ``p``: all parameter values (``p[k]`` is replaced by the continued parameter ``u[-1]``);
    ``n_steps``: integration steps per period (``n_steps // m`` per segment); ``surfaces``:
    switching surfaces ``g(x, p) -> (k,)`` the flow steps exactly onto.
    """
    core = _core(f, n, m, max(1, n_steps // m), method, surfaces)

    def residual(u, args):
        return core(u[:-1], args["p"].at[args["k"]].set(u[-1]), args)

    return residual


def make_value_and_jacobian(f, n: int, m: int, n_steps: int, method: str, surfaces=None):
    """``(u, args) -> (R(u), R_u(u))`` with the Jacobian split by columns.

    ``jax.jacfwd`` of :func:`make_residual` pushes every tangent through ``pvec.at[k].set(p)``
    with a traced ``k``: each of the ``m n + 2`` tangents then carries a derivative for *every*
    parameter through every stage of every step (the wheelset's 19, the bogie's ~60).  Here the
    ``m n + 1`` orbit columns are JVPs at a fixed ``pvec`` (no parameter tangents at all), their
    primal is the residual itself, and the parameter column is one JVP on its own.  Same
    numbers (the same discrete map, differentiated exactly), a fraction of the work.

    With switching surfaces the second pass through the surface-stepping loop costs more (in
    compile time above all: the bogie's 43 s against 66 s) than the parameter tangents save, so
    there all ``m n + 2`` columns are one batched JVP (whose primal is the residual)."""
    core = _core(f, n, m, max(1, n_steps // m), method, surfaces)

    if surfaces is not None:
        def batched(u, args):
            R = lambda z: core(z[:-1], args["p"].at[args["k"]].set(z[-1]), args)
            return jax.vmap(lambda v: jax.jvp(R, (u,), (v,)), out_axes=(None, 1))(
                jnp.eye(u.size, dtype=u.dtype))

        return batched

    def value_and_jacobian(u, args):
        y, q = u[:-1], u[-1]
        pvec = args["p"].at[args["k"]].set(q)
        Ry = lambda z: core(z, pvec, args)
        F, Jy = jax.vmap(lambda v: jax.jvp(Ry, (y,), (v,)), out_axes=(None, 1))(
            jnp.eye(y.size, dtype=u.dtype))
        Jq = jax.jvp(lambda s: core(y, args["p"].at[args["k"]].set(s), args), (q,),
                     (jnp.ones_like(q),))[1]
        return F, jnp.concatenate([Jy, Jq[:, None]], axis=1)

    return value_and_jacobian


class _Corrector:
    """The compiled dense shooting corrector (the call and packed output of
    :func:`contin.continuation.make_corrector`, with extras between ``F_u`` and the four
    statistics, which :class:`contin.continuation.Corrector` passes over).  ``extras(y, pvec)``:
    what a recent converged call computed for the orbit ``y`` at the parameters ``pvec`` (``f(x0)``
    and the orbit's extent), so that ``describe`` and ``accept`` need no integration of their
    own; None when unknown (then they compute it)."""

    dense = True

    def __init__(self, jitted, size: int, n: int, keep: int = 16):
        self.jitted, self.size, self.n, self.keep = jitted, size, n, keep
        self._seen: dict = {}

    def __call__(self, u_pred, t, args, tol, max_iter):
        out = np.asarray(self.jitted(u_pred, t, args, tol, max_iter))
        m, n = self.size + 1, self.n
        if out[-3] == 1.0:   # converged: keep its extras, keyed by the orbit and parameters
            e = 2 * m + (m - 1) * m
            pvec = np.array(args["p"], dtype=float)
            pvec[int(args["k"])] = out[m - 1]
            if len(self._seen) >= self.keep:
                self._seen.pop(next(iter(self._seen)))
            self._seen[out[: m - 1].tobytes() + pvec.tobytes()] = \
                out[e: e + 3 * n].reshape(3, n).copy()
        return out

    def extras(self, y, pvec):
        return self._seen.get(np.asarray(y, dtype=float).tobytes()
                              + np.asarray(pvec, dtype=float).tobytes())


def make_dense_corrector(f, n: int, m: int, n_steps: int, method: str, surfaces, label: str,
                         extent=None):
    """Newton's method on the bordered shooting system and the new tangent, as
    :func:`contin.continuation.make_corrector` does with ``linear="dense"`` — the same iterates —
    but with :func:`make_value_and_jacobian` (the residual is the primal of the Jacobian's JVPs,
    the parameter column apart).  ``extent(x0, T, pvec) -> (2, n)``: computed at the converged
    orbit in the same compiled call, with ``f(x0)``, as the extras (:class:`_Corrector`)."""
    from ..continuation import trace_counts

    vj = make_value_and_jacobian(f, n, m, n_steps, method, surfaces)

    def solve(J, t, g):
        return jnp.linalg.solve(jnp.vstack([J, t[None, :]]), g)

    def correct(u_pred, t, args, tol, max_iter):
        trace_counts[label] += 1
        # one pass of the loop body after convergence evaluates F and F_u at the converged point
        # (for the tangent): the large JVP code is written, and compiled, once

        def cond(state):
            u, it, done, ok, final, F, J = state
            return (~final) & ok & ((it < max_iter) | done)

        def body(state):
            u, it, done, ok, _, _, _ = state
            F, J = vj(u, args)
            du = solve(J, t, jnp.concatenate([F, (t @ (u - u_pred))[None]]))
            u_new = jnp.where(done, u, u - du)
            finite = jnp.all(jnp.isfinite(u_new))
            small = jnp.max(jnp.abs(du)) <= tol * (1.0 + jnp.max(jnp.abs(u_new)))
            return (u_new, jnp.where(done, it, it + 1), done | (small & finite), finite, done,
                    F, J)

        size = u_pred.size
        nan = jnp.asarray(jnp.nan, dtype=u_pred.dtype)
        u, it, done, ok, final, F, J = jax.lax.while_loop(
            cond, body, (u_pred, jnp.asarray(0), jnp.asarray(False), jnp.asarray(True),
                         jnp.asarray(False), jnp.full((size - 1,), nan),
                         jnp.full((size - 1, size), nan)))
        done = done & final
        tau = solve(J, t, jnp.zeros_like(u).at[-1].set(1.0))
        tau = tau / jnp.linalg.norm(tau)
        tau = jnp.where(tau @ t < 0, -tau, tau)
        fnorm = jnp.max(jnp.abs(F))
        converged = done & ok & jnp.all(jnp.isfinite(F)) & jnp.all(jnp.isfinite(tau))
        pvec = args["p"].at[args["k"]].set(u[-1])
        x0, T = u[:n], u[m * n]
        lohi = (extent(x0, T, pvec) if extent is not None
                else jnp.full((2, n), jnp.nan, dtype=u.dtype))
        return jnp.concatenate([u, tau, J.ravel(), f(x0, pvec), lohi.ravel(),
                                jnp.stack([it.astype(u.dtype), converged.astype(u.dtype), fnorm,
                                           jnp.zeros((), u.dtype)])])

    return _Corrector(jax.jit(correct), m * n + 1, n)


class _Shared:
    """One compiled function (``jitted``) that several entries of ``fns`` read parts of."""

    def __init__(self, jitted):
        self.jitted = jitted

    def __call__(self, *a):
        return self.jitted(*a)


class _Pick:
    """Part ``part`` of what a :class:`_Shared` compiled function returns."""

    def __init__(self, shared: _Shared, part):
        self.shared, self.part = shared, part

    def __call__(self, *a):
        return self.shared.jitted(*a)[self.part]


def orbit_flow(f, n: int, m: int, n_steps: int, method: str, surfaces=None):
    """``(x0, T, pvec) -> φ(x0, T)`` over the whole period with the segments' step counts."""
    seg_steps = max(1, n_steps // m)

    def full(x0, T, pvec):
        x = x0
        for _ in range(m):
            x = flow(f, x, T / m, pvec, seg_steps, method, surfaces)
        return x

    return full


@dataclass(frozen=True)
class Shooting(OrbitMethod):
    """Periodic orbits by (multiple) shooting with a fixed-step integrator; ``y = (X_0, ...,
    X_{m-1}, T)``.

    segments : shooting segments ``m`` (1: single shooting).
    steps : fixed integration steps per period (``steps // m`` per segment).
    method : ``"rk4"`` or ``"dopri5"`` (fixed-step 5th order).
    linear : ``"dense"`` (Jacobian + LU), ``"gmres"`` (matrix-free Newton–Krylov) or ``"auto"``
        (dense up to ``dense_max`` unknowns).
    floquet : multipliers to compute by Arnoldi on the matrix-free path (the largest in modulus).
    initial_amplitude : the first orbit's amplitude (max deviation of a state from the Hopf
        equilibrium); ``None``: chosen from l1 so that the parameter moves by ``hopf_shift``
        (relative).
    max_period : the branch ends where the period exceeds this multiple of the first period
        (approach to a homoclinic orbit).
    """

    segments: int = 1
    steps: int = 400
    method: str = "rk4"
    linear: str = "auto"
    dense_max: int = 240
    floquet: int = 8
    initial_amplitude: float | None = None
    hopf_shift: float = 2e-3
    max_period: float = 50.0

    name = "shooting"
    prefix = "shooting"
    refine_hint = "raise --steps or --segments; in Python Shooting(steps=..., segments=...)"

    def __post_init__(self):
        if self.segments < 1:
            raise InputError(f"Shooting: segments must be >= 1, got {self.segments}")
        if self.steps < 4 * self.segments:
            raise InputError(f"Shooting: need at least 4 steps per segment, got steps={self.steps}"
                             f" for {self.segments} segments")
        if self.method not in METHODS:
            raise InputError(f"Shooting: method must be one of {METHODS}, not {self.method!r}")
        if self.linear not in ("auto", "dense", "gmres"):
            raise InputError(f"Shooting: linear must be 'auto', 'dense' or 'gmres', not "
                             f"{self.linear!r}")
        if self.initial_amplitude is not None and not (self.initial_amplitude > 0
                                                       and math.isfinite(self.initial_amplitude)):
            raise InputError("Shooting: initial_amplitude must be a positive number, got "
                             f"{self.initial_amplitude}")

    # -- layout -------------------------------------------------------------------------------
    def size(self, n: int) -> int:
        return self.segments * n + 1

    def period(self, y, n: int) -> float:
        return float(y[self.segments * n])

    def start_point(self, y, n: int) -> np.ndarray:
        return np.asarray(y[:n])

    def unknowns(self, fns, x0, period, pvec, n):
        m = self.segments
        if m == 1:
            X = np.asarray(x0, float)[None]
        else:
            orbit = np.asarray(fns["orbit"](jnp.asarray(x0), period, jnp.asarray(pvec)))
            X = orbit[[i * (self.steps // m) for i in range(m)]]
        return np.concatenate([X.ravel(), [float(period)]])

    def hopf_guess(self, x_star, q, eps, period):
        m = self.segments
        turn = [np.exp(2j * math.pi * j / m) for j in range(m)]
        X = np.stack([x_star + 2 * eps * (q * z).real for z in turn])
        D = np.stack([(q * z).real for z in turn])
        return np.concatenate([X.ravel(), [period]]), np.concatenate([D.ravel(), [0.0]])

    def push(self, w, n):
        W = np.zeros((self.segments, n))
        W[0] = w
        return np.concatenate([W.ravel(), [0.0]])

    def linear_for(self, unknowns: int) -> str:
        if self.linear != "auto":
            return self.linear
        return "dense" if unknowns <= self.dense_max else "gmres"

    def doubled(self) -> "Shooting":
        return dataclasses.replace(self, steps=2 * self.steps)

    # -- the phase condition's reference ---------------------------------------------------------
    def reference_args(self, fns, y, pvec, n) -> dict:
        """``xr``: the reference orbit's initial point, ``fr = f(xr)`` (from the corrector's
        extras when it has just computed this orbit)."""
        known = self.extras(fns, y, pvec)
        if known is not None:
            return {"xr": jnp.asarray(self.start_point(y, n), dtype=float),
                    "fr": jnp.asarray(known[0])}
        return self.reference_at(fns, self.start_point(y, n), self.period(y, n), pvec, n)

    @staticmethod
    def extras(fns, y, pvec):
        """``[f(x0), min, max]`` (``(3, n)``) of the orbit ``y`` at ``pvec`` when the dense
        corrector has just computed it (the extent is NaN with switching surfaces), else None."""
        get = getattr(fns.get("correct"), "extras", None)
        return None if get is None else get(y, pvec)

    def reference_at(self, fns, x0, period, pvec, n) -> dict:
        xr = np.asarray(x0, float)
        fr = np.asarray(fns["f"](jnp.asarray(xr), jnp.asarray(pvec)))
        return {"xr": jnp.asarray(xr), "fr": jnp.asarray(fr)}

    # -- compiled functions ----------------------------------------------------------------------
    def compiled(self, problem, linear: str) -> dict:
        from .. import continuation as cont
        from ..nonsmooth import orbit_summary
        from ..normal_forms import bilinear

        key = (self.name, self.segments, self.steps, self.method, linear)

        def build():
            f, n, m, steps, scheme = problem.f, problem.n, self.segments, self.steps, self.method
            g = problem.g_or_none
            residual = make_residual(f, n, m, steps, scheme, g)
            full = orbit_flow(f, n, m, steps, scheme, g)
            label = f"cycles-correct:{problem.name}:m{m}:N{steps}:{scheme}:{linear}"

            def extent(x0, T, pvec):
                if g is not None:
                    xs = trajectory(f, x0, T, pvec, steps, scheme, g)
                    return jnp.stack([xs.min(axis=0), xs.max(axis=0)])
                h = T / steps

                def body(i, c):
                    x, lo, hi = c
                    x = flow(f, x, h, pvec, 1, scheme)
                    return x, jnp.minimum(lo, x), jnp.maximum(hi, x)

                _, lo, hi = jax.lax.fori_loop(0, steps, body, (x0, x0, x0))
                return jnp.stack([lo, hi])

            if linear == "dense":
                correct = make_dense_corrector(f, n, m, steps, scheme, g, label,
                                               None if g is not None else extent)
            else:
                correct = cont.make_corrector(residual, label, linear)
            fns = {
                "residual": residual,
                "correct": correct,
                "f": jax.jit(f),
                "jac": jax.jit(jax.jacfwd(f)),
                "extent": jax.jit(extent),
                "monodromy_mv": jax.jit(lambda x0, T, pvec, v: jax.jvp(
                    lambda y: full(y, T, pvec), (x0,), (v,))[1]),
                "monodromy": jax.jit(lambda x0, T, pvec: jax.vmap(
                    lambda v: jax.jvp(lambda y: full(y, T, pvec), (x0,), (v,))[1],
                    out_axes=1)(jnp.eye(n))),
                "orbit": jax.jit(lambda x0, T, pvec: trajectory(f, x0, T, pvec, steps, scheme, g)),
                "Bu": bilinear(residual, f"cycles-Bu:{problem.name}"),
            }
            if g is not None:   # the orbit and its summary from one compiled integration
                both = _Shared(jax.jit(orbit_summary(f, g, steps, scheme, with_orbit=True)))
                fns["orbit_summary"] = both
                fns["summary"] = _Pick(both, slice(0, 3))
                fns["orbit"] = _Pick(both, 3)
            return fns

        return problem.cached(key, build)

    def multipliers(self, fns, J, y, pvec, n):
        if J is not None:
            return floquet.multipliers_dense(floquet.monodromy_from_jacobian(J, n, self.segments))
        x0, T = jnp.asarray(y[:n]), self.period(y, n)
        if n <= max(64, self.floquet + 2):
            # small n on the matrix-free path: M from n JVPs in one batched pass
            return floquet.multipliers_dense(np.asarray(fns["monodromy"](x0, T, jnp.asarray(pvec))))
        mv = fns["monodromy_mv"]
        return floquet.multipliers_arnoldi(
            lambda v: mv(x0, T, jnp.asarray(pvec), jnp.asarray(v)), n, k=self.floquet)

    def monodromy(self, J, n: int) -> np.ndarray:
        """The monodromy matrix from the dense Jacobian of the residual."""
        return floquet.monodromy_from_jacobian(J, n, self.segments)
