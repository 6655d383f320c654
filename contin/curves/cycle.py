"""The cycle curve: periodic orbits continued in one parameter through an
:class:`~contin.orbits.base.OrbitMethod`, with Floquet multipliers, the test functions of the
bifurcations of cycles, user events, and the branch it records.

Test functions (``μ``: the multipliers, the trivial one — closest to 1 — set aside):

* LPC (fold of cycles): ``tp``, the parameter component of the tangent;
* BPC (branch point of cycles, e.g. the symmetry-breaking pitchfork): ``bp``, the determinant of
  the bordered Jacobian (as BP for equilibria; dense path), where ``tp`` keeps its sign
  (otherwise it is the LPC);
* PD (period doubling): ``pd = ∏ (μ_i + 1)``;
* NS (Neimark–Sacker): ``ns``, the sign of ``∏_{i<j} (μ_i μ_j − 1)`` times the smallest
  ``| |μ| − 1 |`` of the complex multipliers; real pairs ``μ_i μ_j = 1`` ("neutral saddles of
  cycles") are rejected;
* GR (grazing): the largest and smallest value of each switching-surface function on the orbit.

Where the branch starts (a Hopf point, PD, BPC, a user's orbit, a resume) is
:mod:`contin.curves.cycle_start`.
"""

from __future__ import annotations

import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from ..branch import Branch, SpecialPoint, relabel
from ..continuation import Point
from ..orbits import floquet
from ..orbits.base import OrbitMethod
from ..problem import Problem
from ..status import Status
from .base import Curve
from .detect import (BorderedDeterminant, Singularity, complex_mask, event_singularities,
                     pair_crossed, sign_product_pairs)


class CycleView:
    """What a user event ``g(c, p)`` sees of a cycle: its period ``T`` (time units), its
    ``amplitude`` per state (max ``|x_i|`` over the orbit, refined between the integration
    steps) and ``x0``, its point on the problem's Poincaré section (the maxima of the first state
    when the problem has none) — the same whatever the orbit method. Computed when first read."""

    def __init__(self, curve: "CycleCurve", pt: Point):
        self._curve, self._pt = curve, pt
        self.T = float(pt.info["period"])
        self._orbit = None

    def _trajectory(self):
        if self._orbit is None:
            c, u = self._curve, self._pt.u
            self._orbit = c.method.trajectory(c.fns, u[:-1], c.pvec_at(u), c.n)
        return self._orbit

    @property
    def amplitude(self) -> np.ndarray:
        xs = np.abs(self._trajectory()[:-1])      # the last point repeats the first
        out = np.empty(xs.shape[1])
        for i in range(xs.shape[1]):
            j = int(np.argmax(xs[:, i]))
            a, b, c = xs[j - 1, i], xs[j, i], xs[(j + 1) % len(xs), i]
            den = a - 2 * b + c
            # the vertex of the parabola through the grid maximum and its neighbours
            out[i] = b - 0.125 * (c - a) ** 2 / den if den < 0 else b
        return out

    @property
    def x0(self) -> np.ndarray:
        c = self._curve
        one, many, direction = _section_functions(c.problem)
        pvec = jnp.asarray(c.pvec_at(self._pt.u))
        xs = self._trajectory()
        vals = np.asarray(many(jnp.asarray(xs), pvec))
        dt = self.T / (len(xs) - 1)
        for j in range(len(xs) - 1):
            a, b = vals[j], vals[j + 1]
            if a * b < 0 and (b - a) * direction > 0:
                return _section_point(c.fns["f"], xs[j], xs[j + 1], dt, pvec,
                                      lambda x: float(one(jnp.asarray(x), pvec)), a, b)
        return np.full(c.n, np.nan)


def _section_functions(problem):
    """The problem's Poincaré section ``h(x, p)`` compiled, on one state and on many, and the
    direction it is crossed in (the maxima of the first state when the problem has none)."""
    def build():
        h, direction = problem.section if problem.section is not None else (
            lambda x, p: problem.vector_field(x, p)[0], -1)
        one = lambda x, pv: jnp.asarray(h(x, problem.param_dict(pv)), dtype=float).reshape(())
        return jax.jit(one), jax.jit(jax.vmap(one, in_axes=(0, None))), direction

    return problem.cached("cycle_section", build)


