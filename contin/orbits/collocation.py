"""Orthogonal collocation (:class:`Collocation`, an :class:`~contin.orbits.base.OrbitMethod`):
periodic orbits as piecewise polynomials on a mesh in ``s = t/T ∈ [0, 1]``, as in AUTO (NTST,
NCOL).

Mesh: ``ntst`` uniform intervals of width ``h = 1/ntst``; on each, the orbit is the Lagrange
polynomial through ``ncol + 1`` equally spaced nodes. Neighbouring intervals share their end
nodes (continuity) and the last interval ends on node 0 (periodicity), so there are
``N = ntst·ncol`` distinct nodes, node ``k`` at ``s = k/N``. Unknowns
``y = (X_0, ..., X_{N-1}, T)`` (``size(n) = N n + 1``). Residual (``N n + 1`` rows, square
``R_y``):

    x'(z_jc)/h − T f(x(z_jc), p) = 0    at the ncol Gauss–Legendre points z_jc of each interval,
    Σ_j Σ_c h w_c (x(z_jc) − x_ref(z_jc))·x_ref'(z_jc) = 0    (AUTO's integral phase condition),

``x_ref`` the previous orbit (its values and ``s``-derivative at the collocation points are the
traced args ``cx``, ``cdx``, set by :meth:`Collocation.reference_args` after each accepted step).

Multipliers: the monodromy matrix of the collocation system, by eliminating each interval's
interior and end nodes from its collocation equations (``X_end = E_j X_start``) and multiplying
the blocks, ``M = E_{ntst-1} ··· E_0`` ("product of blocks"). This loses accuracy when the
multipliers span many decades (strongly damped or unstable orbits); a periodic Schur / QR
factorisation of the blocks is the follow-up.

Not yet (issue 14 follow-ups): an adaptive mesh (equidistribution of the error, AUTO's mesh
adaptation) — the mesh is uniform; condensation of parameters / a sparse LU for large ``n`` —
the corrector is dense (``jax.jacfwd`` + LU on ``N n + 2`` unknowns); switching surfaces
(non-smooth problems) — refused, use :class:`~contin.Shooting`.

``orbit(x0, T, pvec)`` and ``extent`` receive only ``x0`` and ``T`` (the cycle curve's
interface), so they integrate the flow from ``x0`` with fixed RK4 steps (``5 N`` steps per
period by default, ``flow_steps``), as do :meth:`unknowns` (sampling a given orbit onto the
mesh) and the multipliers when no dense Jacobian is at hand.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import InputError
from ..integrate import flow, trajectory
from . import floquet
from .base import OrbitMethod


def _lagrange(nodes: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values ``L[c, i] = ℓ_i(z_c)`` and derivatives ``D[c, i] = ℓ_i'(z_c)`` of the Lagrange
    basis on ``nodes``."""
    m = len(nodes)
    L = np.ones((len(z), m))
    D = np.zeros((len(z), m))
    for i in range(m):
        others = [j for j in range(m) if j != i]
        den = np.prod([nodes[i] - nodes[j] for j in others])
        for c, zc in enumerate(z):
            L[c, i] = np.prod([zc - nodes[j] for j in others]) / den
            D[c, i] = sum(np.prod([zc - nodes[j] for j in others if j != l])
                          for l in others) / den
    return L, D


def collocation_matrices(ncol: int):
    """Gauss–Legendre points and weights on [0, 1], and the Lagrange values / derivatives there
    of the basis on ``ncol + 1`` equally spaced nodes."""
    g, w = np.polynomial.legendre.leggauss(ncol)
    z, w = 0.5 * (g + 1.0), 0.5 * w
    L, D = _lagrange(np.linspace(0.0, 1.0, ncol + 1), z)
    return z, w, L, D


def _intervals(ntst: int, ncol: int) -> np.ndarray:
    """Node numbers of each interval, ``(ntst, ncol + 1)`` (the last ends on node 0)."""
    N = ntst * ncol
    return (np.arange(ntst)[:, None] * ncol + np.arange(ncol + 1)[None, :]) % N


