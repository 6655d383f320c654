"""Normal-form coefficients from multilinear forms computed by nested ``jax.jvp`` (no finite
differences).

Conventions (``docs/lyapunov-coefficient.md``; Kuznetsov, *Elements of Applied Bifurcation
Theory*, 3rd ed., §3.5 and §8.7): with ``A`` the Jacobian at a Hopf point, ``A q = iω q``,
``Aᵀ p = -iω p``, normalised ``⟨q, q⟩ = 1`` and ``⟨p, q⟩ = 1`` (``⟨u, v⟩ = ū·v``),

    c1 = ½ ⟨p, C(q,q,q̄) − 2 B(q, A⁻¹B(q,q̄)) + B(q̄, (2iωI − A)⁻¹ B(q,q))⟩,   l1 = Re(c1)/ω.

``l1`` is Kuznetsov's first Lyapunov coefficient (AUTO's "GH function"); ``Re(c1)`` is the number
MatCont and BifurcationKit print. ``l1 < 0``: supercritical; ``l1 > 0``: subcritical. In these
coordinates the restriction to the centre manifold reads ``ż = iωz + c1 z|z|² + ...`` with
``x − x* ≈ z q + z̄ q̄``.

At a fold (``A q = 0``, ``Aᵀ p = 0``, ``|q| = 1`` with its largest component positive,
``⟨p, q⟩ = 1``): ``a = ½ ⟨p, B(q, q)⟩``, the coefficient of ``ẋ = β + a x²`` on the centre
manifold (its sign follows the orientation of ``q``).
"""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np

from .continuation import trace_counts


def bilinear(fn, label: str):
    """Compiled ``B(y, args, u, v) = d²/ds dt fn(y + s u + t v, args)`` for real vectors.

    ``u`` and ``v`` are stacked ``(k, m)`` batches: ``k`` forms in one call (vmap).
    """

    def one(y, args, u, v):
        inner = lambda z: jax.jvp(lambda w: fn(w, args), (z,), (u,))[1]
        return jax.jvp(inner, (y,), (v,))[1]

    def batch(y, args, U, V):
        trace_counts[label] += 1
        return jax.vmap(one, in_axes=(None, None, 0, 0))(y, args, U, V)

    return jax.jit(batch)


def trilinear(fn, label: str):
    """Compiled ``C(y, args, u, v, w)``, third derivative of ``fn`` along ``u, v, w`` (batched)."""

    def one(y, args, u, v, w):
        f1 = lambda z: jax.jvp(lambda s: fn(s, args), (z,), (u,))[1]
        f2 = lambda z: jax.jvp(f1, (z,), (v,))[1]
        return jax.jvp(f2, (y,), (w,))[1]

    def batch(y, args, U, V, W):
        trace_counts[label] += 1
        return jax.vmap(one, in_axes=(None, None, 0, 0, 0))(y, args, U, V, W)

    return jax.jit(batch)


def _parts(z):
    z = np.asarray(z, dtype=complex)
    return [(z.real, 1.0 + 0j), (z.imag, 1j)]


def complex_form(real_form, y, args, *vectors):
    """Evaluate a real multilinear form on complex vectors by expanding into real parts."""
    combos = list(itertools.product(*[_parts(v) for v in vectors]))
    stacks = [np.stack([c[i][0] for c in combos]) for i in range(len(vectors))]
    factors = np.array([np.prod([c[i][1] for i in range(len(vectors))]) for c in combos])
    out = np.asarray(real_form(np.asarray(y, float), args, *stacks))
    return factors @ out


def _traced_complex_form(real_form, y, args, *vectors):
    """:func:`complex_form` inside a traced function (the same expansion with ``jnp``)."""
    combos = list(itertools.product(*[[(v.real, 1.0 + 0j), (v.imag, 1j)] for v in vectors]))
    stacks = [jnp.stack([c[i][0] for c in combos]) for i in range(len(vectors))]
    factors = jnp.asarray([np.prod([c[i][1] for i in range(len(vectors))]) for c in combos])
    return factors @ real_form(y, args, *stacks).astype(factors.dtype)


