"""The suspension optimiser (``contin.design``, ``contin design``): maximise the linear or the
nonlinear critical speed over a box of parameters, optionally requiring a supercritical Hopf
point (``l1 ≤ −margin``), by SciPy's SLSQP with the exact gradients of
:mod:`contin.sensitivity` — the objective's and the constraint's, both from one location of the
Hopf point per evaluation.

Variables are scaled to ``[0, 1]`` over their bounds. ``l1`` is made scale-free by the state
scale ``s`` (``l1 s²``: l1 has the units of 1/state², with ``|q| = 1``); ``margin`` is in those
units (default 0: just supercritical). A robust design (``over={"gamma": (lo, hi, n)}``)
maximises the smallest critical speed over ``n`` values of another parameter in epigraph form
(maximise ``t`` subject to ``v_i(p) ≥ t``), the constraint required at every member; the member
whose speed is the smallest at the optimum is reported as active.

SciPy's SLSQP rather than optistix: the problem is a handful of variables with bounds and a few
nonlinear inequality constraints, which SLSQP handles directly; each evaluation is a
continuation on the host (not traceable), so a JAX-native optimiser would gain nothing.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .critical_speed import locator
from .errors import ContinError, InputError, NumericalError
from .units import unit

OBJECTIVES = {"critical_speed": "linear", "critical-speed": "linear",
              "nonlinear_critical_speed": "nonlinear", "nonlinear-critical-speed": "nonlinear"}
REQUIREMENTS = ("supercritical",)


@dataclasses.dataclass
class DesignResult:
    """The optimum of :func:`design`: ``status`` (converged, infeasible, max_evaluations), the
    parameters, the objective, both critical speeds and l1 there, the active constraints, the
    number of evaluations and the history of every evaluation."""

    status: str
    message: str
    problem: str
    maximize: str
    param: str
    optimum: dict
    objective: float
    critical_speeds: dict
    l1: float | None
    active: list
    evaluations: int
    history: list
    vary: dict
    require: list = dataclasses.field(default_factory=list)
    over: dict | None = None
    ends: list = dataclasses.field(default_factory=list)
    active_member: dict | None = None
    units: dict = dataclasses.field(default_factory=dict)
    file: str | None = None
    figure: str | None = None

    def to_dict(self) -> dict:
        from .branch import _jsonable

        return _jsonable({k: getattr(self, k) for k in (
            "status", "message", "problem", "maximize", "param", "optimum", "objective",
            "critical_speeds", "l1", "active", "evaluations", "history", "vary", "require", "over",
            "ends",
            "active_member", "units", "file", "figure")})

    def save(self, path: str) -> str:
        """The result as HDF5 (atomically): attributes as JSON, the history as datasets."""
        import json

        from .io import atomic_h5, check_output
        from .branch import _version

        check_output(path)
        d = self.to_dict()

        def fill(f):
            f.attrs["contin_version"] = _version()
            f.attrs["format_version"] = 1
            f.attrs["kind"] = "design"
            for k, v in d.items():
                if k != "history":
                    f.attrs[k] = json.dumps(v)
            keys = sorted({k for h in self.history for k, v in h.items()
                           if isinstance(v, (int, float)) or v is None})
            g = f.create_group("history")
            for k in keys:
                g.create_dataset(k, data=np.array([np.nan if h.get(k) is None else h[k]
                                                   for h in self.history], float))

        self.file = atomic_h5(path, fill)
        return self.file


class _Evaluator:
    """Critical speeds, l1 and their gradients at a parameter vector (memoised: SLSQP asks for
    the objective, the constraints and their Jacobians at the same point separately)."""

    def __init__(self, problem, names, kind, param, stop, members):
        self.problem, self.names, self.kind, self.param = problem, names, kind, param
        self.stop = stop
        self.members = members          # [{name: value}] of the robust design ({} if none)
        self.memo = {}
        self.history = []
        self.needs_l1 = False
        self.search = 0   # which of several starts is running (a column of the history)

    def __call__(self, p):
        key = tuple(float(v) for v in p)
        if key not in self.memo:
            self.memo[key] = [self._one(p, m) for m in self.members]
            best = self.memo[key]
            row = dict(zip(self.names, key), search=self.search)
            l1s = [e["l1"] for e in best if e["l1"] is not None]
            row.update(linear=min(e["linear"] for e in best), l1=max(l1s) if l1s else None,
                       objective=min(e["objective"] for e in best))
            if self.kind == "nonlinear":
                row["nonlinear"] = min(e["nonlinear"] for e in best)
            self.history.append(row)
        return self.memo[key]

    def _one(self, p, member):
        from .sensitivity import sensitivity

        prob = self.problem.with_params(**member) if member else self.problem
        loc = locator(prob, self.names, "linear", param=self.param, stop=self.stop)
        try:
            loc.value(np.asarray(p))
        except NumericalError as e:
            at = ", ".join(f"{k} = {v:.6g}" for k, v in zip(self.names, p))
            at += "".join(f", {k} = {v:g}" for k, v in member.items())
            raise NumericalError(f"design: at {at}: {e}; raise stop (--stop) or narrow the "
                                 "box") from None
        hopf, _ = loc.point(np.asarray(p))
        s = sensitivity(hopf, wrt=list(self.names), problem=hopf.problem, l1=self.needs_l1)
        out = {"linear": s.values[self.param], "g_linear": np.array([s[self.param][k]
                                                                     for k in self.names]),
               "l1": hopf.data.get("l1"), "g_l1": None}
        if "l1" in s.values:
            out["l1"], out["g_l1"] = s.values["l1"], np.array([s["l1"][k] for k in self.names])
        elif self.needs_l1 and out["l1"] is None:
            raise NumericalError(
                f"l1 is undefined at the Hopf point for {dict(zip(self.names, p))} "
                f"({hopf.data.get('reason', 'the field is not three times differentiable')}): "
                "the Hopf type cannot be required there")
        if self.kind == "nonlinear":
            nl = locator(prob, self.names, "nonlinear", param=self.param, stop=self.stop)
            point, _ = nl.point(np.asarray(p))
            if point.type == "H":
                out["nonlinear"], out["g_nonlinear"] = out["linear"], out["g_linear"]
            else:
                sn = sensitivity(point, wrt=list(self.names), problem=point.problem, l1=False)
                out["nonlinear"] = sn.values[self.param]
                out["g_nonlinear"] = np.array([sn[self.param][k] for k in self.names])
        out["objective"] = out[self.kind]
        out["g_objective"] = out[f"g_{self.kind}"]
        return out


def _members(problem, over):
    if not over:
        return [{}], None
    if len(over) != 1:
        raise InputError("design: over= takes one parameter, {name: (lo, hi, n)}")
    (name, spec), = over.items()
    problem.check_param(name)
    try:
        lo, hi, n = float(spec[0]), float(spec[1]), int(spec[2])
    except (TypeError, ValueError, IndexError):
        raise InputError(f"design: over {name!r} must be (lo, hi, n), got {spec!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or n < 1 or (n > 1 and lo == hi):
        raise InputError(f"design: over {name!r}: need finite lo < hi and n >= 1")
    values = np.linspace(lo, hi, n) if n > 1 else np.array([lo])
    return ([{name: problem.check_value(name, float(v))} for v in values],
            {"param": name, "values": [float(v) for v in values]})


def design(problem, maximize: str = "critical_speed", vary: dict | None = None,
           require=(), *, start: dict | None = None, over: dict | None = None,
           param: str = "v", stop: float = 400.0, margin: float = 0.0,
           state_scale: float | None = None, max_evaluations: int = 100, tol: float = 1e-12,
           starts: int = 1, report_nonlinear: bool = True,
           figure: str | None = None, output: str | None = None) -> DesignResult:
    """Maximise the linear (``"critical_speed"``) or nonlinear (``"nonlinear_critical_speed"``)
    critical speed of ``problem`` over ``vary={"kx": (lo, hi), ...}`` (SI units), subject to
    ``require=["supercritical"]`` (``l1 state_scale² ≤ −margin``) if asked; ``start``: the first
    point (default: the middle of the box); ``over={"gamma": (lo, hi, n)}``: a robust design
    (maximise the smallest speed over the ``n`` values); ``starts``: SLSQP runs from the start
    and ``starts − 1`` points of a Halton sequence, the best feasible end kept (all are in
    ``ends``). Returns a :class:`DesignResult`
    (``status`` converged, infeasible or max_evaluations); ``output``: an HDF5 file of it;
    ``figure``: the search and, for one varied parameter, the design chart."""
    from scipy.optimize import minimize

    from .plot_common import check_figure
    from .problem import load_problem
    from .io import check_output

    problem = load_problem(problem)
    if maximize not in OBJECTIVES:
        raise InputError(f"design: maximize must be critical_speed or nonlinear_critical_speed, "
                         f"not {maximize!r}")
    kind = OBJECTIVES[maximize]
    if isinstance(require, str):
        require = [r for r in require.split(",") if r.strip()]
    for r in require:
        if r not in REQUIREMENTS:
            raise InputError(f"design: unknown requirement {r!r}; known: "
                             f"{', '.join(REQUIREMENTS)}")
    if not vary:
        raise InputError("design: give the parameters to vary, e.g. vary={'kx': (1e6, 1e7)}")
    problem.check_param(param)
    names = sorted(vary)
    lo, hi = [], []
    for k in names:
        problem.check_param(k)
        if k == param:
            raise InputError(f"design: {param!r} is the speed, not a design parameter")
        try:
            a, b = (float(v) for v in vary[k])
        except (TypeError, ValueError):
            raise InputError(f"design: vary {k!r} must be (lo, hi), got {vary[k]!r}") from None
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise InputError(f"design: vary {k!r}: need finite lo < hi, got {a:g}, {b:g}")
        problem.check_value(k, a)
        problem.check_value(k, b)
        lo.append(a)
        hi.append(b)
    lo, hi = np.array(lo), np.array(hi)
    if not (margin >= 0 and math.isfinite(margin)):
        raise InputError(f"design: margin must be a finite number >= 0, got {margin}")
    if state_scale is None:
        state_scale = getattr(problem, "state_scale", 1.0)
    if not (state_scale > 0 and math.isfinite(state_scale)):
        raise InputError(f"design: state_scale must be > 0, got {state_scale}")
    if max_evaluations < 2:
        raise InputError("design: max_evaluations must be at least 2")
    if not (isinstance(starts, int) and 1 <= starts <= 64):
        raise InputError(f"design: starts must be a whole number in 1..64, got {starts!r}")
    check_figure(figure)
    if output:
        check_output(output)
    members, over_info = _members(problem, over)
    if over_info and over_info["param"] in names + [param]:
        raise InputError(f"design: over {over_info['param']!r} is also varied or the speed")
    u0 = np.full(len(names), 0.5)
    if start:
        unknown = set(start) - set(names)
        if unknown:
            raise InputError(f"design: start names {', '.join(sorted(unknown))}, which are not "
                             "varied")
        for i, k in enumerate(names):
            if k in start:
                v = float(start[k])
                if not lo[i] <= v <= hi[i]:
                    raise InputError(f"design: start {k}={v:g} is outside [{lo[i]:g}, {hi[i]:g}]")
                u0[i] = (v - lo[i]) / (hi[i] - lo[i])
    ev = _Evaluator(problem, names, kind, param, stop, members)
    ev.needs_l1 = "supercritical" in require
    span = hi - lo
    to_p = lambda u: lo + np.clip(u, 0.0, 1.0) * span  # noqa: E731
    first = ev(to_p(u0))
    v_scale = max(abs(min(e["objective"] for e in first)), 1e-300)
    l1s = [e["l1"] for e in first if e["l1"] is not None]
    l1_scale = max(abs(max(l1s)) * state_scale**2, 1e-12) if l1s else 1.0
    robust = len(members) > 1
    supercritical = "supercritical" in require

    # variables: u (scaled parameters), and t for a robust design (epigraph form)
    def objective(z):
        return -z[-1] if robust else -ev(to_p(z))[0]["objective"] / v_scale

    def objective_grad(z):
        if robust:
            g = np.zeros_like(z)
            g[-1] = -1.0
            return g
        return -ev(to_p(z))[0]["g_objective"] * span / v_scale

    cons = []
    if robust:
        for i in range(len(members)):
            cons.append({"type": "ineq",
                         "fun": lambda z, i=i: ev(to_p(z[:-1]))[i]["objective"] / v_scale - z[-1],
                         "jac": lambda z, i=i: np.append(
                             ev(to_p(z[:-1]))[i]["g_objective"] * span / v_scale, -1.0)})
    for i in range(len(members)) if supercritical else ():
        def l1_con(z, i=i):
            u = z[:-1] if robust else z
            return -(ev(to_p(u))[i]["l1"] * state_scale**2 + margin) / l1_scale

        def l1_jac(z, i=i):
            u = z[:-1] if robust else z
            g = -ev(to_p(u))[i]["g_l1"] * state_scale**2 * span / l1_scale
            return np.append(g, 0.0) if robust else g

        cons.append({"type": "ineq", "fun": l1_con, "jac": l1_jac})
    bounds = [(0.0, 1.0)] * len(names) + ([(None, None)] if robust else [])

    class _Budget(Exception):
        pass

    def evaluations():
        return len(ev.memo)

    def budget(z):
        if evaluations() >= max_evaluations:
            raise _Budget()

    def search(u_start):
        """One SLSQP run from ``u_start``: ``(z, status, message)``."""
        z = u_start
        if robust:
            z = np.append(u_start, min(e["objective"] for e in ev(to_p(u_start))) / v_scale)
        status, message = "converged", ""
        try:
            # SLSQP's line search can stop (its status 8) a rounding error short of the optimum
            # when the constraint is active; a restart from where it stopped then converges
            for _ in range(4):
                res = minimize(objective, z, jac=objective_grad, bounds=bounds, constraints=cons,
                               method="SLSQP", options={"maxiter": max_evaluations, "ftol": tol},
                               callback=budget)
                moved = float(np.max(np.abs(res.x - z)))
                z = res.x
                if res.status != 8 or moved <= 1e-12:
                    break
            if not res.success and not (res.status == 8 and moved <= 1e-12):
                status = "max_evaluations" if res.status == 9 else "infeasible"
                message = str(res.message)
        except _Budget:
            z = _best_seen(ev, names, lo, span, robust, supercritical, margin, state_scale)
            status, message = "max_evaluations", f"stopped after {evaluations()} evaluations"
        return z, status, message

    def feasible_at(at):
        l1s = [e["l1"] for e in at if e["l1"] is not None]
        return (not supercritical) or (bool(l1s) and max(l1s) * state_scale**2 + margin
                                       <= 1e-8 * l1_scale)

    # several starts (a Halton sequence after the given one): the critical speed is the first of
    # several Hopf points, and where two of them cross it has a ridge with a local optimum on
    # each side; the best feasible end is the result, every end is reported
    from scipy.stats import qmc

    us = [u0] + list(qmc.Halton(len(names), scramble=False).random(starts)[1:starts]
                     if starts > 1 else [])
    ends = []
    for i, u_start in enumerate(us):
        ev.search = i
        z, st, msg = search(np.asarray(u_start, float))
        u = z[:-1] if robust else z
        at = ev(to_p(u))
        ends.append((feasible_at(at), min(e["objective"] for e in at), u, st, msg))
        if st == "max_evaluations":
            break
    feasible, _, u, status, message = max(ends, key=lambda e: (e[0], e[1]))
    local = [{**{k: float(v) for k, v in zip(names, to_p(e[2]))}, "objective": float(e[1]),
              "feasible": e[0], "status": e[3]} for e in ends]
    p = to_p(u)
    at = ev(p)
    worst = int(np.argmin([e["objective"] for e in at]))
    l1s = [e["l1"] for e in at if e["l1"] is not None]
    l1 = max(l1s) if l1s else None
    if not feasible and status == "converged":
        status = "infeasible"
    if status == "infeasible" and not message:
        message = "the requirement l1 <= -margin cannot be met in the box"
    active = []
    for i, k in enumerate(names):
        if u[i] <= 1e-9:
            active.append(f"{k} = lower bound {lo[i]:g}")
        elif u[i] >= 1 - 1e-9:
            active.append(f"{k} = upper bound {hi[i]:g}")
    if supercritical and abs(l1 * state_scale**2 + margin) <= 1e-6 * l1_scale:
        where = ""
        if robust:
            j = int(np.argmax([e["l1"] for e in at]))
            where = f" at {over_info['param']} = {over_info['values'][j]:g}"
        active.append(f"supercritical: l1 = 0{where} (the Bautin point)" if margin == 0 else
                      f"supercritical: l1 s² = −{margin:g}{where}")
    if status == "converged":
        message = (f"the {kind} critical speed is largest at "
                   + ", ".join(f"{k} = {v:.8g} {unit(problem.units, k)}".rstrip()
                               for k, v in zip(names, p)))
    speeds = {"linear": at[worst]["linear"]}
    if kind == "nonlinear":
        speeds["nonlinear"] = at[worst]["nonlinear"]
    elif report_nonlinear:
        speeds["nonlinear"] = _nonlinear_at(problem, names, p, members[worst], param, stop)
    units = {k: unit(problem.units, k) for k in names + [param]}
    result = DesignResult(
        status=status, message=message, problem=problem.name, maximize=maximize, param=param,
        optimum={k: float(v) for k, v in zip(names, p)}, objective=float(at[worst]["objective"]),
        critical_speeds=speeds, l1=None if l1 is None else float(l1), active=active, evaluations=evaluations(),
        history=ev.history, vary={k: [float(a), float(b)] for k, a, b in zip(names, lo, hi)},
        require=list(require), over=over_info, ends=local, units=units,
        active_member=({over_info["param"]: over_info["values"][worst]} if robust else None))
    if output:
        result.save(output)
    if figure:
        from .plot_design import design_figure

        chart = chart_data(result, problem, stop) if len(names) == 1 else None
        plane = (plane_data(result, problem, stop) if len(names) >= 2 and supercritical
                 and not robust else None)
        design_figure(result, figure, chart=chart, plane=plane, stop=stop)
        result.figure = figure
    return result


def chart_data(result, problem, stop, n: int = 21):
    """On ``n`` values of the one varied parameter: the linear critical speed and l1 of every
    member of a robust design (one row each), and the nonlinear critical speed of the active
    member (the one whose speed is the smallest at the optimum)."""
    (name, (lo, hi)), = result.vary.items()
    xs = np.linspace(lo, hi, n)
    members = ([{result.over["param"]: v} for v in result.over["values"]] if result.over
               else [{}])
    lin, l1 = (np.full((len(members), n), np.nan) for _ in range(2))
    nl = np.full(n, np.nan)
    for j, member in enumerate(members):
        prob = problem.with_params(**member)
        L = locator(prob, [name], "linear", param=result.param, stop=stop)
        active = member == (result.active_member or {})
        N = locator(prob, [name], "nonlinear", param=result.param, stop=stop) if active else None
        for i, x in enumerate(xs):
            try:
                h, _ = L.point(np.array([x]))
                if h is None:
                    continue
                lin[j, i], l1[j, i] = h.params[result.param], h.data.get("l1", np.nan)
                if N is not None:
                    nl[i] = N.point(np.array([x]))[0].params[result.param]
            except ContinError:
                continue
    return name, xs, members, lin, nl, l1


def plane_data(result, problem, stop, n: int = 9):
    """``(xa, xb, l1)``: l1 on an ``n × n`` grid of the plane of the first two varied parameters
    (the others at their optimum; NaN where no Hopf point lies below ``stop``)."""
    a, b = list(result.vary)[:2]
    names = list(result.vary)
    L = locator(problem, names, "linear", param=result.param, stop=stop)
    xa, xb = np.linspace(*result.vary[a], n), np.linspace(*result.vary[b], n)
    l1 = np.full((n, n), np.nan)
    for i, vb in enumerate(xb):
        for j, va in enumerate(xa):
            p = dict(result.optimum, **{a: va, b: vb})
            try:
                h, _ = L.point(np.array([p[k] for k in names]))
            except ContinError:
                continue
            if h is not None and h.data.get("l1") is not None:
                l1[i, j] = h.data["l1"]
    return xa, xb, l1


def _nonlinear_at(problem, names, p, member, param, stop):
    """The nonlinear critical speed at the optimum (None where it cannot be found)."""
    prob = problem.with_params(**member) if member else problem
    try:
        point, _ = locator(prob, names, "nonlinear", param=param, stop=stop).point(np.asarray(p))
    except ContinError:
        return None
    return None if point is None else float(point.params[param])


def _best_seen(ev, names, lo, span, robust, supercritical, margin, state_scale):
    """The best feasible evaluated point (scaled variables), when the budget ran out."""
    best, z = -math.inf, None
    for key, at in ev.memo.items():
        ok = (not supercritical) or all(e["l1"] is not None and e["l1"] * state_scale**2 + margin <= 0
                                        for e in at)
        obj = min(e["objective"] for e in at)
        if ok and obj > best:
            best, z = obj, (np.asarray(key) - lo) / span
    if z is None:
        key = next(iter(ev.memo))
        z = (np.asarray(key) - lo) / span
    return np.append(z, 0.0) if robust else z
