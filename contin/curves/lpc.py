"""Two-parameter continuation of folds of cycles (LPC): the nonlinear critical speed as a function
of a second parameter, through any :class:`~contin.orbits.base.OrbitMethod`.

The curve is ``u = (y, w, s1, s2)`` with ``y`` the orbit unknowns: ``R(y; p) = 0`` (the orbit
method's residual, ``R_y`` square), ``R_y w = 0`` and ``c·w = 1`` (``c`` the previous ``w``).

Special points:

* CPC (cusp of cycles): ``a = ψ·R_yy(w, w)``, the quadratic coefficient of the fold with ``ψ`` the
  left null vector of ``R_y`` (oriented continuously), changes sign;
* the end at a generalised Hopf (GH, Bautin) point: where the cycles at the fold shrink onto the
  equilibrium, shooting degenerates; the curve ends there with an ``EP`` whose reason says so.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import continuation as cont
from ..branch import SpecialPoint
from ..continuation import Point, Settings
from ..errors import InputError, NumericalError
from ..orbits import OrbitMethod, Shooting, method_from_settings
from ..problem import Problem, load_problem
from .detect import Singularity
from .two_parameter import (DOC_FILES, CurveRequest, TwoParameterCurve, continue_curve,
                            first_point, traced_parameters)


def _compiled(problem: Problem, method: OrbitMethod):
    size = method.size(problem.n)

    def build():
        shoot = method.compiled(problem, "dense")["residual"]

        def split(u, args):
            """The orbit unknowns, the null vector, and ``R(·)`` at the point's parameters."""
            y, w = u[:size], u[size:2 * size]
            p1, pvec = traced_parameters(args, u[2 * size], u[2 * size + 1])
            sargs = {"p": pvec, "k": args["k1"], **args["ref"]}
            return y, w, lambda yy: shoot(jnp.concatenate([yy, p1[None]]), sargs)

        def residual(u, args):
            y, w, R = split(u, args)
            Rw = jax.jvp(R, (y,), (w,))[1]
            return jnp.concatenate([R(y), Rw, (args["c"] @ w - 1.0)[None]])

        def second(u, args):
            """``R_yy(w, w)`` at the point ``u``: the fold's quadratic term."""
            y, w, R = split(u, args)
            return jax.jvp(lambda z: jax.jvp(R, (z,), (w,))[1], (y,), (w,))[1]

        return {"residual": residual,
                "correct": cont.make_corrector(residual, f"lpc-curve-correct:{problem.name}"),
                "second": jax.jit(second)}

    return problem.cached(("lpc_curve", method), build)


