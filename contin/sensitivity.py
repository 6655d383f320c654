"""Exact derivatives of special points with respect to the parameters that were not continued, by
the implicit function theorem: at a simple special point ``z*`` of its defining system
``G(z, p) = 0`` (:mod:`contin.defining_systems`), ``dz*/dp = −G_z⁻¹ G_p``.

:func:`sensitivity` re-solves the point's defining system by Newton's method from the located
point (to ``1e-13``, the normalisation vectors fixed there), forms ``G_z`` densely (``jacfwd``) and
``G_p`` for the requested parameters in one batched JVP pass (forward mode: it goes through the
integrator's event stepping of non-smooth problems, and for the wheelset's 19 parameters costs
less than a Newton step), and makes one linear solve with the columns equilibrated. Quantities
that are not unknowns of ``G`` — the first Lyapunov coefficient at H — are differentiated as
functions of ``(z, p)`` and combined by the chain rule: ``dl1/dp = ∇_z l1 · dz/dp + ∂_p l1``.

The result is keyed by the quantity: the critical parameter(s) (``d["v"]["kx"]``; both at GH and
BT), ``"omega"`` (H, GH), ``"l1"`` (H), ``"period"`` (cycle points), ``"theta"`` (NS).
Elasticities ``(p/q)·dq/dp`` are dimensionless: the relative change of ``q`` per relative change
of ``p`` (``None`` where ``p = 0`` or ``q = 0``); there are none for ``l1``, whose sign is what
matters and which passes through zero at a Bautin point.

Cycle points are re-solved by single shooting through the branch's own integrator (its steps and
scheme; the default :class:`~contin.Shooting` for a collocation branch), so the derivative is
that of the same discrete orbit the branch located.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Iterable

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InputError, NumericalError
from .units import unit
from . import defining_systems as ds

#: special-point types with a defining system here
SUPPORTED = ("LP", "H", "BP", "GH", "BT", "LPC", "PD", "NS", "BPC")


@dataclasses.dataclass
class Sensitivity:
    """Derivatives of one special point: ``d[quantity][parameter]`` (``d["v"]["kx"]`` in m/s per
    N/m), the quantities' values at the point, elasticities, and units."""

    label: str
    type: str
    params: dict
    critical: tuple
    wrt: tuple
    values: dict
    derivatives: dict
    units: dict
    problem: str = ""

    def __getitem__(self, quantity: str) -> dict:
        if quantity not in self.derivatives:
            raise KeyError(f"{quantity!r}: this {self.type} point has derivatives of "
                           f"{', '.join(self.derivatives)}")
        return self.derivatives[quantity]

    def __contains__(self, quantity) -> bool:
        return quantity in self.derivatives

    def keys(self):
        return self.derivatives.keys()

    @property
    def elasticities(self) -> dict:
        """``(p/q)·dq/dp`` per quantity (not ``l1``) and parameter; ``None`` where ``p`` or ``q``
        is 0."""
        out = {}
        for q, d in self.derivatives.items():
            if q == "l1":
                continue
            value = self.values[q]
            out[q] = {p: (None if self.params[p] == 0 or value == 0 else
                          float(self.params[p] / value * dq)) for p, dq in d.items()}
        return out

    def derivative_unit(self, quantity: str, param: str) -> str:
        """``"m/s per N/m"``: the unit of ``dq/dp``."""
        uq, up = self.units.get(quantity, ""), self.units.get(param, "")
        return f"{uq or '1'} per {up}" if up else (uq or "")

    def rows(self, quantity: str | None = None) -> list:
        """``[(param, derivative, elasticity)]`` for ``quantity`` (default: the first critical
        parameter), sorted by decreasing ``|elasticity|`` (parameters at 0 last)."""
        q = quantity or self.critical[0]
        el = self.elasticities.get(q, {})
        rows = [(p, d, el.get(p)) for p, d in self.derivatives[q].items()]
        return sorted(rows, key=lambda r: (r[2] is None, -abs(r[2] or 0.0), -abs(r[1])))

    def to_dict(self) -> dict:
        """The JSON form of ``contin sensitivity --json`` (``docs/design.md``)."""
        from .branch import _jsonable

        return _jsonable({"label": self.label, "type": self.type, "problem": self.problem,
                          "params": self.params, "critical": list(self.critical),
                          "values": self.values, "sensitivities": self.derivatives,
                          "elasticities": self.elasticities, "units": self.units})

    def __repr__(self):
        q = self.critical[0]
        top = ", ".join(f"{p}: {e:+.3g}" for p, _, e in self.rows()[:3] if e is not None)
        return f"Sensitivity({self.label}, {q}={self.values[q]:.10g}; elasticities {top})"


