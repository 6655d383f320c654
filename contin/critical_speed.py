"""Critical speeds as differentiable functions of the parameters (``docs/design.md``).

``critical_speed(problem, {"kx": 1e7, "ky": 5e6})`` is a JAX function of the parameter values:
``jax.grad``, ``jax.jacfwd`` and ``jax.jit`` work through it. The forward solve runs on the host
behind ``jax.pure_callback`` (continuation is not traceable); the derivative is a ``custom_jvp``
whose tangent rule is linear in the tangents, ``dv = ∇v · dp``, with ``∇v`` from the implicit
function theorem at the located point (:func:`contin.sensitivity`) — not from differentiating
Newton's iterations. ``custom_vjp`` alone would not support ``jacfwd``; JAX transposes the linear
rule for reverse mode.

* ``kind="linear"``: the first Hopf point of the equilibrium branch in the speed, continued from
  the speed's default value up to ``stop``.
* ``kind="nonlinear"``: the lowest speed on the cycle branch born at that Hopf point where a
  stable cycle exists — the fold of cycles (LPC) where the branch of a subcritical Hopf
  (``l1 > 0``) turns back, and the Hopf speed itself when it is supercritical (``l1 < 0``; at
  ``l1 = 0`` the two meet and the function is only once differentiable).

Warm start: each call first continues the branch only to a little past the last critical speed
found (``1.25×``), and to ``stop`` only when no Hopf point lies there; the point is always the
*first* Hopf point along the branch from its start, because the branch is continued from there.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InputError, NumericalError

KINDS = ("linear", "nonlinear")


class _Locator:
    """The host side of one ``critical_speed`` configuration: locates the point for a parameter
    vector and its gradient, caching the last few (value and gradient share one location)."""

    def __init__(self, problem, names, kind, param, stop, missing):
        self.problem, self.names, self.kind = problem, tuple(names), kind
        self.param, self.stop, self.missing = param, float(stop), missing
        self.cache = {}
        self.last = None   # the last Hopf speed: the warm start's window
        self.bautin_gap = 1e-4  # below this gap (relative) the LPC comes from the normal form
        self.evaluations = 0

    def point(self, vec):
        """``(special point, None)`` at the parameter vector ``vec`` — the first Hopf point, or
        for the nonlinear kind the LPC or Hopf point that sets it — or ``(None, why)``."""
        key = tuple(float(v) for v in np.asarray(vec, float).ravel())
        if key in self.cache:
            return self.cache[key]
        from .curves import equilibria

        prob = self.problem.with_params(**dict(zip(self.names, key)))
        start = float(prob.params[self.param])
        self.evaluations += 1
        hopf = None
        windows = [self.stop]
        if self.last is not None and start < 1.25 * self.last < self.stop:
            windows.insert(0, 1.25 * self.last)
        for stop in windows:
            eq = equilibria(prob, self.param, stop=stop)
            hs = eq.special("H")
            if hs:
                hopf = hs[0]
                break
        if hopf is None:
            result = (None, "no Hopf point on the equilibrium branch in "
                      f"{self.param} = {start:g}..{self.stop:g}")
        elif self.kind == "linear":
            result = (hopf, None)
        else:
            result = (self._nonlinear(hopf, start), None)
        if len(self.cache) > 32:
            self.cache.clear()
        self.cache[key] = result
        if hopf is not None:
            self.last = float(hopf.params[self.param])
        return result

    def _nonlinear(self, hopf, start):
        from .curves import cycles

        l1 = hopf.data.get("l1")
        if l1 is None:
            raise NumericalError(f"the Hopf type at {self.param} = {hopf.params[self.param]:.6g} "
                                 f"is undetermined ({hopf.data.get('reason', 'l1 undefined')}), "
                                 "so the nonlinear critical speed is undefined")
        if l1 <= 0 or hopf.data.get("degenerate"):
            return hopf
        # the cycle branch first; the normal form (its fifth derivatives are costly to compile
        # on a large model) only where the fold it finds is too close to the Hopf point for
        # shooting, whose cycles shrink onto the equilibrium there, or where it finds none
        v_h = float(hopf.params[self.param])
        with warnings.catch_warnings():
            # at l1 ≈ 0+ the first cycles may start on the far side (the warning says the branch
            # then needs a fold): that case is handled below, by the normal form
            warnings.simplefilter("ignore", RuntimeWarning)
            po = cycles(hopf, stop=start)
        lpcs = po.special("LPC")
        if lpcs and abs(lpcs[0].params[self.param] - v_h) > self.bautin_gap * max(abs(v_h), 1.0):
            return lpcs[0]
        near = bautin_asymptote(hopf, self.param)
        if near is not None:
            return near
        if lpcs:
            return lpcs[0]
        raise NumericalError(
            f"the Hopf point at {self.param} = {v_h:.6g} is subcritical (l1 = {l1:.3g}) but its "
            f"cycle branch has no fold (LPC) down to {start:g} ({po.status}: {po.message})")

    def value(self, vec):
        sp, why = self.point(vec)
        if sp is None:
            if self.missing == "inf":
                return np.float64(math.inf)
            raise NumericalError(f"no critical speed: {why}; widen stop= (or missing='inf')")
        return np.float64(sp.params[self.param])

    def gradient(self, vec):
        from .sensitivity import sensitivity

        sp, _ = self.point(vec)
        if sp is None:
            return np.zeros(len(self.names))
        if isinstance(sp, BautinFold):
            return sp.gradient(self.names)
        d = sensitivity(sp, wrt=list(self.names), problem=sp.problem, l1=False)
        return np.array([d[self.param][k] for k in self.names], dtype=np.float64)


@dataclasses.dataclass
class BautinFold:
    """The fold of cycles near a Bautin point from the normal form ``ṙ = r (α'(v − v_H) + Re c1 r²
    + Re c2 r⁴)`` (|q| = 1): at ``r² = −Re c1 / (2 Re c2)``, so ``v_LPC = v_H + shift`` with
    ``shift = (Re c1)² / (4 Re c2 α')`` — valid while Re c1 is small, where shooting degenerates
    because the cycle shrinks onto the equilibrium. ``params`` as a special point's."""

    hopf: object
    param: str
    shift: float
    c1: float
    c2: float
    alpha: float
    type: str = "LPC"
    label: str = "LPC (Bautin normal form)"

    @property
    def params(self) -> dict:
        return {**self.hopf.params, self.param: float(self.hopf.params[self.param]) + self.shift}

    def gradient(self, names) -> np.ndarray:
        """``dv_H/dp + (Re c1 / (2 Re c2 α')) dRe c1/dp``: the derivative of the asymptote to
        first order in Re c1 (the terms in (Re c1)² dropped, as in the asymptote itself)."""
        from .sensitivity import sensitivity

        d = sensitivity(self.hopf, wrt=list(names), problem=self.hopf.problem)
        w, l1 = d.values["omega"], d.values["l1"]
        dc1 = np.array([w * d["l1"][k] + l1 * d["omega"][k] for k in names])
        dv = np.array([d[self.param][k] for k in names])
        return dv + self.c1 / (2 * self.c2 * self.alpha) * dc1


def bautin_asymptote(hopf, param: str):
    """The :class:`BautinFold` at a subcritical Hopf point (None when Re c2 ≥ 0: no fold)."""
    from .defining_systems import sp_pvec
    from .normal_forms import multilinear, second_lyapunov_coefficient

    problem = hopf.problem
    f = problem.f
    forms = problem.cached("bautin-forms", lambda: {
        k: multilinear(f, k, f"bautin-D{k}:{problem.name}") for k in range(2, 6)})
    pvec = jnp.asarray(sp_pvec(hopf, problem))   # the point's values, the speed included
    x = jnp.asarray(hopf.x, dtype=jnp.float64)
    A = np.asarray(jax.jacfwd(f)(x, pvec))
    omega = float(hopf.data["omega"])
    nf = second_lyapunov_coefficient(A, x, pvec, forms, omega)
    c1, c2 = float(hopf.data["c1"][0]), (nf.get("c2") or complex("nan")).real
    if not (c2 < 0):
        return None
    # α' = d Re λ/dv along the branch: ⟨p, (dA/dv) q⟩ / ⟨p, q⟩ with x_v = −A⁻¹ f_v
    k = problem.param_names.index(param)
    e = np.zeros(len(pvec))
    e[k] = 1.0
    f_v = np.asarray(jax.jvp(lambda p: f(x, p), (pvec,), (jnp.asarray(e),))[1])
    x_v = -np.linalg.solve(A, f_v)
    dA = np.asarray(jax.jvp(lambda y, p: jax.jacfwd(f)(y, p), (x, pvec),
                            (jnp.asarray(x_v), jnp.asarray(e)))[1])
    lam, V = np.linalg.eig(A)
    q = V[:, int(np.argmin(np.abs(lam - 1j * omega)))]
    lam, W = np.linalg.eig(A.T)
    p = W[:, int(np.argmin(np.abs(lam + 1j * omega)))]
    alpha = float((np.vdot(p, dA @ q) / np.vdot(p, q)).real)
    if alpha == 0:
        return None
    return BautinFold(hopf, param, c1 * c1 / (4 * c2 * alpha), c1, c2, alpha)


def _function(locator: _Locator):
    """The ``custom_jvp`` function of the parameter vector for one locator."""
    scalar = jax.ShapeDtypeStruct((), jnp.float64)
    vector = jax.ShapeDtypeStruct((len(locator.names),), jnp.float64)

    @jax.custom_jvp
    def speed(vec):
        return jax.pure_callback(locator.value, scalar, vec, vmap_method="sequential")

    @speed.defjvp
    def speed_jvp(primals, tangents):
        (vec,), (dvec,) = primals, tangents
        grad = jax.pure_callback(locator.gradient, vector, vec, vmap_method="sequential")
        return speed(vec), grad @ dvec

    return speed


def critical_speed(problem, params: dict | None = None, kind: str = "linear", *,
                   param: str = "v", stop: float = 400.0, missing: str = "raise"):
    """The linear (first Hopf point) or nonlinear (lowest speed with a stable cycle) critical
    speed of ``problem`` at the parameter values ``params`` (the others at their defaults), in
    the units of ``param``. Differentiable in ``params`` with ``jax.grad`` / ``jax.jacfwd``, and
    usable under ``jax.jit``; ``missing="inf"`` returns ``inf`` (zero gradient) where no Hopf
    point lies below ``stop`` instead of raising (under ``jit`` a failure inside the callback
    reaches the caller as JAX's runtime error, with contin's message in it)."""
    from .problem import load_problem

    problem = load_problem(problem)
    if kind not in KINDS:
        raise InputError(f"critical_speed: kind must be one of {', '.join(KINDS)}, not {kind!r}")
    if missing not in ("raise", "inf"):
        raise InputError(f"critical_speed: missing must be 'raise' or 'inf', not {missing!r}")
    problem.check_param(param)
    params = dict(params or {})
    names = sorted(params)
    for k in names:
        problem.check_param(k)
        if k == param:
            raise InputError(f"critical_speed: {param!r} is the speed itself, not a parameter "
                             "of the critical speed")
    if not names:
        raise InputError("critical_speed: give the parameters to vary, e.g. {'kx': 1e7}")
    loc = locator(problem, names, kind, param=param, stop=stop, missing=missing)
    fn = problem.cached(loc.key + ("function",), lambda: _function(loc))
    vec = jnp.stack([jnp.asarray(params[k], dtype=jnp.float64) for k in names])
    if not isinstance(vec, jax.core.Tracer):
        loc.value(vec)   # concrete values: a failure is a clean NumericalError, not a callback's
    return fn(vec)


def locator(problem, names, kind: str = "linear", *, param: str = "v", stop: float = 400.0,
            missing: str = "raise") -> _Locator:
    """The host locator behind :func:`critical_speed` for these settings (shared by every call
    with them: its ``evaluations`` count, its cache and its warm start)."""
    # the defaults are part of the key: problems made by with_params share one cache
    key = ("critical-speed", tuple(sorted(names)), kind, param, float(stop), missing,
           tuple(float(v) for v in problem.param_vector()))
    loc = problem.cached(key, lambda: _Locator(problem, sorted(names), kind, param, stop, missing))
    loc.key = key
    return loc
