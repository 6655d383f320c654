"""The supercritical Hopf normal form with a dead-band spring on ``x``: a grazing test with an
exact answer.

    x' = μ x − ω y − x (x² + y²)
    y' = ω x + μ y − y (x² + y²) − k · dz(x),   dz(x) = x − η (x > η), 0 (|x| ≤ η), x + η (x < −η)

While the cycle of radius √μ stays inside the dead band it is the normal form's circle; it first
touches the walls ``|x| = η`` at **μ = η²** (grazing, GR), and beyond that it is pushed by the
spring on every pass.  The switching surface is ``|x| − η`` (both walls; the orbit is symmetric).
All quantities are dimensionless.  ``eta`` must be > 0 (``param_bounds``): for η < 0 ``dz`` is
not a dead band (it jumps at x = η and the walls ``|x| = η`` do not exist); the other parameters
are free.
"""

import math

import jax.numpy as jnp

from contin import Problem


def dead_band(x, eta):
    """The dead-band displacement: 0 inside ``|x| <= eta``, the overshoot outside (continuous)."""
    return jnp.where(x > eta, x - eta, jnp.where(x < -eta, x + eta, 0.0))


def vector_field(x, p):
    r2 = x[0] ** 2 + x[1] ** 2
    return jnp.array([
        p["mu"] * x[0] - p["omega"] * x[1] - x[0] * r2,
        p["omega"] * x[0] + p["mu"] * x[1] - x[1] * r2 - p["k"] * dead_band(x[0], p["eta"]),
    ])


problem = Problem(
    vector_field,
    x0=[0.0, 0.0],
    params={"mu": -0.5, "omega": 1.0, "k": 2.0, "eta": 0.5},
    state=("x", "y"),
    name="hopf_deadband",
    surfaces={"wall": lambda x, p: jnp.abs(x[0]) - p["eta"]},
    param_bounds={"eta": (0.0, math.inf, "dead-band half-width")},
    description="Hopf normal form with a dead-band spring on x: grazing exactly at mu = eta^2",
)