class LPCCurve(TwoParameterCurve):
    """Folds of cycles in ``(p1, p2)``: ``u = (y, w, s1, s2)``."""

    kind = "lpc_curve"
    start_type = "LPC"
    start_branch_kind = "cycles"
    has_p1_limit = False
    what = "LPC curve"

    def __init__(self, req: CurveRequest, method: OrbitMethod, y_ref, c):
        n = req.problem.n
        self.method = method
        self.size = method.size(n)
        self._init_parameters(req, 2 * self.size + 1)
        self.n_state = self.size - 1
        self.fns = _compiled(req.problem, method)
        self.orbit_fns = method.compiled(req.problem, "dense")
        self.ptp0 = None
        self._psi_ref = None
        self._set(y_ref, c, self.pvec)

    def monitored(self) -> dict:
        return {"a": self._cpc_value}

    def singularities(self) -> tuple:
        return (Singularity("CPC", ("a",), confirm=self._cpc_confirm),)

    def _set(self, y, c, pvec):
        """The traced arguments: the parameters, the orbit method's reference orbit ``y`` of the
        phase condition (``ref``), and the normalisation ``c`` of the null vector."""
        c = np.asarray(c, float)
        ref = self.method.reference_args(self.orbit_fns, np.asarray(y, float), pvec, self.n)
        self.args = {**self.parameter_args(), "ref": ref, "c": np.asarray(c / (c @ c))}

    def accept(self, pt: Point) -> None:
        N = self.size
        self._set(pt.u[:N], pt.u[N:2 * N], self.pvec_at(pt.u))
        self._psi_ref = pt.info.get("psi")

    def describe(self, pt: Point) -> dict:
        n, N = self.n, self.size
        y = pt.u[:N]
        T = self.method.period(y, n)
        x0 = self.method.start_point(y, n)
        lohi = np.asarray(self.orbit_fns["extent"](np.asarray(x0), T,
                                                   np.asarray(self.pvec_at(pt.u))))
        ptp = float(np.max(lohi[1] - lohi[0]))
        if self.ptp0 is None:
            self.ptp0 = ptp
        info = {"period": T, "stable": False, "n_unstable": 0, "ptp": ptp,
                "amplitude": np.max(np.abs(lohi), axis=0), "x0": x0}
        if pt.J is not None:
            # the left null vector of R_y, oriented like the previous point's
            psi = np.linalg.svd(pt.J[:N, :N])[0][:, -1]
            ref = self._psi_ref
            if ref is not None and psi @ ref < 0:
                psi = -psi
            w = pt.u[N:2 * N]
            Ryy = np.asarray(self.fns["second"](np.asarray(pt.u), self.args))
            info["psi"] = psi
            info["a"] = float(psi @ Ryy) / float(w @ w)
        return info

    # -- CPC -------------------------------------------------------------------------------------
    def _cpc_value(self, pt: Point) -> float:
        return float(pt.info.get("a", math.nan))

    def _cpc_confirm(self, pt: Point):
        return {"period": pt.info["period"], "a": pt.info.get("a")}, True

    # -- the end at GH ---------------------------------------------------------------------------
    def check(self, pt: Point):
        end = self.domain_end(pt)
        if end is not None:
            return end
        T = pt.info["period"]
        if not T > 0:
            return ("newton_failed", f"the period became {T:.3g}: the LPC curve collapsed")
        if pt.info["ptp"] < 0.02 * self.ptp0:
            p1, p2 = self.params_at(pt.u)
            return ("completed", f"the cycles at the fold shrink onto the equilibrium near "
                    f"{self.p1}={p1:.8g}, {self.p2}={p2:.8g}: the LPC curve ends at a generalised "
                    "Hopf (GH) point, where it is born")
        return None

    def finish(self, result):
        if result.status == "newton_failed" and len(result.points) > 2:
            a = [p.info["ptp"] for p in result.points[-3:]]
            if a[-1] < 0.25 * self.ptp0 and a[-1] < a[-2] < a[-3]:
                # the shooting system degenerates as the cycles shrink: the curve runs into GH
                p1v, p2v = self.params_at(result.points[-1].u)
                result.status = "completed"
                result.message = (f"the cycles at the fold shrink towards the equilibrium "
                                  f"(amplitude {a[-1] / self.ptp0:.2g} of the first) near "
                                  f"{self.p1}={p1v:.8g}, {self.p2}={p2v:.8g}: the LPC curve ends "
                                  "at a generalised Hopf (GH) point, where it is born")
        return result

    # -- start, record, resume ----------------------------------------------------------------------
    @classmethod
    def begin(cls, req: CurveRequest, method: OrbitMethod | None = None):
        problem, start = req.problem, req.start
        method = method or _branch_method(start) or Shooting()
        n, N = problem.n, method.size(problem.n)
        orbit_fns = method.compiled(problem, "dense")
        T0 = float(start.data["period"])
        p1_0 = req.p1_start
        pvec = problem.param_vector()
        y0 = method.unknowns(orbit_fns, np.asarray(start.x, float), T0, pvec, n)
        # at the LPC the parameter cannot be held fixed: border with the branch's tangent there
        t_lpc = start.tangent if start.tangent is not None and start.tangent.size == N + 1 \
            else None
        if t_lpc is None:
            raise InputError(f"{start.label} has no tangent of a cycle branch computed with "
                             f"{method}: continue the cycles with the same method (or pass the "
                             "branch's method=) to start an LPC curve from it")
        holder = type("Args", (), {})()
        holder.args = {"p": jnp.asarray(pvec), "k": jnp.asarray(req.k1, dtype=jnp.int32),
                       **method.reference_at(orbit_fns, np.asarray(start.x, float), T0, pvec, n)}
        sc = cont.Corrector(orbit_fns["correct"], holder, req.settings)
        pt = sc(np.append(y0, p1_0), t_lpc, 0.0)
        if pt is None:
            raise NumericalError(f"Newton's method did not converge on the orbit of {start.label}")
        w = np.linalg.svd(pt.J[:, :N])[2][-1]
        curve = cls(req, method, pt.u[:N], w)
        u0 = np.concatenate([pt.u[:N], w / (w @ w), [req.s1(p1_0), req.s_start]])
        first = first_point(curve, u0, f"Newton's method did not converge on the LPC curve at "
                            f"{start.label}; is it a simple fold of cycles?")
        first.info = curve.describe(first)
        curve.accept(first)
        return curve, first

    def arrays(self, points) -> dict:
        return {"period": np.array([p.info["period"] for p in points]),
                "amplitude": np.array([p.info["amplitude"] for p in points]),
                "x": np.array([p.info["x0"] for p in points]),
                "cpc_a": np.array([p.info.get("a", np.nan) for p in points])}

    def settings_record(self) -> dict:
        return self.method.to_settings()

    @classmethod
    def resume_options(cls, old) -> dict:
        return {"method": method_from_settings(old.settings)}

    @classmethod
    def resume_start(cls, old, problem, params):
        method = method_from_settings(old.settings)
        N = method.size(problem.n)
        w = np.asarray(old.u[-1], float)[N:2 * N]
        return {"period": float(old.period[-1])}, np.append(w, 0.0) / np.linalg.norm(w)


