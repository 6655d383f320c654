"""The mesh of :class:`~contin.orbits.collocation.Collocation`: where its nodes lie, the
collocation matrices on one interval, the quadrature weights of the integral norm, and the
adaptive mesh (AUTO-07p's equidistribution).

Kept apart from the method because it is plain NumPy on the host, computed once per mesh, and
because the mesh is a choice made once for a branch: the method holds the mesh (a tuple, part of
its value), the compiled residual receives it as a traced argument, so two meshes of the same
size share one compilation.

* Mesh ``0 = τ_0 < τ_1 < ... < τ_ntst = 1`` in ``s = t/T``; interval ``j`` has width
  ``h_j = τ_{j+1} − τ_j`` and ``ncol + 1`` equally spaced nodes, the last shared with the next
  interval (the last interval ends on node 0: periodicity). Node ``k = j·ncol + i``.
* Weights ``w_k`` of the nodes (the trapezoidal rule on the node positions, periodic): the
  unknowns are ``z_k = √w_k x_k``, so that the Euclidean norm of the unknowns is the integral norm
  ``(∫₀¹ |x(s)|² ds)^½`` of the orbit (AUTO's norm) and not ``√N`` times it: the engine's
  arclength steps then move the parameter as far as they do for an equilibrium.
* Adaptive mesh (:func:`equidistributed`): the ``ncol``-th derivative of the collocation
  polynomial is constant on each interval; its jumps between neighbouring intervals estimate the
  ``(ncol+1)``-th derivative, and the new mesh equidistributes ``∫ |x^{(ncol+1)}|^{1/(ncol+1)} ds``
  (de Boor's criterion, as in AUTO's ADAPT), so the error is spread evenly over the intervals.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..errors import InputError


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


@functools.lru_cache(maxsize=None)
def collocation_matrices(ncol: int):
    """Gauss–Legendre points ``z`` and weights ``w`` on [0, 1], and the Lagrange values ``L`` and
    derivatives ``D`` there of the basis on ``ncol + 1`` equally spaced nodes (cached: read
    only)."""
    g, w = np.polynomial.legendre.leggauss(ncol)
    z, w = 0.5 * (g + 1.0), 0.5 * w
    L, D = _lagrange(np.linspace(0.0, 1.0, ncol + 1), z)
    for a in (z, w, L, D):
        a.flags.writeable = False
    return z, w, L, D


def top_derivative(ncol: int) -> np.ndarray:
    """``c`` with ``Σ_i c_i X_i = p^{(ncol)}`` on [0, 1] for the polynomial ``p`` through the
    ``ncol + 1`` equally spaced nodes (``ncol!`` times the leading coefficient)."""
    nodes = np.linspace(0.0, 1.0, ncol + 1)
    c = np.array([1.0 / np.prod([nodes[i] - nodes[j] for j in range(ncol + 1) if j != i])
                  for i in range(ncol + 1)])
    return c * math.factorial(ncol)


def checked_mesh(mesh, ntst: int) -> "tuple[float, ...] | None":
    """The mesh as a tuple of ``ntst + 1`` floats from 0 to 1, strictly increasing (``None``:
    uniform). Raises InputError otherwise."""
    if mesh is None:
        return None
    try:
        tau = np.asarray([float(v) for v in mesh], dtype=float)
    except (TypeError, ValueError):
        raise InputError("Collocation: mesh must be a sequence of numbers") from None
    if tau.shape != (ntst + 1,):
        raise InputError(f"Collocation: mesh must have ntst + 1 = {ntst + 1} points, got "
                         f"{tau.size}")
    if not (np.all(np.isfinite(tau)) and tau[0] == 0.0 and tau[-1] == 1.0
            and np.all(np.diff(tau) > 0)):
        raise InputError("Collocation: mesh must increase strictly from 0 to 1")
    return tuple(float(v) for v in tau)


def mesh_array(mesh, ntst: int) -> np.ndarray:
    """The mesh points ``τ`` (``ntst + 1``; uniform when ``mesh`` is None)."""
    return np.linspace(0.0, 1.0, ntst + 1) if mesh is None else np.asarray(mesh, dtype=float)


def node_positions(tau: np.ndarray, ncol: int) -> np.ndarray:
    """The ``N = ntst·ncol`` distinct nodes ``s_k`` in [0, 1)."""
    h = np.diff(tau)
    return (tau[:-1, None] + h[:, None] * np.arange(ncol)[None, :] / ncol).ravel()


def node_weights(tau: np.ndarray, ncol: int) -> np.ndarray:
    """Trapezoidal weights of the nodes on the periodic mesh (they sum to 1)."""
    s = node_positions(tau, ncol)
    nxt = np.append(s[1:], 1.0)
    prv = np.concatenate([[s[-1] - 1.0], s[:-1]])
    return 0.5 * (nxt - prv)


def intervals(ntst: int, ncol: int) -> np.ndarray:
    """Node numbers of each interval, ``(ntst, ncol + 1)`` (the last ends on node 0)."""
    N = ntst * ncol
    return (np.arange(ntst)[:, None] * ncol + np.arange(ncol + 1)[None, :]) % N


def error_density(X: np.ndarray, tau: np.ndarray, ncol: int) -> np.ndarray:
    """De Boor's density ``|x^{(ncol+1)}|^{1/(ncol+1)}`` per interval of the orbit with node
    values ``X`` on the mesh ``tau``: the ``ncol``-th derivative ``d_j`` is constant on interval
    ``j``; at mesh point ``j`` the ``(ncol+1)``-th is ``2|d_j − d_{j−1}| / (h_{j−1} + h_j)``
    (periodic), averaged onto the intervals."""
    ntst = len(tau) - 1
    h = np.diff(tau)
    Xi = np.asarray(X, float)[intervals(ntst, ncol)]                  # (ntst, ncol+1, n)
    d = np.einsum("i,jin->jn", top_derivative(ncol), Xi) / h[:, None] ** ncol
    jump = np.linalg.norm(d - np.roll(d, 1, axis=0), axis=1)
    e = 2.0 * jump / (h + np.roll(h, 1))                              # at mesh point j
    return (0.5 * (e + np.roll(e, -1))) ** (1.0 / (ncol + 1))         # on interval j


def equidistributed(X: np.ndarray, tau: np.ndarray, ncol: int, ntst_new: int | None = None,
                    floor: float = 1e-3) -> np.ndarray:
    """A new mesh of ``ntst_new`` intervals (default: as many as now) that equidistributes
    ``|x^{(ncol+1)}|^{1/(ncol+1)}`` for the orbit with node values ``X`` (``(N, n)``, states
    scaled alike) on the mesh ``tau``.

    The ``ncol``-th derivative ``d_j`` is constant on interval ``j``; at mesh point ``j`` the
    ``(ncol+1)``-th is ``2|d_j − d_{j−1}| / (h_{j−1} + h_j)`` (periodic), averaged onto the
    intervals. ``floor`` (relative to the mean density) keeps smooth stretches from being emptied.
    """
    ntst = len(tau) - 1
    m = ntst_new or ntst
    h = np.diff(tau)
    dens = error_density(X, tau, ncol)
    mean = float(np.sum(dens * h))
    if not (math.isfinite(mean) and mean > 0):
        return np.linspace(0.0, 1.0, m + 1)
    dens = dens + floor * mean
    cum = np.concatenate([[0.0], np.cumsum(dens * h)])
    targets = np.linspace(0.0, cum[-1], m + 1)
    new = np.interp(targets, cum, tau)
    new[0], new[-1] = 0.0, 1.0
    return new
