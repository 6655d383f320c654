"""The seed bogie: a 7-DOF lateral model of a bogie frame with two wheelsets on straight track,
with computed wheel–rail contact, saturating creep forces and flange contact with a dead band
(Wang, Ma & Zhang, *Appl. Sci.* 14 (2024) 5492, section 2; `shared/seeds/`).

States (the seed's order, SI units): ``y_w1, dy_w1, y_w2, dy_w2, psi_w1, dpsi_w1, psi_w2, dpsi_w2,
y_t, dy_t, psi_t, dpsi_t, phi_t, dphi_t`` — wheelset lateral displacements (m) and yaw angles
(rad), frame lateral displacement, yaw and roll, each followed by its rate.  Wheelset 1 leads
(at x = +l_t; travel in +x).  Parameters ``v`` (m/s) and ``mu`` (adhesion coefficient) are the
continuation parameters; all others are Table 1 of the seed unless listed below.  Units (SI):
masses ``mw, mt`` kg; inertias ``Iwy, Iwz, Itx, Itz`` kg·m²; stiffnesses ``k1*, k2*, k0`` N/m;
dampings ``c1*, c2*`` N·s/m; lengths ``dw, ds`` (half the lateral spring spacings), ``lt`` (half
the wheelbase), ``a0``, ``eta``, ``htw, hbt`` m; ``G`` Pa; ``N`` N; ``mu``, ``spin`` none.

Parameter domains (``param_bounds``, open intervals where the equations are defined): ``v > 0``
(the creepages divide by v), ``mu > 0`` and ``N > 0`` (the saturation β = |F| / (μ N)), the
masses ``mw, mt`` and inertias ``Iwz, Itz, Itx`` > 0 (the accelerations divide by them),
``eta > 0`` (the dead band; its surfaces ``|y| − η``) and the distances ``a0, dw, ds, lt`` > 0.
Stiffnesses, dampings, ``G``, ``Iwy`` (the gyroscopic term; 0 switches it off), the heights
``htw, hbt`` and ``spin`` only multiply and are free.  The states ``y_w1, y_w2`` are bounded by
the contact table's range (``bounds``).

Conventions (the seed's typeset equations are damaged; these are re-derived from the physics):
x forward, y to the left, z up; yaw ψ about +z, roll φ about +x (left side up).  Contact
quantities come from a :class:`~contin.problems.wheel_rail.ContactTable` (default: S1002 on
UIC60 1:40, computed by contin, see docs/wheel-rail-contact.md); δ is measured in the wheelset
frame, so the track-frame contact angles are ``δ_L + φ_w`` and ``δ_R − φ_w`` (seed eq. 7).

Per wheel (upper sign left), with Ω = v / r_c (r_c the centred rolling radius of the table) and
the wheelset roll rate φ̇_w = φ_w'(y) ẏ (autodiff of the table):

    ξx = 1 − r/r_c ∓ a0 ψ̇ / v
    ξy = (ẏ + r φ̇_w − v ψ) / (v cos δ)
    ξsp = (ψ̇ cos δ ∓ s Ω sin δ) / v            (Kalker: spin about the normal into the wheel)

Kalker's linear forces with Shen–Hedrick–Elkins saturation (``wheel_rail.creep``; the normal
load is N/cos(δ ± φ_w)), rotated to track axes by seed eq. (7); the normal forces' lateral parts
``∓ N tan(δ ± φ_w)`` (eq. 9); the flange force ``k0 · dz(y)`` with the dead band η (eq. 10).

    m_w ÿ_wi = Σ F_y + Σ N_y − F_t(y_wi) − 2 k1y Δ_i − 2 c1y Δ̇_i,
               Δ_i = y_wi − y_t − x_i ψ_t − h_tw φ_t   (x_1 = +l_t, x_2 = −l_t)
    I_wz ψ̈_wi = −a0 (F_xL − F_xR) − a0 ψ_wi (F_yL + N_yL − F_yR − N_yR) + M_zL + M_zR
               − 2 k1x d_w² (ψ_wi − ψ_t) − 2 c1x d_w² (ψ̇_wi − ψ̇_t) − I_wy Ω φ̇_wi
    m_t ÿ_t  = Σ_i (2 k1y Δ_i + 2 c1y Δ̇_i) − 2 k2y (y_t − h_bt φ_t) − 2 c2y (ẏ_t − h_bt φ̇_t)
    I_tz ψ̈_t = Σ_i x_i (2 k1y Δ_i + 2 c1y Δ̇_i) + Σ_i (2 k1x d_w² (ψ_wi − ψ_t) + 2 c1x d_w² (…))
               − 2 k2x d_s² ψ_t − 2 c2x d_s² ψ̇_t
    I_tx φ̈_t = Σ_i [h_tw (2 k1y Δ_i + 2 c1y Δ̇_i) + 2 k1z d_w² (φ_wi − φ_t) + 2 c1z d_w² (φ̇_wi − φ̇_t)]
               + h_bt (2 k2y (y_t − h_bt φ_t) + 2 c2y (ẏ_t − h_bt φ̇_t)) − 2 k2z d_s² φ_t − 2 c2z d_s² φ̇_t

The car body is not modelled (the secondary suspension is anchored to a body running straight),
the track is straight and rigid, and the second-order kinematic products of the seed's
creepages (ψ ẏ, r ψ φ̇_w) are dropped.

Values the seed does not give (each a parameter, so ``--set`` changes it):

* ``N = 55 860`` N — vertical load per wheel: the seed's Table 2 normal force (axle load
  11.39 t); the same load sizes the Hertz ellipses of the table.
* ``htw = 0.10`` m — height of the frame's centre of mass above the primary suspension's
  lateral plane, ``hbt = 0.35`` m — height of the secondary suspension above it: typical
  passenger-bogie values (frame CoG about 0.6 m above rail, axle boxes at 0.46–0.5 m, air springs
  about 0.95 m above rail).  They enter only through the frame roll.
* ``spin = 1`` — the conicity spin ``∓ Ω sin δ`` of the seed's eq. (1).  It makes the creep
  forces at the centred equilibrium non-zero (an outward pair of lateral spin forces, β ≈ 0.16
  at μ = 0.12), so the linear critical speed depends on μ.  ``spin = 0`` removes it: the creep
  vanishes at the equilibrium, the linearisation is Kalker's linear theory for every μ, and the
  field is only C¹ there (|F| F at zero creep) — l1 is then undefined and contin says so.
* ``eta = 9.1e-3`` m and ``k0 = 146e6`` N/m — the seed's flange dead band and stiffness.  The
  default track gauge of the contact table is widened to 1440.6 mm so that S1002's flank meets
  UIC60 at |y| ≈ 9.1 mm, the seed's flange clearance (at 1435 mm this pair touches at 6.3 mm).

Switching surfaces: ``flange_1``, ``flange_2`` (``|y_wi| − η``) and the creep saturation
switches ``saturation_1L`` … ``saturation_2R`` (``β − 3``, where ε(β) changes formula).
Outside the contact table the field is NaN (no silent extrapolation) and branches stop there
(``bounds``).  A cycle found by simulation is labelled with the seed's n-p-q per wheelset
(``motion_label``, :func:`npq_labels`).
"""

