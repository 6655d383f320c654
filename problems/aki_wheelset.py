"""The seed wheelset: a single railway wheelset with lateral displacement y and yaw psi, running
at speed v on straight track, with cubic suspension/contact nonlinearities — equation (1) of
Aki, "Vehicle parameter design based on nonlinear bifurcation analysis of hunting motion of a
wheelset" (shared/seeds/aki-wheelset-hopf-normal-form.txt):

    m y''   + (2 f22 / v) y'            + 2 k_y y      − 2 f22 psi   + α_yyy y³ + α_yyψ y²ψ + α_yψψ yψ² + α_ψψψ ψ³ = 0
    I psi'' + (2 a² f11 / v) psi' + (2 f11 a γ / r0) y + 2 k_x L² psi + β_yyy y³ + β_yyψ y²ψ + β_yψψ yψ² + β_ψψψ ψ³ = 0

State [y (m), dy (m/s), psi (rad), dpsi (rad/s)]; all values SI. Aki gives no numbers. The
defaults are documented choices (issue 2):

* m = 1400 kg (wheelset mass), I = 915 kg·m² (wheelset yaw inertia), a = 0.7465 m (half the
  contact-point distance), r0 = 0.4575 m (wheel radius), L = 1.0 m (half the longitudinal
  distance of the primary springs), k_x = 1.0e7 N/m and k_y = 5.0e6 N/m (primary stiffnesses):
  Table 1 of the bogie seed (Wang et al., shared/seeds/wang-bogie-two-parameter-hunting.txt).
* f11 = f22 = 1.0e7 N (Kalker creep coefficients), γ = 0.15 (equivalent conicity): typical
  values for a worn profile, chosen for the issue.
* α_yyy = 1.0e11 N/m³, all other cubic coefficients 0: a hardening lateral spring, chosen for the
  issue.

Parameter domains (``param_bounds``: open intervals where the equations are defined): v, m, I
and r0 are divided by (v > 0: the creep damping 2 f22 / v and 2 a² f11 / v; m, I > 0: the
accelerations; r0 > 0: the rolling-radius term 2 f11 a γ / r0); a and L are half-distances
(> 0).  The stiffnesses k_x, k_y, the creep coefficients f11, f22, the conicity γ and the cubic
coefficients only multiply and are free (e.g. ``--set kx=1e9``).

The system is Z2-symmetric: (y, psi) -> (−y, −psi) maps solutions to solutions; the trivial
equilibrium x = 0 exists at every speed and loses stability in a Hopf bifurcation (hunting).
"""

import math

import jax.numpy as jnp

from contin import Problem


def aki_wheelset(x, p):
    y, dy, psi, dpsi = x[0], x[1], x[2], x[3]
    v = p["v"]
    fy = (p["alpha_yyy"] * y**3 + p["alpha_yypsi"] * y**2 * psi
          + p["alpha_ypsipsi"] * y * psi**2 + p["alpha_psipsipsi"] * psi**3)
    fpsi = (p["beta_yyy"] * y**3 + p["beta_yypsi"] * y**2 * psi
            + p["beta_ypsipsi"] * y * psi**2 + p["beta_psipsipsi"] * psi**3)
    ddy = -(2 * p["f22"] / v * dy + 2 * p["ky"] * y - 2 * p["f22"] * psi + fy) / p["m"]
    ddpsi = -(2 * p["a"] ** 2 * p["f11"] / v * dpsi + 2 * p["f11"] * p["a"] * p["gamma"] / p["r0"] * y
              + 2 * p["kx"] * p["L"] ** 2 * psi + fpsi) / p["I"]
    return jnp.array([dy, ddy, dpsi, ddpsi])


PARAMS = {
    "v": 20.0,            # m/s, forward speed
    "m": 1400.0,          # kg
    "I": 915.0,           # kg m^2
    "f11": 1.0e7,         # N, longitudinal creep coefficient
    "f22": 1.0e7,         # N, lateral creep coefficient
    "a": 0.7465,          # m
    "r0": 0.4575,         # m
    "gamma": 0.15,        # equivalent conicity
    "ky": 5.0e6,          # N/m
    "kx": 1.0e7,          # N/m
    "L": 1.0,             # m
    "alpha_yyy": 1.0e11,  # N/m^3
    "alpha_yypsi": 0.0,   # N/(m^2 rad)
    "alpha_ypsipsi": 0.0,
    "alpha_psipsipsi": 0.0,
    "beta_yyy": 0.0,      # N m/m^3
    "beta_yypsi": 0.0,
    "beta_ypsipsi": 0.0,
    "beta_psipsipsi": 0.0,
}

#: units of every parameter and state, and of time (SI)
UNITS = {
    "v": "m/s", "m": "kg", "I": "kg m^2", "f11": "N", "f22": "N", "a": "m", "r0": "m",
    "gamma": "", "ky": "N/m", "kx": "N/m", "L": "m",
    "alpha_yyy": "N/m^3", "alpha_yypsi": "N/(m^2 rad)", "alpha_ypsipsi": "N/(m rad^2)",
    "alpha_psipsipsi": "N/rad^3", "beta_yyy": "N/m^2", "beta_yypsi": "N/(m rad)",
    "beta_ypsipsi": "N/rad^2", "beta_psipsipsi": "N m/rad^3",
    "y": "m", "dy": "m/s", "psi": "rad", "dpsi": "rad/s", "t": "s",
}

problem = Problem(
    aki_wheelset,
    x0=[0.0, 0.0, 0.0, 0.0],
    params=PARAMS,
    state=("y", "dy", "psi", "dpsi"),
    name="aki_wheelset",
    section=(lambda x, p: x[0], +1),
    symmetry=[[-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0], [0, 0, 0, -1]],
    units=UNITS,
    # where the field is defined: v, m, I, r0 are divided by; a, L are half-distances
    param_bounds={"v": (0.0, math.inf, "forward speed, m/s"),
                  "m": (0.0, math.inf, "wheelset mass, kg"),
                  "I": (0.0, math.inf, "wheelset yaw inertia, kg m^2"),
                  "r0": (0.0, math.inf, "wheel radius, m"),
                  "a": (0.0, math.inf, "half the contact-point distance, m"),
                  "L": (0.0, math.inf, "half the longitudinal primary-spring distance, m")},
)
