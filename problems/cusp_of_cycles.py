"""A radial normal form with a cusp of cycles (CPC), for the fold-of-cycles curve's test function:

    x' = g x − y,   y' = g y + x,   g = beta1 + beta2 (r² − 1) − (r² − 1)³,

i.e. r' = r g(r²), θ' = 1: every cycle is a circle of radius r (period 2π) with g(r²) = 0.

Known bifurcations (exact), with s = r² − 1:

* the origin has eigenvalues g(0) ± i: a Hopf point at beta1 = beta2 − 1 (ω = 1);
* the cycles satisfy beta1 = −beta2 s + s³; they fold (LPC) where also beta2 = 3 s², i.e. on the
  curve (beta1, beta2) = (−2 s³, 3 s²), at the radius r² = 1 + s;
* the two fold curves (s < 0 and s > 0) meet in a cusp of cycles (CPC) at beta1 = beta2 = 0, on
  the circle r = 1.
"""

import jax.numpy as jnp

from contin import Problem


def cusp_of_cycles(x, p):
    s = x[0] ** 2 + x[1] ** 2 - 1.0
    g = p["beta1"] + p["beta2"] * s - s**3
    return jnp.array([g * x[0] - x[1], g * x[1] + x[0]])


problem = Problem(cusp_of_cycles, x0=[0.0, 0.0], params={"beta1": -1.0, "beta2": 0.48},
                  state=("x", "y"), name="cusp_of_cycles")