def hopf_terms(B, C, label: str):
    """Compiled: every vector ``c1`` is made of at a Hopf point, in one call (a Hopf curve needs
    ``c1`` at every point; term by term on the host it cost 3 ms a point, most of it calls).

    ``terms(A, x, args, omega_guess)`` returns ``[eigenvalues of A, λ, q, p, Bqq, Bqq̄, Cqqq̄,
    B(q, h11), B(q̄, h20)]`` packed in one complex vector, with the normalisation of :func:`hopf_coefficients`; the eigenvectors
    by LAPACK's ``geev`` as with numpy.
    """

    def pick(A, target):
        w, V = jnp.linalg.eig(A)
        i = jnp.argmin(jnp.abs(w - target))
        return w, w[i], V[:, i]

    def terms(A, x, args, omega_guess):
        trace_counts[label] += 1
        n = A.shape[0]
        w, lam, q = pick(A, 1j * omega_guess)
        q = q / jnp.linalg.norm(q)
        _, _, p = pick(A.T, -1j * lam.imag)
        p = p / jnp.conj(jnp.vdot(p, q))
        qb = jnp.conj(q)
        Bqq = _traced_complex_form(B, x, args, q, q)
        Bqqb = _traced_complex_form(B, x, args, q, qb)
        Cqqqb = _traced_complex_form(C, x, args, q, q, qb)
        Ac = A.astype(q.dtype)
        h11 = jnp.linalg.solve(Ac, Bqqb)
        h20 = jnp.linalg.solve(2j * lam.imag * jnp.eye(n, dtype=q.dtype) - Ac, Bqq)
        # one packed vector: one transfer to the host, not nine
        return jnp.concatenate([w, lam[None], q, p, Bqq, Bqqb, Cqqqb,
                                _traced_complex_form(B, x, args, q, h11),
                                _traced_complex_form(B, x, args, qb, h20)])

    return jax.jit(terms)


def _eigvec(A, target):
    w, V = np.linalg.eig(A)
    i = int(np.argmin(np.abs(w - target)))
    return w[i], V[:, i]


def third_derivative_diverges(f, x, args, directions, rel: float = 0.2) -> bool:
    """Whether ``f`` fails to be three times differentiable at ``x`` along some direction.

    Autodiff cannot tell: through a carefully written norm (``|F| F`` with a safe square root, the
    Shen–Hedrick–Elkins saturation at zero creep) it returns finite — and wrong — higher
    derivatives.  The central third difference ``(f(x+2hu) − 2f(x+hu) + 2f(x−hu) − f(x−2hu))/2h³``
    converges for a C³ field as ``h → 0``; for a term homogeneous of degree two such as ``|u|u``
    it grows like ``1/h``.  Differences at ``h`` and ``h/2`` that disagree by more than ``rel``
    (relative to their size and to the field's scale) flag the point.
    """
    x = np.asarray(x, float)
    f0 = np.asarray(f(x, args))
    for u in directions:
        u = np.asarray(u, float)
        nu = float(np.linalg.norm(u))
        if nu == 0:
            continue
        u = u / nu
        d3 = []
        for h in (1e-3, 5e-4):
            vals = [np.asarray(f(x + c * h * u, args)) for c in (2, 1, -1, -2)]
            d3.append((vals[0] - 2 * vals[1] + 2 * vals[2] - vals[3]) / (2 * h**3))
        # rounding noise of the differences: eps |f| / h^3
        noise = 1e-14 * (np.abs(f0) + 1.0) / 5e-4**3
        diff = np.abs(d3[1] - d3[0])
        size = np.maximum(np.abs(d3[0]), np.abs(d3[1]))
        if np.any((diff > rel * size) & (diff > 100 * noise)):
            return True
    return False


NOT_C3 = ("the vector field is not three times differentiable at this Hopf point ({where}), so l1 "
          "is undefined; the Hopf type follows from the direction and stability of the cycle "
          "branch (contin po)")


