"""Collocation on switching surfaces: where the collocation orbit crosses the surfaces, the
layout whose pieces end at those crossings, and the orbit carried from one layout to the next.

A piecewise-smooth field is smooth between the crossings, so collocation keeps its order there
only if no interval straddles a crossing. :class:`~contin.orbits.collocation.Collocation` with
``crossings`` makes the crossings mesh points whose positions are unknowns, with ``g = 0`` there
as equations (:class:`~contin.orbits.collocation_linear.System`); this module chooses that layout
from an orbit and says when it must change.

* **Crossings of an orbit** (:func:`crossings_of`): every surface function on a fine sampling of
  the collocation polynomial (``4·ncol`` points per interval), its sign changes refined by
  bisection on the polynomial to 1e-13 in ``s``.
* **When the layout changes** (:func:`wanted`): the crossing count is fixed along a run; a new
  pair (an orbit that has begun to graze a surface, past its GR point) enters the layout once
  the piece between them is at least ``enter`` long (in ``s``), and a pair of the layout whose
  piece has shrunk below ``leave`` (a contact about to end at its GR point) leaves it. Until
  then the short excursion lies inside one interval: its error is of the order of its length
  cubed (a kink of depth ``O(ℓ²)`` acting for ``ℓ``), below 1e-8 at the defaults. GR points are
  therefore always located on a layout in which the grazing excursion is not a piece: the GR
  test (the largest value of ``g`` on the orbit) is smooth there and passes through zero.
  Two crossings of different surfaces that pass each other along a branch are handled alike:
  while they are closer than :data:`NEAR_ENTER` (:data:`NEAR_LEAVE` once held) the layout holds
  only one of them, since the piece between them would shrink to nothing and turn over.
* **The new layout** (:func:`layout`): the phase origin at the most transversal crossing (the
  first crossing at ``s = 0`` is the phase condition), the ``ntst`` intervals shared among the
  pieces by de Boor's error density of the old orbit (at least one each) and equidistributed
  inside each piece.
* **Re-meshing** (:func:`balanced`): with the crossings unchanged the mesh is laid out again
  when one interval carries more than :data:`UNBALANCED` times the mean share of de Boor's error
  integral (the pieces' lengths change along a branch while their interval counts do not), as
  AUTO re-meshes along a branch; the mesh is a traced argument, so nothing recompiles.
* **The orbit on the new layout** (:func:`carried`): the old polynomial evaluated at the new
  nodes, shifted by the new origin; the tangent by central differences of that map.

Plain NumPy on the host, once per layout change, except the batched surface evaluations.
"""

from __future__ import annotations

import numpy as np

from . import collocation_mesh as cm

#: a new crossing pair enters the layout when its piece is at least this long (in s = t/T)
ENTER = 2e-3
#: a pair of the layout leaves it when its piece is shorter than this
LEAVE = 1e-3
#: a crossing enters the layout only this far (in s) from its neighbours on other surfaces
NEAR_ENTER = 3e-3
#: of two neighbouring crossings of different surfaces that the layout holds, one leaves when
#: they come closer than this (they are about to pass each other)
NEAR_LEAVE = 1.5e-3
#: re-mesh when an interval carries more than this multiple of the mean share of the error
UNBALANCED = 3.0


def evaluate(X: np.ndarray, tau: np.ndarray, ncol: int, s: np.ndarray):
    """Values and ``s``-derivatives of the collocation polynomial with node values ``X``
    (``(N, n)``) on the mesh ``tau`` at the positions ``s`` (taken modulo 1)."""
    s = np.mod(np.asarray(s, float), 1.0)
    ntst = len(tau) - 1
    j = np.clip(np.searchsorted(tau, s, side="right") - 1, 0, ntst - 1)
    h = tau[j + 1] - tau[j]
    xi = (s - tau[j]) / h
    nodes = np.linspace(0.0, 1.0, ncol + 1)
    Xi = np.asarray(X)[cm.intervals(ntst, ncol)][j]                  # (M, ncol+1, n)
    # barycentric-free Lagrange on ncol + 1 equally spaced nodes, per point
    L = np.ones((len(s), ncol + 1))
    D = np.zeros((len(s), ncol + 1))
    for i in range(ncol + 1):
        others = [m for m in range(ncol + 1) if m != i]
        den = np.prod([nodes[i] - nodes[m] for m in others])
        terms = np.stack([xi - nodes[m] for m in others], axis=1)     # (M, ncol)
        L[:, i] = np.prod(terms, axis=1) / den
        for a in range(len(others)):
            D[:, i] += np.prod(np.delete(terms, a, axis=1), axis=1) / den
    x = np.einsum("mi,min->mn", L, Xi)
    dx = np.einsum("mi,min->mn", D, Xi) / h[:, None]
    return x, dx


