"""The collocation system of :class:`~contin.orbits.collocation.Collocation` and its structured
solution: the residual, its Jacobian in blocks, Newton's method by condensation of parameters
(AUTO-07p's method), and the Floquet multipliers by a periodic QR reduction of the condensed
blocks.

Unknowns ``u = (z_0, ..., z_{N−1}, T, p)`` with ``z_k = √w_k x_k`` (node weights of
:mod:`.collocation_mesh`). Rows: ``ncol·n`` collocation equations per interval,
``x'(s_jc)/h_j − T f(x(s_jc), p) = 0``, the integral phase condition, and (in Newton's method)
the engine's bordering row ``t·(u − u_pred)``.

**Why a solver of our own.** The collocation rows of interval ``j`` involve only its ``ncol + 1``
node values and ``(T, p)``: the Jacobian is block bidiagonal (cyclic) with two dense columns and
two dense rows. A dense LU on all ``N n + 2`` unknowns costs ``O((N n)³)`` and forming the
Jacobian by ``jacfwd`` ``N n + 2`` evaluations of the residual; neither jax nor lineax has a
banded/bordered LU, and scipy's sparse LU would leave the compiled step. Condensation of
parameters (AUTO's ``CONPAR``) does it in batched small dense pieces: the blocks come from
``f_x`` at the ``ntst·ncol`` collocation points (one vmapped ``jacfwd`` of ``f``); per interval a
QR of the interior columns (``vmap`` over the intervals) eliminates the ``(ncol−1) n`` interior
values, leaving ``n`` equations that link the mesh values ``V_j`` and ``V_{j+1}``; the two dense
rows are condensed alike; the reduced system in ``(V_0..V_{ntst−1}, T, p)``, of size
``ntst·n + 2``, is solved densely, and the interior values follow by back substitution. For the
wheelset at ``ntst = 20`` this is a ``82 × 82`` solve instead of ``322 × 322``.

**Batched LAPACK calls only for small systems.** Above :data:`BATCHED_MAX` collocation
unknowns the per-interval QR and triangular solves run one interval at a time (``lax.map``), not
``vmap``-batched: jaxlib's batched LAPACK kernels split the batch over XLA's intra-op thread
pool and wait for it from inside a pool thread, which deadlocks on a 2-core machine once the
batch is large enough (seen at ``ntst = 60`` on the bogie, 3 360 unknowns, in most runs: every
thread idle, one blocked in ``ParallelBatchMap`` of ``lapack_dtrsm_ffi``; never seen at 2 240).
Below it the batched calls are kept: one at a time makes the wheelset's points 2.2× slower.

**Multipliers.** The condensed homogeneous equations ``Ã_j V_j + B̃_j V_{j+1} = 0`` with
``V_ntst = μ V_0`` are the discrete Floquet problem. Forming ``M = Π (−B̃_j⁻¹ Ã_j)`` loses the
small multipliers when they span decades (stiff, strongly damped orbits), so the blocks are
reduced by orthogonal eliminations (Fairgrieve & Jepson, "O.K. Floquet multipliers", SIAM J.
Numer. Anal. 28 (1991), as in AUTO's FLOWKM): eliminating ``V_j`` between the running pair
``P V_0 + S V_j = 0`` and the next block by a QR of ``[S; Ã_j]`` leaves a new pair, and at the end
the multipliers are the eigenvalues of the pencil ``P v = μ (−S) v`` (QZ, scipy), no inverse
formed.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .collocation_mesh import collocation_matrices

#: up to this many collocation unknowns (``N n``) the per-interval LAPACK calls are batched
BATCHED_MAX = 1024


def traced_layout(tau, crossings, ntst: int) -> dict:
    """The mesh argument of a :class:`System` built with a crossing count: the reference mesh
    ``tau`` and the crossings ``((mesh index, surface), ...)`` as arrays (traced, so a new
    layout with as many crossings needs no new compilation)."""
    b = [int(q[0]) for q in crossings]
    ends = np.array(b + [int(ntst)])
    return {"tau": jnp.asarray(tau, float), "ends": jnp.asarray(ends),
            "piece": jnp.asarray(np.repeat(np.arange(len(b)), np.diff(ends))),
            "surf": jnp.asarray([int(q[1]) for q in crossings])}


class System:
    """The collocation system for ``n`` states on ``ntst × ncol``; ``args`` of the residual:
    ``p`` (all parameters), ``k`` (the continued one), ``mesh`` (``ntst + 1``: the reference
    mesh), ``cx``, ``cdx`` (the phase reference at the collocation points).

    ``crossings`` (with switching surfaces ``g``): ``((b_1, j_1), ..., (b_c, j_c))``, mesh indices
    ``0 = b_1 < ... < b_c < ntst`` where the orbit crosses surface ``j_q``. The intervals between
    two crossings form a *piece*; the pieces' ends ``σ_2..σ_c`` (in ``s``) are unknowns after
    ``T``, each piece's mesh the reference mesh mapped affinely onto ``[σ_q, σ_{q+1}]``
    (``σ_1 = 0``, ``σ_{c+1} = 1``), and the rows ``g_{j_q}(x(σ_q)) = 0`` replace the integral
    phase condition (the first crossing at ``s = 0`` fixes the phase). Without crossings the
    unknowns are ``(z, T, p)`` and the phase condition is AUTO's integral one.

    ``crossings`` may also be just their count ``c``: then ``args["mesh"]`` must be a layout
    (:func:`traced_layout`) that carries the mesh indices and surfaces as traced arrays, so one
    compiled system serves every layout with ``c`` crossings."""

    def __init__(self, f, n: int, ntst: int, ncol: int, g=None, crossings=()):
        self.f, self.n, self.ntst, self.ncol = f, n, ntst, ncol
        self.N = ntst * ncol
        _, w, L, D = collocation_matrices(ncol)
        self.w, self.L, self.D = jnp.asarray(w), jnp.asarray(L), jnp.asarray(D)
        self.g = g
        if isinstance(crossings, (int, np.integer)):
            self.crossings, c = None, int(crossings)
        else:
            self.crossings = tuple((int(b), int(j)) for b, j in crossings)
            c = len(self.crossings)
        self.c = c
        if c and self.crossings is not None:
            b = [q[0] for q in self.crossings]
            if b[0] != 0 or any(b2 <= b1 for b1, b2 in zip(b, b[1:])) or b[-1] >= ntst:
                raise ValueError(f"crossings must start at mesh index 0 and increase: {b}")
            ends = np.array(b + [ntst])
            self._piece = np.repeat(np.arange(c), np.diff(ends))          # piece of interval j
            self._ends = ends
            self._surf = np.array([q[1] for q in self.crossings])
        #: dense columns after the node values (T, σ_2..σ_c, p) and dense rows (crossings or the
        #: phase, then the engine's border)
        self.d = 2 + max(c - 1, 0)

    # -- the mesh as traced arrays ----------------------------------------------------------------
    def marks(self, mesh):
        """``(tau, ends, piece, surf)`` of a mesh argument: the reference mesh, the mesh index of
        each crossing followed by ``ntst``, the piece of each interval and the crossings'
        surfaces — from a :func:`traced_layout`, else the crossings given to the system."""
        if isinstance(mesh, dict):
            return mesh["tau"], mesh["ends"], mesh["piece"], mesh["surf"]
        if self.c and self.crossings is None:
            raise ValueError("this system knows only its crossing count: pass a traced layout")
        return (mesh, getattr(self, "_ends", None), getattr(self, "_piece", None),
                getattr(self, "_surf", None))

    def scales(self, mesh):
        """The scales ``√w`` of the nodes, from the reference mesh (fixed for a branch)."""
        ncol = self.ncol
        mesh = self.marks(mesh)[0]
        h = jnp.diff(mesh)
        s = (mesh[:-1, None] + h[:, None] * jnp.arange(ncol)[None, :] / ncol).ravel()
        nxt = jnp.append(s[1:], 1.0)
        prv = jnp.concatenate([s[-1:] - 1.0, s[:-1]])
        return jnp.sqrt(0.5 * (nxt - prv))

    def sigma(self, u):
        """The pieces' ends ``(0, σ_2, ..., σ_c, 1)`` (``c + 1``)."""
        i = self.N * self.n + 1
        return jnp.concatenate([jnp.zeros(1), u[i:i + self.c - 1], jnp.ones(1)])

    def actual_mesh(self, u, mesh):
        """The mesh of the orbit ``u``: the reference mesh, each piece mapped onto its ends."""
        tau, ends, piece, _ = self.marks(mesh)
        if not self.c:
            return tau
        sig = self.sigma(u)
        lo = tau[ends[:-1]]
        ratio = (sig[1:] - sig[:-1]) / (tau[ends[1:]] - lo)
        p = jnp.append(piece, self.c - 1)
        return sig[p] + (tau - lo[p]) * ratio[p]

    def geometry(self, mesh, u=None):
        """Interval widths ``h`` (of the orbit ``u``'s mesh when given) and the scales ``√w``."""
        m = self.marks(mesh)[0] if u is None else self.actual_mesh(u, mesh)
        return jnp.diff(m), self.scales(mesh)

    def nodes(self, u, sq):
        """``X`` per interval, ``(ntst, ncol + 1, n)`` (each interval with its end node)."""
        X = (u[: self.N * self.n].reshape(self.N, self.n) / sq[:, None]).reshape(
            self.ntst, self.ncol, self.n)
        return jnp.concatenate([X, jnp.roll(X[:, :1], -1, axis=0)], axis=1)

    def at_points(self, Xi, h):
        """The orbit and its ``s``-derivative at the collocation points, ``(ntst, ncol, n)``."""
        xc = jnp.einsum("ci,jin->jcn", self.L, Xi)
        dxc = jnp.einsum("ci,jin->jcn", self.D, Xi) / h[:, None, None]
        return xc, dxc

    # -- residual ---------------------------------------------------------------------------------
    def parameters(self, u, args):
        return args["p"].at[args["k"]].set(u[-1])

    def phase(self, u, args):
        """The rows that fix the phase: the crossings ``g_{j_q}(x(σ_q))`` (``c``), or AUTO's
        integral phase condition (one)."""
        if self.c:
            pvec = self.parameters(u, args)
            sq = self.scales(args["mesh"])
            _, ends, _, surf = self.marks(args["mesh"])
            nodes = ends[:-1] * self.ncol
            X = u[: self.N * self.n].reshape(self.N, self.n)[nodes] / sq[nodes][:, None]
            G = jax.vmap(lambda x: self.g(x, pvec))(X)
            return G[jnp.arange(self.c), surf]
        h, sq = self.geometry(args["mesh"])
        xc, _ = self.at_points(self.nodes(u, sq), h)
        return jnp.einsum("j,c,jcn->", h, self.w, (xc - args["cx"]) * args["cdx"])[None]

    def residual(self, u, args):
        pvec = self.parameters(u, args)
        T = u[self.N * self.n]
        h, sq = self.geometry(args["mesh"], u)
        xc, dxc = self.at_points(self.nodes(u, sq), h)
        fc = jax.vmap(lambda x: self.f(x, pvec))(xc.reshape(-1, self.n)).reshape(xc.shape)
        return jnp.concatenate([(dxc - T * fc).ravel(), self.phase(u, args)])

    # -- the Jacobian in blocks ----------------------------------------------------------------------
    def blocks(self, u, args, with_params: bool = True):
        """``F`` (collocation rows, ``(ntst, ncol n)``), ``K`` (their derivatives by the interval's
        node values, ``(ntst, ncol n, (ncol+1) n)``), ``G`` (by ``T``, the pieces' ends and ``p``,
        ``(ntst, ncol n, d)``), the phase rows (:meth:`phase`) and their gradients in ``u``."""
        n, ntst, ncol = self.n, self.ntst, self.ncol
        pvec = self.parameters(u, args)
        T = u[self.N * n]
        h, sq = self.geometry(args["mesh"], u)
        Xi = self.nodes(u, sq)
        xc, dxc = self.at_points(Xi, h)
        pts = xc.reshape(-1, n)
        fc = jax.vmap(lambda x: self.f(x, pvec))(pts).reshape(xc.shape)
        Fx = jax.vmap(lambda x: jax.jacfwd(self.f)(x, pvec))(pts).reshape(ntst, ncol, n, n)
        sqi = jnp.concatenate([sq.reshape(ntst, ncol), jnp.roll(sq.reshape(ntst, ncol)[:, :1],
                                                                -1, axis=0)], axis=1)
        eye = jnp.eye(n)
        K = (jnp.einsum("ci,j,ab->jcaib", self.D, 1.0 / h, eye)
             - T * jnp.einsum("ci,jcab->jcaib", self.L, Fx)) / sqi[:, None, None, :, None]
        K = K.reshape(ntst, ncol * n, (ncol + 1) * n)
        F = (dxc - T * fc).reshape(ntst, ncol * n)
        if with_params:
            e = jnp.zeros_like(pvec).at[args["k"]].set(1.0)
            fp = jax.vmap(lambda x: jax.jvp(lambda q: self.f(x, q), (pvec,), (e,))[1])(pts)
            cols = [-fc.reshape(ntst, ncol * n)]
            if self.c > 1:
                # dF_j/dσ: the rows depend on the pieces' ends through 1/h_j only
                dh = jax.jacfwd(lambda sg: jnp.diff(self.actual_mesh(
                    u.at[self.N * n + 1:self.N * n + self.c].set(sg), args["mesh"])))(
                    u[self.N * n + 1:self.N * n + self.c])                       # (ntst, c-1)
                dF = -(dxc / h[:, None, None]).reshape(ntst, ncol * n)
                cols += [dF * dh[:, None, q] for q in range(self.c - 1)]
            cols.append(-T * fp.reshape(ntst, ncol * n))
            G = jnp.stack(cols, axis=-1)
        else:
            G = None
        phase = self.phase(u, args)
        grad = jax.jacfwd(self.phase)(u, args)
        return F, K, G, phase, grad

    def dense_jacobian(self, K, G, grad):
        """``F_u`` (``N n + d − 1`` rows, ``N n + d`` columns) assembled from the blocks."""
        n, ntst, ncol, N, d = self.n, self.ntst, self.ncol, self.N, self.d
        rows = np.arange(ntst * ncol * n).reshape(ntst, ncol * n)
        nodes = (np.arange(ntst)[:, None] * ncol + np.arange(ncol + 1)[None, :]) % N
        cols = (nodes[:, :, None] * n + np.arange(n)[None, None, :]).reshape(ntst, -1)
        J = jnp.zeros((N * n, N * n + d), dtype=K.dtype)
        J = J.at[rows[:, :, None], cols[:, None, :]].set(K)
        J = J.at[:, N * n:].set(G.reshape(N * n, d))
        return jnp.vstack([J, grad])

    # -- condensation of parameters -----------------------------------------------------------------
    def condense(self, K):
        """Per interval, the QR of the interior columns: ``Q``, ``R1`` and the transformed mesh
        columns ``Qᵀ[A B]``."""
        n, ncol = self.n, self.ncol
        C = K[:, :, n:ncol * n]
        Q, R = self._per_interval(lambda c: jnp.linalg.qr(c, mode="complete"), C)
        AB = jnp.concatenate([K[:, :, :n], K[:, :, ncol * n:]], axis=2)
        return Q, R[:, : (ncol - 1) * n, :], jnp.einsum("jrq,jrc->jqc", Q, AB)

    def _per_interval(self, fn, xs):
        """``fn`` over the intervals: batched (``vmap``) for small systems, one interval at a
        time (``lax.map``) from :data:`BATCHED_MAX` collocation unknowns on (see the module
        docstring: jaxlib's batched LAPACK kernels can deadlock)."""
        if self.N * self.n <= BATCHED_MAX:
            return jax.vmap(fn)(xs)
        return jax.lax.map(fn, xs)

    def solve(self, K, G, dense, rhs, rhs_dense):
        """Solve ``[K-blocks, G; dense] du = [rhs; rhs_dense]`` (``dense``: two full rows of
        length ``N n + d``: the phase rows and the border) by condensation."""
        n, ntst, ncol, N, d = self.n, self.ntst, self.ncol, self.N, self.d
        m1 = (ncol - 1) * n
        Q, R1, QAB = self.condense(K)
        QG = jnp.einsum("jrq,jrc->jqc", Q, G)
        Qr = jnp.einsum("jrq,jr->jq", Q, rhs)
        At, Bt, Gt, rt = QAB[:, :m1, :n], QAB[:, :m1, n:], QG[:, :m1], Qr[:, :m1]
        Ab, Bb, Gb, rb = QAB[:, m1:, :n], QAB[:, m1:, n:], QG[:, m1:], Qr[:, m1:]
        dX = dense[:, : N * n].reshape(d, ntst, ncol, n)
        dV, dW = dX[:, :, 0, :], dX[:, :, 1:, :].reshape(d, ntst, m1)
        # Y_j = R1_j^{-T} dW_j: the dense rows' weights on the interior eliminations
        Y = self._per_interval(lambda a: jax.scipy.linalg.solve_triangular(a[0], a[1], trans="T"),
                               (R1, jnp.transpose(dW, (1, 2, 0))))      # (ntst, m1, d)
        cA = jnp.einsum("jmr,jmc->jrc", Y, At)                          # (ntst, d, n)
        cB = jnp.einsum("jmr,jmc->jrc", Y, Bt)
        coefV = jnp.transpose(dV, (1, 0, 2)) - cA - jnp.roll(cB, 1, axis=0)
        coefP = dense[:, N * n:] - jnp.einsum("jmr,jmc->rc", Y, Gt)
        rhsD = rhs_dense - jnp.einsum("jmr,jm->r", Y, rt)
        # the reduced system in (V_0..V_{ntst-1}, T, σ, p)
        size = ntst * n + d
        rows = np.arange(ntst * n).reshape(ntst, n)
        colB = np.roll(rows, -1, axis=0)
        M = jnp.zeros((size, size), dtype=K.dtype)
        M = M.at[rows[:, :, None], rows[:, None, :]].set(Ab)
        M = M.at[rows[:, :, None], colB[:, None, :]].set(Bb)
        M = M.at[: ntst * n, ntst * n:].set(Gb.reshape(ntst * n, d))
        M = M.at[ntst * n:, : ntst * n].set(jnp.transpose(coefV, (1, 0, 2)).reshape(d, ntst * n))
        M = M.at[ntst * n:, ntst * n:].set(coefP)
        sol = jnp.linalg.solve(M, jnp.concatenate([rb.ravel(), rhsD]))
        V, P = sol[: ntst * n].reshape(ntst, n), sol[ntst * n:]
        Vn = jnp.roll(V, -1, axis=0)
        b = (rt - jnp.einsum("jmc,jc->jm", At, V) - jnp.einsum("jmc,jc->jm", Bt, Vn)
             - jnp.einsum("jmc,c->jm", Gt, P))
        W = self._per_interval(lambda a: jax.scipy.linalg.solve_triangular(*a), (R1, b)).reshape(
            ntst, ncol - 1, n)
        X = jnp.concatenate([V[:, None, :], W], axis=1).ravel()
        return jnp.concatenate([X, P])

    # -- Floquet multipliers ------------------------------------------------------------------------
    def pencil(self, u, args):
        """``(P, S)`` of the periodic QR reduction: the multipliers solve ``P v = μ (−S) v``."""
        n = self.n
        _, K, _, _, _ = self.blocks(u, args, with_params=False)
        _, _, QAB = self.condense(K)
        m1 = (self.ncol - 1) * n
        Ab, Bb = QAB[:, m1:, :n], QAB[:, m1:, n:]

        def step(carry, blk):
            P, S = carry
            A, B = blk
            Q, _ = jnp.linalg.qr(jnp.vstack([S, A]), mode="complete")
            low = Q[:, n:].T
            z = jnp.zeros_like(P)
            return (low @ jnp.vstack([P, z]), low @ jnp.vstack([z, B])), None

        (P, S), _ = jax.lax.scan(step, (Ab[0], Bb[0]), (Ab[1:], Bb[1:]))
        return P, S