from __future__ import annotations

import functools
import math
import os

import jax
import jax.numpy as jnp

from contin import Problem
from contin.problems.wheel_rail.creep import creep_coefficients, saturated_forces
from contin.problems.wheel_rail.table import ContactTable

HERE = os.path.dirname(os.path.abspath(__file__))
#: the default contact table: S1002 / UIC60 1:40 on a 1440.6 mm gauge (flange contact at 9.1 mm)
DEFAULT_TABLE = os.path.join(HERE, "wheel_rail", "s1002_uic60_wide.csv")
#: smoothing width of the table (m): the contact-point jumps become ramps (docs/wheel-rail-contact)
DEFAULT_SMOOTH = 5e-4

PARAMS = {
    "v": 60.0, "mu": 0.12,
    "mw": 1400.0, "Iwy": 140.0, "Iwz": 915.0, "mt": 3000.0, "Itx": 2084.0, "Itz": 2496.0,
    "k1x": 10e6, "k1y": 5e6, "k1z": 5.5e6, "c1x": 0.0, "c1y": 0.0, "c1z": 1.6e4,
    "k2x": 0.2e6, "k2y": 0.2e6, "k2z": 0.25e6, "c2x": 0.0, "c2y": 3.4e4, "c2z": 1.93e5,
    "dw": 1.0, "ds": 1.2, "lt": 1.2, "a0": 0.7465, "k0": 146e6, "eta": 9.1e-3, "G": 8.2677e10,
    "N": 55860.0, "htw": 0.10, "hbt": 0.35, "spin": 1.0,
}