def make_residual(f, n: int, ntst: int, ncol: int):
    """The collocation residual ``R(u, args)`` with ``args = {p, k, cx, cdx}`` (``cx``, ``cdx``:
    the reference orbit and its ``s``-derivative at the collocation points, ``(ntst, ncol, n)``).
    """
    N = ntst * ncol
    _, w, L, D = collocation_matrices(ncol)
    idx = jnp.asarray(_intervals(ntst, ncol))
    L, D, w = jnp.asarray(L), jnp.asarray(D), jnp.asarray(w)
    h = 1.0 / ntst

    def residual(u, args):
        pvec = args["p"].at[args["k"]].set(u[-1])
        T = u[N * n]
        X = u[: N * n].reshape(N, n)
        Xi = X[idx]                                        # (ntst, ncol+1, n)
        xc = jnp.einsum("ci,jin->jcn", L, Xi)
        dxc = jnp.einsum("ci,jin->jcn", D, Xi) / h
        fc = jax.vmap(lambda x: f(x, pvec))(xc.reshape(-1, n)).reshape(xc.shape)
        eqs = (dxc - T * fc).ravel()
        phase = h * jnp.einsum("c,jcn->", w, (xc - args["cx"]) * args["cdx"])
        return jnp.concatenate([eqs, phase[None]])

    return residual