def grid_values(X, tau, ncol: int, gfun, per: int | None = None):
    """The positions ``s`` (``per`` per interval, the mesh points among them) and the surface
    functions there, ``(M, k)``, on the collocation polynomial (one matrix product)."""
    ntst = len(tau) - 1
    per = per or 4 * ncol
    L, _ = cm._lagrange(np.linspace(0.0, 1.0, ncol + 1), np.arange(per) / per)
    Xi = np.asarray(X)[cm.intervals(ntst, ncol)]                     # (ntst, ncol+1, n)
    pts = np.einsum("qi,jin->jqn", L, Xi).reshape(ntst * per, -1)
    s = (tau[:-1, None] + np.diff(tau)[:, None] * np.arange(per)[None, :] / per).ravel()
    return s, np.asarray(gfun(pts))


def sign_changes(G) -> list[tuple[int, int]]:
    """``(i, j)``: surface ``j`` changes sign between grid points ``i`` and ``i + 1`` (cyclic),
    in the order of ``i``."""
    Gn = np.roll(G, -1, axis=0)
    i, j = np.nonzero((G < 0) != (Gn < 0))
    order = np.lexsort((j, i))
    return [(int(i[m]), int(j[m])) for m in order]


def crossings_of(X, tau, ncol: int, gfun, per: int | None = None) -> list[tuple[float, int]]:
    """The crossings ``(s, j)`` of the surfaces by the orbit, sorted by ``s`` in [0, 1);
    ``gfun(points) -> (M, k)`` evaluates every surface function."""
    s, G = grid_values(X, tau, ncol, gfun, per)
    changes = sign_changes(G)
    if not changes:
        return []
    i = np.array([c[0] for c in changes])
    j = np.array([c[1] for c in changes])
    lo = s[i].copy()
    hi = np.where(i + 1 < len(s), s[(i + 1) % len(s)], 1.0)
    rows = np.arange(len(i))
    roots = _bisected(lambda t: np.asarray(gfun(evaluate(X, tau, ncol, t)[0]))[rows, j],
                      lo, hi, G[i, j])
    order = np.argsort(roots)
    return [(float(roots[m]), int(j[m])) for m in order]


def refined_roots(X, tau, ncol: int, gfun, near, surfaces) -> np.ndarray:
    """The crossings of the surfaces ``surfaces[q]`` nearest ``near[q]`` (in ``s``), by
    bisection in a bracket widened from 1e-4 until the surface function changes sign (the
    guess itself where it never does within 0.05)."""
    near = np.asarray(near, float)
    j = np.asarray(surfaces, int)
    rows = np.arange(len(j))

    def gval(s):
        return np.asarray(gfun(evaluate(X, tau, ncol, s)[0]))[rows, j]

    lo, hi = near.copy(), near.copy()
    ok = np.zeros(len(j), bool)
    for w in (1e-4, 1e-3, 1e-2, 5e-2):
        a, b = near - w, near + w
        ga, gb = gval(a), gval(b)
        new = ~ok & ((ga < 0) != (gb < 0))
        lo[new], hi[new] = a[new], b[new]
        ok |= new
    return np.where(ok, _bisected(gval, lo, hi, gval(lo)), np.mod(near, 1.0))


def _bisected(gval, lo, hi, glo, steps: int = 50) -> np.ndarray:
    """The sign changes of ``gval`` in the brackets ``[lo, hi]`` (``glo`` its values at ``lo``),
    all at once by bisection, as positions modulo 1."""
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        gm = gval(mid)
        left = (gm < 0) == (glo < 0)
        lo, glo = np.where(left, mid, lo), np.where(left, gm, glo)
        hi = np.where(left, hi, mid)
    return np.mod(0.5 * (lo + hi), 1.0)