@dataclasses.dataclass
class DefiningSystem:
    """A point's system ``G(z, pvec, a)``: the unknowns ``z`` (refined by :func:`solve`), the
    parameter vector, the fixed arguments ``a``, where the critical parameters and the other
    quantities sit in ``z`` (an index) or how they are computed (``(z, pvec, a) -> scalar``)."""

    key: tuple
    G: Callable
    z: np.ndarray
    pvec: np.ndarray
    a: dict
    critical: dict
    quantities: dict
    least_squares: bool = False


def _compiled(problem, key, G):
    """``G``, ``G_z`` and ``G_p E`` (the columns of the parameters in the rows of ``E``), jitted
    once per problem and point type."""
    def build():
        def Gp(z, pvec, a, E):
            return jax.vmap(lambda e: jax.jvp(lambda p: G(z, p, a), (pvec,), (e,))[1],
                            out_axes=1)(E)

        return {"G": jax.jit(G), "Gz": jax.jit(jax.jacfwd(G)), "Gp": jax.jit(Gp)}

    return problem.cached(("sensitivity",) + key, build)


def _scaled_solve(J, B, least_squares: bool):
    """``J⁻¹ B`` (least squares when ``J`` has more rows), the columns of ``J`` equilibrated."""
    s = np.max(np.abs(J), axis=0)
    s = np.where(s > 0, s, 1.0)
    Js = J / s
    cond = np.linalg.cond(Js)
    if not np.isfinite(cond) or cond > 1e14:
        raise NumericalError(f"the defining system is singular here (condition number {cond:.3g}): "
                             "the point is not a simple special point of its type")
    if least_squares:
        X = np.linalg.lstsq(Js, B, rcond=None)[0]
    else:
        X = np.linalg.solve(Js, B)
    return X / (s[:, None] if X.ndim == 2 else s)


def solve(problem, system: DefiningSystem, tol: float = 1e-13, max_iter: int = 30) -> np.ndarray:
    """Newton's method on the defining system from ``system.z``; the refined ``z``."""
    fns = _compiled(problem, system.key, system.G)
    z = np.asarray(system.z, float)
    p = jnp.asarray(system.pvec)
    for _ in range(max_iter):
        g = np.asarray(fns["G"](jnp.asarray(z), p, system.a))
        J = np.asarray(fns["Gz"](jnp.asarray(z), p, system.a))
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(J))):
            raise NumericalError("the defining system is not finite at this point")
        dz = _scaled_solve(J, g, system.least_squares)
        z = z - dz
        if np.all(np.abs(dz) <= tol * (1.0 + np.abs(z))):
            g = np.asarray(fns["G"](jnp.asarray(z), p, system.a))
            return z
    raise NumericalError("Newton's method on the point's defining system did not converge from "
                         "the located point; relocate it with a tighter tolerance")


