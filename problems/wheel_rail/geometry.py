"""Contact-point search for a rigid wheelset (S1002) on two canted rails (UIC60), numpy/scipy.

Track frame: x forward, y lateral positive to the LEFT, z up. The wheelset (yaw neglected) is
displaced by ``y``, lifted to axle height ``z`` and rolled by ``phi`` (positive: left side up).
Track: gauge 1435 mm measured 14 mm below the top of rail, rails canted 1:40 towards the track
centre. Wheelset: flange-back spacing 1360 mm (taping lines 1500 mm apart), nominal rolling radius
r0 = 0.4575 m.

Minimum-distance method in the wheelset cross-section (2-D, valid for zero yaw): because the rail
head is a chain of convex circular arcs, every wheel-profile point ``s`` has exactly one rail point
with the same (opposed) normal direction; ``d(s)`` is the separation of the two along that common
normal. The contact point of one wheel is the global minimum of ``d(s)`` over the wheel profile
(single-point contact; a tread -> flange jump shows up as a jump of the minimiser). For each ``y``
the pair (z, phi) is solved so that both wheels touch: d_L = d_R = 0.

Outputs per wheel: rolling radius r = r0 + F(s); contact angle delta = -atan(F'(s)) measured in
the wheelset frame, positive when the contact normal on the rail points towards the track centre
(the track-frame angle is delta_L + phi_w on the left and delta_R - phi_w on the right, as in the
seed's force transformation); wheel and rail profile curvatures at the contact point (1/m,
convex positive). Right-wheel quantities are obtained by mirroring (y, phi) -> (-y, -phi), so the
table is exactly symmetric.

This module is the geometry alone (no Hertz, Kalker or files): :mod:`.build` turns it into the
contact table, :mod:`.table` stores and evaluates that table. ``python -m
contin.problems.wheel_rail.geometry --write`` still regenerates ``s1002_uic60.csv``: it runs the
package's command, ``python -m contin.problems.wheel_rail`` (:func:`.build.main`).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .profiles import S1002_TAPING_FROM_FLANGE_BACK, THETA3, s1002, uic60_point, uic60_flank_point

GAUGE = 1.435                  #: track gauge (m)
#: the bogie's track: the gauge widened so that the flange touches at |y| = 9.1 mm (the seed's
#: flange clearance; ``problems/wang_bogie.py``, table ``s1002_uic60_wide.csv``)
WIDE_GAUGE = 1.4407
GAUGE_DEPTH = 0.014            #: gauge measured this far below the top of rail (m)
CANT = np.arctan(1 / 40)       #: rail inclination (rad)
FLANGE_BACK = 1.360            #: flange-back spacing (m)
R0 = 0.4575                    #: nominal rolling radius (m), seed Table 1
TAPING = 0.5 * FLANGE_BACK + S1002_TAPING_FROM_FLANGE_BACK   #: taping line at y = +-0.75 m
S_MIN, S_MAX = -0.060, 0.060  #: wheel profile range searched (m from the taping line)
_S_GRID = np.linspace(S_MIN, S_MAX, 2401)   #: 0.05 mm coarse search grid


def _rot(u, v, ang):
    c, s = np.cos(ang), np.sin(ang)
    return c * u - s * v, s * u + c * v


def _left_rail_offset(gauge=GAUGE):
    """Translation (dy, dz) putting the canted left rail's top at z = 0 and its gauge point at
    y = gauge/2 (14 mm below the top, on the gauge face)."""
    ut, vt, _ = uic60_point(CANT)            # local point whose normal is vertical after canting
    yt, zt = _rot(ut, vt, CANT)
    dz = -float(zt)

    def z_of(t):                            # t < 0: R13 arc angle; t >= 0: depth down the flank
        if t < 0:
            u, v, _ = uic60_point(-THETA3 - t)
        else:
            u, v = uic60_flank_point(t)
        return float(_rot(u, v, CANT)[1]) + dz + GAUGE_DEPTH

    t = brentq(z_of, -(THETA3 - 0.3), 0.02, xtol=1e-15)
    if t < 0:
        u, v, _ = uic60_point(-THETA3 - t)
    else:
        u, v = uic60_flank_point(t)
    yg = float(_rot(u, v, CANT)[0])
    return 0.5 * gauge - yg, dz


_RAIL_DY, _RAIL_DZ = _left_rail_offset()


@contextlib.contextmanager
def track_gauge(gauge):
    """Compute contacts on a track of another gauge (m) inside this block (numpy code, one
    thread: the rail position is a module setting)."""
    global _RAIL_DY, _RAIL_DZ
    old = _RAIL_DY, _RAIL_DZ
    _RAIL_DY, _RAIL_DZ = _left_rail_offset(gauge)
    try:
        yield
    finally:
        _RAIL_DY, _RAIL_DZ = old


@dataclass
class Contact:
    """One wheel's contact: wheel abscissa s (m), separation d (m), track normal angle (rad),
    wheel and rail curvatures (1/m)."""

    s: float
    d: float
    theta: float
    kappa_w: float
    kappa_r: float


def _left_pair(s, y, z, phi):
    """Left-wheel point s and the left-rail point with the opposed normal: returns the
    separation d along the common normal, the offset e along the common tangent, the track
    normal angle and the rail curvature."""
    f, f1, _ = s1002(s)
    yw, zw = TAPING + s, -(R0 + f)
    py, pz = _rot(yw, zw, phi)
    py, pz = py + y, pz + z
    theta = np.arctan(f1) - phi            # rail outward normal angle in the track frame
    tl = theta + CANT                       # ... in the local (uncanted) rail frame
    ok = np.abs(tl) < THETA3
    u, v, kap = uic60_point(np.clip(tl, -THETA3, THETA3))
    ry, rz = _rot(u, v, CANT)
    dy, dz = py - (ry + _RAIL_DY), pz - (rz + _RAIL_DZ)
    d = dy * np.sin(theta) + dz * np.cos(theta)
    e = dy * np.cos(theta) - dz * np.sin(theta)
    return np.where(ok, d, np.inf), np.where(ok, e, np.nan), theta, kap


def left_contact(y, z, phi, d_floor=-0.005):
    """Minimum-distance contact of the left wheel for wheelset state (y, z, phi).

    The candidate pairs are the stationary points of d(s) (d'(s) = theta'(s) e(s), so e = 0:
    the two points lie on one common normal); the contact is the candidate with the smallest
    separation d. Candidates deeper than ``d_floor`` (m) pair far-apart parts of the profiles
    and are ignored.
    """
    d, e, _, _ = _left_pair(_S_GRID, y, z, phi)
    sg = np.sign(e)
    idx = np.nonzero((sg[:-1] * sg[1:] <= 0) & np.isfinite(d[:-1]) & np.isfinite(d[1:]))[0]
    best, deep = None, None
    for i in idx:
        lo, hi = _S_GRID[i], _S_GRID[i + 1]
        el = _left_pair(np.array([lo]), y, z, phi)[1][0]
        eh = _left_pair(np.array([hi]), y, z, phi)[1][0]
        if el == 0.0:
            s = lo
        elif eh == 0.0:
            s = hi
        else:
            s = brentq(lambda q: float(_left_pair(np.array([q]), y, z, phi)[1][0]), lo, hi,
                       xtol=1e-14, rtol=1e-15)
        ds = float(_left_pair(np.array([s]), y, z, phi)[0][0])
        if ds > d_floor and (best is None or ds < best[1]):
            best = (s, ds)
        if deep is None or ds < deep[1]:
            deep = (s, ds)
    if best is None:      # everything is deeply interpenetrating: report the deepest pair
        best = deep
    if best is None:
        raise RuntimeError(f"no contact candidate for y={y}, z={z}, phi={phi}")
    s = best[0]
    dd, _, th, kr = _left_pair(np.array([s]), y, z, phi)
    _, f1, f2 = s1002(np.array([s]))
    kw = float(-f2[0] / (1 + f1[0] ** 2) ** 1.5)
    return Contact(s, float(dd[0]), float(th[0]), kw, float(kr[0]))


def right_contact(y, z, phi):
    """Right wheel by mirror symmetry of the left (y, phi) -> (-y, -phi)."""
    return left_contact(-y, z, -phi)


def _z_touching_left(y, phi, z0):
    z = z0
    for _ in range(50):
        c = left_contact(y, z, phi)
        dz = -c.d / np.cos(c.theta)
        z += dz
        if abs(dz) < 1e-14:
            break
    return z


def solve_wheelset(y, phi_bracket=0.02):
    """Roll angle and axle height at lateral displacement y (m) with both wheels touching.

    Returns (phi_w, z, left Contact, right Contact).
    """
    zc = {}

    def h(phi):
        z0 = R0 * np.cos(phi) - TAPING * np.sin(phi) + y * np.sin(phi)   # left taping point at z=0
        zc["z"] = _z_touching_left(y, phi, z0)
        return right_contact(y, zc["z"], phi).d

    phi = brentq(h, -phi_bracket, phi_bracket, xtol=1e-15, rtol=1e-14, maxiter=200)
    z = _z_touching_left(y, phi, zc["z"])
    return phi, z, left_contact(y, z, phi), right_contact(y, z, phi)


def contact_geometry(y):
    """Geometric contact quantities at lateral displacements ``y`` (m, array).

    Returns a dict of arrays: y, r_L, r_R, delta_L, delta_R, phi_w, z, s_L, s_R,
    kw_L, kw_R, kr_L, kr_R (curvatures of wheel and rail profile, 1/m, convex positive).
    """
    y = np.atleast_1d(np.asarray(y, dtype=float))
    keys = ("r_L", "r_R", "delta_L", "delta_R", "phi_w", "z", "s_L", "s_R",
            "kw_L", "kw_R", "kr_L", "kr_R")
    out = {k: np.empty_like(y) for k in keys}
    for i, yi in enumerate(y):
        phi, z, cl, cr = solve_wheelset(float(yi))
        fl = s1002(np.array([cl.s, cr.s]))
        out["r_L"][i], out["r_R"][i] = R0 + fl[0][0], R0 + fl[0][1]
        out["delta_L"][i], out["delta_R"][i] = -np.arctan(fl[1][0]), -np.arctan(fl[1][1])
        out["phi_w"][i], out["z"][i] = phi, z
        out["s_L"][i], out["s_R"][i] = cl.s, cr.s
        out["kw_L"][i], out["kw_R"][i] = cl.kappa_w, cr.kappa_w
        out["kr_L"][i], out["kr_R"][i] = cl.kappa_r, cr.kappa_r
    out["y"] = y
    return out


def equivalent_conicity(y, dr, amplitude):
    """Equivalent conicity by harmonic linearisation of the rolling-radius difference.

    lambda(A) = 1/(2 pi A) * int_0^{2pi} dr(A sin t) sin t dt, with dr = r_L - r_R tabulated at
    ``y`` (linearly interpolated; a cone of half-angle gamma gives dr = 2 y tan(gamma) and
    lambda = tan(gamma)). ``amplitude`` (m) may be an array.
    """
    amp = np.atleast_1d(np.asarray(amplitude, dtype=float))
    t = (np.arange(4096) + 0.5) * (2 * np.pi / 4096)
    lam = np.array([np.mean(np.interp(a * np.sin(t), y, dr) * np.sin(t)) / a for a in amp])
    return lam if np.ndim(amplitude) else float(lam[0])


if __name__ == "__main__":  # ``python -m ...wheel_rail.geometry --write``, as the docs give it:
    import runpy               # run the package's command (build.main), importing nothing above

    runpy.run_module("contin.problems.wheel_rail", run_name="__main__", alter_sys=True)
