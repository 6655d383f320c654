"""Two-parameter continuation of Hopf points, with the first Lyapunov coefficient along the curve
and its codimension-2 points.

The Hopf curve is the standard augmented system (Kuznetsov, Elements of Applied Bifurcation
Theory, 3rd ed., §10.2.2) in ``u = (x, q_r, q_i, ω, p1, s2)``:

    f(x, p) = 0,   A q_r + ω q_i = 0,   A q_i − ω q_r = 0,   c·q_r = 1,   c·q_i = 0,

(``A q = iωq`` for ``q = q_r + i q_i``; ``A q_r`` and ``A q_i`` by ``jax.jvp``), where ``c`` is the
previous point's ``q_r`` (updated after every step, a traced argument: no recompilation), ``p1``
the parameter of the equilibrium branch the Hopf point came from and ``s2`` the second parameter,
or its base-10 logarithm for wide ranges (``log=True``).

Test functions: GH (Bautin, ``Re c1 = 0``; located, with ``l2``), ZH (zero-Hopf: a real eigenvalue
through 0, ``det A`` changes sign), BT (``ω → 0``: the curve ends there). A curve along which
``p1`` grows without bound (the wheelset's critical speed as the creep damping vanishes like
``1/v``) ends with an ``EP`` giving the extrapolated limit of the second parameter.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from . import continuation as cont
from ._x64 import require_x64
from .branch import (Branch, SpecialPoint, joined, recorder, relabel, resumable,
                     resumed_settings)
from .continuation import Point, Settings, TestFunction
from .errors import InputError, NumericalError
from .io import RunOutput
from .normal_forms import (complex_form, hopf_coefficients, multilinear,
                           second_lyapunov_coefficient)
from .problem import Problem, load_problem


def _curve_settings(settings: Settings, span: float, log: bool = False) -> Settings:
    """Step sizes for two-parameter curves. In log10 coordinates the span is a few units while the
    other unknowns (eigenvectors, null vectors, orbits) still move by order one, so the largest
    step defaults to a tenth of the span there (a 25th otherwise, as for branches)."""
    if settings.ds_max is None and log:
        settings = settings.replace(ds_max=span / 10)
    return settings.resolved(span)


def _setup(start, kind: str, what: str, param: str, stop, log, problem, settings):
    """The checks and scaling shared by the two-parameter curves: the start point's type and
    problem, a second parameter that exists and differs from the first, a finite stop value, the
    log scale. Returns ``(problem, p1, log, s_start, s_stop, settings, window)``."""
    if not isinstance(start, SpecialPoint) or start.type != kind:
        raise InputError(f"{what}: start must be an {kind} special point")
    problem = load_problem(problem) if problem is not None else start.resolved_problem()
    if problem is None:
        raise InputError(f"{start.label}: the problem it belongs to is unknown; pass problem=")
    p1 = start.param
    problem.check_param(param)
    if param == p1:
        raise InputError(f"the second parameter must differ from the first ({p1!r}); choose "
                         f"another parameter of {problem.name!r}")
    problem = problem.with_params(**{k: v for k, v in start.params.items() if k in problem.params})
    stop = float(stop)
    if not math.isfinite(stop):
        raise InputError(f"stop value must be finite, got {stop}")
    problem.check_value(param, stop, "the stop value")
    v2 = problem.params[param]
    if stop == v2:
        raise InputError(f"the stop value {param}={stop:g} equals the start value")
    if log is None:
        log = v2 > 0 and stop > 0 and max(stop / v2, v2 / stop) > 30
    if log and not (v2 > 0 and stop > 0):
        raise InputError(f"a log-scaled {param} needs positive values; the range "
                         f"[{min(v2, stop):g}, {max(v2, stop):g}] includes zero or negatives")
    s_start = math.log10(v2) if log else v2
    s_stop = math.log10(stop) if log else stop
    settings = settings if isinstance(settings, Settings) else Settings(**(settings or {}))
    span = abs(s_stop - s_start)
    settings = _curve_settings(settings, span, bool(log))
    window = (min(s_start, s_stop) - settings.span_factor * span,
              max(s_start, s_stop) + settings.span_factor * span)
    if log:
        (lo, hi), bounds = problem.param_window(param, (10.0 ** window[0], 10.0 ** window[1]))
        window = (math.log10(lo), math.log10(hi))
    else:
        window, bounds = problem.param_window(param, window)
    return problem, p1, bool(log), s_start, s_stop, settings, (window, bounds)


def _compiled(problem: Problem):
    def build():
        f, n = problem.f, problem.n

        def residual(u, args):
            x, qr, qi = u[:n], u[n:2 * n], u[2 * n:3 * n]
            omega, s1, s2 = u[3 * n] * args["w0"], u[3 * n + 1], u[3 * n + 2]
            p1 = jnp.where(args["log1"], 10.0 ** s1, s1)
            p2 = jnp.where(args["log"], 10.0 ** s2, s2)
            pvec = args["p"].at[args["k1"]].set(p1).at[args["k2"]].set(p2)
            g = lambda y: f(y, pvec)
            Aqr = jax.jvp(g, (x,), (qr,))[1]
            Aqi = jax.jvp(g, (x,), (qi,))[1]
            return jnp.concatenate([g(x), Aqr + omega * qi, Aqi - omega * qr,
                                    jnp.stack([args["c"] @ qr - 1.0, args["c"] @ qi])])

        forms = {k: multilinear(f, k, f"hopf-curve-D{k}:{problem.name}") for k in range(2, 6)}
        return {"residual": residual,
                "correct": cont.make_corrector(residual, f"hopf-curve-correct:{problem.name}"),
                "jac": jax.jit(jax.jacfwd(f)), "forms": forms}

    return problem.cached("hopf_curve", build)


class _TwoParameterCurve:
    """What the curves in two parameters share: the parameters ``(p1, p2)`` with optional log10
    scaling (``u[-2:] = (s1, s2)``), the continued coordinate ``s2`` shown as ``p2``, the stop on
    ``p2``, and the end where ``|p1|`` exceeds ``p1_max``."""

    w0 = 1.0  # scale of an ω unknown (Hopf curves)

    def _init_parameters(self, problem: Problem, p1: str, p2: str, log: bool, log1: bool,
                         param_index: int, p1_max: float = math.inf):
        self.problem = problem
        self.n = problem.n
        self.n_state = problem.n
        self.p1, self.p2, self.log, self.log1 = p1, p2, log, log1
        self.k1, self.k2 = problem.param_names.index(p1), problem.param_names.index(p2)
        self.param_name = p2
        self.param_index = param_index
        self.p1_max = p1_max
        self.pvec = problem.param_vector()

    def shown(self, s2: float) -> float:
        return 10.0 ** s2 if self.log else s2

    def params_at(self, u) -> tuple[float, float]:
        s1, s2 = float(u[-2]), float(u[-1])
        return (10.0 ** s1 if self.log1 else s1), (10.0 ** s2 if self.log else s2)

    def pvec_at(self, u) -> np.ndarray:
        p = self.pvec.copy()
        p[self.k1], p[self.k2] = self.params_at(u)
        return p

    def _domain_end(self, pt: Point):
        """``("bound", message)`` where the first parameter leaves its domain (a speed <= 0)."""
        p1, p2 = self.params_at(pt.u)
        if self.p1 in self.problem.param_bounds:
            lo, hi, what = self.problem.param_bounds[self.p1]
            if not lo < p1 < hi:
                return ("bound", f"{self.p1} ({what}) reached the edge of its domain "
                        f"({self.problem.describe_bounds(self.p1)}) at {self.p1}={p1:.6g}, "
                        f"{self.p2}={p2:.8g}")
        return None


class HopfCurve(_TwoParameterCurve):
    """Hopf points of ``problem`` in the parameters ``(p1, p2)``."""

    kind = "hopf_curve"

    def __init__(self, problem: Problem, p1: str, p2: str, log: bool, c, p1_max: float,
                 log1: bool = False, w0: float = 1.0):
        self._init_parameters(problem, p1, p2, log, log1, 3 * problem.n + 2, p1_max)
        self.w0 = float(w0)
        self.fns = _compiled(problem)
        self._set_c(c)
        self._det_scale = None
        self.test_functions = (TestFunction("GH", self._gh_value, self._gh_confirm),
                               TestFunction("ZH", self._zh_value, self._zh_confirm),
                               TestFunction("BT", self._bt_value, self._bt_confirm))

    def _set_c(self, c):
        c = np.asarray(c, float)
        self.args = {"p": jnp.asarray(self.pvec), "k1": jnp.asarray(self.k1, dtype=jnp.int32),
                     "k2": jnp.asarray(self.k2, dtype=jnp.int32), "log": jnp.asarray(self.log),
                     "log1": jnp.asarray(self.log1), "w0": jnp.asarray(self.w0),
                     "c": jnp.asarray(c / (c @ c))}

    def accept(self, pt: Point) -> None:
        self._set_c(pt.u[self.n:2 * self.n])

    def omega(self, u) -> float:
        """ω in rad per time unit (the unknown is ω/ω0, of order one like the rest of u)."""
        return float(u[3 * self.n]) * self.w0

    def describe(self, pt: Point) -> dict:
        n = self.n
        x, omega = pt.u[:n], self.omega(pt.u)
        pvec = self.pvec_at(pt.u)
        A = np.asarray(self.fns["jac"](jnp.asarray(x), jnp.asarray(pvec)))
        lam = np.linalg.eigvals(A)
        info = {"eigenvalues": lam, "omega": omega, "A": A, "stable": False, "n_unstable": 0}
        if abs(omega) > 1e-10:
            nf = hopf_coefficients(A, x, jnp.asarray(pvec), self.fns["forms"][2],
                                   self.fns["forms"][3], abs(omega))
            info["c1"] = nf["c1"]
            info["l1"] = nf["l1"]
        else:
            info["c1"] = info["l1"] = None
        return info

    def check(self, pt: Point):
        end = self._domain_end(pt)
        if end is not None:
            return end
        p1, p2 = self.params_at(pt.u)
        if abs(p1) > self.p1_max:
            return ("completed", f"{self.p1} grows without bound along the Hopf curve "
                    f"({self.p1}={p1:.6g} at {self.p2}={p2:.8g}): no Hopf point beyond the limit "
                    f"{self.p2} → {{limit}}")  # filled in by _build
        return None

    # -- GH --------------------------------------------------------------------------------------
    def _gh_value(self, pt: Point) -> float:
        c1 = pt.info["c1"]
        return float(c1.real) if c1 is not None else 0.0

    def _gh_confirm(self, pt: Point):
        c1 = pt.info["c1"]
        if c1 is None or abs(c1.real) > 1e-6 * max(abs(c1), 1e-300):
            return None  # Re c1 changed sign through a pole (e.g. near a BT point), not zero
        n = self.n
        pvec = self.pvec_at(pt.u)
        nf = second_lyapunov_coefficient(pt.info["A"], pt.u[:n], jnp.asarray(pvec),
                                         self.fns["forms"], abs(self.omega(pt.u)))
        data = {"omega": abs(self.omega(pt.u)), "l2": nf["l2"]}
        if nf.get("c2") is not None:
            data["c2"] = [nf["c2"].real, nf["c2"].imag]
        return data, True

    # -- ZH --------------------------------------------------------------------------------------
    def _zh_value(self, pt: Point) -> float:
        A = pt.info["A"]
        if self._det_scale is None:
            r = np.linalg.norm(A, axis=1)
            self._det_scale = np.where(r > 0, r, 1.0)
        sign, logdet = np.linalg.slogdet(A / self._det_scale[:, None])
        return float(sign * math.exp(logdet)) if math.isfinite(logdet) else 0.0

    def _zh_confirm(self, pt: Point):
        lam = pt.info["eigenvalues"]
        real = lam[np.abs(lam.imag) <= 1e-9 * max(1.0, float(np.max(np.abs(lam))))]
        if real.size == 0 or np.min(np.abs(real)) > 1e-6 * max(1.0, float(np.max(np.abs(lam)))):
            return None
        return {"omega": abs(self.omega(pt.u))}, True

    # -- BT --------------------------------------------------------------------------------------
    def _bt_value(self, pt: Point) -> float:
        """``ω/ω0 − 1e-6``: at a BT point the Hopf curve meets the fold curve, which solves the
        same equations with ``ω ≡ 0``; the offset locates the BT from the Hopf side (where
        ``ω ∝ √distance``) instead of a point on the fold curve."""
        return float(pt.u[3 * self.n]) - 1e-6

    def _bt_confirm(self, pt: Point):
        return {"omega": self.omega(pt.u)}, abs(float(pt.u[3 * self.n])) < 1e-5


def _hopf_curve(start: SpecialPoint, param: str, stop: float, settings=None, *,
                log: bool | None = None, problem=None, p1_max: float | None = None,
                on_point=None) -> Branch:
    """Continue a Hopf point in its branch's parameter and ``param`` up to ``param = stop``.

    Parameters
    ----------
    start : an ``H`` special point of an equilibrium branch (``eq.special("H", 1)``).
    param : the second parameter (e.g. ``"kx"``).
    stop : the value of ``param`` where the curve ends.
    log : continue in ``log10(param)`` (for ranges over decades; ``None``: automatic when
        ``stop`` and the start value differ by more than a factor 30 and are both positive). The
        first parameter is then continued in ``log10`` too when it is positive, so that a curve
        along which it grows without bound is followed in few steps.
    p1_max : the curve ends where ``|p1|`` exceeds this (default: 10⁴ times its start value),
        reporting the limit of ``param`` (extrapolated in ``1/p1``).

    Returns a :class:`Branch` of kind ``"hopf_curve"`` with per-point ``omega``, ``l1``,
    ``re_c1`` and both parameters (``param_values``, ``to_dataframe()`` columns), special points
    ``GH`` (with ``l2``), ``ZH``, ``BT`` and ``EP``.
    """
    require_x64()
    problem, p1, log, s_start, s_stop, settings, (window, bounds) = _setup(
        start, "H", "hopf_curve", param, stop, log, problem, settings)
    n = problem.n
    fns = _compiled(problem)
    pvec = problem.param_vector()
    x = np.asarray(start.x, float)
    A = np.asarray(fns["jac"](jnp.asarray(x), jnp.asarray(pvec)))
    lam, V = np.linalg.eig(A)
    omega0 = float(start.data.get("omega") or np.max(np.abs(lam.imag)))
    i = int(np.argmin(np.abs(lam - 1j * omega0)))
    q = V[:, i] / np.linalg.norm(V[:, i])
    # phase: make c·q_i = 0 with c = q_r
    phase = 0.5 * math.atan2(-2 * (q.real @ q.imag), (q.real @ q.real) - (q.imag @ q.imag))
    q = q * np.exp(1j * phase)
    q = q / (q.real @ q.real)
    p1_0 = float(start.params[p1])
    p1_max = p1_max if p1_max is not None else 1e4 * max(abs(p1_0), 1.0)
    log1 = bool(log) and p1_0 > 0
    curve = HopfCurve(problem, p1, param, bool(log), q.real, p1_max, log1, w0=omega0)
    correct = cont.Corrector(fns["correct"], curve, settings)
    u0 = np.concatenate([x, q.real, q.imag,
                         [1.0, math.log10(p1_0) if log1 else p1_0, s_start]])
    e = np.zeros_like(u0)
    e[-1] = 1.0
    first = correct(u0, e, 0.0)
    if first is None:
        raise NumericalError(f"Newton's method did not converge on the Hopf curve at "
                             f"{start.label}; is it a simple Hopf point?")
    direction = 1 if s_stop > s_start else -1
    first.t = first.t * direction  # the corrector orients it with e (towards larger s2)
    result = _run(curve, first, correct, settings, s_stop, window, bounds, on_point,
                  lambda r: _build(r, curve, start, settings))
    bts = [(i, h) for i, h in result.hits if h.type == "BT"]
    if bts:
        # ω → 0: the Hopf curve ends at the Bogdanov–Takens point, where it meets the fold curve
        # (ω ≡ 0 solves the same equations). Keep the curve up to the BT, located exactly by
        # Newton's method on the BT system from the last Hopf point before it.
        i_bt = bts[0][0]
        result.points = result.points[: i_bt + 1]
        result.hits = [(i, h) for i, h in result.hits if i <= i_bt]
        before = result.points[i_bt - 1] if i_bt > 0 else result.points[i_bt]
        refined = _refine_bt(curve, before)
        if refined is not None:
            bt_pt = result.points[i_bt]
            bt_pt.u = refined
            bt_pt.info = curve.describe(bt_pt)
            result.hits[-1][1].converged = True
            result.hits[-1][1].data.update(omega=0.0)
        p1v, p2v = curve.params_at(result.points[-1].u)
        result.status = "completed"
        result.message = (f"ω → 0 at a Bogdanov–Takens point (BT) at {p1}={p1v:.8g}, "
                          f"{param}={p2v:.8g}: the Hopf curve ends there")
    return _build(result, curve, start, settings)


def _refine_bt(curve: HopfCurve, pt: Point):
    """Newton's method on the Bogdanov–Takens system ``f = 0, A v = 0, A w = v, c·v = 1,
    c·w = 0`` (unknowns ``x, v, w, p1, s2``) from a Hopf point near it (``v = q_r``,
    ``w = q_i/ω``, since ``A q_i = ω q_r``). Returns the Hopf-curve vector at the BT, or None."""
    n = curve.n
    f = curve.problem.f
    u = np.asarray(pt.u, float)
    x, qr, qi = u[:n], u[n:2 * n], u[2 * n:3 * n]
    omega = curve.omega(u)
    if abs(omega) < 1e-300:
        return None
    c = qr / (qr @ qr)
    v = qr / (c @ qr)
    w = qi / omega
    w = w - (c @ w) * v
    args = curve.args

    def G(z):
        xx, vv, ww, s1, s2 = z[:n], z[n:2 * n], z[2 * n:3 * n], z[3 * n], z[3 * n + 1]
        p1 = jnp.where(args["log1"], 10.0 ** s1, s1)
        p2 = jnp.where(args["log"], 10.0 ** s2, s2)
        pvec = args["p"].at[args["k1"]].set(p1).at[args["k2"]].set(p2)
        g = lambda y: f(y, pvec)
        Av = jax.jvp(g, (xx,), (vv,))[1]
        Aw = jax.jvp(g, (xx,), (ww,))[1]
        return jnp.concatenate([g(xx), Av, Aw - vv, jnp.stack([jnp.asarray(c) @ vv - 1.0,
                                                              jnp.asarray(c) @ ww])])

    fns = curve.problem.cached("bt_refine", lambda: {"G": jax.jit(G), "J": jax.jit(jax.jacfwd(G))})
    z = np.concatenate([x, v, w, u[-2:]])
    for _ in range(30):
        g = np.asarray(fns["G"](jnp.asarray(z)))
        try:
            dz = np.linalg.solve(np.asarray(fns["J"](jnp.asarray(z))), g)
        except np.linalg.LinAlgError:
            return None
        z = z - dz
        if not np.all(np.isfinite(z)):
            return None
        if np.max(np.abs(dz)) <= 1e-12 * (1 + np.max(np.abs(z))):
            break
    else:
        return None
    out = u.copy()
    out[:n], out[n:2 * n], out[2 * n:3 * n] = z[:n], z[n:2 * n], 0.0
    out[3 * n], out[-2:] = 0.0, z[-2:]
    return out


def _limit(curve: HopfCurve, points) -> float | None:
    """The second parameter's limit as ``p1 → ∞``: polynomial extrapolation to ``1/p1 = 0``
    through the last three points (in ``log10`` of the parameter when it is log-scaled)."""
    if len(points) < 3:
        return None
    P = np.array([curve.params_at(pt.u) for pt in points[-3:]])
    eps = 1.0 / P[:, 0]
    y = np.log10(P[:, 1]) if curve.log else P[:, 1]
    if np.ptp(eps) == 0:
        return float(P[-1, 1])
    coef = np.polyfit(eps, y, 2)
    y0 = float(coef[-1])
    return 10.0 ** y0 if curve.log else y0


def _build(result, curve: HopfCurve, start: SpecialPoint, settings) -> Branch:
    problem, n = curve.problem, curve.n
    pts = result.points
    U = np.array([pt.u for pt in pts])
    P = np.array([curve.params_at(u) for u in U])
    l1 = np.array([np.nan if pt.info["l1"] is None else pt.info["l1"] for pt in pts])
    rec1 = np.array([np.nan if pt.info["c1"] is None else pt.info["c1"].real for pt in pts])
    arrays = {"values": P[:, 1], "param_values": P, "x": U[:, :n],
              "u": U,  # the whole continuation vector: for resuming
              "omega": np.array([pt.info["omega"] for pt in pts]),
              "l1": l1, "re_c1": rec1,
              "stable": np.zeros(len(pts), dtype=bool), "n_unstable": np.zeros(len(pts), int),
              "eigenvalues": np.array([pt.info["eigenvalues"] for pt in pts], dtype=complex),
              "tangent": np.array([pt.t for pt in pts]),
              "newton_iterations": np.array([pt.newton_iterations for pt in pts], dtype=np.int64),
              "step_size": np.array([pt.ds for pt in pts]),
              "residual_norm": np.array([pt.residual_norm for pt in pts])}
    message = result.message
    limit = None
    if "{limit}" in message:
        limit = _limit(curve, pts)
        message = message.replace("{limit}", f"{limit:.8g} (extrapolated in 1/{curve.p1})")
    base = dict(problem.params)

    def special(typ, index, data, converged):
        params = dict(base)
        params[curve.p1], params[curve.p2] = float(P[index, 0]), float(P[index, 1])
        return SpecialPoint(typ, typ, index, params, U[index, :n].copy(), data, converged,
                            tangent=pts[index].t.copy(), branch_kind="hopf_curve",
                            param=curve.p2, problem=problem, varying=[curve.p1, curve.p2])

    sps = [special("EP", 0, {"reason": f"start at {start.label}"}, True)]
    for index, hit in result.hits:
        sps.append(special(hit.type, index, hit.data, hit.converged))
    end = {"reason": message}
    if limit is not None:
        end["limit"] = limit
    if len(pts) > 1:
        sps.append(special("EP", len(pts) - 1, end, result.status == "completed"))
    relabel(sps)
    settings_d = dict(settings.__dict__)
    settings_d["log"] = curve.log
    settings_d["log1"] = curve.log1
    settings_d["p1_max"] = curve.p1_max
    return Branch("hopf_curve", curve.p2, arrays, sps, problem=problem,
                  problem_name=problem.name, params=base,
                  state_names=problem.state_names, varying=[curve.p1, curve.p2],
                  settings=settings_d, status=result.status, message=message,
                  stats=result.stats)


# -- fold curves ----------------------------------------------------------------------------------

def _fold_compiled(problem: Problem):
    def build():
        f, n = problem.f, problem.n

        def residual(u, args):
            x, w = u[:n], u[n:2 * n]
            s1, s2 = u[2 * n], u[2 * n + 1]
            p1 = jnp.where(args["log1"], 10.0 ** s1, s1)
            p2 = jnp.where(args["log"], 10.0 ** s2, s2)
            pvec = args["p"].at[args["k1"]].set(p1).at[args["k2"]].set(p2)
            g = lambda y: f(y, pvec)
            Aw = jax.jvp(g, (x,), (w,))[1]
            return jnp.concatenate([g(x), Aw, (args["c"] @ w - 1.0)[None]])

        return {"residual": residual,
                "correct": cont.make_corrector(residual, f"fold-curve-correct:{problem.name}"),
                "jac": jax.jit(jax.jacfwd(f)),
                "B": multilinear(f, 2, f"fold-curve-B:{problem.name}")}

    return problem.cached("fold_curve", build)


class FoldCurve(HopfCurve):
    """Folds of equilibria in ``(p1, p2)``: ``u = (x, w, p1, s2)`` with ``f = 0``, ``A w = 0``,
    ``c·w = 1``. Test functions: CP (cusp: ``a = ½⟨p, B(w, w)⟩ = 0``), BT (Bogdanov–Takens: the
    zero eigenvalue becomes double, ``⟨p, w⟩ = 0`` for the left null vector ``p``), ZH (a pair of
    the other eigenvalues crosses the imaginary axis: sign of ``∏_{i<j}(λ_i + λ_j)`` over them)."""

    kind = "fold_curve"

    def __init__(self, problem, p1, p2, log, c, p1_max, log1=False):
        self._init_parameters(problem, p1, p2, log, log1, 2 * problem.n + 1, p1_max)
        self.fns = _fold_compiled(problem)
        self.refs = None
        self._set_c(c)
        self.test_functions = (TestFunction("CP", self._cp_value, self._cp_confirm),
                               TestFunction("BT", self._fbt_value, self._fbt_confirm),
                               TestFunction("ZH", self._fzh_value, self._fzh_confirm))

    def accept(self, pt: Point) -> None:
        self._set_c(pt.u[self.n:2 * self.n])

    def describe(self, pt: Point) -> dict:
        n = self.n
        x = pt.u[:n]
        pvec = self.pvec_at(pt.u)
        A = np.asarray(self.fns["jac"](jnp.asarray(x), jnp.asarray(pvec)))
        lam = np.linalg.eigvals(A)
        if self.refs is None:
            U, _, Vt = np.linalg.svd(A)
            self.refs = (U[:, -1], Vt[-1])
        pr, wr = self.refs
        # right and left null vectors with orientations fixed by the references (smooth)
        z = np.zeros((1, 1))
        v = np.linalg.solve(np.block([[A, pr[:, None]], [wr[None, :], z]]), np.append(np.zeros(n), 1.0))[:n]
        phi = np.linalg.solve(np.block([[A.T, wr[:, None]], [pr[None, :], z]]),
                              np.append(np.zeros(n), 1.0))[:n]
        v, phi = v / np.linalg.norm(v), phi / np.linalg.norm(phi)
        pv = float(phi @ v)
        Bvv = np.real(complex_form(self.fns["B"], x, jnp.asarray(pvec), v, v))
        a = 0.5 * float(phi @ Bvv) / pv if abs(pv) > 1e-14 else None
        return {"eigenvalues": lam, "A": A, "a": a, "pv": pv, "stable": False, "n_unstable": 0,
                "omega": 0.0, "c1": None, "l1": None}

    def _cp_value(self, pt):
        return float(pt.info["a"]) if pt.info["a"] is not None else 0.0

    def _cp_confirm(self, pt):
        if pt.info["a"] is None or abs(pt.info["pv"]) < 1e-3:
            return None  # a passes through infinity at a BT point, not through zero
        return {"a": pt.info["a"]}, True

    def _fbt_value(self, pt):
        """``⟨φ, v⟩`` of the unit left and right null vectors: zero where the zero eigenvalue
        becomes double (Bogdanov–Takens)."""
        return pt.info["pv"]

    def _fbt_confirm(self, pt):
        lam = pt.info["eigenvalues"]
        small = np.sort(np.abs(lam))[:2]
        if small[1] > 1e-4 * max(1.0, float(np.max(np.abs(lam)))):
            return None
        return {}, True

    def _others(self, pt):
        lam = pt.info["eigenvalues"]
        return np.delete(lam, int(np.argmin(np.abs(lam))))

    def _fzh_value(self, pt):
        z = self._others(pt)
        sign = 1.0
        for i in range(z.size):
            for j in range(i + 1, z.size):
                v = (z[i] + z[j])
                if abs(v.imag) < 1e-12 * max(1.0, abs(v)):
                    sign *= 1.0 if v.real >= 0 else -1.0
        cm = np.abs(z.imag) > 1e-9 * max(1.0, float(np.max(np.abs(z)))) if z.size else z.real > 0
        up = z[cm & (z.imag > 0)]
        return sign * (float(np.min(np.abs(up.real))) if up.size else 1.0)

    def _fzh_confirm(self, pt):
        z = self._others(pt)
        up = z[z.imag > 1e-9 * max(1.0, float(np.max(np.abs(z))))] if z.size else z
        if up.size == 0 or np.min(np.abs(up.real)) > 1e-6 * max(1.0, float(np.max(np.abs(up)))):
            return None
        return {"omega": float(up[np.argmin(np.abs(up.real))].imag)}, True


def _fold_curve(start: SpecialPoint, param: str, stop: float, settings=None, *,
                log: bool | None = None, problem=None, on_point=None, p1_max=None) -> Branch:
    """Continue a fold (``LP``) of equilibria in its branch's parameter and ``param``.

    Special points: ``CP`` (cusp), ``BT`` (Bogdanov–Takens), ``ZH`` (zero-Hopf), ``EP``.
    Same conventions as :func:`hopf_curve`.
    """
    require_x64()
    problem, p1, log, s_start, s_stop, settings, (window, bounds) = _setup(
        start, "LP", "fold_curve", param, stop, log, problem, settings)
    n = problem.n
    fns = _fold_compiled(problem)
    x = np.asarray(start.x, float)
    A = np.asarray(fns["jac"](jnp.asarray(x), jnp.asarray(problem.param_vector())))
    w = np.linalg.svd(A)[2][-1]
    w = w / (w @ w)
    p1_0 = float(start.params[p1])
    log1 = bool(log) and p1_0 > 0
    curve = FoldCurve(problem, p1, param, bool(log), w,
                      p1_max if p1_max is not None else 1e4 * max(abs(p1_0), 1.0), log1)
    correct = cont.Corrector(fns["correct"], curve, settings)
    u0 = np.concatenate([x, w, [math.log10(p1_0) if log1 else p1_0, s_start]])
    e = np.zeros_like(u0)
    e[-1] = 1.0
    first = correct(u0, e, 0.0)
    if first is None:
        raise NumericalError(f"Newton's method did not converge on the fold curve at "
                             f"{start.label}; is it a simple fold?")
    first.t = first.t * (1 if s_stop > s_start else -1)

    def finish(result):
        branch = _build(result, curve, start, settings)
        branch.kind = "fold_curve"
        for sp in branch.special_points:
            sp.branch_kind = "fold_curve"
        for key in ("omega", "l1", "re_c1"):
            branch.arrays.pop(key, None)
        branch.arrays["a"] = np.array([np.nan if pt.info["a"] is None else pt.info["a"]
                                       for pt in result.points])
        return branch

    return finish(_run(curve, first, correct, settings, s_stop, window, bounds, on_point,
                       finish))


# -- fold-of-cycles (LPC) curves --------------------------------------------------------------------

def _lpc_compiled(problem: Problem, sh):
    from .shooting import make_residual

    def build():
        f, n = problem.f, problem.n
        shoot = make_residual(f, n, 1, sh.steps, sh.method)

        def residual(u, args):
            y, w = u[:n + 1], u[n + 1:2 * n + 2]
            s1, s2 = u[2 * n + 2], u[2 * n + 3]
            p1 = jnp.where(args["log1"], 10.0 ** s1, s1)
            p2 = jnp.where(args["log"], 10.0 ** s2, s2)
            pvec = args["p"].at[args["k1"]].set(p1).at[args["k2"]].set(p2)
            sargs = {"p": pvec, "k": args["k1"], "xr": args["xr"], "fr": args["fr"]}
            R = lambda yy: shoot(jnp.concatenate([yy, p1[None]]), sargs)
            Rw = jax.jvp(R, (y,), (w,))[1]
            return jnp.concatenate([R(y), Rw, (args["c"] @ w - 1.0)[None]])

        return {"residual": residual, "shoot": shoot,
                "correct": cont.make_corrector(residual, f"lpc-curve-correct:{problem.name}"),
                "f": jax.jit(f),
                "shoot_correct": cont.make_corrector(shoot, f"lpc-shoot-correct:{problem.name}")}

    return problem.cached(("lpc_curve", sh.steps, sh.method), build)


class LPCCurve(HopfCurve):
    """Folds of cycles in ``(p1, p2)`` by single shooting: ``u = (x0, T, w, p1, s2)`` with the
    shooting residual ``R(x0, T; p) = 0``, ``R_(x0,T) w = 0`` and ``c·w = 1``."""

    kind = "lpc_curve"

    def __init__(self, problem, p1, p2, log, log1, sh, x_ref, c):
        self._init_parameters(problem, p1, p2, log, log1, 2 * problem.n + 3)
        self.sh = sh
        self.fns = _lpc_compiled(problem, sh)
        from .cycles import _compiled as cycle_fns

        self.extent = cycle_fns(problem, sh, "dense")["extent"]
        self.ptp0 = None
        self.test_functions = ()
        self._set(x_ref, c, self.pvec)

    def _set(self, xr, c, pvec):
        xr = np.asarray(xr, float)
        fr = np.asarray(self.fns["f"](jnp.asarray(xr), jnp.asarray(pvec)))
        c = np.asarray(c, float)
        self.args = {"p": jnp.asarray(self.pvec), "k1": jnp.asarray(self.k1, dtype=jnp.int32),
                     "k2": jnp.asarray(self.k2, dtype=jnp.int32), "log": jnp.asarray(self.log),
                     "log1": jnp.asarray(self.log1), "xr": jnp.asarray(xr), "fr": jnp.asarray(fr),
                     "c": jnp.asarray(c / (c @ c))}

    def accept(self, pt: Point) -> None:
        n = self.n
        self._set(pt.u[:n], pt.u[n + 1:2 * n + 2], self.pvec_at(pt.u))

    def describe(self, pt: Point) -> dict:
        n = self.n
        lohi = np.asarray(self.extent(jnp.asarray(pt.u[:n]), float(pt.u[n]),
                                      jnp.asarray(self.pvec_at(pt.u))))
        ptp = float(np.max(lohi[1] - lohi[0]))
        if self.ptp0 is None:
            self.ptp0 = ptp
        return {"period": float(pt.u[n]), "stable": False, "n_unstable": 0, "ptp": ptp,
                "amplitude": np.max(np.abs(lohi), axis=0),
                "eigenvalues": np.zeros(0, complex), "omega": 2 * math.pi / float(pt.u[n]),
                "c1": None, "l1": None}

    def check(self, pt: Point):
        end = self._domain_end(pt)
        if end is not None:
            return end
        T = float(pt.u[self.n])
        if not T > 0:
            return ("newton_failed", f"the period became {T:.3g}: the LPC curve collapsed")
        if pt.info["ptp"] < 0.02 * self.ptp0:
            p1, p2 = self.params_at(pt.u)
            return ("completed", f"the cycles at the fold shrink onto the equilibrium near "
                    f"{self.p1}={p1:.8g}, {self.p2}={p2:.8g}: the LPC curve ends at a generalised "
                    "Hopf (GH) point, where it is born")
        return None


def _lpc_curve(start: SpecialPoint, param: str, stop: float, settings=None, *,
               log: bool | None = None, problem=None, shooting=None, on_point=None) -> Branch:
    """Continue a fold of cycles (``LPC`` of a cycle branch) in its parameter and ``param``: the
    nonlinear critical speed as a function of a second parameter. Single shooting, dense."""
    from .cycles import Shooting

    require_x64()
    if isinstance(start, SpecialPoint) and start.type == "GH":
        lpc = _lpc_near_gh(start, param, problem, shooting)
        branch = _lpc_curve(lpc, param, stop, settings, log=log, problem=lpc.problem,
                            shooting=shooting, on_point=on_point)
        branch.special_points[0].data["reason"] = (
            f"near {start.label}: the fold of the cycles born at the GH point, found on a cycle "
            f"branch at {param}={lpc.params[param]:.8g}")
        return branch
    if isinstance(start, SpecialPoint) and start.type != "LPC":
        raise InputError("lpc_curve: start must be an LPC special point of a cycle branch, or a "
                         "GH point of a Hopf curve")
    problem, p1, log, s_start, s_stop, settings, (window, bounds) = _setup(
        start, "LPC", "lpc_curve", param, stop, log, problem, settings)
    sh = shooting or Shooting()
    n = problem.n
    fns = _lpc_compiled(problem, sh)
    x0 = np.asarray(start.x, float)
    T0 = float(start.data["period"])
    p1_0 = float(start.params[p1])
    log1 = bool(log) and p1_0 > 0
    pvec = problem.param_vector()
    # the null vector of R_(x0,T) at the LPC, from the shooting Jacobian
    holder = type("H", (), {})()
    fr = np.asarray(fns["f"](jnp.asarray(x0), jnp.asarray(pvec)))
    holder.args = {"p": jnp.asarray(pvec), "k": jnp.asarray(problem.param_names.index(p1),
                                                             dtype=jnp.int32),
                   "xr": jnp.asarray(x0), "fr": jnp.asarray(fr)}
    sc = cont.Corrector(fns["shoot_correct"], holder, settings)
    # at the LPC the parameter cannot be held fixed: border with the branch's tangent there
    t_lpc = start.tangent if start.tangent is not None and start.tangent.size == n + 2 else None
    if t_lpc is None:
        raise InputError(f"{start.label} has no tangent of a single-shooting branch: continue the "
                         "cycles with Shooting(segments=1) to start an LPC curve from it")
    pt = sc(np.concatenate([x0, [T0, p1_0]]), t_lpc, 0.0)
    if pt is None:
        raise NumericalError(f"Newton's method did not converge on the orbit of {start.label}")
    w = np.linalg.svd(pt.J[:, : n + 1])[2][-1]
    curve = LPCCurve(problem, p1, param, bool(log), log1, sh, pt.u[:n], w)
    correct = cont.Corrector(fns["correct"], curve, settings)
    u0 = np.concatenate([pt.u[: n + 1], w / (w @ w),
                         [math.log10(p1_0) if log1 else p1_0, s_start]])
    e = np.zeros_like(u0)
    e[-1] = 1.0
    first = correct(u0, e, 0.0)
    if first is None:
        raise NumericalError(f"Newton's method did not converge on the LPC curve at "
                             f"{start.label}; is it a simple fold of cycles?")
    curve.accept(first)
    first.t = first.t * (1 if s_stop > s_start else -1)

    def finish(result):
        if result.status == "newton_failed" and len(result.points) > 2:
            a = [p.info["ptp"] for p in result.points[-3:]]
            if a[-1] < 0.25 * curve.ptp0 and a[-1] < a[-2] < a[-3]:
                # the shooting system degenerates as the cycles shrink: the curve runs into GH
                p1v, p2v = curve.params_at(result.points[-1].u)
                result.status = "completed"
                result.message = (f"the cycles at the fold shrink towards the equilibrium "
                                  f"(amplitude {a[-1] / curve.ptp0:.2g} of the first) near "
                                  f"{p1}={p1v:.8g}, {param}={p2v:.8g}: the LPC curve ends at a "
                                  "generalised Hopf (GH) point, where it is born")
        branch = _build(result, curve, start, settings)
        branch.kind = "lpc_curve"
        for sp in branch.special_points:
            sp.branch_kind = "lpc_curve"
        for key in ("omega", "l1", "re_c1", "eigenvalues"):
            branch.arrays.pop(key, None)
        branch.arrays["period"] = np.array([p.info["period"] for p in result.points])
        branch.arrays["amplitude"] = np.array([p.info["amplitude"] for p in result.points])
        branch.settings.update({f"shooting_{k}": v for k, v in dataclasses.asdict(sh).items()})
        return branch

    return finish(_run(curve, first, correct, settings, s_stop, window, bounds, on_point,
                       finish))


def _lpc_near_gh(gh: SpecialPoint, p2: str, problem, shooting, delta: float = 0.02):
    """An LPC close to a GH point: at ``p2`` shifted by ``delta`` (relative) to the side where
    ``l1 l2 < 0`` the Hopf point is found again (equilibria in ``p1``), and the cycles born there
    fold back at ``|z|² ≈ −Re c1 / (2 Re c2)`` (the GH normal form)."""
    from .cycles import Shooting, cycles
    from .equilibria import equilibria

    problem = load_problem(problem) if problem is not None else gh.resolved_problem()
    if problem is None:
        raise InputError(f"{gh.label}: the problem it belongs to is unknown; pass problem=")
    if gh.branch_kind != "hopf_curve" or not gh.varying:
        raise InputError(f"{gh.label} is not a GH point of a Hopf curve")
    p1 = gh.varying[0] if gh.varying[0] != p2 else gh.varying[1]
    l2, c2 = gh.data.get("l2"), gh.data.get("c2")
    if l2 is None or c2 is None:
        raise NumericalError(f"{gh.label} has no second Lyapunov coefficient: cannot start the "
                             "LPC curve there")
    base = problem.with_params(**{k: v for k, v in gh.params.items() if k in problem.params})
    p1_gh, p2_gh = gh.params[p1], gh.params[p2]
    for side in (1.0, -1.0):
        v2 = p2_gh * (1 + side * delta) if p2_gh != 0 else side * delta
        lo = p1_gh * 0.9 if p1_gh > 0 else p1_gh - 0.1 * max(abs(p1_gh), 1.0)
        hi = p1_gh * 1.1 if p1_gh > 0 else p1_gh + 0.1 * max(abs(p1_gh), 1.0)
        try:
            eq = equilibria(base.with_params(**{p2: v2, p1: lo}), p1, hi, x0=gh.x)
        except (InputError, NumericalError):
            continue
        for h in eq.special("H"):
            c1 = h.data.get("c1")
            if c1 is None or c1[0] * c2[0] >= 0:
                continue
            A = np.asarray(jax.jacfwd(problem.f)(jnp.asarray(h.x),
                                                  jnp.asarray(h.problem.param_vector())))
            lam, V = np.linalg.eig(A)
            q = V[:, int(np.argmin(np.abs(lam - 1j * h.data["omega"])))]
            q = q / np.linalg.norm(q)
            z_lpc = math.sqrt(-c1[0] / (2 * c2[0]))
            sh = shooting or Shooting()
            sh = Shooting(**{**sh.__dict__, "initial_amplitude": 0.5 * 2 * z_lpc *
                             float(np.max(np.abs(q)))})
            p1_h = h.params[p1]
            po = cycles(h, p1_h - 0.2 * max(abs(p1_h), 1e-3), shooting=sh,
                        window=(p1_h - 0.2 * max(abs(p1_h), 1e-3), p1_h + 0.2 * max(abs(p1_h), 1e-3)),
                        settings=Settings(max_steps=80))
            if po.special("LPC"):
                return po.special("LPC", 1)
    raise NumericalError(f"no fold of cycles found near {gh.label}: the cycles born at the nearby "
                         "Hopf points did not turn back; start the LPC curve from an LPC of a "
                         "cycle branch instead")



# -- files: output, checkpoints, resume (shared by the three curves) ------------------------------

#: the running curve's output and the branch it resumes, for :func:`_run`
_OUTPUT = contextvars.ContextVar("contin_curve_output", default=(None, None))

_START_TYPE = {"hopf_curve": "H", "fold_curve": "LP", "lpc_curve": "LPC"}


def _run(curve, first, correct, settings, s_stop, window, bounds, on_point, finish):
    """The engine on a two-parameter curve, checkpointing ``finish(partial run)`` to the output's
    partial file; when resuming, the first tangent keeps the saved curve's sense."""
    out, old = _OUTPUT.get()
    if old is not None and old.tangent.shape[1] >= 2:
        if float(first.t[-2:] @ old.tangent[-1][-2:]) < 0:
            first.t = -first.t
    if on_point is not None:  # the caller sees both parameters in their own units (not log10)
        user = on_point

        def on_point(i, pt):
            shown = cont.Point(np.concatenate([pt.u[:-2], curve.params_at(pt.u)]), pt.t, pt.J,
                               pt.newton_iterations, pt.residual_norm, pt.ds, pt.info)
            user(i, shown)
    on_pt, on_hit = recorder(out, old, lambda pts, hits: finish(cont.Run(
        pts, hits, "interrupted", "partial curve (still running)", 0.0, {})), on_point)
    return cont.run(curve, first, correct, settings, s_stop, window, on_point=on_pt,
                    on_hit=on_hit, bounds=bounds)


