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

Not yet: switching surfaces (refused: use :class:`~contin.Shooting`), re-meshing at checkpoints.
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
    flow_steps : RK4 steps per period for ``orbit``/``extent``/``unknowns`` (integrating the
        flow from ``x0``); 0: ``5 N``; rounded up to a multiple of ``N``.
    linear : ``"auto"``, ``"dense"`` (the full Jacobian is packed: BPC test, PD/BPC switching)
        or ``"condensed"`` (not packed); every Newton solve is by condensation.
    dense_max : ``"auto"`` is dense up to this many unknowns.
    initial_amplitude, hopf_shift, max_period : as for :class:`~contin.Shooting`.

    Problems with switching surfaces are refused (use Shooting).
    """

    ntst: int = 40
    ncol: int = 4
    flow_steps: int = 0
    mesh: "tuple | None" = None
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

    def size(self, n: int) -> int:
        return self.nodes * n + 1

    def period(self, y, n: int) -> float:
        return float(y[self.nodes * n])

    def states(self, y, n: int) -> np.ndarray:
        """The node values ``x_k`` (``(N, n)``) of the unknowns ``y``."""
        return np.asarray(y[: self.nodes * n], float).reshape(self.nodes, n) / self.scale[:, None]

    def packed(self, X, period: float) -> np.ndarray:
        """``y`` of the node values ``X`` (``(N, n)``) and the period."""
        return np.concatenate([(np.asarray(X, float) * self.scale[:, None]).ravel(),
                               [float(period)]])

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
        return self.packed(X, period), self.packed(D, 0.0)

    def push(self, w, n):
        """The switch onto the period-doubled orbit (``self`` is the doubled method): ``+w`` at
        the nodes of the first half of the period and ``−w`` on the second, the sign pattern of
        the critical Floquet eigenvector (``v(s + ½) = −v(s)`` on the doubled orbit); the
        direction is orthogonal to every orbit traversed twice, so Newton's method cannot fall
        back onto the single orbit. (Not the eigenvector propagated around the orbit.)"""
        sign = np.where(cm.node_positions(self.tau, self.ncol) < 0.5, 1.0, -1.0)
        return self.packed(sign[:, None] * np.asarray(w, float)[None, :], 0.0)

    def linear_for(self, unknowns: int) -> str:
        if self.linear == "auto":
            return "dense" if unknowns <= self.dense_max else "gmres"
        return "dense" if self.linear == "dense" else "gmres"

    def doubled(self) -> "Collocation":
        mesh = None if self.mesh is None else tuple(np.concatenate(
            [self.tau / 2, 0.5 + self.tau[1:] / 2]))
        return dataclasses.replace(self, ntst=2 * self.ntst, flow_steps=2 * self.flow_steps,
                                   mesh=mesh)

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
        return jnp.asarray(self.tau)

    # -- compiled functions ----------------------------------------------------------------------
    def compiled(self, problem, linear: str) -> dict:
        from ..normal_forms import bilinear

        if problem.g_or_none is not None:
            raise InputError("collocation does not handle switching surfaces yet; use Shooting "
                             "(method=contin.Shooting(...), CLI --method rk4)")
        dense = linear == "dense"
        key = (self.name, self.ntst, self.ncol, self.steps, "dense" if dense else "condensed")

        def build():
            f, n, steps = problem.f, problem.n, self.steps
            system = lin.System(f, n, self.ntst, self.ncol)
            label = (f"cycles-correct:{problem.name}:colloc{self.ntst}x{self.ncol}:"
                     f"{'dense' if dense else 'condensed'}")

            def extent(x0, T, pvec):
                xs = trajectory(f, x0, T, pvec, steps, "rk4")
                return jnp.stack([xs.min(axis=0), xs.max(axis=0)])

            def sample(x0, T, pvec, s):
                """The RK4 orbit (``steps`` uniform steps) at the nodes ``s``, by cubic Hermite
                interpolation between the steps."""
                xs = trajectory(f, x0, T, pvec, steps, "rk4")
                fs = jax.vmap(lambda x: f(x, pvec))(xs)
                i = jnp.clip(jnp.floor(s * steps).astype(int), 0, steps - 1)
                th = (s * steps - i)[:, None]
                dt = T / steps
                h00, h10 = (1 + 2 * th) * (1 - th) ** 2, th * (1 - th) ** 2
                h01, h11 = th ** 2 * (3 - 2 * th), th ** 2 * (th - 1)
                return (h00 * xs[i] + h10 * dt * fs[i] + h01 * xs[i + 1]
                        + h11 * dt * fs[i + 1])

            return {
                "residual": system.residual,
                "correct": lin.make_corrector(system, label, dense),
                "pencil": jax.jit(lambda y, pvec, mesh: jnp.stack(system.pencil(
                    jnp.append(y, pvec[0]), {"p": pvec, "k": 0, "mesh": mesh,
                                             "cx": jnp.zeros((self.ntst, self.ncol, n)),
                                             "cdx": jnp.zeros((self.ntst, self.ncol, n))}))),
                "sample": jax.jit(sample),
                "f": jax.jit(f),
                "jac": jax.jit(jax.jacfwd(f)),
                "extent": jax.jit(extent),
                "orbit": jax.jit(lambda x0, T, pvec: trajectory(f, x0, T, pvec, steps, "rk4")),
                "Bu": bilinear(system.residual, f"cycles-Bu:{problem.name}:colloc"),
            }

        return problem.cached(key, build)

    def _pencil(self, fns, y, pvec, n):
        """``(P, S)`` of the periodic QR reduction at the orbit ``y`` (the phase reference is not
        involved)."""
        P, S = np.asarray(fns["pencil"](np.asarray(y, float), np.asarray(pvec, float),
                                        self.tau))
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
    s_new = cm.node_positions(new.tau, new.ncol)
    tau, ncol = old.tau, old.ncol
    j = np.clip(np.searchsorted(tau, s_new, side="right") - 1, 0, old.ntst - 1)
    xi = (s_new - tau[j]) / (tau[j + 1] - tau[j])
    L, _ = cm._lagrange(np.linspace(0.0, 1.0, ncol + 1), xi)
    Xi = np.asarray(X)[cm.intervals(old.ntst, ncol)]               # (ntst, ncol+1, n)
    return np.einsum("ki,kin->kn", L, Xi[j])
