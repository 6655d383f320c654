"""The shared driver of the two-parameter curves (:mod:`~contin.curves.hopf`,
:mod:`~contin.curves.fold`, :mod:`~contin.curves.lpc`): the request checked once, the log10
scaling of the parameters, the first point, the run with checkpoints, the branch recorded, and
resuming. A two-parameter curve is one small :class:`TwoParameterCurve` subclass that says how it
starts (:meth:`~TwoParameterCurve.begin`), what it records (:meth:`~TwoParameterCurve.arrays`)
and, if it has one, how its run ends (:meth:`~TwoParameterCurve.finish`).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from .. import continuation as cont
from .._x64 import require_x64
from ..branch import Branch, SpecialPoint, relabel
from ..resume import joined, recorder, resumable, resumed_settings
from ..continuation import Point, Settings
from ..errors import InputError
from ..io import RunOutput
from ..problem import Problem, load_problem
from .base import Curve, checked_request


def traced_parameters(args: dict, s1, s2):
    """``(p1, pvec)`` inside a compiled residual: the coordinates ``s1, s2`` (log10 where
    ``args["log1"]``, ``args["log"]``) as parameter values, set into the parameter vector."""
    p1 = jnp.where(args["log1"], 10.0 ** s1, s1)
    p2 = jnp.where(args["log"], 10.0 ** s2, s2)
    return p1, args["p"].at[args["k1"]].set(p1).at[args["k2"]].set(p2)


def _curve_settings(settings: Settings, span: float, log: bool = False) -> Settings:
    """Step sizes for two-parameter curves. In log10 coordinates the span is a few units while the
    other unknowns (eigenvectors, null vectors, orbits) still move by order one, so the largest
    step defaults to a tenth of the span there (a 25th otherwise, as for branches)."""
    if settings.ds_max is None and log:
        settings = settings.replace(ds_max=span / 10)
    return settings.resolved(span)


@dataclass(frozen=True)
class CurveRequest:
    """A checked two-parameter request: the start point, the problem at its parameters, the
    first parameter ``p1`` (the start branch's) and the second ``p2`` (continued to ``stop``),
    their indices, the log scales, the continued coordinate's start and stop ``s_start, s_stop``
    (log10 when ``log``), the resolved settings, the window and which of its edges are bounds."""

    start: SpecialPoint
    problem: Problem
    p1: str
    p2: str
    k1: int
    k2: int
    log: bool
    log1: bool
    s_start: float
    s_stop: float
    settings: Settings
    window: tuple
    bounds: tuple

    @property
    def p1_start(self) -> float:
        return float(self.start.params[self.p1])

    def s1(self, value: float) -> float:
        """The first parameter's coordinate (log10 when ``log1``)."""
        return math.log10(value) if self.log1 else value


def check_curve_request(start, kind: str, what: str, param: str, stop, log, problem,
                        settings) -> CurveRequest:
    """The checks and scaling shared by the two-parameter curves, done once: the start point's
    type and problem, a second parameter that exists and differs from the first, a finite stop
    value in its domain, the log scale."""
    if not isinstance(start, SpecialPoint) or start.type != kind:
        raise InputError(f"{what}: start must be an {kind} special point")
    problem = problem if problem is not None else start.resolved_problem()
    if problem is None:
        raise InputError(f"{start.label}: the problem it belongs to is unknown; pass problem=")
    p1 = start.param
    if param == p1:
        raise InputError(f"the second parameter must differ from the first ({p1!r}); choose "
                         f"another parameter of {load_problem(problem).name!r}")
    req = checked_request(problem, param, stop, at=start.params, settings=settings)
    problem, stop, v2 = req.problem, req.stop, req.start_value
    if log is None:
        log = v2 > 0 and stop > 0 and max(stop / v2, v2 / stop) > 30
    if log and not (v2 > 0 and stop > 0):
        raise InputError(f"a log-scaled {param} needs positive values; the range "
                         f"[{min(v2, stop):g}, {max(v2, stop):g}] includes zero or negatives")
    s_start = math.log10(v2) if log else v2
    s_stop = math.log10(stop) if log else stop
    span = abs(s_stop - s_start)
    settings = _curve_settings(req.settings, span, bool(log))
    window = (min(s_start, s_stop) - settings.span_factor * span,
              max(s_start, s_stop) + settings.span_factor * span)
    if log:
        (lo, hi), bounds = problem.param_window(param, (10.0 ** window[0], 10.0 ** window[1]))
        window = (math.log10(lo), math.log10(hi))
    else:
        window, bounds = problem.param_window(param, window)
    p1_0 = float(start.params[p1])
    return CurveRequest(start, problem, p1, param, problem.param_names.index(p1), req.k,
                        bool(log), bool(log) and p1_0 > 0, s_start, s_stop, settings,
                        tuple(window), bounds)


class TwoParameterCurve(Curve):
    """What the curves in two parameters share: the parameters ``(p1, p2)`` with optional log10
    scaling (``u[-2:] = (s1, s2)``), the continued coordinate ``s2`` shown as ``p2``, the stop on
    ``p2``, the end where ``|p1|`` exceeds ``p1_max`` or leaves its domain, and the branch
    recorded."""

    #: the special-point type a curve of this kind starts from ("H", "LP", "LPC"), and the kind
    #: of branch such a point is on
    start_type: ClassVar[str] = ""
    start_branch_kind: ClassVar[str] = "equilibria"
    #: whether ``p1_max`` applies (a limit of the second parameter as ``p1`` grows)
    has_p1_limit: ClassVar[bool] = True
    #: the curve in words, for messages
    what: ClassVar[str] = "curve"
    point_word: ClassVar[str] = "point"

    def _init_parameters(self, req: CurveRequest, param_index: int, p1_max: float = math.inf):
        self.req = req
        self.problem = req.problem
        self.n = req.problem.n
        self.n_state = req.problem.n
        self.p1, self.p2, self.log, self.log1 = req.p1, req.p2, req.log, req.log1
        self.k1, self.k2 = req.k1, req.k2
        self.param_name = req.p2
        self.param_index = param_index
        self.p1_max = p1_max
        self.pvec = req.problem.param_vector()

    def shown(self, s2: float) -> float:
        return 10.0 ** s2 if self.log else s2

    def params_at(self, u) -> tuple[float, float]:
        s1, s2 = float(u[-2]), float(u[-1])
        return (10.0 ** s1 if self.log1 else s1), (10.0 ** s2 if self.log else s2)

    def pvec_at(self, u) -> np.ndarray:
        p = self.pvec.copy()
        p[self.k1], p[self.k2] = self.params_at(u)
        return p

    def parameter_args(self) -> dict:
        """The traced arguments every two-parameter residual reads."""
        # numpy, not jax arrays: a jnp.asarray is a dispatch (~50 us), and these are rebuilt at
        # every accepted point of a curve (jit takes numpy arrays as they are)
        return {"p": np.array(self.pvec, float), "k1": np.asarray(self.k1, dtype=np.int32),
                "k2": np.asarray(self.k2, dtype=np.int32), "log": np.asarray(bool(self.log)),
                "log1": np.asarray(bool(self.log1))}

    def domain_end(self, pt: Point):
        """``("bound", message)`` where the first parameter leaves its domain (a speed <= 0)."""
        p1, p2 = self.params_at(pt.u)
        if self.p1 in self.problem.param_bounds:
            lo, hi, what = self.problem.param_bounds[self.p1]
            if not lo < p1 < hi:
                return ("bound", f"{self.p1} ({what}) reached the edge of its domain "
                        f"({self.problem.describe_bounds(self.p1)}) at {self.p1}={p1:.6g}, "
                        f"{self.p2}={p2:.8g}")
        return None

    def check(self, pt: Point):
        end = self.domain_end(pt)
        if end is not None or not self.has_p1_limit:
            return end
        p1, p2 = self.params_at(pt.u)
        if abs(p1) > self.p1_max:
            return ("completed", f"{self.p1} grows without bound along the {self.what} "
                    f"({self.p1}={p1:.6g} at {self.p2}={p2:.8g}): no {self.point_word} "
                    f"beyond the limit {self.p2} → {{limit}}")  # filled in by end_data
        return None

    # -- what a subclass says ------------------------------------------------------------------
    @classmethod
    def begin(cls, req: CurveRequest, **options) -> "tuple[TwoParameterCurve, Point]":
        """The curve and its first converged point (tangent towards ``s_stop``)."""
        raise NotImplementedError

    def arrays(self, points) -> dict:
        """Per-point arrays of this kind beside the common ones."""
        return {}

    def finish(self, result: cont.Run) -> cont.Run:
        """A last look at the run (e.g. cut a Hopf curve at its BT point)."""
        return result

    def end_data(self, result: cont.Run, message: str) -> tuple[str, dict]:
        """The final message and the end point's extra data (the limit of ``p2`` where ``p1``
        grows without bound)."""
        if "{limit}" not in message:
            return message, {}
        limit = self.limit(result.points)
        return message.replace("{limit}", f"{limit:.8g} (extrapolated in 1/{self.p1})"), \
            {"limit": limit}

    def limit(self, points) -> float | None:
        """The second parameter's limit as ``p1 → ∞``: polynomial extrapolation to ``1/p1 = 0``
        through the last three points (in ``log10`` of the parameter when it is log-scaled)."""
        if len(points) < 3:
            return None
        P = np.array([self.params_at(pt.u) for pt in points[-3:]])
        eps = 1.0 / P[:, 0]
        y = np.log10(P[:, 1]) if self.log else P[:, 1]
        if np.ptp(eps) == 0:
            return float(P[-1, 1])
        y0 = float(np.polyfit(eps, y, 2)[-1])
        return 10.0 ** y0 if self.log else y0

    def settings_record(self) -> dict:
        return {}

    @classmethod
    def resume_options(cls, old: Branch) -> dict:
        """Options of :meth:`begin` recorded in a saved curve (e.g. the orbit method)."""
        return {}

    @classmethod
    def resume_start(cls, old: Branch, problem: Problem, params: dict) -> tuple[dict, object]:
        """``(data, tangent)`` of the start point made from a saved curve's last point."""
        return {}, None

    # -- the branch -------------------------------------------------------------------------------
    def record(self, result: cont.Run, settings: Settings) -> Branch:
        problem, n, pts = self.problem, self.n, result.points
        start = self.req.start
        U = np.array([pt.u for pt in pts])
        P = np.array([self.params_at(u) for u in U])
        arrays = {"values": P[:, 1], "param_values": P, "x": U[:, :n],
                  "u": U,  # the whole continuation vector: for resuming
                  "stable": np.zeros(len(pts), dtype=bool), "n_unstable": np.zeros(len(pts), int),
                  "tangent": np.array([pt.t for pt in pts]),
                  "newton_iterations": np.array([pt.newton_iterations for pt in pts],
                                                dtype=np.int64),
                  "step_size": np.array([pt.ds for pt in pts]),
                  "residual_norm": np.array([pt.residual_norm for pt in pts])}
        arrays.update(self.arrays(pts))
        message, end = self.end_data(result, result.message)
        base = dict(problem.params)

        def special(typ, index, data, converged):
            params = dict(base)
            params[self.p1], params[self.p2] = float(P[index, 0]), float(P[index, 1])
            return SpecialPoint(typ, typ, index, params, U[index, :n].copy(), data, converged,
                                tangent=pts[index].t.copy(), branch_kind=self.kind,
                                param=self.p2, problem=problem, varying=[self.p1, self.p2])

        sps = [special("EP", 0, {"reason": f"start at {start.label}"}, True)]
        for index, hit in result.hits:
            sps.append(special(hit.type, index, hit.data, hit.converged))
        if len(pts) > 1:
            sps.append(special("EP", len(pts) - 1, {"reason": message, **end},
                               result.status == "completed"))
        relabel(sps)
        settings_d = dict(settings.__dict__)
        settings_d.update(log=self.log, log1=self.log1)
        if self.has_p1_limit:
            settings_d["p1_max"] = self.p1_max
        settings_d.update(self.settings_record())
        return Branch(self.kind, self.p2, arrays, sps, problem=problem,
                      problem_name=problem.name, params=base,
                      state_names=problem.state_names, varying=[self.p1, self.p2],
                      settings=settings_d, status=result.status, message=message,
                      stats=result.stats)


def _run(curve: TwoParameterCurve, first: Point, out, old, on_point) -> Branch:
    """The engine on a two-parameter curve, checkpointing the partial curve to the output's
    partial file; when resuming, the first tangent keeps the saved curve's sense."""
    req = curve.req
    settings = req.settings
    if old is not None and old.tangent.shape[1] >= 2:
        if float(first.t[-2:] @ old.tangent[-1][-2:]) < 0:
            first.t = -first.t
    if on_point is not None:  # the caller sees both parameters in their own units (not log10)
        user = on_point

        def on_point(i, pt):
            shown = cont.Point(np.concatenate([pt.u[:-2], curve.params_at(pt.u)]), pt.t, pt.J,
                               pt.newton_iterations, pt.residual_norm, pt.ds, pt.info)
            user(i, shown)
    on_pt, on_hit = recorder(out, old, lambda pts, hits: curve.record(cont.Run(
        pts, hits, "interrupted", "partial curve (still running)", 0.0, {}), settings),
        on_point)
    correct = cont.Corrector(curve.fns["correct"], curve, settings)
    result = cont.run(curve, first, correct, settings, req.s_stop, req.window, on_point=on_pt,
                      on_hit=on_hit, bounds=req.bounds)
    return curve.record(curve.finish(result), settings)


def continue_curve(cls, start, param: str, stop: float, settings=None, *, log=None,
                   problem=None, on_point=None, output: str | None = None,
                   checkpoint_seconds: float = 2.0, resume=None,
                   trust_changed_problem: bool = False, **options) -> Branch:
    """Continue a two-parameter curve of class ``cls`` from ``start`` (or resume a saved one):
    the front door of :func:`hopf_curve`, :func:`fold_curve` and :func:`lpc_curve`."""
    require_x64()
    what = cls.kind
    if resume is None:
        req = check_curve_request(start, cls.start_type, what, param, stop, log, problem,
                                  settings)
        with (RunOutput(output, checkpoint_seconds) if output
              else contextlib.nullcontext()) as out:
            curve, first = cls.begin(req, **options)
            branch = _run(curve, first, out, None, on_point)
            if out is not None:
                branch.file = out.finish(branch.save, branch.status == "interrupted")
            return branch
    old = resume
    if not isinstance(old, Branch):
        from ..branch import load
        from ..resume import resume_source

        old = load(resume_source(old), problem=problem, trust_changed_problem=trust_changed_problem)
    p1, p2 = old.varying
    old = resumable(old, what, old.problem_name, p2)
    prob = load_problem(problem) if problem is not None else old.problem
    params = dict(old.params)
    params[p1], params[p2] = (float(v) for v in old.param_values[-1])
    data, tangent = cls.resume_start(old, prob, params)
    prob = prob.with_params(**{k: v for k, v in params.items() if k in prob.params})
    last = SpecialPoint(cls.start_type, cls.start_type, len(old) - 1, params,
                        np.asarray(old.x[-1], float), data, True, tangent=tangent,
                        branch_kind=cls.start_branch_kind,
                        param=p1, problem=prob)
    settings = resumed_settings(old, settings)
    if cls.has_p1_limit:
        options["p1_max"] = old.settings.get("p1_max")
    options.update(cls.resume_options(old))
    req = check_curve_request(last, cls.start_type, what, p2, stop, old.settings.get("log"),
                              prob, settings)
    with (RunOutput(output, checkpoint_seconds, resuming=True) if output
          else contextlib.nullcontext()) as out:
        curve, first = cls.begin(req, **options)
        new = _run(curve, first, out, old, on_point)
        new.special_points[0].data["reason"] = f"resumed at point {len(old) - 1}"
        branch = joined(old, new)
        if out is not None:
            branch.file = out.finish(branch.save, branch.status == "interrupted")
        return branch


def first_point(curve: TwoParameterCurve, u0, failure: str) -> Point:
    """Newton's method at the start of a two-parameter curve, bordered with the second parameter's
    direction (``failure``: the message when it does not converge); the tangent then points
    towards the stop value."""
    from ..errors import NumericalError

    correct = cont.Corrector(curve.fns["correct"], curve, curve.req.settings)
    e = np.zeros_like(u0)
    e[-1] = 1.0
    first = correct(u0, e, 0.0)
    if first is None:
        raise NumericalError(failure)
    first.t = first.t * (1 if curve.req.s_stop > curve.req.s_start else -1)
    return first


DOC_FILES = """

    ``output``: the curve file ``NAME.h5`` (``NAME.partial.h5`` while it runs or when
    interrupted); ``resume``: a curve (or its file) whose run was interrupted, failed or hit
    max_steps — it goes on from its last point towards ``stop`` (``start`` may be None)."""