def _with_output(kind, impl, start, param, stop, settings, output, checkpoint_seconds, resume,
                 problem, trust, **kw):
    if resume is None:
        if output is None:
            return impl(start, param, stop, settings, problem=problem, **kw)
        with RunOutput(output, checkpoint_seconds) as out:
            token = _OUTPUT.set((out, None))
            try:
                branch = impl(start, param, stop, settings, problem=problem, **kw)
            finally:
                _OUTPUT.reset(token)
            branch.file = out.finish(branch.save, branch.status == "interrupted")
            return branch
    old = resume
    if not isinstance(old, Branch):
        from .branch import load, resume_source

        old = load(resume_source(old), problem=problem, trust_changed_problem=trust)
    p1, p2 = old.varying
    old = resumable(old, kind, old.problem_name, p2)
    prob = load_problem(problem) if problem is not None else old.problem
    params = dict(old.params)
    params[p1], params[p2] = (float(v) for v in old.param_values[-1])
    n = prob.n
    data = {}
    tangent = None
    if kind == "hopf_curve":
        data["omega"] = float(old.omega[-1])
    if kind == "lpc_curve":
        data["period"] = float(old.period[-1])
        u = np.asarray(old.u[-1], float)
        w = u[n + 1: 2 * n + 2]
        tangent = np.append(w, 0.0) / np.linalg.norm(w)
        names = {f.name for f in dataclasses.fields(_shooting_cls())}
        kw["shooting"] = _shooting_cls()(**{k[9:]: v for k, v in old.settings.items()
                                            if k.startswith("shooting_") and k[9:] in names})
    last = SpecialPoint(_START_TYPE[kind], f"{_START_TYPE[kind]}", len(old) - 1, params,
                        np.asarray(old.x[-1], float), data, True, tangent=tangent,
                        branch_kind="cycles" if kind == "lpc_curve" else "equilibria",
                        param=p1, problem=prob.with_params(**{k: v for k, v in params.items()
                                                              if k in prob.params}))
    settings = resumed_settings(old, settings)
    kw["log"] = old.settings.get("log")
    if kind != "lpc_curve":  # the LPC curve has no p1 limit
        kw["p1_max"] = old.settings.get("p1_max")
    with (RunOutput(output, checkpoint_seconds, resuming=True) if output
          else contextlib.nullcontext()) as out:
        token = _OUTPUT.set((out, old))
        try:
            new = impl(last, p2, stop, settings, problem=last.problem, **kw)
        finally:
            _OUTPUT.reset(token)
        new.special_points[0].data["reason"] = f"resumed at point {len(old) - 1}"
        branch = joined(old, new)
        if out is not None:
            branch.file = out.finish(branch.save, branch.status == "interrupted")
        return branch


