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
from typing import Iterable

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InputError, NumericalError
from .units import unit
from .defining_systems import DefiningSystem, defining_system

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