def _ptp(pt: Point) -> float:
    """The orbit's size: its largest peak-to-peak extent over the states."""
    return float(np.max(pt.info["extent"][1] - pt.info["extent"][0]))


def _section_point(f, x_a, x_b, dt, pvec, h, ha, hb):
    """The zero of ``h`` on the cubic Hermite interpolant of one integration step (``O(dt⁴)``,
    like RK4), by the secant method in the step's fraction."""
    fa = np.asarray(f(jnp.asarray(x_a), jnp.asarray(pvec))) * dt
    fb = np.asarray(f(jnp.asarray(x_b), jnp.asarray(pvec))) * dt

    def x_at(s):
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        return h00 * x_a + h10 * fa + h01 * x_b + h11 * fb

    lo, hi, flo, fhi = 0.0, 1.0, ha, hb
    s = 0.5
    for _ in range(60):
        s = lo - flo * (hi - lo) / (fhi - flo)
        fs = h(x_at(s))
        if fs == 0.0 or hi - lo < 1e-15:
            break
        if fs * flo < 0:
            hi, fhi = s, fs
            flo *= 0.5
        else:
            lo, flo = s, fs
            fhi *= 0.5
    return x_at(s)


class CycleCurve(Curve):
    """Periodic orbits of ``problem`` continued in its parameter number ``k``;
    ``u = (y, p_k)`` with ``y`` the orbit method's unknowns."""

    kind = "cycles"

    def __init__(self, problem: Problem, k: int, method: OrbitMethod, x_ref, period0: float,
                 events: dict | None = None, y_ref=None):
        self.problem = problem
        self.k = k
        self.param_name = problem.param_names[k]
        self.n = problem.n
        self.method = method
        size = method.size(self.n)
        self.n_state = size - 1                # the period is not a state
        self.param_index = size
        self.linear = method.linear_for(size + 1)
        self.fns = method.compiled(problem, self.linear)
        self.pvec = problem.param_vector()
        self.period0 = float(period0)
        self.pending = None    # (method, origin): the layout the next run of the branch needs
        self.events = events or {}
        self._bp = BorderedDeterminant()
        self.ptp_max = 0.0   # the largest orbit so far (peak-to-peak): a branch that shrinks
        self._collapse = None  # (parameter, size) where the branch passed through a Hopf point
        # the phase condition's first reference: the orbit's unknowns when known (a resume),
        # else the orbit through x_ref with the first period
        self._set_ref(method.reference_args(self.fns, np.asarray(y_ref, float), self.pvec, self.n)
                      if y_ref is not None else
                      method.reference_at(self.fns, np.asarray(x_ref, float), self.period0,
                                          self.pvec, self.n))

    # -- declared special points -----------------------------------------------------------------
    def monitored(self) -> dict:
        out = {"tp": self._tp, "bp": self._bp.value, "pd": self._pd_value, "ns": self._ns_value}
        for j in range(len(self.problem.surface_names)):
            for col, which in ((0, "max"), (1, "min")):
                out[f"gr:{j}:{which}"] = lambda pt, j=j, col=col: float(
                    pt.info["extremes"][j, col])
        out.update(self._event_parts()[0])
        return out

    def singularities(self) -> tuple:
        rows = [Singularity("LPC", ("tp",), confirm=self._lpc_confirm)]
        if self.linear == "dense":
            rows.append(Singularity("BPC", ("bp",), keep=("tp",), confirm=self._bpc_confirm))
        rows += [Singularity("PD", ("pd",), confirm=self._pd_confirm, crossed=self._pd_crossed),
                 Singularity("NS", ("ns",), confirm=self._ns_confirm, crossed=self._ns_crossed)]
        for j, name in enumerate(self.problem.surface_names):
            for which in ("max", "min"):
                rows.append(Singularity("GR", (f"gr:{j}:{which}",),
                                        confirm=lambda pt, name=name, which=which:
                                        self._gr_confirm(pt, name, which)))
        return (*rows, *self._event_parts()[1])

    def _event_parts(self):
        names = self.problem.param_names

        def arguments(pt):
            if "view" not in pt.info:  # one view per point: its orbit is integrated once
                pt.info["view"] = CycleView(self, pt)
            return pt.info["view"], dict(zip(names, (float(v) for v in self.pvec_at(pt.u))))

        return event_singularities(self.events, arguments, self._data)

    # -- arguments ---------------------------------------------------------------------------
    def _set_ref(self, ref: dict):
        """The residual's args: all parameters, the continued one's index (device arrays made
        once), and the method's description of the phase condition's reference orbit
        (``reference_args``)."""
        if getattr(self, "_fixed", None) is None:
            self._fixed = {"p": jnp.asarray(self.pvec), "k": jnp.asarray(self.k, dtype=jnp.int32)}
        self.args = {**self._fixed, **ref}

    def pvec_at(self, u) -> np.ndarray:
        p = self.pvec.copy()
        p[self.k] = u[-1]
        return p

    def accept(self, pt: Point) -> None:
        """After an accepted step: the phase condition now refers to this orbit."""
        self._set_ref(self.method.reference_args(self.fns, pt.u[:-1], self.pvec_at(pt.u),
                                                 self.n))
        if pt.info:
            self.ptp_max = max(self.ptp_max, _ptp(pt))

    # -- per point -----------------------------------------------------------------------------
    def describe(self, pt: Point) -> dict:
        n = self.n
        y = pt.u[:-1]
        x0, T, pvec = self.method.start_point(y, n), self.method.period(y, n), self.pvec_at(pt.u)
        mu = self.method.multipliers(self.fns, pt.J, y, pvec, n)
        triv, rest = floquet.split_trivial(mu)
        extremes = None
        known = getattr(self.method, "extras", None)
        known = known(self.fns, y, pvec) if known is not None else None
        own = self.method.summary(self.fns, y, pvec, n)
        if own is not None:       # from the orbit's own unknowns (collocation)
            lohi, extremes = own
        elif "summary" in self.fns:  # one integration through the surfaces: extent and extremes
            lo, hi, extremes = self.fns["summary"](jnp.asarray(x0), T, jnp.asarray(pvec))
            lohi, extremes = np.stack([np.asarray(lo), np.asarray(hi)]), np.asarray(extremes)
        elif known is not None:   # computed by the corrector in the same compiled call
            lohi = known[1:]
        else:
            lohi = np.asarray(self.fns["extent"](jnp.asarray(x0), T, jnp.asarray(pvec)))
        amplitude = np.max(np.abs(lohi), axis=0)
        # multipliers are as accurate as the trivial one is close to 1
        tol = max(1e-9, 10 * float(abs(triv - 1.0)))
        n_unstable = int(np.sum(np.abs(rest) > 1.0 + tol))
        info = {"multipliers": mu, "trivial_error": float(abs(triv - 1.0)), "rest": rest,
                "n_unstable": n_unstable, "stable": n_unstable == 0, "period": T,
                "amplitude": amplitude, "extent": lohi}
        if extremes is not None:
            info["extremes"] = extremes
        return info

    def relayout(self, pt: Point):
        """``(method, origin)`` when the orbit at ``pt`` needs another layout of the method's
        unknowns (:meth:`OrbitMethod.relaid`), else None."""
        return self.method.relaid(self.problem, self.fns, pt.u[:-1], self.pvec_at(pt.u), self.n)

    def check(self, pt: Point):
        T = pt.info["period"]
        if not (T > 0) or T > self.method.max_period * self.period0:
            return (Status.DIVERGED, f"the period grew to {T:.6g} (more than "
                    f"{self.method.max_period:g} times the first period {self.period0:.6g}): the "
                    f"branch approaches a homoclinic orbit (or the period diverges) near "
                    f"{self.param_name}={pt.u[-1]:.10g}")
        ptp = _ptp(pt)
        biggest = float(np.max(np.abs(pt.info["multipliers"])))
        scale = max(1.0, float(np.max(np.abs(pt.u[: self.n]))))
        if self._collapse is None and self._shrunk(pt) and ptp >= 1e-9 * scale:
            self._collapse = (float(pt.u[-1]), ptp)
        if self._collapse is not None:
            where, size = self._collapse
            return (Status.COMPLETED, f"the cycles shrink onto an equilibrium near "
                    f"{self.param_name}={where:.10g} (peak-to-peak {size:.2e}, "
                    f"{size / self.ptp_max:.1e} of the largest on the branch): the branch has "
                    "reached a Hopf point")
        if ptp < 1e-9 * scale:
            return (Status.NEWTON_FAILED, f"the orbit collapsed onto an equilibrium at "
                    f"{self.param_name}={pt.u[-1]:.10g} (peak-to-peak {ptp:.2e}): the "
                    "continuation has reached the Hopf point or lost the cycle; start closer to "
                    "the Hopf point or with a smaller step")
        out = self.problem.outside_bounds(pt.info["extent"][0], pt.info["extent"][1], 0.01)
        if out:
            return (Status.BOUND, f"the orbit at {self.param_name}={pt.u[-1]:.10g} leaves the "
                    f"range where the model is defined: {out}; the branch stops here rather than "
                    "extrapolate (extend the model's range, e.g. a wider contact table)")
        # an orbit that needs a new layout (a contact begun or ended) is re-laid before its
        # discretisation is judged: on the old layout its new excursion lies inside an interval
        nxt = self.relayout(pt)
        if nxt is not None:
            self.pending = nxt
            return (Status.COMPLETED, "the orbit's crossings of the switching surfaces changed")
        if _discretisation_error(pt) > 1e-2:
            if biggest > 1e4:
                return (Status.DIVERGED, f"the monodromy matrix is ill-conditioned at "
                        f"{self.param_name}={pt.u[-1]:.10g} (largest multiplier {biggest:.3g}, "
                        f"period {T:.6g}): the branch is probably approaching a homoclinic "
                        "orbit; more shooting segments extend it")
            return (Status.NEWTON_FAILED, f"the trivial Floquet multiplier is "
                    f"{pt.info['trivial_error']:.2e} away from 1: the discretisation is too "
                    f"coarse ({self.method.refine_hint})")
        return None

    def _data(self, pt: Point) -> dict:
        mu = pt.info["multipliers"]
        return {"period": pt.info["period"], "multipliers": [[float(z.real), float(z.imag)]
                                                             for z in mu]}

    # -- GR -------------------------------------------------------------------------------------
    def _gr_confirm(self, pt: Point, surface: str, which: str):
        data = self._data(pt)
        data["surface"] = surface
        data["extreme"] = which  # the orbit's max (or min) of the surface function is zero here
        return data, True

    # -- LPC ------------------------------------------------------------------------------------
    def _tp(self, pt: Point) -> float:
        return float(pt.t[-1])

    def _lpc_confirm(self, pt: Point):
        if self._shrunk(pt):
            # t_p turns where the branch passes through a Hopf point (the orbit shrinks to the
            # equilibrium and comes out phase-shifted): no fold; the branch ends there
            self._collapse = (float(pt.u[-1]), _ptp(pt))
            return None
        return self._data(pt), abs(pt.t[-1]) < 1e-7

    def _shrunk(self, pt: Point) -> bool:
        """The orbit has shrunk to a thousandth of the largest one on the branch: the cycles
        are collapsing onto an equilibrium (a Hopf point)."""
        return self.ptp_max > 0 and _ptp(pt) < 1e-3 * self.ptp_max

    # -- BPC ------------------------------------------------------------------------------------
    def _bpc_confirm(self, pt: Point):
        rel = self._bp.smallest(pt)
        if rel > 1e-5:
            return None
        data = self._data(pt)
        sym = self._symmetry_breaking(pt)
        if sym is not None:
            data["symmetric_cycle"] = sym
        return data, rel < 1e-8

    def _symmetry_breaking(self, pt: Point):
        """With a declared symmetry ``S`` (``Problem(symmetry=...)``): whether the cycle at a BPC
        is ``S``-symmetric (``S x(t) = x(t + T/2)`` or ``S x(t) = x(t)``), i.e. the BPC is the
        pitchfork of cycles that breaks the symmetry; None without a symmetry."""
        S = self.problem.symmetry
        if S is None:
            return None
        xs = CycleView(self, pt)._trajectory()[:-1]
        half = len(xs) // 2
        size = max(1.0, float(np.max(np.abs(xs))))
        shifted = np.roll(xs, -half, axis=0) if len(xs) % 2 == 0 else None
        mapped = xs @ S.T
        same = float(np.max(np.abs(mapped - xs))) < 1e-6 * size
        half_turn = shifted is not None and float(np.max(np.abs(mapped - shifted))) < 1e-6 * size
        return bool(same or half_turn)

    # -- PD ---------------------------------------------------------------------------------------
    def _pd_value(self, pt: Point) -> float:
        return float(np.prod(pt.info["multipliers"] + 1.0).real)

    @staticmethod
    def _below_minus_one(pt: Point) -> int:
        mu = pt.info["rest"]
        return int(np.sum(~complex_mask(mu) & (mu.real < -1.0)))

    def _pd_crossed(self, p0: Point, p1: Point) -> bool:
        # a real multiplier through -1 changes the count by one; collisions change it by two
        return (self._below_minus_one(p0) - self._below_minus_one(p1)) % 2 == 1

    def _pd_confirm(self, pt: Point):
        mu = pt.info["rest"]
        real = mu[~complex_mask(mu)].real
        if real.size == 0 or np.min(np.abs(real + 1.0)) > 1e-4:
            return None
        return self._data(pt), float(np.min(np.abs(real + 1.0))) < 1e-7

    # -- NS ---------------------------------------------------------------------------------------
    def _ns_value(self, pt: Point) -> float:
        mu = pt.info["rest"]
        cm = complex_mask(mu)
        sign = sign_product_pairs(mu, cm, lambda a, b: a * b - 1.0)
        up = mu[cm & (mu.imag > 0)]
        mag = float(np.min(np.abs(np.abs(up) - 1.0))) if up.size else 1.0
        return sign * mag

    def _ns_crossed(self, p0: Point, p1: Point) -> bool:
        """A complex pair crossed the unit circle (matched by nearness between the two points)."""
        return pair_crossed(p0.info["rest"], p1.info["rest"], lambda z: abs(z) - 1.0)

    def _ns_confirm(self, pt: Point):
        mu = pt.info["rest"]
        up = mu[complex_mask(mu) & (mu.imag > 0)]
        if up.size == 0:
            return None
        z = up[np.argmin(np.abs(np.abs(up) - 1.0))]
        if abs(abs(z) - 1.0) > 1e-5:
            return None
        data = self._data(pt)
        data["theta"] = float(abs(np.angle(z)))
        return data, abs(abs(z) - 1.0) < 1e-8


