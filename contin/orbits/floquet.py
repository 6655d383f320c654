"""Floquet multipliers of a periodic orbit: eigenvalues of the monodromy matrix
``M = ∂φ(x0, T)/∂x0``.

Dense (small n): ``M`` is read off the shooting Jacobian the corrector already formed (single
shooting: ``M = R_x0 + I``; multiple shooting: the product of the segments' blocks), so the
multipliers cost one small eigenvalue problem per point. Large n: the few multipliers of largest
modulus by Arnoldi (ARPACK through scipy) on ``v -> M v`` computed as one JVP of the flow — no
``n × n`` matrix. The trivial multiplier (exactly 1 for the exact flow) measures the accuracy;
its distance from 1 is reported and a warning is given when it is poor.
"""

from __future__ import annotations

import warnings

import numpy as np


def monodromy_from_jacobian(J: np.ndarray, n: int, m: int = 1) -> np.ndarray:
    """The monodromy matrix from the dense shooting Jacobian (rows: segments; columns: X_i)."""
    M = np.eye(n)
    for i in range(m):
        r = slice(i * n, (i + 1) * n)
        block = J[r, r]
        if m == 1:
            block = block + np.eye(n)  # R = φ(x0) − x0 in single shooting
        M = block @ M
    return M


def multipliers_dense(M: np.ndarray) -> np.ndarray:
    """All multipliers, largest modulus first."""
    mu = np.linalg.eigvals(M)
    return mu[np.argsort(-np.abs(mu), kind="stable")]


def multipliers_arnoldi(matvec, n: int, k: int = 6, tol: float = 1e-10) -> np.ndarray:
    """The ``k`` multipliers of largest modulus by Arnoldi on a matrix-free ``matvec`` (for small
    ``n`` all of them, from ``M`` formed by ``n`` products). A complex pair cut in two by ``k`` is
    completed."""
    from scipy.sparse.linalg import LinearOperator, eigs

    if k >= n - 1:
        # ARPACK needs k < n - 1: for small n form M from n products and take all multipliers
        M = np.stack([np.asarray(matvec(e)) for e in np.eye(n)], axis=1)
        return multipliers_dense(M)
    op = LinearOperator((n, n), matvec=lambda v: np.asarray(matvec(np.asarray(v, float).ravel())),
                        dtype=float)
    mu = eigs(op, k=k, which="LM", tol=tol, return_eigenvectors=False,
              v0=np.ones(n) / np.sqrt(n), maxiter=max(1000, 20 * n))
    mu = mu[np.argsort(-np.abs(mu), kind="stable")]
    last = mu[-1]
    if abs(last.imag) > 1e-12 * max(1.0, abs(last)) and not np.any(np.isclose(mu[:-1], np.conj(last))):
        mu = np.append(mu, np.conj(last))
    return mu


def split_trivial(mu: np.ndarray) -> tuple[complex, np.ndarray]:
    """The multiplier closest to 1 (the trivial one) and the others."""
    i = int(np.argmin(np.abs(mu - 1.0)))
    return mu[i], np.delete(mu, i)


def trivial_error(mu: np.ndarray, warn_above: float = 1e-5) -> float:
    """``|μ_trivial − 1|``: the accuracy diagnostic (warns when it exceeds ``warn_above``)."""
    err = float(np.min(np.abs(mu - 1.0)))
    if err > warn_above:
        warnings.warn(f"the trivial Floquet multiplier is {err:.2e} away from 1: the orbit or its "
                      "monodromy matrix is inaccurate; use more integration steps per period "
                      "(steps=) or more shooting segments", RuntimeWarning, stacklevel=3)
    return err
