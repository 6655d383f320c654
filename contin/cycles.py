"""Periodic-orbit branches by shooting: start at a Hopf point (or switch at PD / BPC), continue in a
parameter with the same pseudo-arclength engine as equilibria, with Floquet multipliers and the
test functions of the bifurcations of cycles.

Test functions (``μ``: the multipliers, the trivial one — closest to 1 — set aside):

* LPC (fold of cycles): ``t_p``, the parameter component of the tangent;
* BPC (branch point of cycles, e.g. the symmetry-breaking pitchfork): the determinant of the
  bordered shooting Jacobian (as BP for equilibria; dense path), localised only where ``t_p``
  keeps its sign (otherwise it is the LPC);
* PD (period doubling): ``∏ (μ_i + 1)``;
* NS (Neimark–Sacker): the sign of ``∏_{i<j} (μ_i μ_j − 1)`` times the smallest ``| |μ| − 1 |`` of
  the complex multipliers; real pairs ``μ_i μ_j = 1`` ("neutral saddles of cycles") are rejected.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import warnings
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from . import continuation as cont
from . import floquet
from ._x64 import require_x64
from .branch import (Branch, SpecialPoint, joined, recorder, relabel, resumable,
                     resumed_settings)
from .continuation import Point, Settings, TestFunction
from .equilibria import _pair_crossed
from .errors import InputError, NumericalError
from .integrate import METHODS, flow, trajectory
from .io import RunOutput
from .nonsmooth import orbit_summary
from .normal_forms import bilinear
from .problem import Problem, load_problem
from .shooting import make_residual, orbit_flow


@dataclass(frozen=True)
class Shooting:
    """How periodic orbits are computed.

    segments : shooting segments ``m`` (1: single shooting).
    steps : fixed integration steps per period (``steps // m`` per segment).
    method : ``"rk4"`` or ``"dopri5"`` (fixed-step 5th order).
    linear : ``"dense"`` (Jacobian + LU), ``"gmres"`` (matrix-free Newton–Krylov) or ``"auto"``
        (dense up to ``dense_max`` unknowns).
    floquet : multipliers to compute by Arnoldi on the matrix-free path (the largest in modulus).
    initial_amplitude : the first orbit's amplitude (max deviation of a state from the Hopf equilibrium);
        ``None``: chosen from l1 so that the parameter moves by ``hopf_shift`` (relative).
    max_period : the branch ends where the period exceeds this multiple of the first period
        (approach to a homoclinic orbit).
    """

    segments: int = 1
    steps: int = 400
    method: str = "rk4"
    linear: str = "auto"
    dense_max: int = 240
    floquet: int = 8
    initial_amplitude: float | None = None
    hopf_shift: float = 2e-3
    max_period: float = 50.0

    def __post_init__(self):
        if self.segments < 1:
            raise InputError(f"Shooting: segments must be >= 1, got {self.segments}")
        if self.steps < 4 * self.segments:
            raise InputError(f"Shooting: need at least 4 steps per segment, got steps={self.steps}"
                             f" for {self.segments} segments")
        if self.method not in METHODS:
            raise InputError(f"Shooting: method must be one of {METHODS}, not {self.method!r}")
        if self.linear not in ("auto", "dense", "gmres"):
            raise InputError(f"Shooting: linear must be 'auto', 'dense' or 'gmres', not "
                             f"{self.linear!r}")
        if self.initial_amplitude is not None and not (self.initial_amplitude > 0
                                                       and math.isfinite(self.initial_amplitude)):
            raise InputError("Shooting: initial_amplitude must be a positive number, got "
                             f"{self.initial_amplitude}")

    def linear_for(self, unknowns: int) -> str:
        if self.linear != "auto":
            return self.linear
        return "dense" if unknowns <= self.dense_max else "gmres"


def _compiled(problem: Problem, sh: Shooting, linear: str):
    key = ("cycles", sh.segments, sh.steps, sh.method, linear)

    def build():
        f, n, m = problem.f, problem.n, sh.segments
        g = problem.g_or_none
        residual = make_residual(f, n, m, sh.steps, sh.method, g)
        full = orbit_flow(f, n, m, sh.steps, sh.method, g)
        label = f"cycles-correct:{problem.name}:m{m}:N{sh.steps}:{sh.method}:{linear}"

        def extent(x0, T, pvec):
            if g is not None:
                xs = trajectory(f, x0, T, pvec, sh.steps, sh.method, g)
                return jnp.stack([xs.min(axis=0), xs.max(axis=0)])
            h = T / sh.steps

            def body(i, c):
                x, lo, hi = c
                x = flow(f, x, h, pvec, 1, sh.method)
                return x, jnp.minimum(lo, x), jnp.maximum(hi, x)

            _, lo, hi = jax.lax.fori_loop(0, sh.steps, body, (x0, x0, x0))
            return jnp.stack([lo, hi])

        fns = {
            "residual": residual,
            "correct": cont.make_corrector(residual, label, linear),
            "f": jax.jit(f),
            "jac": jax.jit(jax.jacfwd(f)),
            "extent": jax.jit(extent),
            "monodromy_mv": jax.jit(lambda x0, T, pvec, v: jax.jvp(
                lambda y: full(y, T, pvec), (x0,), (v,))[1]),
            "monodromy": jax.jit(lambda x0, T, pvec: jax.vmap(
                lambda v: jax.jvp(lambda y: full(y, T, pvec), (x0,), (v,))[1],
                out_axes=1)(jnp.eye(n))),
            "orbit": jax.jit(lambda x0, T, pvec: trajectory(f, x0, T, pvec, sh.steps, sh.method,
                                                            g)),
            "Bu": bilinear(residual, f"cycles-Bu:{problem.name}"),
        }
        if g is not None:
            fns["summary"] = jax.jit(orbit_summary(f, g, sh.steps, sh.method))
        return fns

    return problem.cached(key, build)


def _sign_product_pairs(z: np.ndarray, complex_mask: np.ndarray, pair_value) -> float:
    """Sign of ``∏_{i<j} pair_value(z_i, z_j)`` from its real factors (conjugate pairs give
    ``pair_value(z, z̄)``; mixed factors come in conjugate couples and are positive)."""
    sign = 1.0
    for z1 in z[complex_mask & (z.imag > 0)]:
        sign *= 1.0 if pair_value(z1, np.conj(z1)).real >= 0 else -1.0
    real = z[~complex_mask].real
    for i in range(real.size):
        for j in range(i + 1, real.size):
            sign *= 1.0 if pair_value(real[i], real[j]) >= 0 else -1.0
    return sign


def _cmask(z):
    return np.abs(z.imag) > 1e-9 * max(1.0, float(np.max(np.abs(z)))) if z.size else z.real > 0


class CycleCurve:
    """Periodic orbits of ``problem`` continued in ``param``; ``u = (X_0..X_{m-1}, T, p)``."""

    kind = "cycles"

    def __init__(self, problem: Problem, param: str, pvec, sh: Shooting, x_ref, period0: float):
        self.problem = problem
        self.param_name = param
        self.k = problem.param_names.index(param)
        self.n = problem.n
        self.m = sh.segments
        self.sh = sh
        self.n_state = self.m * self.n
        self.param_index = self.m * self.n + 1
        self.linear = sh.linear_for(self.m * self.n + 2)
        self.fns = _compiled(problem, sh, self.linear)
        self.pvec = np.asarray(pvec, dtype=float)
        self.period0 = float(period0)
        self._scale = None
        self._set_ref(np.asarray(x_ref, float), self.pvec)
        self.test_functions = [TestFunction("LPC", self._lpc_value, self._lpc_confirm),
                               TestFunction("PD", self._pd_value, self._pd_confirm,
                                            self._pd_crossed),
                               TestFunction("NS", self._ns_value, self._ns_confirm,
                                            self._ns_crossed)]
        if self.linear == "dense":
            self.test_functions.insert(1, TestFunction("BPC", self._bpc_value, self._bpc_confirm,
                                                       self._bpc_crossed))
        # grazing: the largest and the smallest value of each surface function over the orbit
        for j, name in enumerate(problem.surface_names):
            for col, which in ((0, "max"), (1, "min")):
                self.test_functions.append(TestFunction(
                    "GR", lambda pt, j=j, col=col: float(pt.info["extremes"][j, col]),
                    lambda pt, name=name, which=which: self._gr_confirm(pt, name, which)))

    # -- arguments ---------------------------------------------------------------------------
    def _set_ref(self, xr, pvec):
        fr = np.asarray(self.fns["f"](jnp.asarray(xr), jnp.asarray(pvec)))
        self.args = {"p": jnp.asarray(self.pvec), "k": jnp.asarray(self.k, dtype=jnp.int32),
                     "xr": jnp.asarray(xr), "fr": jnp.asarray(fr)}

    def pvec_at(self, u) -> np.ndarray:
        p = self.pvec.copy()
        p[self.k] = u[-1]
        return p

    def accept(self, pt: Point) -> None:
        """After an accepted step: the phase condition now refers to this orbit."""
        self._set_ref(pt.u[: self.n], self.pvec_at(pt.u))

    # -- per point -----------------------------------------------------------------------------
    def describe(self, pt: Point) -> dict:
        n, m = self.n, self.m
        x0, T, pvec = pt.u[:n], float(pt.u[m * n]), self.pvec_at(pt.u)
        if pt.J is not None:
            mu = floquet.multipliers_dense(floquet.monodromy_from_jacobian(pt.J, n, m))
        elif n <= max(64, self.sh.floquet + 2):
            # small n on the matrix-free path: M from n JVPs in one batched pass, all multipliers
            M = np.asarray(self.fns["monodromy"](jnp.asarray(x0), T, jnp.asarray(pvec)))
            mu = floquet.multipliers_dense(M)
        else:
            mv = self.fns["monodromy_mv"]
            mu = floquet.multipliers_arnoldi(
                lambda v: mv(jnp.asarray(x0), T, jnp.asarray(pvec), jnp.asarray(v)), n,
                k=self.sh.floquet)
        triv, rest = floquet.split_trivial(mu)
        extremes = None
        if "summary" in self.fns:  # one integration through the surfaces: extent and extremes
            lo, hi, extremes = self.fns["summary"](jnp.asarray(x0), T, jnp.asarray(pvec))
            lohi, extremes = np.stack([np.asarray(lo), np.asarray(hi)]), np.asarray(extremes)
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

    def check(self, pt: Point):
        T = pt.info["period"]
        if not (T > 0) or T > self.sh.max_period * self.period0:
            return ("completed", f"the period grew to {T:.6g} (more than {self.sh.max_period:g} "
                    f"times the first period {self.period0:.6g}): the branch approaches a "
                    f"homoclinic orbit (or the period diverges) near "
                    f"{self.param_name}={pt.u[-1]:.10g}")
        ptp = float(np.max(pt.info["extent"][1] - pt.info["extent"][0]))
        biggest = float(np.max(np.abs(pt.info["multipliers"])))
        scale = max(1.0, float(np.max(np.abs(pt.u[: self.n]))))
        if ptp < 1e-9 * scale:
            return ("newton_failed", f"the orbit collapsed onto an equilibrium at "
                    f"{self.param_name}={pt.u[-1]:.10g} (peak-to-peak {ptp:.2e}): the "
                    "continuation has reached the Hopf point or lost the cycle; start closer to "
                    "the Hopf point or with a smaller step")
        out = self.problem.outside_bounds(pt.info["extent"][0], pt.info["extent"][1], 0.01)
        if out:
            return ("bound", f"the orbit at {self.param_name}={pt.u[-1]:.10g} leaves the range "
                    f"where the model is defined: {out}; the branch stops here rather than "
                    "extrapolate (extend the model's range, e.g. a wider contact table)")
        if pt.info["trivial_error"] > 1e-2:
            if biggest > 1e4:
                return ("completed", f"the monodromy matrix is ill-conditioned at "
                        f"{self.param_name}={pt.u[-1]:.10g} (largest multiplier {biggest:.3g}, "
                        f"period {T:.6g}): the branch is probably approaching a homoclinic "
                        "orbit; more shooting segments extend it")
            return ("newton_failed", f"the trivial Floquet multiplier is {pt.info['trivial_error']:.2e}"
                    " away from 1: the integration is too coarse (raise --steps or --segments; in "
                    "Python Shooting(steps=..., segments=...))")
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
    def _lpc_value(self, pt: Point) -> float:
        return float(pt.t[-1])

    def _lpc_confirm(self, pt: Point):
        return self._data(pt), abs(pt.t[-1]) < 1e-7

    # -- BPC ------------------------------------------------------------------------------------
    def _bpc_value(self, pt: Point) -> float:
        if self._scale is None:
            r = np.linalg.norm(pt.J, axis=1)
            self._scale = np.append(np.where(r > 1e-8 * r.max(), r, max(r.max(), 1.0)), 1.0)
        M = np.vstack([pt.J, pt.t[None, :]]) / self._scale[:, None]
        sign, logdet = np.linalg.slogdet(M)
        return float(sign * math.exp(logdet)) if math.isfinite(logdet) else 0.0

    def _bpc_crossed(self, p0: Point, p1: Point) -> bool:
        return p0.t[-1] * p1.t[-1] > 0  # a sign change of t_p as well is the LPC

    def _bpc_confirm(self, pt: Point):
        s = np.linalg.svd(pt.J / self._scale[:-1, None], compute_uv=False)
        rel = s[-1] / max(s[0], 1.0)
        if rel > 1e-5:
            return None
        return self._data(pt), rel < 1e-8

    # -- PD ---------------------------------------------------------------------------------------
    def _pd_value(self, pt: Point) -> float:
        return float(np.prod(pt.info["multipliers"] + 1.0).real)

    @staticmethod
    def _below_minus_one(pt: Point) -> int:
        mu = pt.info["rest"]
        return int(np.sum(~_cmask(mu) & (mu.real < -1.0)))

    def _pd_crossed(self, p0: Point, p1: Point) -> bool:
        # a real multiplier through -1 changes the count by one; collisions change it by two
        return (self._below_minus_one(p0) - self._below_minus_one(p1)) % 2 == 1

    def _pd_confirm(self, pt: Point):
        mu = pt.info["rest"]
        real = mu[~_cmask(mu)].real
        if real.size == 0 or np.min(np.abs(real + 1.0)) > 1e-4:
            return None
        return self._data(pt), float(np.min(np.abs(real + 1.0))) < 1e-7

    # -- NS ---------------------------------------------------------------------------------------
    def _ns_value(self, pt: Point) -> float:
        mu = pt.info["rest"]
        cm = _cmask(mu)
        sign = _sign_product_pairs(mu, cm, lambda a, b: a * b - 1.0)
        up = mu[cm & (mu.imag > 0)]
        mag = float(np.min(np.abs(np.abs(up) - 1.0))) if up.size else 1.0
        return sign * mag

    def _ns_crossed(self, p0: Point, p1: Point) -> bool:
        """A complex pair crossed the unit circle (matched by nearness between the two points)."""
        return _pair_crossed(p0.info["rest"], p1.info["rest"], lambda z: abs(z) - 1.0)

    def _ns_confirm(self, pt: Point):
        mu = pt.info["rest"]
        up = mu[_cmask(mu) & (mu.imag > 0)]
        if up.size == 0:
            return None
        z = up[np.argmin(np.abs(np.abs(up) - 1.0))]
        if abs(abs(z) - 1.0) > 1e-5:
            return None
        data = self._data(pt)
        data["theta"] = float(abs(np.angle(z)))
        return data, abs(abs(z) - 1.0) < 1e-8


# -- starting orbits ----------------------------------------------------------------------------

def _segment_points(fns, x0, T, pvec, m: int, sh: Shooting) -> np.ndarray:
    """``X_i = φ(x0, i T/m)``: the multiple-shooting unknowns of one orbit."""
    if m == 1:
        return np.asarray(x0, float)[None]
    orbit = np.asarray(fns["orbit"](jnp.asarray(x0), T, jnp.asarray(pvec)))
    step = sh.steps // m
    return orbit[[i * step for i in range(m)]]


def _hopf_start(problem: Problem, sp: SpecialPoint, param: str, sh: Shooting):
    """Predictor and constraint direction of the first orbit near a Hopf point.

    The orbit is ``x(t) ≈ x* + 2ε Re(q e^{iωt})`` with the parameter shifted by
    ``δ = −Re(c1) ε² / Re λ'(p)`` (the normal form ``ż = (λ(p) + c1|z|²) z``, ``|z| = ε``). The
    first correction keeps the orbit's component along ``Re q`` fixed, so Newton cannot slide back
    onto the equilibrium.
    """
    fns = _compiled(problem, sh, "dense")
    k = problem.param_names.index(param)
    pvec = problem.param_vector()
    x_star = np.asarray(sp.x, float)
    A = np.asarray(fns["jac"](jnp.asarray(x_star), jnp.asarray(pvec)))
    lam, V = np.linalg.eig(A)
    omega_saved = sp.data.get("omega")
    target = 1j * (omega_saved if omega_saved else np.max(np.abs(lam.imag)))
    i = int(np.argmin(np.abs(lam - target)))
    omega = float(abs(lam[i].imag))
    scale = max(1.0, float(np.max(np.abs(lam))))
    if omega <= 1e-8 * scale:
        raise InputError(f"{sp.label}: the Hopf frequency is ω = {omega:.3g} ≈ 0 (a "
                         "Bogdanov–Takens point?): no periodic orbit to start from it")
    q = V[:, i] / np.linalg.norm(V[:, i])
    if lam[i].imag < 0:
        q = np.conj(q)
    # transversality Re λ'(p) = Re <p, (dJ/dp) q> along the equilibrium branch (autodiff)
    _, Pv = np.linalg.eig(A.T)
    pl = Pv[:, int(np.argmin(np.abs(np.linalg.eigvals(A.T) - (-1j * omega))))]
    pl = pl / np.conj(np.vdot(pl, q))
    e_k = np.zeros_like(pvec)
    e_k[k] = 1.0
    f = problem.f
    fp = np.asarray(jax.jvp(lambda pv: f(jnp.asarray(x_star), pv), (jnp.asarray(pvec),),
                            (jnp.asarray(e_k),))[1])
    xp = -np.linalg.solve(A, fp)

    def dJq(v):
        g = lambda x, pv: jax.jvp(lambda y: f(y, pv), (x,), (jnp.asarray(v),))[1]
        return np.asarray(jax.jvp(g, (jnp.asarray(x_star), jnp.asarray(pvec)),
                                  (jnp.asarray(xp), jnp.asarray(e_k)))[1])

    dq = dJq(q.real) + 1j * dJq(q.imag)
    alpha = float(np.vdot(pl, dq).real)
    c1 = sp.data.get("c1")
    re_c1 = float(c1[0]) if c1 else None
    p_h = float(pvec[k])
    qmax = float(np.max(np.abs(q)))
    if sh.initial_amplitude is not None:
        eps = sh.initial_amplitude / (2 * qmax)
    elif re_c1 and alpha and re_c1 * alpha != 0:
        delta = sh.hopf_shift * max(abs(p_h), 1e-2)
        eps = math.sqrt(delta * abs(alpha / re_c1))
        # near a degenerate (l1 ≈ 0) Hopf point this grows without bound: keep the first orbit
        # below a tenth of the state's size (at least 0.1 units)
        eps = min(eps, 0.1 * max(1.0, float(np.max(np.abs(x_star)))) / (2 * qmax))
    else:
        eps = 1e-3 * max(1.0, float(np.max(np.abs(x_star)))) / (2 * qmax)
    shift = -re_c1 * eps**2 / alpha if (re_c1 is not None and alpha) else 0.0
    T = 2 * math.pi / omega
    m = sh.segments
    X = np.stack([x_star + 2 * eps * (q * np.exp(2j * math.pi * j / m)).real for j in range(m)])
    D = np.stack([(q * np.exp(2j * math.pi * j / m)).real for j in range(m)])
    u_pred = np.concatenate([X.ravel(), [T, p_h + shift]])
    t0 = np.concatenate([D.ravel(), [0.0, 0.0]])
    t0 /= np.linalg.norm(t0)
    info = {"omega": omega, "transversality": alpha, "epsilon": eps, "parameter_shift": shift}
    return u_pred, t0, X[0], T, info


def cycles(start: SpecialPoint, stop: float, settings=None, *, param: str | None = None,
           shooting: Shooting | None = None, problem=None, store_orbits: int = 0,
           on_point=None, output: str | None = None,
           checkpoint_seconds: float = 2.0, window: tuple | None = None,
           resume: "Branch | str | None" = None) -> Branch:
    """Continue periodic orbits from a Hopf point (``H``) of an equilibrium branch, or switch
    branches at a period doubling (``PD``: onto the doubled orbit) or a branch point of cycles
    (``BPC``) of a cycle branch.

    Parameters
    ----------
    start : the special point (``eq.special("H", 1)``, ``contin.load(f).point("PD1")``).
    stop : the parameter value where the branch ends.
    settings : continuation :class:`Settings`.
    param : the continued parameter (default: the one of the branch the point is on).
    shooting : :class:`Shooting` options (segments, steps per period, linear solver, ...).
    store_orbits : keep the full trajectories of this many orbits along the branch (evenly
        spaced, special points included) in ``branch.orbits``.
    window : ``(lo, hi)``: the branch also ends where the parameter leaves this interval
        (default: the start-stop interval widened by its length on both sides).
    output : the branch file ``NAME.h5`` (``NAME.partial.h5`` while running or interrupted;
        see :func:`contin.equilibria`).
    resume : a cycle branch (or its file) whose run was interrupted, failed or hit max_steps:
        continue from its last orbit with its shooting layout, settings and window (``start``
        may then be None).

    Returns a :class:`Branch` of kind ``"cycles"`` with ``period``, ``multipliers``,
    ``amplitude`` (max ``|x_i|`` over the orbit, per state), ``trivial_error`` per point.
    """
    require_x64()
    if resume is not None:
        return _resume_cycles(resume, stop, settings, problem=problem, store_orbits=store_orbits,
                              on_point=on_point, output=output,
                              checkpoint_seconds=checkpoint_seconds)
    if store_orbits < 0:
        raise InputError(f"store_orbits must be >= 0, got {store_orbits}")
    if not isinstance(start, SpecialPoint):
        raise InputError("cycles: start must be a special point (H of an equilibrium branch, "
                         "PD or BPC of a cycle branch)")
    if start.type not in ("H", "PD", "BPC"):
        raise InputError(f"cannot start periodic orbits from {start.label} (type "
                         f"{start.type}); start from an H (Hopf) point of an equilibrium "
                         "branch, or a PD or BPC point of a cycle branch")
    if start.type == "H" and start.branch_kind != "equilibria":
        raise InputError(f"{start.label} is not on an equilibrium branch")
    if start.type in ("PD", "BPC") and start.branch_kind != "cycles":
        raise InputError(f"{start.label} is not on a cycle branch")
    problem = load_problem(problem) if problem is not None else start.resolved_problem()
    if problem is None:
        raise InputError(f"{start.label}: the problem it belongs to is unknown; pass problem=")
    param = param or start.param
    problem.check_param(param)
    problem = problem.with_params(**{k: v for k, v in start.params.items() if k in problem.params})
    settings = settings if isinstance(settings, Settings) else Settings(**(settings or {}))
    sh = shooting or Shooting()
    stop = float(stop)
    if not math.isfinite(stop):
        raise InputError(f"stop value must be finite, got {stop}")
    problem.check_value(param, stop, "the stop value")
    p0 = problem.params[param]
    if stop == p0:
        raise InputError(f"the stop value {param}={stop:g} equals the start value")
    span = abs(stop - p0)
    n, m = problem.n, sh.segments
    with (RunOutput(output, checkpoint_seconds) if output else contextlib.nullcontext()) as out:
        return _from_start(start, problem, param, stop, settings, sh, span, p0, n, m, window,
                           store_orbits, on_point, out)


def _from_start(start, problem, param, stop, settings, sh, span, p0, n, m, window, store_orbits,
                on_point, out):
    """The first orbit of a cycle branch from its special point, then the run."""
    pvec = problem.param_vector()
    ignore: tuple = ()
    start_info: dict = {}

    if start.type == "H":
        u_pred, t0, xr, T0, start_info = _hopf_start(problem, start, param, sh)
        reason = f"Hopf point {start.label}"
    else:
        fns = _compiled(problem, sh, sh.linear_for(m * n + 2))
        T_old = float(start.data["period"])
        X = _segment_points(fns, start.x, T_old, pvec, m, sh)
        u_old = np.concatenate([X.ravel(), [T_old, p0]])
        xr, T0 = np.asarray(start.x, float), T_old
        reason = f"branch switch at {start.label}"
    # step sizes: relative to the parameter span, as for equilibria
    settings = settings.resolved(span)
    curve = CycleCurve(problem, param, pvec, sh, xr, T0)
    correct = cont.Corrector(curve.fns["correct"], curve, settings)

    if start.type == "H":
        first = correct(u_pred, t0, 0.0)
        if first is None:
            raise NumericalError(
                f"Newton's method did not converge on the first orbit near {start.label} "
                f"({param}={p0:.10g}, amplitude {2 * start_info['epsilon']:.3g}); try a smaller "
                "or larger --initial-amplitude, more --steps per period, or more --segments (in "
                "Python Shooting(initial_amplitude=..., steps=..., segments=...))")
        first.info = curve.describe(first)
        ptp = float(np.max(first.info["extent"][1] - first.info["extent"][0]))
        if ptp < 1e-3 * start_info["epsilon"]:
            raise NumericalError(f"the first orbit near {start.label} collapsed onto the "
                                 "equilibrium; try a larger --initial-amplitude "
                                 "(Shooting(initial_amplitude=...))")
        curve.accept(first)
        if (first.u[-1] - p0) * (stop - p0) < 0:
            warnings.warn(f"the cycles from {start.label} start on the side {param} "
                          f"{'>' if first.u[-1] > p0 else '<'} {p0:.6g}, away from the stop value "
                          f"{stop:g}: the branch reaches it only if it turns at a fold of cycles "
                          "inside the window", RuntimeWarning, stacklevel=2)
        ignore = ()
    elif start.type == "PD":
        if curve.linear != "dense":
            raise InputError("switching at PD needs the dense path (Shooting(linear='dense'))")
        pt = correct(u_old, np.eye(u_old.size)[-1], 0.0)
        if pt is None:
            raise NumericalError(f"Newton's method did not converge at {start.label}")
        M = floquet.monodromy_from_jacobian(pt.J, n, m)
        lam, V = np.linalg.eig(M)
        w = np.real(V[:, int(np.argmin(np.abs(lam + 1.0)))])
        w /= np.linalg.norm(w)
        extent = curve.describe(pt)["extent"]
        eps = sh.initial_amplitude or 1e-2 * float(np.max(extent[1] - extent[0]))
        # the doubled orbit: twice the period, pushed along the critical eigenvector
        sh2 = dataclasses.replace(sh, steps=2 * sh.steps)
        curve = CycleCurve(problem, param, pvec, sh2, xr, 2 * T_old)
        correct = cont.Corrector(curve.fns["correct"], curve, settings)
        X2 = _segment_points(curve.fns, start.x, 2 * T_old, pvec, m, sh2)
        W = np.zeros_like(X2)
        W[0] = w
        u_pred = np.concatenate([(X2 + eps * W).ravel(), [2 * T_old, p0]])
        t0 = np.concatenate([W.ravel(), [0.0, 0.0]])
        t0 /= np.linalg.norm(t0)
        first = correct(u_pred, t0, 0.0)
        if first is None:
            raise NumericalError(f"Newton's method did not converge on the period-doubled orbit "
                                 f"at {start.label}; try another --initial-amplitude (Shooting(initial_amplitude=...))")
        first.info = curve.describe(first)
        curve.accept(first)
        sh = sh2
        ignore = ("PD",)
    else:  # BPC
        if curve.linear != "dense":
            raise InputError("switching at BPC needs the dense path (Shooting(linear='dense'))")
        t_old = start.tangent if start.tangent is not None and start.tangent.size == u_old.size \
            else None
        first = cont.branch_switch(curve.fns["Bu"], curve.args, correct, u_old, t_old, start.label)
        if abs(first.t[-1]) > 1e-6:
            first.t = first.t * np.sign(first.t[-1]) * (1 if stop > p0 else -1)
        else:
            # a pitchfork of cycles: the largest state component of the tangent is positive for
            # direction +1 (the default), negative for -1
            big = first.t[np.argmax(np.abs(first.t[: m * n]))]
            first.t = first.t * np.sign(big) * (settings.direction or 1)
        ignore = ("BPC", "LPC")

    if window is None:
        window = (min(p0, stop) - settings.span_factor * span,
                  max(p0, stop) + settings.span_factor * span)
    meta = dict(problem=problem, param=param, settings=settings, sh=sh, start_info=start_info)
    branch = _follow(curve, first, correct, stop, window, ignore, reason, meta, store_orbits,
                     on_point, out)
    if start.type == "H":
        _hopf_type_from_branch(branch, p0, start_info.get("transversality", 0.0), start)
    if out is not None:
        branch.file = out.finish(branch.save, branch.status == "interrupted")
    return branch


def _follow(curve, first, correct, stop, window, ignore, reason, meta, store_orbits, on_point,
            out, old: Branch | None = None) -> Branch:
    """Run the engine from ``first``: checkpoints to ``out``'s partial file, the branch built
    (joined to ``old`` when resuming), the window recorded for a resume."""
    problem, param, settings = meta["problem"], meta["param"], meta["settings"]
    window, bounds = problem.param_window(param, tuple(window))
    def built(pts, hits, status, message, stats, orbits):
        b = _build(pts, hits, status, message, reason, stats, curve, orbits, **meta)
        b.settings["window"] = list(window)
        return b

    on_pt, on_hit = recorder(out, old, lambda pts, hits: built(
        pts, hits, "interrupted", "partial branch (still running)", {}, 0), on_point)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = cont.run(curve, first, correct, settings, stop, window, ignore_at_start=ignore,
                          on_point=on_pt, on_hit=on_hit,
                          first_ds=float(old.step_size[-1]) if old is not None else None,
                          bounds=bounds)
    branch = built(result.points, result.hits, result.status, result.message, result.stats,
                   store_orbits)
    if old is not None:
        branch = joined(old, branch)
    worst = float(np.max(branch.trivial_error))
    if worst > 1e-5:
        warnings.warn(f"the trivial Floquet multiplier is up to {worst:.2e} away from 1 on this "
                      "branch: the multipliers are inaccurate; raise --steps (Shooting(steps=...))",
                      RuntimeWarning, stacklevel=3)
    return branch


def _resume_cycles(resume, stop, settings, *, problem, store_orbits, on_point, output,
                   checkpoint_seconds) -> Branch:
    """Continue an interrupted or unfinished cycle branch from its last orbit."""
    if isinstance(resume, Branch):
        old = resume
        problem = load_problem(problem) if problem is not None else old.problem
    else:
        from .branch import load, resume_source

        old = load(resume_source(resume), problem=problem)
        problem = old.problem
    old = resumable(old, "cycles", problem.name, old.param)
    param = old.param
    problem = problem.with_params(**{k: v for k, v in old.params.items()
                                     if k in problem.params and k != param})
    problem = problem.with_params(**{param: float(old.values[-1])})
    stop = float(stop)
    if not math.isfinite(stop):
        raise InputError(f"stop value must be finite, got {stop}")
    problem.check_value(param, stop, "the stop value")
    settings = resumed_settings(old, settings)
    names = {f.name for f in dataclasses.fields(Shooting)}
    sh = Shooting(**{k[len("shooting_"):]: v for k, v in old.settings.items()
                     if k.startswith("shooting_") and k[len("shooting_"):] in names})
    window = tuple(old.settings.get("window") or (min(old.values.min(), stop),
                                                  max(old.values.max(), stop)))
    window = (min(window[0], stop), max(window[1], stop))
    ep = old.special_points[0]
    reason = ep.data.get("reason", "resumed")
    start_info = {k: v for k, v in ep.data.items()
                  if k in ("omega", "transversality", "epsilon", "parameter_shift")}
    with (RunOutput(output, checkpoint_seconds, resuming=True) if output
          else contextlib.nullcontext()) as out:
        curve = CycleCurve(problem, param, problem.param_vector(), sh,
                           np.asarray(old.x[-1], float), float(old.period[0]))
        correct = cont.Corrector(curve.fns["correct"], curve, settings)
        first = correct(np.asarray(old.u[-1], float), np.asarray(old.tangent[-1], float), 0.0)
        if first is None:
            raise NumericalError("cannot resume: Newton's method does not converge on the last "
                                 "orbit of the saved branch")
        first.info = curve.describe(first)
        curve.accept(first)
        if (stop - float(old.values[-1])) * first.t[-1] < 0 and abs(first.t[-1]) > 1e-12:
            warnings.warn(f"the saved branch was heading away from the stop value {stop:g}",
                          RuntimeWarning, stacklevel=2)
        meta = dict(problem=problem, param=param, settings=settings, sh=sh,
                    start_info=start_info)
        branch = _follow(curve, first, correct, stop, window, (), reason, meta, store_orbits,
                         on_point, out, old=old)
        branch.special_points[0].data.update(ep.data)
        if out is not None:
            branch.file = out.finish(branch.save, branch.status == "interrupted")
        return branch


def _hopf_type_from_branch(branch: Branch, p_h: float, alpha: float, start: SpecialPoint):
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


def _padded(rows) -> np.ndarray:
    """Per-point multipliers as one array (Arnoldi may return one more at some points, to keep a
    complex pair whole): shorter rows are padded with NaN."""
    width = max(len(r) for r in rows)
    out = np.full((len(rows), width), np.nan + 0j, dtype=complex)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def _build(points, hits, status, message, reason, stats, curve: CycleCurve, store_orbits,
           *, problem, param, settings, sh, start_info):
    n, m = problem.n, sh.segments
    U = np.array([pt.u for pt in points])
    arrays = {
        "values": U[:, -1],
        "x": U[:, :n],
        "u": U,  # the whole continuation vector (all segments, T, parameter): for resuming
        "period": U[:, m * n],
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
        return SpecialPoint(typ, typ, index, params, U[index, :n].copy(), data, converged,
                            tangent=points[index].t.copy(), branch_kind="cycles", param=param,
                            problem=problem)

    start_data = {"reason": reason, "period": float(U[0, m * n])}
    start_data.update({k: float(v) for k, v in start_info.items()})
    sps.append(special("EP", 0, start_data, True))
    for index, hit in hits:
        sps.append(special(hit.type, index, hit.data, hit.converged))
    if len(points) > 1:
        sps.append(special("EP", len(points) - 1, {"reason": message,
                                                   "period": float(U[-1, m * n])},
                           status == "completed"))
    relabel(sps)
    if store_orbits and len(points):
        idx = sorted(set(np.linspace(0, len(points) - 1, store_orbits).round().astype(int).tolist())
                     | {sp.index for sp in sps})
        orbit = curve.fns["orbit"]
        arrays["orbit_index"] = np.array(idx, dtype=np.int64)
        arrays["orbits"] = np.array([np.asarray(orbit(jnp.asarray(U[i, :n]), float(U[i, m * n]),
                                                      jnp.asarray(curve.pvec_at(U[i]))))
                                     for i in idx])
    settings_d = dict(settings.__dict__)
    settings_d.update({f"shooting_{k}": v for k, v in dataclasses.asdict(sh).items()})
    settings_d["linear"] = curve.linear
    return Branch("cycles", param, arrays, sps, problem=problem, problem_name=problem.name,
                  params=base, state_names=problem.state_names,
                  varying=[param], settings=settings_d, status=status, message=message,
                  stats=stats)