def _discretisation_error(pt: Point) -> float:
    """How far the discretised monodromy is from having an exact multiplier 1: the trivial
    multiplier's error ``|μ_a − 1|`` times ``|μ_b − 1| / (1 + |μ_b − 1|)``, ``μ_b`` the next
    closest to 1. Away from a fold it is about ``|μ_a − 1|``; next to a fold of cycles, where
    ``μ_b → 1`` and a discretisation error ``ε`` moves the trivial multiplier by ``ε / |μ_b − 1|``
    (or ``√ε`` at the fold), it stays about ``ε`` instead of growing."""
    a = float(pt.info["trivial_error"])
    rest = np.asarray(pt.info["rest"])
    if rest.size == 0:
        return a
    b = float(np.min(np.abs(rest - 1.0)))
    return a * b / (1.0 + b)


def _padded(rows) -> np.ndarray:
    """Per-point multipliers as one array (Arnoldi may return one more at some points, to keep a
    complex pair whole): shorter rows are padded with NaN."""
    width = max(len(r) for r in rows)
    out = np.full((len(rows), width), np.nan + 0j, dtype=complex)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def build_branch(points, hits, status, message, reason, stats, curve: CycleCurve, store_orbits,
                 *, settings, start_info) -> Branch:
    """The cycle branch of a run: per-point arrays, special points, the orbit method's options
    in its settings (a resume rebuilds the method from them)."""
    problem, param, method, n = curve.problem, curve.param_name, curve.method, curve.n
    U = np.array([pt.u for pt in points])
    periods = np.array([method.period(u[:-1], n) for u in U])
    starts = np.array([method.start_point(u[:-1], n) for u in U])
    arrays = {
        "values": U[:, -1],
        "x": starts,
        "u": U,  # the whole continuation vector (orbit unknowns and parameter): for resuming
        "period": periods,
        "stable": np.array([pt.info["stable"] for pt in points], dtype=bool),
        "n_unstable": np.array([pt.info["n_unstable"] for pt in points], dtype=np.int64),
        "multipliers": _padded([pt.info["multipliers"] for pt in points]),
        "trivial_error": np.array([pt.info["trivial_error"] for pt in points]),
        "amplitude": np.array([pt.info["amplitude"] for pt in points]),
        "minimum": np.array([pt.info["extent"][0] for pt in points]),
        "maximum": np.array([pt.info["extent"][1] for pt in points]),
        "tangent": np.array([pt.t for pt in points]),
        "newton_iterations": np.array([pt.newton_iterations for pt in points], dtype=np.int64),
        "step_size": np.array([pt.ds for pt in points]),
        "residual_norm": np.array([pt.residual_norm for pt in points]),
    }
    base = dict(problem.params)
    sps = []

    def special(typ, index, data, converged):
        params = dict(base)
        params[param] = float(U[index, -1])
        return SpecialPoint(typ, typ, index, params, starts[index].copy(), data, converged,
                            tangent=points[index].t.copy(), branch_kind="cycles", param=param,
                            problem=problem)

    start_data = {"reason": reason, "period": float(periods[0])}
    start_data.update({k: float(v) for k, v in start_info.items()})
    sps.append(special("EP", 0, start_data, True))
    for index, hit in hits:
        sps.append(special(hit.type, index, hit.data, hit.converged))
    if len(points) > 1:
        sps.append(special("EP", len(points) - 1, {"reason": message,
                                                   "period": float(periods[-1])},
                           status == "completed"))
    relabel(sps)
    if store_orbits and len(points):
        idx = sorted(set(np.linspace(0, len(points) - 1, store_orbits).round().astype(int).tolist())
                     | {sp.index for sp in sps})
        arrays["orbit_index"] = np.array(idx, dtype=np.int64)
        arrays["orbits"] = np.array([method.trajectory(curve.fns, U[i, :-1], curve.pvec_at(U[i]),
                                                       n) for i in idx])
    settings_d = dict(settings.__dict__)
    settings_d.update(method.to_settings())
    settings_d["linear"] = curve.linear
    return Branch("cycles", param, arrays, sps, problem=problem, problem_name=problem.name,
                  params=base, state_names=problem.state_names,
                  varying=[param], settings=settings_d, status=status, message=message,
                  stats=stats)