#: units of every parameter and state, and of time (SI; mu and the spin factor are pure numbers)
UNITS = {
    "v": "m/s", "mu": "", "mw": "kg", "Iwy": "kg m^2", "Iwz": "kg m^2", "mt": "kg",
    "Itx": "kg m^2", "Itz": "kg m^2", "k1x": "N/m", "k1y": "N/m", "k1z": "N/m", "c1x": "N s/m",
    "c1y": "N s/m", "c1z": "N s/m", "k2x": "N/m", "k2y": "N/m", "k2z": "N/m", "c2x": "N s/m",
    "c2y": "N s/m", "c2z": "N s/m", "dw": "m", "ds": "m", "lt": "m", "a0": "m", "k0": "N/m",
    "eta": "m", "G": "Pa", "N": "N", "htw": "m", "hbt": "m", "spin": "",
    "y_w1": "m", "dy_w1": "m/s", "y_w2": "m", "dy_w2": "m/s", "psi_w1": "rad",
    "dpsi_w1": "rad/s", "psi_w2": "rad", "dpsi_w2": "rad/s", "y_t": "m", "dy_t": "m/s",
    "psi_t": "rad", "dpsi_t": "rad/s", "phi_t": "rad", "dphi_t": "rad/s", "t": "s",
}

STATES = ("y_w1", "dy_w1", "y_w2", "dy_w2", "psi_w1", "dpsi_w1", "psi_w2", "dpsi_w2",
          "y_t", "dy_t", "psi_t", "dpsi_t", "phi_t", "dphi_t")


def dead_band(y, eta):
    """Flange-force displacement: ``y ∓ η`` beyond the dead band, 0 inside (m)."""
    return jnp.where(y > eta, y - eta, jnp.where(y < -eta, y + eta, 0.0))