def pencil_multipliers(P, S) -> np.ndarray:
    """The eigenvalues of ``P v = μ (−S) v`` (QZ), largest modulus first."""
    import scipy.linalg  # here, not at the top: 0.2-0.3 s of every command's import

    mu = scipy.linalg.eigvals(np.asarray(P), -np.asarray(S))
    return mu[np.argsort(-np.abs(mu), kind="stable")]


def pencil_monodromy(P, S) -> np.ndarray:
    """``M = −S⁻¹ P`` (for its eigenvectors near a period doubling; the multipliers themselves
    come from :func:`pencil_multipliers`)."""
    return -np.linalg.solve(np.asarray(S), np.asarray(P))


def make_corrector(system: System, label: str, dense: bool):
    """The engine's corrector for the collocation system (the call and the packed output of
    :func:`contin.continuation.make_corrector`): Newton's method on ``[F; t·(u − u_pred)] = 0``
    and the new tangent, every linear solve by condensation; ``dense``: the packed output
    carries ``F_u`` (assembled from the blocks) for the branch-point test and switching."""
    from ..continuation import trace_counts

    def bordered(u, args, t):
        F, K, G, phase, grad = system.blocks(u, args)
        return F, K, G, phase, jnp.vstack([grad, t])

    def correct(u_pred, t, args, tol, max_iter):
        trace_counts[label] += 1

        def cond(state):
            u, it, done, ok = state
            return (~done) & ok & (it < max_iter)

        def body(state):
            u, it, done, ok = state
            F, K, G, phase, D = bordered(u, args, t)
            du = system.solve(K, G, D, F, jnp.append(phase, t @ (u - u_pred)))
            u_new = u - du
            finite = jnp.all(jnp.isfinite(u_new))
            small = jnp.max(jnp.abs(du)) <= tol * (1.0 + jnp.max(jnp.abs(u_new)))
            return u_new, it + 1, small & finite, finite

        u, it, done, ok = jax.lax.while_loop(
            cond, body, (u_pred, jnp.asarray(0), jnp.asarray(False), jnp.asarray(True)))
        F, K, G, phase, D = bordered(u, args, t)
        tau = system.solve(K, G, D, jnp.zeros_like(F), jnp.eye(system.d)[-1])
        tau = tau / jnp.linalg.norm(tau)
        tau = jnp.where(tau @ t < 0, -tau, tau)
        Fall = jnp.concatenate([F.ravel(), phase])
        fnorm = jnp.max(jnp.abs(Fall))
        converged = done & ok & jnp.all(jnp.isfinite(Fall)) & jnp.all(jnp.isfinite(tau))
        parts = [u, tau]
        if dense:
            parts.append(system.dense_jacobian(K, G, D[:-1]).ravel())
        parts.append(jnp.stack([it.astype(u.dtype), converged.astype(u.dtype), fnorm,
                                jnp.zeros((), u.dtype)]))
        return jnp.concatenate(parts)

    compiled = jax.jit(correct)
    compiled.dense = dense
    return compiled
