"""Defining systems of special points: ``G(z, pvec, a) = 0`` with ``z`` the point's unknowns (the
state or orbit, eigenvectors or null vectors, the critical parameters) and ``a`` fixed
normalisation vectors, so that ``G_z`` is non-singular at a simple special point of its type.

They are what the implicit function theorem needs (:mod:`contin.sensitivity`): ``dz/dp =
−G_z⁻¹ G_p``. The row builders (``fold_rows``, ``hopf_rows``, ``bt_rows``) are shared with the
two-parameter curves, which continue the same systems.

| type | unknowns ``z`` | equations |
| --- | --- | --- |
| LP | ``x, w, v`` | ``f = 0, A w = 0, c·w = 1`` |
| H | ``x, q_r, q_i, ω, v`` | ``f = 0, A q = iω q, c·q_r = 1, c·q_i = 0`` |
| BP (symmetric) | ``x, w, v`` | LP's rows and ``P_a x = 0`` (least squares: it is a fold of the branch restricted to the symmetric subspace) |
| GH | H's and a second parameter | H's rows and ``Re c1 = 0`` |
| BT | ``x, q0, q1, v1, v2`` | ``f = 0, A q0 = 0, A q1 = q0, c·q0 = 1, c·q1 = 0`` |
| LPC | ``y, w, v`` (``y = (x0, T)``) | ``R(y) = 0, R_y w = 0, c·w = 1`` |
| PD | ``y, q, v`` | ``R = 0, M q = −q, c·q = 1`` |
| NS | ``y, q_r, q_i, θ, v`` | ``R = 0, M q = e^{iθ} q, c·q_r = 1, c·q_i = 0`` |
| BPC (symmetric) | ``y, q, v`` | ``R = 0, S M½ q = −q, c·q = 1`` (``M½`` the half-period map's Jacobian) |

``R`` is the single-shooting residual ``[φ(x0, T) − x0 ; (x0 − x_r)·f(x_r)]`` and ``M =
∂φ/∂x0`` the monodromy matrix, both through the branch's own integrator (steps, scheme, the
switching surfaces stepped onto exactly), so that a cycle point here is the point of the same
discrete map the branch located.
"""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np


# -- rows shared with the two-parameter curves ----------------------------------------------------
def fold_rows(g, x, w, c):
    """``f = 0, A w = 0, c·w = 1`` for ``g = f(·, p)`` (``A w`` by one JVP)."""
    return jnp.concatenate([g(x), jax.jvp(g, (x,), (w,))[1], (c @ w - 1.0)[None]])


def hopf_rows(g, x, qr, qi, omega, c):
    """``f = 0, A q_r + ω q_i = 0, A q_i − ω q_r = 0, c·q_r = 1, c·q_i = 0`` (``A q = iω q``)."""
    Aqr = jax.jvp(g, (x,), (qr,))[1]
    Aqi = jax.jvp(g, (x,), (qi,))[1]
    return jnp.concatenate([g(x), Aqr + omega * qi, Aqi - omega * qr,
                            jnp.stack([c @ qr - 1.0, c @ qi])])


def bt_rows(g, x, v, w, c):
    """``f = 0, A v = 0, A w = v, c·v = 1, c·w = 0``: a double zero eigenvalue (Bogdanov–Takens)."""
    Av = jax.jvp(g, (x,), (v,))[1]
    Aw = jax.jvp(g, (x,), (w,))[1]
    return jnp.concatenate([g(x), Av, Aw - v, jnp.stack([c @ v - 1.0, c @ w])])


# -- the first Lyapunov coefficient as a differentiable function -----------------------------------
def _real_form(g, x, *vs):
    """The ``len(vs)``-th derivative of ``g`` at ``x`` along the real directions ``vs``."""
    h = g
    for v in vs[:-1]:
        h = (lambda k, d: (lambda z: jax.jvp(k, (z,), (d,))[1]))(h, v)
    return jax.jvp(h, (x,), (vs[-1],))[1]