def hopf_type_from_branch(branch: Branch, p_h: float, alpha: float, start: SpecialPoint):
    """The Hopf type from the cycles themselves: supercritical when they bifurcate to the side
    where the critical pair is unstable (``(p − p_H) Re λ′ > 0``), subcritical otherwise.  The
    stability of the first cycles is reported with it.  Stored in the start point's data; needed
    where l1 is undefined (a field only once differentiable at the Hopf point) and a cross-check
    of the sign of l1 elsewhere."""
    vals = branch.values
    tol = 1e-9 * max(1.0, abs(p_h))
    idx = [i for i in range(min(len(vals), 6)) if abs(vals[i] - p_h) > tol]
    if not idx or not alpha:
        return
    i = idx[0]
    side = math.copysign(1.0, vals[i] - p_h)
    kind = "supercritical" if side * alpha > 0 else "subcritical"
    data = branch.special_points[0].data
    data["hopf_type"] = kind
    data["first_cycles_stable"] = bool(branch.stable[i])
    data["hopf_type_from"] = (f"the cycles bifurcate to {branch.param} "
                              f"{'>' if side > 0 else '<'} {p_h:.10g}, where the equilibrium is "
                              f"{'unstable' if side * alpha > 0 else 'stable'}; the first cycles "
                              f"are {'stable' if branch.stable[i] else 'unstable'}")
    l1 = start.data.get("l1")
    if l1 is not None and not start.data.get("hopf_type") == "degenerate":
        if (l1 > 0) != (kind == "subcritical"):
            warnings.warn(f"{start.label}: the sign of l1 ({l1:.4g}) and the direction of the "
                          f"cycle branch ({kind}) disagree; the first orbit may be too large "
                          "(try a smaller Shooting(hopf_shift=...))", RuntimeWarning,
                          stacklevel=3)