def _shooting_cls():
    from .cycles import Shooting

    return Shooting


def hopf_curve(start: SpecialPoint | None, param: str, stop: float, settings=None, *,
               log: bool | None = None, problem=None, p1_max: float | None = None,
               on_point=None, output: str | None = None, checkpoint_seconds: float = 2.0,
               resume=None, trust_changed_problem: bool = False) -> Branch:
    return _with_output("hopf_curve", _hopf_curve, start, param, stop, settings, output,
                        checkpoint_seconds, resume, problem, trust_changed_problem, log=log,
                        p1_max=p1_max, on_point=on_point)


def fold_curve(start: SpecialPoint | None, param: str, stop: float, settings=None, *,
               log: bool | None = None, problem=None, on_point=None,
               output: str | None = None, checkpoint_seconds: float = 2.0, resume=None,
               trust_changed_problem: bool = False) -> Branch:
    return _with_output("fold_curve", _fold_curve, start, param, stop, settings, output,
                        checkpoint_seconds, resume, problem, trust_changed_problem, log=log,
                        on_point=on_point)


def lpc_curve(start: SpecialPoint | None, param: str, stop: float, settings=None, *,
              log: bool | None = None, problem=None, shooting=None, on_point=None,
              output: str | None = None, checkpoint_seconds: float = 2.0, resume=None,
              trust_changed_problem: bool = False) -> Branch:
    return _with_output("lpc_curve", _lpc_curve, start, param, stop, settings, output,
                        checkpoint_seconds, resume, problem, trust_changed_problem, log=log,
                        shooting=shooting, on_point=on_point)


_DOC_FILES = """

    ``output``: the curve file ``NAME.h5`` (``NAME.partial.h5`` while it runs or when
    interrupted); ``resume``: a curve (or its file) whose run was interrupted, failed or hit
    max_steps — it goes on from its last point towards ``stop`` (``start`` may be None)."""
hopf_curve.__doc__ = (_hopf_curve.__doc__ or "") + _DOC_FILES
fold_curve.__doc__ = (_fold_curve.__doc__ or "") + _DOC_FILES
lpc_curve.__doc__ = (_lpc_curve.__doc__ or "") + _DOC_FILES