def unchanged(G, current) -> bool:
    """Quick test on the grid values ``G`` (:func:`grid_values`): the orbit crosses the surfaces
    as often and in the same cyclic order as the layout ``current`` holds, no two successive
    crossings of one surface are closer than :data:`LEAVE`, and no two neighbouring ones of
    different surfaces closer than :data:`NEAR_LEAVE`."""
    seq = [j for _, j in sign_changes(G)]
    held = [j for _, j in current]
    if len(seq) != len(held):
        return False
    if held and not any(seq[r:] + seq[:r] == held for r in range(len(seq))):
        return False
    if len(current) >= 2:
        pair = _closest_pair(current)
        if pair is not None and pair[2] < LEAVE:
            return False
        gaps = _cyclic_gaps(current)
        for a in range(len(current)):
            if current[a][1] != current[(a + 1) % len(current)][1] and gaps[a] < NEAR_LEAVE:
                return False
    return True


def _cyclic_gaps(found):
    s = np.array([f[0] for f in found])
    return np.diff(np.append(s, s[0] + 1.0))          # piece after each crossing


def kinks(X, tau, ncol: int, fv, found, delta: float = 1e-7) -> np.ndarray:
    """How sharp the orbit's kink is at each crossing ``found[q] = (s, j)``: the jump of
    ``d f(x(s))/ds`` across it (one-sided differences ``delta`` apart on the collocation
    polynomial), each state scaled by the range of ``f`` over the orbit; ``fv(points)`` is the
    vector field at many points. A flange that starts a stiff spring kinks hard, a creep law that
    changes formula smoothly hardly at all."""
    if not found:
        return np.zeros(0)
    s = np.array([c[0] for c in found])
    offs = np.array([-2.0, -1.0, 1.0, 2.0]) * delta
    pts = evaluate(X, tau, ncol, (s[:, None] + offs[None, :]).ravel())[0]
    F = np.asarray(fv(pts)).reshape(len(s), 4, -1)
    scale = np.ptp(np.asarray(fv(np.asarray(X))), axis=0) + 1e-300
    jump = ((F[:, 3] - F[:, 2]) - (F[:, 1] - F[:, 0])) / delta
    return np.linalg.norm(jump / scale, axis=1)


def wanted(found, current, strength=None) -> list[tuple[float, int]]:
    """The crossings the layout should hold: ``found`` (the orbit's, :func:`crossings_of`) less

    * the short excursions: pairs of successive crossings of one surface (other surfaces'
      crossings may lie between them) closer than :data:`ENTER` where the current layout
      ``current`` (its crossings' ``(s, j)``) does not hold both, or than :data:`LEAVE` where it
      does: such a pair is about to vanish at a tangency, where a held crossing would move like
      the square root of the parameter and the layout's branch would turn back;
    * one of two neighbouring crossings of different surfaces closer than :data:`NEAR_ENTER`
      (:data:`NEAR_LEAVE` where the layout holds both): where two crossings pass each other
      along a branch the piece between them would shrink to nothing and turn over, so the one
      with the milder kink (``strength``, one value per crossing of ``found``: :func:`kinks`;
      without it the one the layout does not hold, else the later one) is left inside an
      interval until they are apart again. Its kink then lies within ``NEAR_ENTER`` of a mesh
      point.
    """
    keep = list(found)
    sharp = dict(zip(found, strength)) if strength is not None else None
    held = [(s, j) for s, j in current]

    def in_layout(c):
        return any(j == c[1] and min(abs(s - c[0]), 1 - abs(s - c[0])) < 1e-7 for s, j in held)

    changed = True
    while changed and len(keep) >= 2:
        changed = False
        pair = _closest_pair(keep)
        if pair is not None:
            a, b, gap = pair
            if gap < (LEAVE if in_layout(keep[a]) and in_layout(keep[b]) else ENTER):
                keep = [c for m, c in enumerate(keep) if m not in (a, b)]
                changed = True
                continue
        gaps = _cyclic_gaps(keep)
        for a in np.argsort(gaps):
            b = (a + 1) % len(keep)
            if keep[a][1] == keep[b][1]:
                continue
            if gaps[a] < (NEAR_LEAVE if in_layout(keep[a]) and in_layout(keep[b]) else NEAR_ENTER):
                if sharp is not None:
                    drop = a if sharp[keep[a]] < sharp[keep[b]] else b
                else:
                    drop = a if (in_layout(keep[b]) and not in_layout(keep[a])) else b
                keep = [c for m, c in enumerate(keep) if m != drop]
                changed = True
                break
    return keep