class Contacts:
    """Wheel–rail forces of one wheelset from a contact table."""

    def __init__(self, table: ContactTable):
        self.table = table
        mid = table.evaluate_numpy(0.0)
        self.r_c = 0.5 * float(mid["r_L"] + mid["r_R"])  # centred rolling radius (m)
        self.y_max = min(-table.y_min, table.y_max)

    def wheelset(self, y, dy, psi, dpsi, p):
        """``(F_y, M_z, φ_w, φ̇_w, β)``: lateral force (N) and yaw moment (N·m) on a wheelset from
        both contacts (creep + normal), its roll angle and rate, and ``β = (β_L, β_R)``.

        Both wheels are computed as one vector (index 0: left, 1: right), which keeps the traced
        graph — and the compile time of the shooting code — small."""
        geo, rate = jax.jvp(self.table.evaluate, (y,), (dy,))
        v, a0, N = p["v"], p["a0"], p["N"]
        omega = v / self.r_c
        phw, dphw = geo["phi_w"], rate["phi_w"]
        sgn = jnp.array([1.0, -1.0])
        col = lambda k: jnp.stack([geo[f"{k}_L"], geo[f"{k}_R"]])
        r, d = col("r"), col("delta")
        e = d + sgn * phw                           # contact angles in the track frame
        xi_x = 1.0 - r / self.r_c - sgn * a0 * dpsi / v
        xi_y = (dy + r * dphw - v * psi) / (v * jnp.cos(d))
        xi_sp = (dpsi * jnp.cos(d) - sgn * p["spin"] * omega * jnp.sin(d)) / v
        f = creep_coefficients(col("a"), col("b"), col("C11"), col("C22"), col("C23"),
                               col("C33"), p["G"])
        Fx, Fy, Mz, beta = saturated_forces(xi_x, xi_y, xi_sp, *f, p["mu"], N / jnp.cos(e))
        c, s = jnp.cos(psi), jnp.sin(psi)
        FxT = c * Fx - s * jnp.cos(e) * Fy
        FyT = s * Fx + c * jnp.cos(e) * Fy
        MzT = jnp.cos(e) * Mz
        Ny = -sgn * N * jnp.tan(e)
        Fy_w = jnp.sum(FyT + Ny)
        Mz_w = (-a0 * (FxT[0] - FxT[1]) - a0 * psi * jnp.sum(sgn * (FyT + Ny)) + jnp.sum(MzT)
                - p["Iwy"] * omega * dphw)
        return Fy_w, Mz_w, phw, dphw, beta


def npq_labels(motion, traj) -> dict:
    """The seed's n-p-q per wheelset of a periodic motion (the problem's ``motion_label``):
    n section returns, p left-flange (y_wi > 0) and q right-flange (y_wi < 0) contacts per n
    returns, counted over the window the classification checked."""
    from contin.classify import as_count

    t0, t1 = motion.data["window"]
    c = motion.data["cycles"]
    out = {}
    for i in (1, 2):
        imp = traj.impacts[f"flange_{i}"]
        sel = (imp.t >= t0) & (imp.t < t1)
        y = imp.x[sel, traj.problem.state_names.index(f"y_w{i}")]
        p, q = as_count((y > 0).sum() / c), as_count((y < 0).sum() / c)
        out[f"wheelset_{i}"] = f"{motion.n}-{p}-{q}"
    return out