def derivatives(problem, system: DefiningSystem, wrt_idx: list) -> tuple[dict, dict]:
    """``({quantity: dq/dp (len(wrt_idx),)}, {quantity: value})`` at the solved ``system``."""
    fns = _compiled(problem, system.key, system.G)
    z, p = jnp.asarray(system.z), jnp.asarray(system.pvec)
    J = np.asarray(fns["Gz"](z, p, system.a))
    E = jnp.asarray(np.eye(len(system.pvec))[wrt_idx])
    Gp = np.asarray(fns["Gp"](z, p, system.a, E))
    dz = -_scaled_solve(J, Gp, system.least_squares)
    out = {name: dz[i] for name, i in system.critical.items()}
    vals = {name: float(system.z[i]) for name, i in system.critical.items()}
    for name, q in system.quantities.items():
        if isinstance(q, int):
            out[name], vals[name] = dz[q], float(system.z[q])
            continue
        # forward mode (it compiled in 3.6 s against reverse mode's 4.9 s for the wheelset's l1),
        # the value as its auxiliary output
        grad = problem.cached(("sensitivity-grad", name) + system.key, lambda q=q: jax.jit(
            jax.jacfwd(lambda z, p, a: (q(z, p, a),) * 2, argnums=(0, 1), has_aux=True)))
        (gz, gp), value = grad(z, p, system.a)
        out[name] = np.asarray(gz) @ dz + np.asarray(gp)[wrt_idx]
        vals[name] = float(value)
    return out, vals


# -- the systems of each point type --------------------------------------------------------------
def _with(pvec, k, values):
    return pvec.at[k].set(values)


def _jacobian(problem, x, pvec) -> np.ndarray:
    jac = problem.cached("sensitivity-jac", lambda: jax.jit(jax.jacfwd(problem.f)))
    return np.asarray(jac(jnp.asarray(x, float), jnp.asarray(pvec)))


def _lp(problem, x, pvec, k, v):
    n = problem.n
    U, s, Vt = np.linalg.svd(_jacobian(problem, x, pvec))
    w = Vt[-1]
    c = w / (w @ w)

    def G(z, p, a):
        pp = _with(p, a["k"], z[2 * n:])
        return ds.fold_rows(lambda y: problem.f(y, pp), z[:n], z[n:2 * n], a["c"])

    return DefiningSystem(("LP",), G, np.concatenate([x, w, [v]]), pvec,
                          {"k": jnp.asarray([k]), "c": jnp.asarray(c)}, {}, {})


def _symmetric_bp(problem, x, pvec, k, v, label):
    """A branch point that persists because of a symmetry: LP's rows and ``P_a x = 0``."""
    S = problem.symmetry
    if S is None:
        raise InputError(f"{label}: a branch point persists under parameter changes only when a "
                         "symmetry forces it; this problem declares none (symmetry=), so the BP "
                         "moves off the branch and has no sensitivity")
    n = problem.n
    w_, V = np.linalg.eigh(0.5 * (S + S.T)) if np.allclose(S, S.T) else np.linalg.eig(S)
    Pa = np.real(V[:, np.real(w_) < 0]).T
    if Pa.shape[0] == 0 or np.max(np.abs(Pa @ x)) > 1e-8 * (1 + np.max(np.abs(x))):
        raise InputError(f"{label}: the equilibrium is not symmetric (S x ≠ x), so this branch "
                         "point is not forced by the symmetry and has no sensitivity")
    base = _lp(problem, x, pvec, k, v)

    def G(z, p, a):
        return jnp.concatenate([base.G(z, p, a), a["Pa"] @ z[:n]])

    return dataclasses.replace(base, key=("BP",), G=G, a={**base.a, "Pa": jnp.asarray(Pa)},
                               least_squares=True)


def _hopf(problem, x, pvec, k, v, omega, with_l1: bool = True):
    n = problem.n
    A = _jacobian(problem, x, pvec)
    q, c = ds.eigenvector(A, 1j * omega)
    borders = ds.hopf_borders(A, omega)

    def G(z, p, a):
        pp = _with(p, a["k"], z[3 * n + 1:])
        return ds.hopf_rows(lambda y: problem.f(y, pp), z[:n], z[n:2 * n], z[2 * n:3 * n],
                            z[3 * n], a["c"])

    def l1(z, p, a):
        pp = _with(p, a["k"], z[3 * n + 1:])
        c1 = ds.first_lyapunov(lambda y: problem.f(y, pp), z[:n], z[3 * n], a["border"])
        return c1.real / z[3 * n]

    z = np.concatenate([x, q.real, q.imag, [omega, v]])
    quantities = {"omega": 3 * n}
    if with_l1:   # not where l1 is undefined (a field that is not C³ at the point)
        quantities["l1"] = l1
    return DefiningSystem(("H",), G, z, pvec,
                          {"k": jnp.asarray([k]), "c": jnp.asarray(c), "border": borders},
                          {}, quantities)


