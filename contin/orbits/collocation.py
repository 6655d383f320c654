"""Orthogonal collocation (:class:`Collocation`, an :class:`~contin.orbits.base.OrbitMethod`):
periodic orbits as piecewise polynomials on a mesh in ``s = t/T ∈ [0, 1]``, as in AUTO (NTST,
NCOL).

Mesh (:mod:`.collocation_mesh`): ``ntst`` intervals, uniform or a given ``mesh`` (chosen once for a
branch, e.g. by :meth:`Collocation.adapted`, and kept fixed along it: a mesh that moved between
points would make the residual non-smooth in the parameter). On each interval the orbit is the
Lagrange polynomial through ``ncol + 1`` equally spaced nodes; neighbouring intervals share their
end nodes and the last ends on node 0, so there are ``N = ntst·ncol`` nodes. Unknowns
``y = (z_0, ..., z_{N−1}, T)`` with ``z_k = √w_k x_k``, ``w_k`` the node's quadrature weight:
the Euclidean norm of ``y`` is the orbit's integral norm (AUTO's), so the engine's default step
sizes serve collocation as they serve shooting. Residual (``N n + 1`` rows, square ``R_y``):

    x'(s_jc)/h_j − T f(x(s_jc), p) = 0    at the ncol Gauss–Legendre points of each interval,
    Σ_j h_j Σ_c w_c (x(s_jc) − x_ref(s_jc))·x_ref'(s_jc) = 0    (AUTO's integral phase condition),

``x_ref`` the previous orbit (its values and ``s``-derivative at the collocation points are the
traced args ``cx``, ``cdx``; the mesh is the traced arg ``mesh``; all set by
:meth:`Collocation.reference_args`).

Linear algebra (:mod:`.collocation_linear`): Newton's method by condensation of parameters (the
interior node values eliminated per interval, batched; a dense solve of the ``ntst·n + 2``
mesh values, period and parameter), and the Floquet multipliers by a periodic QR reduction of the
condensed blocks (QZ of the final pencil), accurate when they span many decades.
``linear="dense"`` packs the full Jacobian (assembled from the blocks) for the branch-point test
and switching at PD/BPC and for the LPC curve; ``"condensed"`` does not (the engine's matrix-free
path: no BPC test); ``"auto"``: dense up to ``dense_max`` unknowns.

``orbit(x0, T, pvec)`` and ``extent`` receive only ``x0`` and ``T`` (the cycle curve's
interface), so they integrate the flow from ``x0`` with fixed RK4 steps (``5 N`` per period by
default, ``flow_steps``), as does :meth:`Collocation.unknowns` (sampling an orbit onto the nodes).

Switching surfaces (:mod:`.collocation_surfaces`): the crossings are mesh points with unknown
positions and ``g = 0`` as equations; the layout changes only where an orbit begins or ceases to
cross a surface (after a GR point), the branch then going on from the same orbit on the new
layout. ``extent`` and the GR test functions are those of the collocation orbit itself
(:meth:`Collocation.summary`).

Not yet: re-meshing at checkpoints.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import InputError, NumericalError
from ..integrate import trajectory
from . import collocation_linear as lin
from . import collocation_surfaces as cs
from . import collocation_mesh as cm
from .base import OrbitMethod

# kept under their old names for callers of the first version
collocation_matrices = cm.collocation_matrices
_intervals = cm.intervals


def make_residual(f, n: int, ntst: int, ncol: int):
    """The collocation residual ``R(u, args)``, ``args = {p, k, mesh, cx, cdx}``."""
    return lin.System(f, n, ntst, ncol).residual


@dataclass(frozen=True)
class Collocation(OrbitMethod):
    """Periodic orbits by orthogonal collocation (AUTO's method); ``y = (z_0, ..., z_{N−1}, T)``,
    the weighted values at the ``N = ntst·ncol`` mesh nodes and the period.

    ntst : mesh intervals (AUTO's NTST).
    ncol : Gauss–Legendre collocation points per interval (AUTO's NCOL, 2 to 7), the polynomials'
        degree; the error at the mesh points is ``O(h^{2 ncol})`` (superconvergence).
    mesh : the ``ntst + 1`` mesh points from 0 to 1 (None: uniform); :meth:`adapted` gives a
        method whose mesh equidistributes the error of a given orbit.
    crossings : on a problem with switching surfaces, ``((mesh index, surface index), ...)``:
        the mesh points where the orbit crosses a surface (the first at index 0, ``s = 0``);
        chosen by contin from the orbit where a branch starts and after each grazing point
        (:mod:`.collocation_surfaces`); None or () for none.
    flow_steps : RK4 steps per period for ``orbit``/``extent``/``unknowns`` (integrating the
        flow from ``x0``); 0: ``5 N``; rounded up to a multiple of ``N``.
    linear : ``"auto"``, ``"dense"`` (the full Jacobian is packed: BPC test, PD/BPC switching)
        or ``"condensed"`` (not packed); every Newton solve is by condensation.
    dense_max : ``"auto"`` is dense up to this many unknowns.
    initial_amplitude, hopf_shift, max_period : as for :class:`~contin.Shooting`.

    On a problem with switching surfaces the mesh follows the crossings: each crossing is a
    mesh point whose position is an unknown, with ``g = 0`` there as an equation, the number of
    crossings fixed along a run; where an orbit begins or ceases to cross a surface (after a GR
    point) the branch goes on with a new layout (:mod:`.collocation_surfaces`).
    """

    ntst: int = 40
    ncol: int = 4
    flow_steps: int = 0
    mesh: "tuple | None" = None
    crossings: "tuple | None" = None
    linear: str = "auto"
    dense_max: int = 240
    initial_amplitude: float | None = None
    hopf_shift: float = 2e-3
    max_period: float = 50.0

    name = "collocation"
    prefix = "collocation"
    refine_hint = "raise --ntst; in Python Collocation(ntst=...)"

    def __post_init__(self):
        if int(self.ntst) != self.ntst or self.ntst < 2:
            raise InputError(f"Collocation: ntst must be an integer >= 2, got {self.ntst}")
        if int(self.ncol) != self.ncol or not 2 <= self.ncol <= 7:
            raise InputError(f"Collocation: ncol must be an integer from 2 to 7, got {self.ncol}")
        if self.flow_steps < 0:
            raise InputError(f"Collocation: flow_steps must be >= 0, got {self.flow_steps}")
        if self.linear not in ("auto", "dense", "condensed"):
            raise InputError(f"Collocation: linear must be 'auto', 'dense' or 'condensed', not "
                             f"{self.linear!r}")
        if self.initial_amplitude is not None and not (self.initial_amplitude > 0
                                                       and math.isfinite(self.initial_amplitude)):
            raise InputError("Collocation: initial_amplitude must be a positive number, got "
                             f"{self.initial_amplitude}")
        object.__setattr__(self, "mesh", cm.checked_mesh(self.mesh, int(self.ntst)))
        object.__setattr__(self, "crossings", _checked_crossings(self.crossings, int(self.ntst)))

    # -- layout -------------------------------------------------------------------------------
    @property
    def nodes(self) -> int:
        """The number of distinct mesh nodes ``N = ntst·ncol``."""
        return int(self.ntst) * int(self.ncol)

    @property
    def steps(self) -> int:
        """RK4 steps per period of the flow (a multiple of the node count)."""
        N = self.nodes
        want = self.flow_steps or 5 * N
        return N * max(1, -(-int(want) // N))

    @functools.cached_property
    def tau(self) -> np.ndarray:
        """The mesh points (``ntst + 1``)."""
        return cm.mesh_array(self.mesh, int(self.ntst))

    @functools.cached_property
    def scale(self) -> np.ndarray:
        """``√w_k`` of the nodes: ``z_k = √w_k x_k``."""
        return np.sqrt(cm.node_weights(self.tau, int(self.ncol)))

    @property
    def n_sigma(self) -> int:
        """How many crossing positions are unknowns (all but the first, at ``s = 0``)."""
        return max(len(self.crossings or ()) - 1, 0)

    def size(self, n: int) -> int:
        return self.nodes * n + 1 + self.n_sigma

    def sigma_of(self, y, n: int) -> np.ndarray:
        """The crossing positions ``σ_2..σ_c`` held in ``y`` (in ``s``)."""
        i = self.nodes * n + 1
        return np.asarray(y[i:i + self.n_sigma], float)

    def actual_tau(self, y, n: int) -> np.ndarray:
        """The mesh of the orbit ``y``: the reference mesh, each piece between two crossings
        mapped onto the crossings' positions."""
        return self.mapped_tau(self.sigma_of(y, n))

    def mapped_tau(self, sigma) -> np.ndarray:
        """The reference mesh with its pieces mapped onto the crossing positions ``sigma``
        (``σ_2..σ_c``)."""
        if not self.n_sigma:
            return self.tau
        b = [q[0] for q in self.crossings] + [int(self.ntst)]
        sig = np.concatenate([[0.0], np.asarray(sigma, float), [1.0]])
        out = self.tau.copy()
        for q in range(len(b) - 1):
            lo, hi = self.tau[b[q]], self.tau[b[q + 1]]
            seg = slice(b[q], b[q + 1] + 1)
            out[seg] = sig[q] + (self.tau[seg] - lo) * (sig[q + 1] - sig[q]) / (hi - lo)
        out[0], out[-1] = 0.0, 1.0
        return out

    def period(self, y, n: int) -> float:
        return float(y[self.nodes * n])

    def states(self, y, n: int) -> np.ndarray:
        """The node values ``x_k`` (``(N, n)``) of the unknowns ``y``."""
        return np.asarray(y[: self.nodes * n], float).reshape(self.nodes, n) / self.scale[:, None]

    def packed(self, X, period: float, sigma=None) -> np.ndarray:
        """``y`` of the node values ``X`` (``(N, n)``), the period and the crossing positions
        (default: the reference mesh's)."""
        if sigma is None:
            sigma = [self.tau[q[0]] for q in (self.crossings or ())[1:]]
        return np.concatenate([(np.asarray(X, float) * self.scale[:, None]).ravel(),
                               [float(period)], np.asarray(sigma, float).ravel()])

    def start_point(self, y, n: int) -> np.ndarray:
        return np.asarray(y[:n], float) / self.scale[0]

    def unknowns(self, fns, x0, period, pvec, n):
        s = cm.node_positions(self.tau, self.ncol)
        X = np.asarray(fns["sample"](jnp.asarray(x0, dtype=float), float(period),
                                     jnp.asarray(pvec), jnp.asarray(s)))
        return self.packed(X, period)

    def hopf_guess(self, x_star, q, eps, period):
        s = cm.node_positions(self.tau, self.ncol)
        D = (np.asarray(q)[None, :] * np.exp(2j * math.pi * s)[:, None]).real
        X = np.asarray(x_star)[None, :] + 2 * eps * D
        return self.packed(X, period), self.packed(D, 0.0, np.zeros(self.n_sigma))

    def push(self, w, n):
        """The switch onto the period-doubled orbit (``self`` is the doubled method): ``+w`` at
        the nodes of the first half of the period and ``−w`` on the second, the sign pattern of
        the critical Floquet eigenvector (``v(s + ½) = −v(s)`` on the doubled orbit); the
        direction is orthogonal to every orbit traversed twice, so Newton's method cannot fall
        back onto the single orbit. (Not the eigenvector propagated around the orbit.)"""
        sign = np.where(cm.node_positions(self.tau, self.ncol) < 0.5, 1.0, -1.0)
        return self.packed(sign[:, None] * np.asarray(w, float)[None, :], 0.0,
                           np.zeros(self.n_sigma))

    def linear_for(self, unknowns: int) -> str:
        if self.linear == "auto":
            return "dense" if unknowns <= self.dense_max else "gmres"
        return "dense" if self.linear == "dense" else "gmres"

    def doubled(self) -> "Collocation":
        mesh = None if self.mesh is None else tuple(np.concatenate(
            [self.tau / 2, 0.5 + self.tau[1:] / 2]))
        crossings = None if not self.crossings else tuple(
            self.crossings + tuple((b + int(self.ntst), j) for b, j in self.crossings))
        return dataclasses.replace(self, ntst=2 * self.ntst, flow_steps=2 * self.flow_steps,
                                   mesh=mesh, crossings=crossings)

    # -- the adaptive mesh -----------------------------------------------------------------------
    def corrected(self, problem, x0, period: float, params: dict | None = None,
                  y: np.ndarray | None = None) -> np.ndarray:
        """The collocation orbit ``y`` at fixed parameters ``params`` (default: the problem's),
        by Newton's method from the orbit through ``x0`` with period ``period`` (or from the
        unknowns ``y``)."""
        from ..continuation import Corrector, Settings
        from ..problem import load_problem

        problem = load_problem(problem) if isinstance(problem, str) else problem
        n = problem.n
        pvec = problem.param_vector({**problem.params, **(params or {})})
        fns = self.compiled(problem, "gmres")
        if y is None:
            y = self.unknowns(fns, x0, float(period), pvec, n)
        holder = type("Args", (), {})()
        holder.args = {"p": jnp.asarray(pvec), "k": jnp.asarray(0, dtype=jnp.int32),
                       **self.reference_args(fns, y, pvec, n)}
        u = np.append(y, pvec[0])
        pt = Corrector(fns["correct"], holder, Settings())(u, np.eye(u.size)[-1])
        if pt is None:
            raise NumericalError("Collocation: Newton's method did not converge on the orbit; "
                                 "give a closer orbit or more intervals")
        return pt.u[:-1]

    def adapted(self, problem, x0, period: float, params: dict | None = None,
                ntst: int | None = None, rounds: int = 3) -> "Collocation":
        """This method with a mesh of ``ntst`` intervals (default: as many as now; ``rounds >= 1``) that
        equidistributes the error of the orbit through ``x0`` with period ``period`` at the
        parameters ``params`` (default: the problem's): the orbit is corrected on the current
        mesh (parameters fixed), the mesh equidistributed
        (:func:`.collocation_mesh.equidistributed`) and the orbit corrected again on the new mesh,
        ``rounds`` times. Choose the mesh once, where a branch starts, and use the returned
        method for the whole branch."""
        from ..problem import load_problem

        problem = load_problem(problem) if isinstance(problem, str) else problem
        n = problem.n
        method = self
        y = method.corrected(problem, x0, period, params)
        for r in range(rounds):
            X, T = method.states(y, n), method.period(y, n)
            # the interval count changes in the last round only, on an already adapted mesh
            m = (ntst or method.ntst) if r == rounds - 1 else method.ntst
            mesh = cm.equidistributed(X, method.tau, method.ncol, m)
            new = dataclasses.replace(method, ntst=len(mesh) - 1, mesh=tuple(mesh))
            y = new.corrected(problem, None, T, params, y=new.packed(_resampled(X, method, new), T))
            method = new
        return method

    # -- the phase condition's reference --------------------------------------------------------
    def reference_args(self, fns, y, pvec, n) -> dict:
        """The mesh, and the reference orbit ``y`` at the collocation points: values ``cx`` and
        derivatives ``cdx`` (with respect to ``s = t/T``)."""
        _, _, L, D = cm.collocation_matrices(self.ncol)
        Xi = self.states(y, n)[self._intervals]
        cx = np.einsum("ci,jin->jcn", L, Xi)
        cdx = np.einsum("ci,jin->jcn", D, Xi) / self._widths[:, None, None]
        return {"mesh": self._mesh_traced, "cx": jnp.asarray(cx), "cdx": jnp.asarray(cdx)}

    @functools.cached_property
    def _intervals(self) -> np.ndarray:
        return cm.intervals(int(self.ntst), int(self.ncol))

    @functools.cached_property
    def _widths(self) -> np.ndarray:
        return np.diff(self.tau)

    @functools.cached_property
    def _mesh_traced(self):
        """The mesh argument of the compiled functions: the reference mesh, with the crossings'
        mesh indices and surfaces where there are any (traced: one compilation per count)."""
        if self.crossings:
            return lin.traced_layout(self.tau, self.crossings, int(self.ntst))
        return jnp.asarray(self.tau)

    # -- compiled functions ----------------------------------------------------------------------
    def compiled(self, problem, linear: str) -> dict:
        from ..normal_forms import bilinear
        from ..nonsmooth import hermite_max

        g = problem.g_or_none
        if self.crossings and g is None:
            raise InputError("Collocation: crossings= needs a problem with switching surfaces")
        if self.crossings and max(j for _, j in self.crossings) >= len(problem.surface_names):
            raise InputError("Collocation: a crossing names a surface the problem does not have")
        dense = linear == "dense"
        c = len(self.crossings or ())
        key = (self.name, self.ntst, self.ncol, self.steps, "dense" if dense else "condensed", c)

        def build():
            f, n, steps, ntst, ncol = problem.f, problem.n, self.steps, self.ntst, self.ncol
            system = lin.System(f, n, ntst, ncol, g, c)
            label = (f"cycles-correct:{problem.name}:colloc{ntst}x{ncol}:"
                     f"{'dense' if dense else 'condensed'}:c{c}")
            Q = 2 * ncol
            Ls, Ds = (jnp.asarray(a) for a in cm._lagrange(np.linspace(0.0, 1.0, ncol + 1),
                                                            np.linspace(0.0, 1.0, Q + 1)))

            def extent(x0, T, pvec):
                xs = trajectory(f, x0, T, pvec, steps, "rk4", g)
                return jnp.stack([xs.min(axis=0), xs.max(axis=0)])

            def sample(x0, T, pvec, s):
                """The RK4 orbit (``steps`` uniform steps) at the nodes ``s``, by cubic Hermite
                interpolation between the steps."""
                xs = trajectory(f, x0, T, pvec, steps, "rk4", g)
                fs = jax.vmap(lambda x: f(x, pvec))(xs)
                i = jnp.clip(jnp.floor(s * steps).astype(int), 0, steps - 1)
                th = (s * steps - i)[:, None]
                dt = T / steps
                h00, h10 = (1 + 2 * th) * (1 - th) ** 2, th * (1 - th) ** 2
                h01, h11 = th ** 2 * (3 - 2 * th), th ** 2 * (th - 1)
                return (h00 * xs[i] + h10 * dt * fs[i] + h01 * xs[i + 1]
                        + h11 * dt * fs[i + 1])

            def polynomial(y, pvec, mesh):
                """The orbit at ``Q + 1`` points of each interval and its ``s``-derivative."""
                u = jnp.append(y, pvec[0])
                h, sq = system.geometry(mesh, u)
                Xi = system.nodes(u, sq)
                return (jnp.einsum("qi,jin->jqn", Ls, Xi),
                        jnp.einsum("qi,jin->jqn", Ds, Xi) / h[:, None, None], h / Q)

            def highest(v, dv, hs):
                """The largest value of each column of ``v`` (``(ntst, Q + 1, k)``), cubic
                Hermite between the points (slopes ``dv``, widths ``hs`` per interval)."""
                hh = jnp.broadcast_to(hs[:, None], v[:, :-1, 0].shape).ravel()

                def one(a, da):
                    return jnp.max(jax.vmap(hermite_max)(a[:, :-1].ravel(), da[:, :-1].ravel(),
                                                         a[:, 1:].ravel(), da[:, 1:].ravel(), hh))

                return jax.vmap(one, in_axes=(2, 2))(v, dv)

            def poly_summary(y, pvec, mesh):
                """Per-state minimum and maximum of the collocation orbit and, per surface,
                ``[max g_j, min g_j]`` (``(k, 2)``), between the points by cubic Hermite."""
                x, dx, hs = polynomial(y, pvec, mesh)
                lo, hi = -highest(-x, -dx, hs), highest(x, dx, hs)
                if g is None:
                    return lo, hi, jnp.zeros((0, 2))
                G, dG = jax.vmap(jax.vmap(lambda z, d: jax.jvp(lambda w: g(w, pvec), (z,),
                                                               (d,))))(x, dx)
                return lo, hi, jnp.stack([highest(G, dG, hs), -highest(-G, -dG, hs)], axis=1)

            def poly_at(y, pvec, mesh, s):
                """The collocation orbit at the positions ``s`` in [0, 1]."""
                u = jnp.append(y, pvec[0])
                tau = system.actual_mesh(u, mesh)
                h, sq = jnp.diff(tau), system.scales(mesh)
                Xi = system.nodes(u, sq)
                j = jnp.clip(jnp.searchsorted(tau, s, side="right") - 1, 0, ntst - 1)
                xi = (s - tau[j]) / h[j]
                nodes = jnp.linspace(0.0, 1.0, ncol + 1)
                diff = xi[:, None] - nodes[None, :]                       # (M, ncol+1)
                den = np.array([np.prod([a - b for b in np.linspace(0, 1, ncol + 1) if b != a])
                                for a in np.linspace(0, 1, ncol + 1)])
                L = jnp.stack([jnp.prod(diff[:, [m for m in range(ncol + 1) if m != i]], axis=1)
                               / den[i] for i in range(ncol + 1)], axis=1)
                return jnp.einsum("mi,min->mn", L, Xi[j])

            fns = {
                "residual": system.residual,
                "correct": lin.make_corrector(system, label, dense),
                "pencil": jax.jit(lambda y, pvec, mesh: jnp.stack(system.pencil(
                    jnp.append(y, pvec[0]), {"p": pvec, "k": 0, "mesh": mesh,
                                             "cx": jnp.zeros((ntst, ncol, n)),
                                             "cdx": jnp.zeros((ntst, ncol, n))}))),
                "sample": jax.jit(sample),
                "f": jax.jit(f),
                "jac": jax.jit(jax.jacfwd(f)),
                "extent": jax.jit(extent),
                "orbit": jax.jit(lambda x0, T, pvec: trajectory(f, x0, T, pvec, steps, "rk4", g)),
                "poly_summary": jax.jit(poly_summary),
                "poly_at": jax.jit(poly_at),
                "Bu": bilinear(system.residual, f"cycles-Bu:{problem.name}:colloc"),
            }
            if g is not None:
                fns["g"] = jax.jit(jax.vmap(g, in_axes=(0, None)))
                fns["fv"] = jax.jit(jax.vmap(f, in_axes=(0, None)))
                fns["gdot"] = jax.jit(jax.vmap(lambda z, d, pvec: jax.jvp(
                    lambda w: g(w, pvec), (z,), (d,))[1], in_axes=(0, 0, None)))
            return fns

        return problem.cached(key, build)

    # -- the orbit itself, and switching surfaces ------------------------------------------------
    def summary(self, fns, y, pvec, n):
        """``(lohi, extremes)`` of the collocation orbit ``y`` itself (not of a flow from its
        start): per-state min and max, and per surface ``[max g, min g]`` (None without
        surfaces)."""
        lo, hi, ext = fns["poly_summary"](np.asarray(y, float), np.asarray(pvec, float),
                                          self._mesh_traced)
        ext = np.asarray(ext)
        return np.stack([np.asarray(lo), np.asarray(hi)]), (ext if ext.size else None)

    def trajectory(self, fns, y, pvec, n):
        """The collocation orbit at ``steps + 1`` equally spaced times over one period."""
        s = np.linspace(0.0, 1.0, self.steps + 1)
        return np.asarray(fns["poly_at"](np.asarray(y, float), np.asarray(pvec, float),
                                         self._mesh_traced, s))

    def relaid(self, problem, fns, y, pvec, n):
        """``(method, origin)``: the layout the orbit ``y`` needs where it differs from this
        method's (an orbit that began or ceased to cross a surface), else None."""
        if problem.g_or_none is None:
            return None
        pv = np.asarray(pvec, float)
        X, tau = self.states(y, n), self.actual_tau(y, n)
        gfun = lambda pts: fns["g"](np.asarray(pts, float), pv)
        current = [(float(tau[b]), j) for b, j in (self.crossings or ())]
        balanced = cs.balanced(X, tau, self.ncol)
        if balanced and cs.unchanged(cs.grid_values(X, tau, self.ncol, gfun)[1], current):
            return None
        found = cs.crossings_of(X, tau, self.ncol, gfun)
        keep = cs.wanted(found, current, cs.kinks(
            X, tau, self.ncol, lambda pts: fns["fv"](np.asarray(pts, float), pv), found))
        if cs.same_layout(keep, current) and balanced:
            return None
        if not keep:
            mesh = cm.equidistributed(X, tau, self.ncol)
            return dataclasses.replace(self, mesh=tuple(mesh), crossings=None), 0.0
        s = np.array([c[0] for c in keep])
        x, dx = cs.evaluate(X, tau, self.ncol, s)
        dg = np.asarray(fns["gdot"](x, dx, pv))
        G = np.asarray(gfun(cs.evaluate(X, tau, self.ncol, np.linspace(0, 1, 8 * self.nodes,
                                                                        endpoint=False))[0]))
        span = np.ptp(G, axis=0) + 1e-300
        dgds = np.array([abs(dg[m, j]) / span[j] for m, (_, j) in enumerate(keep)])
        origin, mesh, marks = cs.layout(keep, X, tau, self.ncol, int(self.ntst), dgds)
        return dataclasses.replace(self, mesh=tuple(mesh), crossings=marks), origin

    def carried(self, old: "Collocation", u, origin: float, fns_old, pvec, n) -> np.ndarray:
        """The continuation vector ``u`` of ``old`` on this method's layout (chosen by
        ``old.relaid`` with the phase origin ``origin``): the crossings refined on the orbit,
        the old polynomial evaluated at the new nodes."""
        u = np.asarray(u, float)
        y, p = u[:-1], u[-1]
        X, tau, T = old.states(y, n), old.actual_tau(y, n), old.period(y, n)
        marks = self.crossings or ()
        if marks:
            pv = np.asarray(pvec, float)
            gfun = lambda pts: fns_old["g"](np.asarray(pts, float), pv)
            roots = cs.refined_roots(X, tau, old.ncol, gfun,
                                     origin + self.tau[[b for b, _ in marks]],
                                     [j for _, j in marks])
            o = roots[0]
            sig = np.mod(roots - o, 1.0)[1:]
        else:
            o, sig = origin, np.zeros(0)
        s = cm.node_positions(self.mapped_tau(sig), self.ncol)
        Xn = cs.evaluate(X, tau, old.ncol, s + o)[0]
        return np.append(self.packed(Xn, T, sig), p)

    def _pencil(self, fns, y, pvec, n):
        """``(P, S)`` of the periodic QR reduction at the orbit ``y`` (the phase reference is not
        involved)."""
        P, S = np.asarray(fns["pencil"](np.asarray(y, float), np.asarray(pvec, float),
                                        self._mesh_traced))
        return P, S

    def multipliers(self, fns, J, y, pvec, n):
        """By the periodic QR reduction of the condensed blocks at the orbit ``y`` (``J`` is not
        needed)."""
        return lin.pencil_multipliers(*self._pencil(fns, y, pvec, n))

    def monodromy(self, J, n: int) -> np.ndarray:
        """The monodromy matrix of the collocation system from its dense Jacobian (for the
        eigenvectors at a period doubling): the blocks are read off ``J``, condensed and reduced
        as for the multipliers, ``M = −S⁻¹ P``."""
        J = np.asarray(J)
        ntst, ncol = int(self.ntst), int(self.ncol)
        rows = J[: ntst * ncol * n].reshape(ntst, ncol * n, -1)
        cols = (cm.intervals(ntst, ncol)[:, :, None] * n + np.arange(n)).reshape(ntst, -1)
        K = np.stack([rows[j][:, cols[j]] for j in range(ntst)])
        system = lin.System(None, n, ntst, ncol)
        _, _, QAB = system.condense(jnp.asarray(K))
        m1 = (ncol - 1) * n
        Ab, Bb = np.asarray(QAB[:, m1:, :n]), np.asarray(QAB[:, m1:, n:])
        P, S = Ab[0], Bb[0]
        for A, B in zip(Ab[1:], Bb[1:]):
            Q = np.linalg.qr(np.vstack([S, A]), mode="complete")[0]
            low = Q[:, n:].T
            P, S = low[:, :n] @ P, low[:, n:] @ B
        return lin.pencil_monodromy(P, S)


def _resampled(X, old: Collocation, new: Collocation) -> np.ndarray:
    """The node values of the collocation polynomial ``X`` (on ``old``'s mesh) at ``new``'s
    nodes."""
    return cs.evaluate(X, old.tau, old.ncol, cm.node_positions(new.tau, new.ncol))[0]


def _checked_crossings(crossings, ntst: int):
    """The crossings as a tuple of ``(mesh index, surface index)`` pairs starting at mesh index
    0 and increasing (None or empty: None). Raises InputError otherwise."""
    if not crossings:
        return None
    try:
        out = tuple((int(b), int(j)) for b, j in crossings)
    except (TypeError, ValueError):
        raise InputError("Collocation: crossings must be (mesh index, surface index) pairs") \
            from None
    b = [q[0] for q in out]
    if b[0] != 0 or any(y <= x for x, y in zip(b, b[1:])) or b[-1] >= ntst \
            or min(q[1] for q in out) < 0:
        raise InputError("Collocation: crossings' mesh indices must start at 0 and increase "
                         f"below ntst = {ntst}, with surface indices >= 0")
    return out