def _branch_method(start: SpecialPoint):
    """The orbit method of the cycle branch a point was found on (None when unknown)."""
    branch = getattr(start, "_branch", None)
    if branch is None or branch.kind != "cycles":
        return None
    return method_from_settings(branch.settings)


def _lpc_near_gh(gh: SpecialPoint, p2: str, problem, method, delta: float = 0.02):
    """An LPC close to a GH point: at ``p2`` shifted by ``delta`` (relative) to the side where
    ``l1 l2 < 0`` the Hopf point is found again (equilibria in ``p1``), and the cycles born there
    fold back at ``|z|² ≈ −Re c1 / (2 Re c2)`` (the GH normal form)."""
    from .cycle_start import cycles
    from .equilibrium import equilibria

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
            sh = dataclasses.replace(method or Shooting(), initial_amplitude=0.5 * 2 * z_lpc *
                                     float(np.max(np.abs(q))))
            p1_h = h.params[p1]
            po = cycles(h, p1_h - 0.2 * max(abs(p1_h), 1e-3), method=sh,
                        window=(p1_h - 0.2 * max(abs(p1_h), 1e-3), p1_h + 0.2 * max(abs(p1_h), 1e-3)),
                        settings=Settings(max_steps=80))
            if po.special("LPC"):
                return po.special("LPC", 1)
    raise NumericalError(f"no fold of cycles found near {gh.label}: the cycles born at the nearby "
                         "Hopf points did not turn back; start the LPC curve from an LPC of a "
                         "cycle branch instead")



def lpc_curve(start, param: str, stop: float, settings=None, *, log: bool | None = None,
              problem=None, method: OrbitMethod | None = None,
              shooting: OrbitMethod | None = None, on_point=None, output: str | None = None,
              checkpoint_seconds: float = 2.0, resume=None, trust_changed_problem: bool = False):
    """Continue a fold of cycles (``LPC`` of a cycle branch) in its parameter and ``param``: the
    nonlinear critical speed as a function of a second parameter. ``start`` may also be a ``GH``
    point of a Hopf curve (the LPC curve born there). ``method``: the orbit method (default: the
    cycle branch's; ``shooting=`` is its older name). Special points: ``CPC`` (cusp of cycles) and
    the ``EP`` where the curve runs into a GH point."""
    if method is not None and shooting is not None:
        raise InputError("give the orbit method once: method=... (shooting= is its older name)")
    method = method if method is not None else shooting
    if isinstance(start, SpecialPoint) and start.type == "GH" and resume is None:
        lpc = _lpc_near_gh(start, param, problem, method)
        branch = lpc_curve(lpc, param, stop, settings, log=log, problem=lpc.problem,
                           method=method, on_point=on_point, output=output,
                           checkpoint_seconds=checkpoint_seconds)
        branch.special_points[0].data["reason"] = (
            f"near {start.label}: the fold of the cycles born at the GH point, found on a cycle "
            f"branch at {param}={lpc.params[param]:.8g}")
        return branch
    if isinstance(start, SpecialPoint) and start.type != "LPC":
        raise InputError("lpc_curve: start must be an LPC special point of a cycle branch, or a "
                         "GH point of a Hopf curve")
    options = {} if resume is not None else {"method": method}
    return continue_curve(LPCCurve, start, param, stop, settings, log=log, problem=problem,
                          on_point=on_point, output=output,
                          checkpoint_seconds=checkpoint_seconds, resume=resume,
                          trust_changed_problem=trust_changed_problem, **options)


lpc_curve.__doc__ = (lpc_curve.__doc__ or "") + DOC_FILES