@dataclass(frozen=True)
class Collocation(OrbitMethod):
    """Periodic orbits by orthogonal collocation (AUTO's method) on a uniform mesh; ``y = (X_0,
    ..., X_{N-1}, T)``, the values at the ``N = ntst·ncol`` mesh nodes and the period.

    ntst : mesh intervals (AUTO's NTST).
    ncol : Gauss–Legendre collocation points per interval (AUTO's NCOL), the polynomials'
        degree; the error at the mesh nodes is ``O(h^{2 ncol})`` (superconvergence).
    flow_steps : RK4 steps per period for ``orbit``/``extent``/``unknowns`` (integrating the
        flow from ``x0``); 0: ``5 N``; rounded up to a multiple of ``N``.
    initial_amplitude, hopf_shift, max_period : as for :class:`~contin.Shooting`.

    The mesh is uniform (an adaptive mesh is the next step), the corrector dense (condensation
    of parameters / a sparse LU for large ``n`` is the next step), and problems with switching
    surfaces are refused (use Shooting).
    """

    ntst: int = 40
    ncol: int = 4
    flow_steps: int = 0
    initial_amplitude: float | None = None
    hopf_shift: float = 2e-3
    max_period: float = 50.0

    name = "collocation"
    prefix = "collocation"
    refine_hint = "raise --ntst; in Python Collocation(ntst=...)"

    def __post_init__(self):
        if int(self.ntst) != self.ntst or self.ntst < 2:
            raise InputError(f"Collocation: ntst must be an integer >= 2, got {self.ntst}")
        if int(self.ncol) != self.ncol or not 1 <= self.ncol <= 7:
            raise InputError(f"Collocation: ncol must be an integer from 1 to 7, got {self.ncol}")
        if self.flow_steps < 0:
            raise InputError(f"Collocation: flow_steps must be >= 0, got {self.flow_steps}")
        if self.initial_amplitude is not None and not (self.initial_amplitude > 0
                                                       and math.isfinite(self.initial_amplitude)):
            raise InputError("Collocation: initial_amplitude must be a positive number, got "
                             f"{self.initial_amplitude}")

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

    def size(self, n: int) -> int:
        return self.nodes * n + 1

    def period(self, y, n: int) -> float:
        return float(y[self.nodes * n])

    def start_point(self, y, n: int) -> np.ndarray:
        return np.asarray(y[:n])

    def unknowns(self, fns, x0, period, pvec, n):
        orbit = np.asarray(fns["orbit"](jnp.asarray(x0, dtype=float), float(period),
                                        jnp.asarray(pvec)))
        X = orbit[:-1][:: self.steps // self.nodes]
        return np.concatenate([X.ravel(), [float(period)]])

    def hopf_guess(self, x_star, q, eps, period):
        s = np.arange(self.nodes) / self.nodes
        turn = np.exp(2j * math.pi * s)
        D = (q[None, :] * turn[:, None]).real
        X = np.asarray(x_star)[None, :] + 2 * eps * D
        return np.concatenate([X.ravel(), [period]]), np.concatenate([D.ravel(), [0.0]])

    def push(self, w, n):
        """First version: ``w`` at every node (the whole orbit shifted along ``w``), not the
        critical Floquet eigenvector propagated around the orbit."""
        W = np.tile(np.asarray(w, float), (self.nodes, 1))
        return np.concatenate([W.ravel(), [0.0]])

    def linear_for(self, unknowns: int) -> str:
        return "dense"

    def doubled(self) -> "Collocation":
        return dataclasses.replace(self, ntst=2 * self.ntst,
                                   flow_steps=2 * self.flow_steps)

    # -- the phase condition's reference --------------------------------------------------------
    def reference_args(self, fns, y, pvec, n) -> dict:
        """The reference orbit ``y`` at the collocation points: values ``cx`` and derivatives
        ``cdx`` (with respect to ``s = t/T``)."""
        _, _, L, D = collocation_matrices(self.ncol)
        X = np.asarray(y[: self.nodes * n], float).reshape(self.nodes, n)
        Xi = X[_intervals(self.ntst, self.ncol)]
        cx = np.einsum("ci,jin->jcn", L, Xi)
        cdx = np.einsum("ci,jin->jcn", D, Xi) * self.ntst
        return {"cx": jnp.asarray(cx), "cdx": jnp.asarray(cdx)}

    # -- compiled functions ----------------------------------------------------------------------
    def compiled(self, problem, linear: str) -> dict:
        from .. import continuation as cont
        from ..normal_forms import bilinear

        if problem.g_or_none is not None:
            raise InputError("collocation does not handle switching surfaces yet; use Shooting "
                             "(method=contin.Shooting(...), CLI --method rk4)")
        key = (self.name, self.ntst, self.ncol, self.steps, "dense")

        def build():
            f, n, steps = problem.f, problem.n, self.steps
            residual = make_residual(f, n, self.ntst, self.ncol)
            label = f"cycles-correct:{problem.name}:colloc{self.ntst}x{self.ncol}"

            def extent(x0, T, pvec):
                xs = trajectory(f, x0, T, pvec, steps, "rk4")
                return jnp.stack([xs.min(axis=0), xs.max(axis=0)])

            full = lambda x0, T, pvec: flow(f, x0, T, pvec, steps, "rk4")
            return {
                "residual": residual,
                "correct": cont.make_corrector(residual, label, "dense"),
                "f": jax.jit(f),
                "jac": jax.jit(jax.jacfwd(f)),
                "extent": jax.jit(extent),
                "monodromy": jax.jit(lambda x0, T, pvec: jax.vmap(
                    lambda v: jax.jvp(lambda y: full(y, T, pvec), (x0,), (v,))[1],
                    out_axes=1)(jnp.eye(n))),
                "orbit": jax.jit(lambda x0, T, pvec: trajectory(f, x0, T, pvec, steps, "rk4")),
                "Bu": bilinear(residual, f"cycles-Bu:{problem.name}:colloc"),
            }

        return problem.cached(key, build)

    def multipliers(self, fns, J, y, pvec, n):
        if J is not None:
            return floquet.multipliers_dense(self.monodromy(J, n))
        x0, T = jnp.asarray(y[:n]), self.period(y, n)
        return floquet.multipliers_dense(np.asarray(fns["monodromy"](x0, T, jnp.asarray(pvec))))

    def monodromy(self, J, n: int) -> np.ndarray:
        """The monodromy matrix of the collocation system from its dense Jacobian: per interval,
        the ``ncol n`` collocation rows give the interval's other nodes in terms of its first,
        ``X_end = E_j X_start``; ``M = E_{ntst-1} ··· E_0`` (product of blocks)."""
        J = np.asarray(J)
        ncol = self.ncol
        M = np.eye(n)
        for j, nodes in enumerate(_intervals(self.ntst, self.ncol)):
            rows = J[j * ncol * n:(j + 1) * ncol * n]
            cols = [rows[:, k * n:(k + 1) * n] for k in nodes]
            A = cols[0]
            B = np.concatenate(cols[1:], axis=1)
            E = -np.linalg.solve(B, A)[-n:]
            M = E @ M
        return M