def make(table: ContactTable | None = None, name: str = "wang_bogie") -> Problem:
    """The bogie with a contact table (default: the shipped wide-gauge S1002/UIC60 table)."""
    table = table or ContactTable.from_csv(DEFAULT_TABLE, smooth=DEFAULT_SMOOTH)
    contacts = Contacts(table)

    def wheelsets(x, p):
        """Both wheelsets at once (vmap): arrays with a leading axis of 2."""
        return jax.vmap(contacts.wheelset, in_axes=(0, 0, 0, 0, None))(
            x[jnp.array([0, 2])], x[jnp.array([1, 3])], x[jnp.array([4, 6])],
            x[jnp.array([5, 7])], p)

    def vector_field(x, p):
        yt, dyt, pst, dpst, pht, dpht = x[8], x[9], x[10], x[11], x[12], x[13]
        lt, dw, ds = p["lt"], p["dw"], p["ds"]
        Fy, Mz, phw, dphw, _ = wheelsets(x, p)
        y, dy, psi, dpsi = x[jnp.array([0, 2])], x[jnp.array([1, 3])], x[jnp.array([4, 6])], \
            x[jnp.array([5, 7])]
        xi = jnp.array([lt, -lt])                               # wheelset positions (m)
        D = y - yt - xi * pst - p["htw"] * pht
        dD = dy - dyt - xi * dpst - p["htw"] * dpht
        Fp = 2 * p["k1y"] * D + 2 * p["c1y"] * dD               # primary lateral, on the frame
        Mp = 2 * dw**2 * (p["k1x"] * (psi - pst) + p["c1x"] * (dpsi - dpst))
        nan_out = jnp.where(jnp.abs(y) <= contacts.y_max, 1.0, jnp.nan)  # no extrapolation
        acc_w = nan_out * (Fy - p["k0"] * dead_band(y, p["eta"]) - Fp) / p["mw"]
        acc_psi = nan_out * (Mz - Mp) / p["Iwz"]
        Fyt = jnp.sum(Fp)
        Mzt = jnp.sum(xi * Fp + Mp)
        Mxt = jnp.sum(p["htw"] * Fp + 2 * dw**2 * (p["k1z"] * (phw - pht) + p["c1z"] * (dphw - dpht)))
        Fs = 2 * p["k2y"] * (yt - p["hbt"] * pht) + 2 * p["c2y"] * (dyt - p["hbt"] * dpht)
        ddyt = (Fyt - Fs) / p["mt"]
        ddpst = (Mzt - 2 * ds**2 * (p["k2x"] * pst + p["c2x"] * dpst)) / p["Itz"]
        ddpht = (Mxt + p["hbt"] * Fs - 2 * ds**2 * (p["k2z"] * pht + p["c2z"] * dpht)) / p["Itx"]
        return jnp.stack([x[1], acc_w[0], x[3], acc_w[1], x[5], acc_psi[0], x[7], acc_psi[1],
                          dyt, ddyt, dpst, ddpst, dpht, ddpht])

    surfaces = {"flange_1": lambda x, p: jnp.abs(x[0]) - p["eta"],
                "flange_2": lambda x, p: jnp.abs(x[2]) - p["eta"],
                ("saturation_1L", "saturation_1R", "saturation_2L", "saturation_2R"):
                    lambda x, p: wheelsets(x, p)[4].ravel() - 3.0}
    prob = Problem(
        vector_field, x0=[0.0] * 14, params=PARAMS, state=STATES, name=name,
        surfaces=surfaces, units=UNITS,
        section=(lambda x, p: x[8], +1),  # the seed's Σ1: y_t = 0 crossed with dy_t > 0
        bounds={"y_w1": (-contacts.y_max, contacts.y_max),
                "y_w2": (-contacts.y_max, contacts.y_max)},
        bounds_note=f"the contact table covers |y_w| <= {1e3 * contacts.y_max:g} mm",
        # where the field is defined: v (creepages / v), mu and N (β = |F| / (μ N)), the masses
        # and inertias (accelerations) are divided by; eta is a dead band, the lengths distances
        param_bounds={"v": (0.0, math.inf, "running speed, m/s"),
                      "mu": (0.0, math.inf, "wheel-rail adhesion coefficient"),
                      "eta": (0.0, math.inf, "flange clearance, m"),
                      "N": (0.0, math.inf, "vertical wheel load, N"),
                      "mw": (0.0, math.inf, "wheelset mass, kg"),
                      "Iwz": (0.0, math.inf, "wheelset yaw inertia, kg m^2"),
                      "mt": (0.0, math.inf, "frame mass, kg"),
                      "Itz": (0.0, math.inf, "frame yaw inertia, kg m^2"),
                      "Itx": (0.0, math.inf, "frame roll inertia, kg m^2"),
                      "a0": (0.0, math.inf, "half the contact-point distance, m"),
                      "dw": (0.0, math.inf, "half the lateral primary-spring distance, m"),
                      "ds": (0.0, math.inf, "half the lateral secondary-spring distance, m"),
                      "lt": (0.0, math.inf, "half the wheelbase, m")},
        description="Wang, Ma & Zhang (2024) 7-DOF bogie: S1002/UIC60 contact, Kalker + "
                    "Shen-Hedrick-Elkins creep, flange dead band 9.1 mm",
        motion_label=npq_labels)
    prob.contacts = contacts
    return prob


@functools.lru_cache(maxsize=1)
def _default() -> Problem:
    return make()


problem = _default()