def _gh(problem, x, pvec, ks, vs, omega):
    """H's rows with both parameters unknown, and ``Re c1 = 0``."""
    base = _hopf(problem, x, pvec, ks[0], vs[0], omega)
    n = problem.n

    def G(z, p, a):
        pp = _with(p, a["k"], z[3 * n + 1:])
        c1 = ds.first_lyapunov(lambda y: problem.f(y, pp), z[:n], z[3 * n], a["border"])
        return jnp.concatenate([base.G(z, p, a), c1.real[None]])

    return DefiningSystem(("GH",), G, np.concatenate([base.z, [vs[1]]]), pvec,
                          {**base.a, "k": jnp.asarray(list(ks))}, {}, {"omega": 3 * n})


def _bt(problem, x, pvec, ks, vs):
    n = problem.n
    A = _jacobian(problem, x, pvec)
    U, s, Vt = np.linalg.svd(A)
    v0 = Vt[-1]
    w0 = np.linalg.lstsq(A, v0, rcond=None)[0]
    c = v0 / (v0 @ v0)
    w0 = w0 - (c @ w0) * v0

    def G(z, p, a):
        pp = _with(p, a["k"], z[3 * n:])
        return ds.bt_rows(lambda y: problem.f(y, pp), z[:n], z[n:2 * n], z[2 * n:3 * n], a["c"])

    return DefiningSystem(("BT",), G, np.concatenate([x, v0, w0, vs]), pvec,
                          {"k": jnp.asarray(list(ks)), "c": jnp.asarray(c)}, {}, {})


