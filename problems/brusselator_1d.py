r"""The 1-D Brusselator reaction–diffusion system, discretised in space (method of lines):

    u_t = D1 u_xx + A − (B+1) u + u² v,
    v_t = D2 v_xx + B u − u² v,          x in (0, L),   u = A, v = B/A at x = 0 and x = L,

on ``N`` interior points ``x_i = i dx`` (``i = 1..N``, ``dx = L/(N+1)``) with the 3-point
Laplacian ``(w_{i-1} − 2 w_i + w_{i+1}) / dx²``, the boundary values entering the end points.
State ``[u_1..u_N, v_1..v_N]`` (names ``u0..u{N-1}``, ``v0..v{N-1}``), ``n = 2N``; parameters
``A, B, D1, D2, L``. ``problem = make(N=1000)``: 2000 states, the large test case of the
matrix-free (GMRES + Arnoldi) periodic-orbit path.

Hopf point of the homogeneous state
-----------------------------------
``(u, v) = (A, B/A)`` at every grid point is an equilibrium for every ``B`` (the Laplacian of a
constant is zero and the boundary values are the same constants). Linearised, the reaction part is

    J0 = [[B − 1, A²], [−B, −A²]],

and the discrete Laplacian with zero boundary values has the eigenvectors ``sin(j π x_i / L)``
with eigenvalues ``−κ_j``, exactly

    κ_j = (4 / dx²) sin²(j π dx / (2L)),    j = 1..N    (→ (jπ/L)² as dx → 0).

So the Jacobian splits into ``N`` blocks ``J_j = J0 − diag(D1, D2) κ_j`` with

    tr J_j  = B − 1 − A² − (D1 + D2) κ_j,
    det J_j = A² + A² D1 κ_j − (B − 1) D2 κ_j + D1 D2 κ_j².

A complex pair crosses the imaginary axis where ``tr J_j = 0`` with ``det J_j > 0``:

    B_H(j) = 1 + A² + (D1 + D2) κ_j,     ω_H(j)² = det J_j = A² + (D1 − D2) A² κ_j − D2² κ_j²

(substitute ``B − 1 = A² + (D1 + D2) κ_j`` in ``det``: ``−(A² + D2κ)² + A²(1 + A² + (D1+D2)κ)``).
The smallest is the first mode, ``B_H = 1 + A² + (D1 + D2) κ_1`` — the one the homogeneous state
loses stability at; :func:`hopf` returns it (``tests/test_shooting.py`` checks it against the
eigenvalues of the autodiff Jacobian and against contin's own H point). With ``D1 = D2 = D``
every block is ``J0 − Dκ_j I``: all eigenvalues are ``λ(J0) − Dκ_j``, complex with the same
imaginary part, ``ω_H = sqrt(A² − D² κ_1²)``, and there is no Turing (real) instability. The
next mode's Hopf is ``(D1 + D2)(κ_2 − κ_1) ≈ 6 D π²/L²`` further on.

Defaults: why ``D = 1e-4`` (with ``A = 1``, ``L = 1``, ``N = 1000``)
--------------------------------------------------------------------
Shooting integrates with explicit fixed-step RK4, whose stability interval on the negative real
axis is ``h |λ| < 2.785``. The stiffest eigenvalue is ``≈ −D κ_N ≈ −4 D / dx²``
(``= −4 D (N+1)² / L²``); the period is ``≈ 2π/A``. With ``D = 1e-4``, ``dx = 1/1001``:
``|λ_max| ≈ 400.8``, so ``h < 6.95e-3``, i.e. at least ~905 RK4 steps per period (use
``Shooting(steps=1000)`` or more: ``h |λ_max| = 2.52``). With ``D = 1e-3`` (or 1e-2) one would need
~9 000 (~90 000) steps per period for the same grid, so the defaults are the largest diffusion
that keeps "a thousand steps per period" stable. Only ``D/L²`` matters: ``D = 1e-2, L = 10`` is the
same system. The first Hopf is then at ``B_H ≈ 2 + 2e-4 π² ≈ 2.001974``, the second mode's at
``≈ 2.00790``; ``ω_H ≈ 1`` (period ≈ 2π). Note that ``RK4`` at these steps damps the stiff modes
correctly but the slow diffusive modes ``j = 2, 3, ...`` have Floquet multipliers
``≈ exp(−D (κ_j − κ_1) T)`` close to 1 (0.98, 0.95, ...): a clustered spectrum, which is what
makes this a realistic test of GMRES and Arnoldi.

The default ``B = 1.9`` is below the Hopf point (``x0`` is the homogeneous equilibrium there).

Parameter domains (``param_bounds``): ``A > 0`` (the boundary value ``v = B/A`` divides by it) and
``L > 0`` (the grid spacing ``dx = L/(N+1)`` divides the Laplacian); ``B``, ``D1``, ``D2`` only
multiply and are free.  All quantities are dimensionless.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from contin import Problem

DEFAULTS = {"A": 1.0, "B": 1.9, "D1": 1e-4, "D2": 1e-4, "L": 1.0}


def _laplacian(w, left, right, dx):
    """3-point Laplacian of the interior values ``w`` with Dirichlet values ``left``/``right``."""
    wl = jnp.concatenate([jnp.reshape(left, (1,)), w[:-1]])
    wr = jnp.concatenate([w[1:], jnp.reshape(right, (1,))])
    return (wl - 2.0 * w + wr) / (dx * dx)


def make(N: int = 1000, **params) -> Problem:
    """The Brusselator on ``N`` interior grid points (``2N`` states); ``params`` override the
    defaults ``A=1, B=1.9, D1=D2=1e-4, L=1``."""
    N = int(N)
    if N < 2:
        raise ValueError(f"brusselator_1d: need N >= 2 interior points, got {N}")
    p0 = dict(DEFAULTS)
    p0.update({k: float(v) for k, v in params.items()})
    unknown = set(p0) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"brusselator_1d: unknown parameters {sorted(unknown)}")

    def brusselator_1d(x, p):
        A, B = p["A"], p["B"]
        dx = p["L"] / (N + 1)
        u, v = x[:N], x[N:]
        u2v = u * u * v
        du = p["D1"] * _laplacian(u, A, A, dx) + A - (B + 1.0) * u + u2v
        dv = p["D2"] * _laplacian(v, B / A, B / A, dx) + B * u - u2v
        return jnp.concatenate([du, dv])

    x0 = np.concatenate([np.full(N, p0["A"]), np.full(N, p0["B"] / p0["A"])])
    state = tuple(f"u{i}" for i in range(N)) + tuple(f"v{i}" for i in range(N))
    return Problem(brusselator_1d, x0=x0, params=p0, state=state, name="brusselator_1d",
                   param_bounds={"A": (0.0, math.inf, "feed concentration (v = B/A at the ends)"),
                                 "L": (0.0, math.inf, "domain length")},
                   description=f"1-D Brusselator, {N} interior points (n = {2 * N})")


def kappa(N: int, L: float = 1.0, j: int = 1) -> float:
    """``κ_j = (4/dx²) sin²(jπ dx/(2L))``, minus the ``j``-th eigenvalue of the discrete
    Dirichlet Laplacian on ``N`` interior points (``dx = L/(N+1)``)."""
    dx = L / (N + 1)
    return 4.0 / dx**2 * math.sin(j * math.pi * dx / (2.0 * L)) ** 2


def hopf(N: int = 1000, A: float = 1.0, D1: float = 1e-4, D2: float = 1e-4, L: float = 1.0,
         j: int = 1) -> tuple[float, float]:
    """``(B_H, ω_H)`` of mode ``j`` of the discretised system (see the module docstring)."""
    k = kappa(N, L, j)
    return 1.0 + A * A + (D1 + D2) * k, math.sqrt(A * A + (D1 - D2) * A * A * k - D2 * D2 * k * k)


def homogeneous(N: int, A: float, B: float) -> np.ndarray:
    """The homogeneous equilibrium ``(A, B/A)`` as a state vector."""
    return np.concatenate([np.full(N, A), np.full(N, B / A)])


problem = make(N=1000)