def complex_form(g, x, *vs):
    """A real multilinear form on complex vectors, by expanding each into its real and imaginary
    parts: the ``2^k`` real forms in one vmapped pass (one trace, not ``2^k``)."""
    combos = list(itertools.product(*[((v.real, 1.0), (v.imag, 1j)) for v in vs]))
    stacks = [jnp.stack([c[i][0] for c in combos]) for i in range(len(vs))]
    factors = jnp.asarray([np.prod([c[i][1] for i in range(len(vs))]) for c in combos])
    forms = jax.vmap(lambda *d: _real_form(g, x, *d))(*stacks)
    return factors @ forms.astype(factors.dtype)


def first_lyapunov(g, x, omega, border):
    """``c1`` (complex) of ``g = f(·, p)`` at a Hopf point ``x`` with frequency ``omega``,
    differentiable in ``x``, ``omega`` and the parameters inside ``g`` (to fourth derivatives of f).

    ``q`` and the adjoint ``p`` come from bordered solves with the fixed vectors of ``border``
    (``qb, qc`` for ``q``; ``pb, pc`` for ``p``), never from ``eig``, whose phase and scaling
    jump from one call to the next: ``[[A − iω, qb], [qc^H, 0]] (q, s) = (0, 1)``, then ``|q| = 1``;
    ``[[Aᵀ + iω, pb], [pc^H, 0]] (p, s) = (0, 1)``, then ``⟨p, q⟩ = 1``. ``c1`` does not depend on
    the phase the borders give ``q`` (``q → e^{iα} q`` takes ``p → e^{iα} p``)."""
    n = x.shape[0]
    A = jax.jacfwd(g)(x).astype(jnp.complex128)
    eye = jnp.eye(n, dtype=jnp.complex128)
    e = jnp.zeros(n + 1, dtype=jnp.complex128).at[n].set(1.0)

    def bordered(M, b, c):
        K = jnp.block([[M, b[:, None]], [jnp.conj(c)[None, :], jnp.zeros((1, 1), M.dtype)]])
        return jnp.linalg.solve(K, e)[:n]

    q = bordered(A - 1j * omega * eye, border["qb"], border["qc"])
    q = q / jnp.sqrt(jnp.vdot(q, q).real)
    p = bordered(A.T + 1j * omega * eye, border["pb"], border["pc"])
    p = p / jnp.conj(jnp.vdot(p, q))
    qb = jnp.conj(q)
    h11 = jnp.linalg.solve(A, complex_form(g, x, q, qb))
    h20 = jnp.linalg.solve(2j * omega * eye - A, complex_form(g, x, q, q))
    return 0.5 * jnp.vdot(p, complex_form(g, x, q, q, qb) - 2 * complex_form(g, x, q, h11)
                          + complex_form(g, x, qb, h20))


def hopf_borders(A: np.ndarray, omega: float) -> dict:
    """Fixed bordering vectors for :func:`first_lyapunov` at a Hopf point with Jacobian ``A``: the
    eigenvectors ``q0`` (``A q0 = iω q0``) and ``p0`` (``Aᵀ p0 = −iω p0``) of ``eig`` at this one
    point (``qb = p0, qc = q0``; ``pb = q0, pc = p0``)."""
    lam, V = np.linalg.eig(A)
    q0 = V[:, int(np.argmin(np.abs(lam - 1j * omega)))]
    lam, V = np.linalg.eig(A.T)
    p0 = V[:, int(np.argmin(np.abs(lam + 1j * omega)))]
    return {"qb": jnp.asarray(p0), "qc": jnp.asarray(q0), "pb": jnp.asarray(q0),
            "pc": jnp.asarray(p0)}


def eigenvector(A: np.ndarray, target: complex):
    """``(q, c)``: the eigenvector of ``A`` whose eigenvalue is nearest ``target``, normalised as
    :func:`hopf_rows` wants: ``c = Re q`` scaled so that ``c·q_r = 1`` and ``c·q_i = 0`` (the
    phase chosen so that ``q_r ⊥ q_i``; for a real eigenvector ``c·q = 1``)."""
    lam, V = np.linalg.eig(A)
    q = V[:, int(np.argmin(np.abs(lam - target)))]
    q = q / np.linalg.norm(q)
    phase = 0.5 * np.arctan2(-2 * (q.real @ q.imag), (q.real @ q.real) - (q.imag @ q.imag))
    q = q * np.exp(1j * phase)
    c = q.real / (q.real @ q.real)
    return q / (c @ q), c
