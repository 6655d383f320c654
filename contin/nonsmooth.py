"""Non-smooth dynamics on switching surfaces: the grazing test function of periodic orbits.

A problem declares switching surfaces ``g_j(x, p) = 0`` (flange contact ``|y_w| − η``, the creep
saturation switch, ...).  Along a periodic branch, ``max_t g_j(x(t))`` and ``min_t g_j(x(t))`` are
test functions: an orbit that stays on one side of a surface has both of one sign, and one of them
passes through zero where the orbit first touches the surface — a **grazing** point (``GR``).

The extreme values are computed to the accuracy of the integration, not of the sampling: around
the largest sample, ``g_j`` is the cubic Hermite interpolant of its values and time derivatives
``ġ_j = ∇g_j · f`` at the step points (error O(h⁴)), maximised in closed form, so the test function
is smooth in the parameter and its zero is located to 1e-6 and better.  Only first derivatives
enter (no second-order autodiff): the compiled orbit summary stays small.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from .integrate import trajectory


def hermite_max(ga, da, gb, db, h):
    """Maximum over ``[0, h]`` of the cubic with values ``ga, gb`` and slopes ``da, db``."""
    A = 6 * ga + 3 * h * da - 6 * gb + 3 * h * db    # p'(θ) = A θ² + B θ + C  (θ = t/h)
    B = -6 * ga - 4 * h * da + 6 * gb - 2 * h * db
    C = h * da
    disc = jnp.maximum(B * B - 4 * A * C, 0.0)
    sq = jnp.sqrt(disc)
    small = jnp.abs(A) < 1e-12 * (jnp.abs(B) + jnp.abs(C) + 1e-300)
    r_lin = jnp.where(B != 0, -C / jnp.where(B != 0, B, 1.0), 0.0)
    den = jnp.where(small, 1.0, 2 * A)
    r1 = jnp.where(small, r_lin, (-B + sq) / den)
    r2 = jnp.where(small, r_lin, (-B - sq) / den)

    def p(th):
        th = jnp.clip(th, 0.0, 1.0)
        h00 = 2 * th**3 - 3 * th**2 + 1
        h10 = th**3 - 2 * th**2 + th
        h01 = -2 * th**3 + 3 * th**2
        h11 = th**3 - th**2
        return h00 * ga + h10 * h * da + h01 * gb + h11 * h * db

    return jnp.max(jnp.stack([p(0.0), p(1.0), p(r1), p(r2)]))


def _extremes(G, D, h):
    """``(k, 2)``: max and min over a periodic sampled orbit of each column of ``G`` (values at
    t_i = i h, i = 0..N-1) with time derivatives ``D``."""
    N = G.shape[0]

    def one(gcol, dcol, sign):
        vals, ders = sign * gcol, sign * dcol
        i = jnp.argmax(vals)
        im, ip = (i - 1) % N, (i + 1) % N
        left = hermite_max(vals[im], ders[im], vals[i], ders[i], h)
        right = hermite_max(vals[i], ders[i], vals[ip], ders[ip], h)
        return sign * jnp.maximum(left, right)

    hi = jax.vmap(lambda gc, dc: one(gc, dc, 1.0), in_axes=1)(G, D)
    lo = jax.vmap(lambda gc, dc: one(gc, dc, -1.0), in_axes=1)(G, D)
    return jnp.stack([hi, lo], axis=1)


def orbit_summary(f: Callable, g: Callable, n_steps: int, method: str = "rk4",
                  with_orbit: bool = False):
    """``(x0, T, args) -> (lo, hi, extremes)``: per-state minimum and maximum over the orbit and,
    per surface, ``[max_t g_j, min_t g_j]`` (``(k, 2)``), from one integration through the
    surfaces with ``n_steps`` fixed steps; ``with_orbit``: and the states themselves (one
    compiled integration then serves both, the surface-stepping loop compiled once)."""

    def summary(x0, T, args):
        xs = trajectory(f, x0, T, args, n_steps, method, g)
        X = xs[:-1]
        G, D = jax.vmap(lambda x: jax.jvp(lambda z: g(z, args), (x,), (f(x, args),)))(X)
        out = (xs.min(axis=0), xs.max(axis=0), _extremes(G, D, T / n_steps))
        return (*out, xs) if with_orbit else out

    return summary