def _period_map(problem, method):
    """``P(x0, T, pvec, fraction)``: the flow over ``T / fraction`` as the branch integrates it —
    steps of ``T / (m (steps // m))``, the switching surfaces stepped onto (``m`` segments of
    ``steps // m`` steps make the same sequence of steps as one flow)."""
    from .integrate import flow

    m = getattr(method, "segments", 1)
    total = m * max(1, method.steps // m)
    g = problem.g_or_none

    def P(x0, T, pvec, fraction=1):
        return flow(problem.f, x0, T / fraction, pvec, total // fraction, method.method, g)

    return P


def _cycle_parts(problem, method):
    """The shooting residual ``R(y, p, a)``, ``M q`` and the compiled start-up pieces (``f``,
    ``R_y``, ``M``, the half-period map and its Jacobian), built once per problem and method."""
    n = problem.n
    P = _period_map(problem, method)

    def R(y, pp, a):
        return jnp.concatenate([P(y[:n], y[n], pp) - y[:n], ((y[:n] - a["xr"]) @ a["fr"])[None]])

    def M_dot(y, pp, q, fraction=1):
        return jax.jvp(lambda s: P(s, y[n], pp, fraction), (y[:n],), (q,))[1]

    def build():
        return {"f": jax.jit(problem.f),
                "Ry": jax.jit(jax.jacfwd(R)),
                "M": jax.jit(jax.jacfwd(P)),
                "half": jax.jit(lambda x, T, pp: P(x, T, pp, 2)),
                "Mhalf": jax.jit(jax.jacfwd(lambda x, T, pp: P(x, T, pp, 2)))}

    key = ("sensitivity-cycle", getattr(method, "segments", 1), method.steps, method.method)
    return R, M_dot, problem.cached(key, build)


def _cycle(problem, sp, method, typ, pvec, k, v):
    """LPC, PD, NS and BPC: single shooting with the phase condition through the point itself."""
    n = problem.n
    R, M_dot, fns = _cycle_parts(problem, method)
    x0, T = np.asarray(sp.x, float), float(sp.data["period"])
    pv = jnp.asarray(pvec)
    fr = np.asarray(fns["f"](jnp.asarray(x0), pv))
    key = (typ, "shooting", getattr(method, "segments", 1), method.steps, method.method)
    a = {"k": jnp.asarray([k]), "xr": jnp.asarray(x0), "fr": jnp.asarray(fr)}
    y0 = np.append(x0, T)
    if typ == "LPC":
        Ry = np.asarray(fns["Ry"](jnp.asarray(y0), pv, a))
        w = np.linalg.svd(Ry)[2][-1]
        a["c"] = jnp.asarray(w / (w @ w))

        def G(z, p, a):
            pp = _with(p, a["k"], z[-1:])
            y, w = z[:n + 1], z[n + 1:2 * n + 2]
            Rw = jax.jvp(lambda s: R(s, pp, a), (y,), (w,))[1]
            return jnp.concatenate([R(y, pp, a), Rw, (a["c"] @ w - 1.0)[None]])

        return DefiningSystem(key, G, np.concatenate([y0, w, [v]]), pvec, a, {},
                              {"period": n})
    if typ == "BPC":
        return _bpc(problem, sp, method, R, M_dot, fns, key, a, y0, v)
    M = np.asarray(fns["M"](jnp.asarray(x0), T, pv))
    if typ == "PD":
        q, c = ds.eigenvector(M, -1.0)
        a["c"] = jnp.asarray(c)

        def G(z, p, a):
            pp = _with(p, a["k"], z[-1:])
            y, q = z[:n + 1], z[n + 1:2 * n + 1]
            return jnp.concatenate([R(y, pp, a), M_dot(y, pp, q) + q,
                                    (a["c"] @ q - 1.0)[None]])

        return DefiningSystem(key, G, np.concatenate([y0, q.real, [v]]), pvec, a, {},
                              {"period": n})
    theta = sp.data.get("theta")
    if theta is None:   # the complex multiplier nearest the unit circle
        mu = np.linalg.eigvals(M)
        mu = mu[mu.imag > 1e-9]
        theta = float(np.angle(mu[np.argmin(np.abs(np.abs(mu) - 1.0))]))
    theta = abs(float(theta))
    q, c = ds.eigenvector(M, np.exp(1j * theta))
    a["c"] = jnp.asarray(c)

    def G(z, p, a):
        pp = _with(p, a["k"], z[-1:])
        y, qr, qi, th = z[:n + 1], z[n + 1:2 * n + 1], z[2 * n + 1:3 * n + 1], z[3 * n + 1]
        Mqr, Mqi = M_dot(y, pp, qr), M_dot(y, pp, qi)
        co, si = jnp.cos(th), jnp.sin(th)
        return jnp.concatenate([R(y, pp, a), Mqr - co * qr + si * qi, Mqi - si * qr - co * qi,
                                jnp.stack([a["c"] @ qr - 1.0, a["c"] @ qi])])

    z = np.concatenate([y0, q.real, q.imag, [theta, v]])
    return DefiningSystem(key, G, z, pvec, a, {}, {"period": n, "theta": 3 * n + 1})


def _bpc(problem, sp, method, R, M_dot, fns, key, a, y0, v):
    """A pitchfork of cycles forced by the symmetry ``S``: for a cycle in ``Fix S`` (``S x(t) =
    x(t)``) a multiplier +1 of ``M`` on the antisymmetric subspace (``B`` its basis, ``q = B r``);
    for a cycle with ``x(t + T/2) = S x(t)`` a multiplier −1 of the half-period map ``S M½``.
    ``R_y`` is singular there (the symmetry-breaking direction), so the rows that keep the orbit
    symmetric are added (``Bᵀ x0 = 0``, or ``S φ(x0, T/2) = x0``) and the system is solved in
    least squares: consistent, because the parameters keep the symmetry."""
    n, S = problem.n, problem.symmetry
    if S is None:
        raise InputError(f"{sp.label}: a branch point of cycles persists under parameter changes "
                         "only when a symmetry forces it; this problem declares none (symmetry=)")
    x0, T, pv = y0[:n], y0[n], jnp.asarray(sp_pvec(sp, problem))
    M = np.asarray(fns["M"](jnp.asarray(x0), T, pv))
    size = 1.0 + float(np.max(np.abs(x0)))
    if float(np.max(np.abs(S @ x0 - x0))) < 1e-8 * size:
        w, V = np.linalg.eig(S)
        B = np.real(V[:, np.real(w) < 0])
        r, c = ds.eigenvector(B.T @ M @ B, 1.0)
        a.update(c=jnp.asarray(c), B=jnp.asarray(B))

        def G(z, p, a):
            pp = _with(p, a["k"], z[-1:])
            y, r = z[:n + 1], z[n + 1:-1]
            q = a["B"] @ r
            return jnp.concatenate([R(y, pp, a), a["B"].T @ (M_dot(y, pp, q) - q),
                                    (a["c"] @ r - 1.0)[None], a["B"].T @ y[:n]])

        return DefiningSystem(key + ("fixed",), G, np.concatenate([y0, r.real, [v]]),
                              np.asarray(pv), a, {}, {"period": n}, least_squares=True)
    x_half = np.asarray(fns["half"](jnp.asarray(x0), T, pv))
    if float(np.max(np.abs(S @ x_half - x0))) > 1e-6 * size:
        raise InputError(f"{sp.label}: the cycle is not symmetric (neither S x(t) = x(t) nor "
                         "x(t + T/2) = S x(t)), so this branch point is not forced by the symmetry "
                         "and has no sensitivity")
    Mh = S @ np.asarray(fns["Mhalf"](jnp.asarray(x0), T, pv))
    P = _period_map(problem, method)
    half = lambda y, pp: P(y[:n], y[n], pp, 2)  # noqa: E731
    q, c = ds.eigenvector(Mh, -1.0)
    a.update(c=jnp.asarray(c), S=jnp.asarray(S))

    def G(z, p, a):
        pp = _with(p, a["k"], z[-1:])
        y, q = z[:n + 1], z[n + 1:2 * n + 1]
        return jnp.concatenate([R(y, pp, a), a["S"] @ M_dot(y, pp, q, 2) + q,
                                (a["c"] @ q - 1.0)[None], a["S"] @ half(y, pp) - y[:n]])

    return DefiningSystem(key + ("half",), G, np.concatenate([y0, q.real, [v]]),
                          np.asarray(pv), a, {}, {"period": n}, least_squares=True)


def sp_pvec(sp, problem) -> np.ndarray:
    """All parameter values of ``sp`` as the problem's vector (defaults for those it lacks)."""
    return problem.param_vector({**problem.params,
                                 **{k: v for k, v in sp.params.items() if k in problem.params}})


def _orbit_method(sp):
    from .orbits import Shooting, method_from_settings

    branch = getattr(sp, "_branch", None)
    method = method_from_settings(branch.settings) if branch is not None else None
    return method if isinstance(method, Shooting) else Shooting()


def defining_system(sp, problem=None) -> DefiningSystem:
    """The defining system of the special point ``sp`` at its located values (not yet refined)."""
    problem = problem if problem is not None else sp.resolved_problem()
    if problem is None:
        raise InputError(f"{sp.label}: the problem it belongs to is unknown; pass problem=")
    if sp.type not in SUPPORTED:
        raise InputError(f"{sp.label}: no sensitivity for points of type {sp.type} (known: "
                         f"{', '.join(SUPPORTED)})")
    names = problem.param_names
    pvec = jnp.asarray(sp_pvec(sp, problem))
    x = np.asarray(sp.x, float)
    critical = list(sp.varying) if sp.varying else [sp.param]
    ks = [names.index(c) for c in critical]
    vs = [float(sp.params[c]) for c in critical]
    two = sp.type in ("GH", "BT")
    if two != (len(critical) == 2):
        raise InputError(f"{sp.label}: a {sp.type} point must come from "
                         + ("a two-parameter curve" if two else "a one-parameter branch"))
    cycle = sp.type in ("LPC", "PD", "NS", "BPC")
    if cycle != (sp.branch_kind == "cycles"):
        raise InputError(f"{sp.label}: a {sp.type} point of a {sp.branch_kind} branch has no "
                         "defining system here")
    if sp.type == "LP":
        s = _lp(problem, x, pvec, ks[0], vs[0])
    elif sp.type == "BP":
        s = _symmetric_bp(problem, x, pvec, ks[0], vs[0], sp.label)
    elif sp.type == "H":
        omega = sp.data.get("omega")
        if not omega:
            raise InputError(f"{sp.label}: a Hopf point needs its frequency omega")
        s = _hopf(problem, x, pvec, ks[0], vs[0], float(omega),
                  with_l1=sp.data.get("l1") is not None or "l1" not in sp.data)
    elif sp.type == "GH":
        s = _gh(problem, x, pvec, ks, vs, float(sp.data["omega"]))
    elif sp.type == "BT":
        s = _bt(problem, x, pvec, ks, vs)
    else:
        s = _cycle(problem, sp, _orbit_method(sp), sp.type, pvec, ks[0], vs[0])
    n_c = len(critical)
    s.critical = {c: len(s.z) - n_c + i for i, c in enumerate(critical)}
    return s


def _wrt(problem, wrt, critical, label) -> list:
    names = problem.param_names
    if wrt is None:
        return [p for p in names if p not in critical]
    if isinstance(wrt, str):
        wrt = [w for w in wrt.split(",")]
    out = []
    for p in wrt:
        p = str(p).strip()
        if p not in names:
            raise InputError(f"unknown parameter {p!r} in wrt; {problem.name} has "
                             f"{', '.join(names)}")
        if p in critical:
            raise InputError(f"{p!r} is the critical parameter of {label} (continued along its "
                             "branch), not one to differentiate with respect to")
        if p not in out:
            out.append(p)
    if not out:
        raise InputError("wrt names no parameter")
    return out


def sensitivity(sp, wrt: Iterable[str] | str | None = None, *, problem=None,
                l1: bool = True) -> Sensitivity:
    """Exact derivatives of the special point ``sp`` (H, LP, BP; LPC, PD, NS, BPC; GH, BT) with
    respect to the parameters ``wrt`` (default: every parameter not continued), by the implicit
    function theorem on its defining system. ``d = sensitivity(h); d["v"]["kx"]`` is ``dv_H/dk_x``
    in the problem's units (m/s per N/m); ``d["omega"]``, ``d["l1"]`` at H, ``d["period"]`` on
    cycle points, ``d["theta"]`` at NS; ``d.elasticities``; ``d.to_dict()`` is the JSON form.
    ``l1=False`` leaves out l1 at H: its fourth derivatives are most of the cost on a large
    model (the bogie's compile, 150 s of 160)."""
    from .branch import SpecialPoint

    if not isinstance(sp, SpecialPoint):
        raise InputError(f"sensitivity: expected a special point (branch.special('H', 1) or "
                         f"branch.point('H1')), got {type(sp).__name__}")
    problem = problem if problem is not None else sp.resolved_problem()
    system = defining_system(sp, problem)
    if not l1:
        system.quantities.pop("l1", None)
    critical = list(system.critical)
    names = _wrt(problem, wrt, critical, sp.label)
    system.z = solve(problem, system)
    moved = abs(system.z[-1] - float(sp.params[critical[-1]]))
    if moved > 1e-6 * (1 + abs(float(sp.params[critical[-1]]))):
        raise NumericalError(f"{sp.label}: Newton's method on its defining system went to "
                             f"{critical[-1]}={system.z[-1]:.10g}, far from the located "
                             f"{sp.params[critical[-1]]:.10g}: another point of the same type")
    idx = [problem.param_names.index(p) for p in names]
    d, vals = derivatives(problem, system, idx)
    params = {k: float(v) for k, v in zip(problem.param_names, np.asarray(system.pvec))}
    params.update({c: vals[c] for c in critical})
    units = {name: unit(problem.units, name) for name in list(problem.param_names)}
    t = unit(problem.units, "t")
    units.update({"omega": f"rad/{t}" if t else "rad per time unit", "period": t,
                  "theta": "rad", "l1": ""})
    units = {k: v for k, v in units.items() if k in params or k in vals}
    return Sensitivity(
        label=sp.label, type=sp.type, params=params, critical=tuple(critical), wrt=tuple(names),
        values=vals, units=units, problem=problem.name,
        derivatives={q: {p: float(dq[i]) for i, p in enumerate(names)} for q, dq in d.items()})