def _closest_pair(keep):
    """``(a, b, gap)``: the two cyclically successive crossings of one surface (other surfaces'
    crossings may lie between them) with the shortest piece between them, or None."""
    best = None
    for j in {c[1] for c in keep}:
        idx = [m for m, c in enumerate(keep) if c[1] == j]
        if len(idx) < 2:
            continue
        gaps = _cyclic_gaps([keep[m] for m in idx])
        q = int(np.argmin(gaps))
        if best is None or gaps[q] < best[2]:
            best = (idx[q], idx[(q + 1) % len(idx)], float(gaps[q]))
    return best


def same_layout(keep, current) -> bool:
    """Whether the crossings ``keep`` are those of the layout (same count, same surfaces in
    order, at the same places)."""
    if len(keep) != len(current):
        return False
    if not keep:
        return True
    s0 = np.array([c[0] for c in current])
    for s, j in keep:
        d = np.abs(s0 - s)
        m = int(np.argmin(np.minimum(d, 1 - d)))
        if current[m][1] != j or min(d[m], 1 - d[m]) > 1e-7:
            return False
    return True


def layout(keep, X, tau, ncol: int, ntst: int, dgds) -> tuple[float, np.ndarray, tuple]:
    """The new layout for the crossings ``keep``: ``(origin, mesh, crossings)`` — the phase
    origin (in the old ``s``) at the crossing with the largest ``|dg/ds|`` relative to its
    surface's range (``dgds``, one value per crossing), the reference mesh (``ntst + 1`` points
    in the new ``s``) and ``((mesh index, surface), ...)``."""
    if not keep:
        return 0.0, None, ()
    pin = int(np.argmax(dgds))
    origin = keep[pin][0]
    rot = sorted(((s - origin) % 1.0, j) for s, j in keep)
    rot[0] = (0.0, rot[0][1])
    # de Boor's density of the old orbit, piecewise constant on the old intervals, in new s
    dens = _density(X, tau, ncol)
    fine = np.linspace(0.0, 1.0, 20 * ntst + 1)
    j_old = np.clip(np.searchsorted(tau, (fine + origin) % 1.0, side="right") - 1, 0, ntst - 1)
    rho = dens[j_old]
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (rho[1:] + rho[:-1]) * np.diff(fine))])
    ends = np.array([r[0] for r in rot] + [1.0])
    W = np.diff(np.interp(ends, fine, cum))
    c = len(rot)
    m = np.maximum(1, np.floor(W / W.sum() * (ntst - c)).astype(int) + 1)
    while m.sum() > ntst:
        m[np.argmax(m)] -= 1
    while m.sum() < ntst:
        m[np.argmax(W / m)] += 1
    mesh, marks = [0.0], []
    for p in range(c):
        marks.append((len(mesh) - 1, rot[p][1]))
        a, b = ends[p], ends[p + 1]
        targets = np.linspace(np.interp(a, fine, cum), np.interp(b, fine, cum), m[p] + 1)[1:]
        pts = np.interp(targets, cum, fine)
        pts[-1] = b
        pts = np.maximum.accumulate(np.clip(pts, a, b))
        mesh.extend(pts.tolist())
    mesh = np.array(mesh)
    mesh[-1] = 1.0
    # keep the mesh strictly increasing (flat density stretches can repeat a point)
    for i in range(1, len(mesh)):
        if mesh[i] <= mesh[i - 1]:
            mesh[i] = mesh[i - 1] + 1e-12
    return origin, mesh, tuple(marks)


def balanced(X, tau, ncol: int, ratio: float = UNBALANCED) -> bool:
    """Whether the mesh still spreads the error evenly: no interval carries more than ``ratio``
    times the mean share of de Boor's error integral (else the branch is re-meshed, on the same
    crossings: the mesh is a traced argument, nothing recompiles)."""
    e = _density(X, tau, ncol) * np.diff(tau)
    return bool(np.max(e) <= ratio * np.mean(e))


def _density(X, tau, ncol):
    """De Boor's error density per interval (:func:`.collocation_mesh.error_density`), with a
    floor of 1e-3 of its mean."""
    h = np.diff(tau)
    dens = cm.error_density(X, tau, ncol)
    mean = float(np.sum(dens * h))
    if not (np.isfinite(mean) and mean > 0):
        return np.ones(len(h))
    return dens + 1e-3 * mean