def hopf_coefficients(A, x, args, terms, omega_guess: float, state_names=None, f=None) -> dict:
    """``omega``, ``c1``, ``l1`` (and ``q``, ``p``) at a Hopf point with Jacobian ``A``.

    ``terms`` is the compiled :func:`hopf_terms` of the vector field's batched real forms
    (:func:`bilinear` / :func:`trilinear`). Returns ``l1 = None`` with a ``reason`` when the
    forms are not finite, or (given the field ``f``) when finite differences show that ``f`` is
    not three times differentiable at the point (:func:`third_derivative_diverges`).

    ``degenerate``: l1 = 0 within its error, ``|Re c1| <= 1e-10 M + 1e4 ε max(ω, ‖A‖_F)``. ``M`` is
    the size of the terms of c1, whose rounding (amplified by the solves with ``A``, ``2iω − A``)
    is relative to it. The absolute floor is for terms that are themselves tiny, where a relative
    test is 0/0: at van der Pol's μ = 0 every term is O(μ) and the located point has μ ≈ 1e-17,
    so c1 ≈ 1e-18 of either sign. With ``|q| = 1``, Re c1 is the cubic part of the radial rate at
    unit amplitude; below rounding (with a margin) of the linear rates ω, ‖A‖ it is zero.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    packed = np.asarray(terms(A, np.asarray(x, float), args, float(omega_guess)))
    lam_all, lam = packed[:n], packed[n]
    q, p, Bqq, Bqqb, Cqqqb, Bqh11, Bqbh20 = packed[n + 1:].reshape(7, n)
    omega = float(lam.imag)
    out = {"omega": omega, "q": q, "p": p}
    if omega <= 0:
        out.update(c1=None, l1=None, reason="ω = 0: a Bogdanov–Takens point, l1 is undefined")
        return out
    if np.min(np.abs(lam_all)) <= 1e-8 * max(1.0, float(np.max(np.abs(lam_all)))):
        out.update(c1=None, l1=None, reason=(
            "a zero eigenvalue accompanies the imaginary pair (a zero-Hopf / fold-Hopf point): "
            "A is singular and l1 is undefined"))
        return out
    parts = [Cqqqb, -2 * Bqh11, Bqbh20]
    c1 = 0.5 * np.vdot(p, sum(parts))
    # size of the terms that cancel in c1, and the error of Re c1 (see the docstring)
    magnitude = 0.5 * sum(abs(np.vdot(p, t)) for t in parts)
    error = 1e-10 * magnitude + 1e4 * np.finfo(float).eps * max(omega, float(np.linalg.norm(A)))
    if not np.isfinite(c1):
        bad2 = sorted(set(np.flatnonzero(~np.isfinite(Bqq) | ~np.isfinite(Bqqb)).tolist()))
        bad3 = sorted(set(np.flatnonzero(~np.isfinite(Cqqqb)).tolist()) - set(bad2))
        names = list(state_names) if state_names is not None else [f"x{i}" for i in range(n)]
        where = "; ".join(
            [f"second derivatives of the equation for {', '.join(names[i] for i in bad2)}"] * bool(bad2)
            + [f"third derivatives of the equation for {', '.join(names[i] for i in bad3)}"] * bool(bad3))
        out.update(c1=None, l1=None, reason=NOT_C3.format(
            where=f"{where or 'its multilinear forms'} are not finite, e.g. a |F| or sqrt term "
                  "at zero"))
        return out
    if f is not None and third_derivative_diverges(
            f, x, args, [q.real, q.imag, q.real + q.imag, q.real - q.imag]):
        out.update(c1=None, l1=None, reason=NOT_C3.format(
            where="its third differences grow like 1/h along the critical eigenvectors, e.g. a "
                  "|F| F term at zero such as creep saturation at zero creep"))
        return out
    out.update(c1=complex(c1), l1=float(c1.real / omega),
               degenerate=bool(abs(c1.real) <= error))
    return out


def fold_coefficient(A, x, args, B) -> dict:
    """``a = ½ ⟨p, B(q, q)⟩`` at a fold with Jacobian ``A`` (``|q| = 1``, ``⟨p, q⟩ = 1``)."""
    A = np.asarray(A, dtype=float)
    U, s, Vt = np.linalg.svd(A)
    q = Vt[-1]
    q = q if q[np.argmax(np.abs(q))] > 0 else -q   # orientation: largest component positive
    p = U[:, -1]
    p = p / (p @ q) if abs(p @ q) > 1e-14 else p * np.nan
    a = 0.5 * float(p @ np.real(complex_form(B, x, args, q, q)))
    return {"a": a if np.isfinite(a) else None, "q": q, "p": p}


def multilinear(fn, order: int, label: str):
    """Compiled symmetric ``order``-linear form of ``fn`` (``order``-th derivative along the given
    directions, by nested ``jax.jvp``), batched over stacked directions like :func:`bilinear`."""

    def one(y, args, *vs):
        g = lambda z: fn(z, args)
        for v in vs[:-1]:
            g = (lambda h, d: (lambda z: jax.jvp(h, (z,), (d,))[1]))(g, v)
        return jax.jvp(g, (y,), (vs[-1],))[1]

    def batch(y, args, *V):
        trace_counts[label] += 1
        return jax.vmap(one, in_axes=(None, None) + (0,) * order)(y, args, *V)

    return jax.jit(batch)


def second_lyapunov_coefficient(A, x, args, forms: dict, omega: float) -> dict:
    """``c2`` and ``l2 = Re(c2)/ω`` at a generalised Hopf (Bautin) point, where ``Re c1 = 0``.

    Kuznetsov, "Numerical normalization techniques for all codim 2 bifurcations of equilibria in
    ODE's", SIAM J. Numer. Anal. 36 (1999), with the normalisation of :func:`hopf_coefficients`
    (normal form ``ż = iωz + c1 z|z|² + c2 z|z|⁴``). ``forms`` maps 2..5 to the batched
    multilinear forms of the vector field. The ``Re(c1) h11`` terms of ``h22`` vanish at GH and
    are omitted.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    I = np.eye(n)
    lam, q = _eigvec(A, 1j * omega)
    omega = float(lam.imag)
    q = q / np.linalg.norm(q)
    _, p = _eigvec(A.T, -1j * omega)
    p = p / np.conj(np.vdot(p, q))
    qb = np.conj(q)

    def F(*vs):
        return complex_form(forms[len(vs)], x, args, *vs)

    h20 = np.linalg.solve(2j * omega * I - A, F(q, q))
    h11 = -np.linalg.solve(A, F(q, qb))
    c1 = 0.5 * np.vdot(p, F(qb, h20) + 2 * F(q, h11) + F(q, q, qb))
    h30 = np.linalg.solve(3j * omega * I - A, 3 * F(q, h20) + F(q, q, q))
    r21 = F(q, q, qb) + F(qb, h20) + 2 * F(q, h11) - 2 * c1 * q
    # bordered solve of (iω − A) h21 = r21 with ⟨p, h21⟩ = 0
    M = np.block([[1j * omega * I - A, q[:, None]], [np.conj(p)[None, :], np.zeros((1, 1))]])
    h21 = np.linalg.solve(M, np.append(r21, 0.0))[:n]
    h21b, h20b = np.conj(h21), np.conj(h20)
    h31 = np.linalg.solve(2j * omega * I - A,
                          F(qb, h30) + 3 * F(q, h21) + 3 * F(h20, h11) + 3 * F(q, qb, h20)
                          + 3 * F(q, q, h11) + F(q, q, q, qb) - 6 * c1 * h20)
    h22 = -np.linalg.solve(A, 2 * F(qb, h21) + 2 * F(h11, h11) + 2 * F(q, h21b) + F(h20, h20b)
                           + F(qb, qb, h20) + F(q, q, h20b) + 4 * F(q, qb, h11)
                           + F(q, q, qb, qb))
    c2 = np.vdot(p, 6 * F(h11, h21) + 3 * F(h21b, h20) + F(h20b, h30) + 3 * F(q, h22)
                 + 2 * F(qb, h31) + 6 * F(qb, h20, h11) + 6 * F(q, h11, h11)
                 + 3 * F(q, h20, h20b) + 6 * F(q, qb, h21) + 3 * F(q, q, h21b)
                 + F(qb, qb, h30) + 6 * F(q, q, qb, h11) + 3 * F(q, qb, qb, h20)
                 + F(q, q, q, h20b) + F(q, q, q, qb, qb)) / 12.0
    if not np.isfinite(c2):
        return {"c2": None, "l2": None, "reason": "derivatives up to fifth order are not finite"}
    return {"c1": complex(c1), "c2": complex(c2), "l2": float(c2.real / omega)}
