"""The equilibrium curve ``f(x, p) = 0`` in one parameter: residual, stability, the test functions
of fold (LP), Hopf (H) and branch points (BP), their normal-form data, user events, and branch
switching at BP.

Test functions (evaluated on the converged point, its unit tangent ``t`` and ``J = F_u``):

* LP: ``t_p``, the parameter component of the tangent (zero at a fold);
* BP: ``det [F_u; tᵀ]`` with each row scaled to unit length (changes sign at a simple BP, not at
  a fold, because the tangent is oriented continuously);
* H: the sign of the bialternate product ``∏_{i<j} (λ_i + λ_j)`` times the smallest ``|Re λ|`` of
  the complex eigenvalues. It changes sign at Hopf points and at neutral saddles (real pairs
  ``±λ``); the latter are rejected after localisation because no complex pair is then critical.
  With only the ``k`` rightmost eigenvalues (Arnoldi), the sign is instead the parity of the
  complex pairs with ``Re λ > 0``: a product over a subset would flip whenever an eigenvalue
  enters or leaves it.
"""

from __future__ import annotations

import contextlib
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import continuation as cont
from .._x64 import require_x64
from ..branch import Branch, SpecialPoint, relabel
from ..resume import joined, recorder, resumable, resumed_settings
from ..continuation import Point
from ..errors import InputError, NumericalError
from ..io import RunOutput
from ..normal_forms import bilinear, fold_coefficient, hopf_coefficients, hopf_terms, trilinear
from ..problem import Problem, load_problem
from .base import Curve, checked_request
from .detect import (BorderedDeterminant, Singularity, check_events, complex_mask, eig_scale,
                     event_singularities, pair_crossed)


def _compiled(problem: Problem):
    """The compiled functions of the equilibrium curve of a problem (built once, shared)."""

    def build():
        f = problem.f

        def residual(u, args):
            pvec = args["p"].at[args["k"]].set(u[-1])
            return f(u[:-1], pvec)

        B = bilinear(f, f"equilibria-B:{problem.name}")
        return {
            "residual": residual,
            "correct": cont.make_corrector(residual, f"equilibria-correct:{problem.name}"),
            "B": B,
            "hopf_terms": hopf_terms(B, trilinear(f, f"equilibria-C:{problem.name}"),
                                     f"equilibria-c1:{problem.name}"),
            "Bu": bilinear(residual, f"equilibria-Bu:{problem.name}"),
            "f": jax.jit(f),
        }

    return problem.cached("equilibria", build)


def _rightmost(A: np.ndarray, k: int) -> np.ndarray:
    """The ``k`` rightmost eigenvalues of ``A``, by shift-invert Arnoldi (ARPACK).

    ``which="LR"`` on ``A`` itself barely converges on stiff (diffusion) spectra: the rightmost
    eigenvalues are a tight cluster at one end of a spectrum thousands of times wider. Instead the
    pole ``σ`` is a bound on the numerical abscissa (Gershgorin on ``(A + Aᵀ)/2``, so every
    ``Re λ <= σ``) plus a margin; the largest eigenvalues of ``(A − σI)⁻¹`` are those of ``A``
    nearest ``σ``, i.e. from the right edge in. ``2k`` of them are computed and the ``k`` with the
    largest real part kept (one near the axis with a large ``Im λ`` is further from ``σ``). The
    start vector is random with a fixed seed: a constant one is orthogonal to every antisymmetric
    mode of a symmetric grid, which Arnoldi then never sees. Dense ``eigvals`` if ARPACK fails.
    """
    import scipy.linalg as sla
    import scipy.sparse as sp
    from scipy.sparse.linalg import LinearOperator, eigs, splu

    n = A.shape[0]
    S = 0.5 * (A + A.T)
    d = np.diag(S)
    g = float(np.max(d + np.sum(np.abs(S), axis=1) - np.abs(d)))
    sigma = g + 1e-2 * max(1.0, abs(g))
    m = min(2 * k, n - 2)
    sparse = np.count_nonzero(A) < 0.05 * n * n
    try:
        if sparse:
            lu = splu(sp.csc_matrix(A) - sigma * sp.identity(n, format="csc"))
            solve = lu.solve
        else:
            fac = sla.lu_factor(A - sigma * np.eye(n), check_finite=False)
            solve = lambda v: sla.lu_solve(fac, v, check_finite=False)  # noqa: E731
        op = LinearOperator((n, n), matvec=solve, dtype=float)
        v0 = np.random.default_rng(20240611).standard_normal(n)
        mu = eigs(op, k=m, which="LM", return_eigenvectors=False, tol=1e-12, v0=v0,
                  maxiter=max(1000, 10 * n))
        lam = sigma + 1.0 / mu
    except (RuntimeError, ValueError, np.linalg.LinAlgError):  # ArpackError is a RuntimeError
        lam = np.linalg.eigvals(A)
    return lam[np.lexsort((-lam.imag, -lam.real))][:k]


class EquilibriumCurve(Curve):
    """Equilibria of ``problem`` continued in its parameter number ``k``; ``u = (x, p_k)``.

    Special points (the singularity matrix: which test function changes sign): LP — ``tp``;
    BP — ``bp``; H — ``hopf`` (and a complex pair crossed); a user event ``NAME`` — its ``g``.
    """

    kind = "equilibria"

    def __init__(self, problem: Problem, k: int, eigenvalues: "int | None" = None,
                 events: dict | None = None):
        self.problem = problem
        self.k = k
        self.param_name = problem.param_names[k]
        self.n_state = problem.n
        self.param_index = problem.n
        self.pvec = problem.param_vector()
        self.fns = _compiled(problem)
        # numpy: an eager jnp.asarray compiles a small program on first use (25 ms each)
        self.args = {"p": np.array(self.pvec, float), "k": np.asarray(self.k, dtype=np.int32)}
        self._bp = BorderedDeterminant()
        # all eigenvalues (small n), or the `eigenvalues` rightmost ones by Arnoldi (large n)
        self.n_eig = eigenvalues if eigenvalues and eigenvalues < problem.n - 2 else None
        self.events = events or {}

    def monitored(self) -> dict:
        out = {"tp": self._lp_value, "bp": self._bp.value, "hopf": self._hopf_value}
        out.update(self._event_parts()[0])
        return out

    def singularities(self) -> tuple:
        return (Singularity("LP", ("tp",), confirm=self._lp_confirm),
                Singularity("BP", ("bp",), confirm=self._bp_confirm),
                Singularity("H", ("hopf",), confirm=self._hopf_confirm,
                            crossed=self._hopf_crossed),
                *self._event_parts()[1])

    def _event_parts(self):
        names = self.problem.param_names
        return event_singularities(self.events, lambda pt: (
            pt.u[: self.n_state], dict(zip(names, (float(v) for v in self.pvec_at(pt.u))))))

    # -- per point -------------------------------------------------------------------------
    def pvec_at(self, u) -> np.ndarray:
        p = self.pvec.copy()
        p[self.k] = u[-1]
        return p

    def describe(self, pt: Point) -> dict:
        A = pt.J[:, : self.n_state]
        if self.n_eig is None:
            lam = np.linalg.eigvals(A)
        else:
            lam = _rightmost(A, self.n_eig)
        lam = lam[np.lexsort((-lam.imag, -lam.real))]
        n_unstable = int(np.sum(lam.real > 1e-12 * eig_scale(lam)))
        return {"eigenvalues": lam, "n_unstable": n_unstable, "stable": n_unstable == 0}

    # -- LP ---------------------------------------------------------------------------------
    def _lp_value(self, pt: Point) -> float:
        return float(pt.t[-1])

    def _lp_confirm(self, pt: Point):
        n = self.n_state
        A = pt.J[:, :n]
        lam = pt.info["eigenvalues"]
        if np.min(np.abs(lam)) > 1e-6 * eig_scale(lam):
            return None
        nf = fold_coefficient(A, pt.u[:n], self.pvec_at(pt.u), self.fns["B"])
        return {"a": nf["a"]}, abs(pt.t[-1]) < 1e-8

    # -- BP ---------------------------------------------------------------------------------
    def _bp_confirm(self, pt: Point):
        rel = self._bp.smallest(pt)
        if rel > 1e-6:
            return None
        return {"sigma_min": float(rel)}, rel < 1e-8

    # -- H ----------------------------------------------------------------------------------
    def _hopf_value(self, pt: Point) -> float:
        lam = pt.info["eigenvalues"]
        cmask = complex_mask(lam)
        if self.n_eig is not None:
            # k rightmost only: (-1)^(complex pairs with Re > 0) times the smallest |Re| of a
            # complex pair. Eigenvalues entering or leaving the subset (at its left end) change
            # the magnitude, never the sign; folds and neutral saddles do not change it either.
            up = lam[cmask & (lam.imag > 0)]
            if up.size == 0:
                return eig_scale(lam)
            sign = -1.0 if int(np.sum(up.real > 0)) % 2 else 1.0
            return sign * float(np.min(np.abs(up.real)))
        sign = 1.0
        up = lam[cmask & (lam.imag > 0)]
        for z in up:
            sign *= 1.0 if z.real >= 0 else -1.0
        real = lam[~cmask].real
        for i in range(real.size):
            for j in range(i + 1, real.size):
                sign *= 1.0 if real[i] + real[j] >= 0 else -1.0
        mag = float(np.min(np.abs(up.real))) if up.size else eig_scale(lam)
        return sign * mag

    def _hopf_crossed(self, p0: Point, p1: Point) -> bool:
        """A complex pair crossed the imaginary axis (else the sign change is a neutral saddle)."""
        return pair_crossed(p0.info["eigenvalues"], p1.info["eigenvalues"], lambda z: z.real)

    def _hopf_confirm(self, pt: Point):
        lam = pt.info["eigenvalues"]
        up = lam[complex_mask(lam) & (lam.imag > 0)]
        if up.size == 0:
            return None  # a neutral saddle: the sign change came from a real pair
        z = up[np.argmin(np.abs(up.real))]
        if abs(z.real) > 1e-6 * abs(z):
            return None  # a neutral saddle elsewhere in the spectrum
        n = self.n_state
        nf = hopf_coefficients(pt.J[:, :n], pt.u[:n], self.pvec_at(pt.u), self.fns["hopf_terms"],
                               float(z.imag),
                               state_names=self.problem.state_names, f=self.fns["f"])
        data = {"omega": nf["omega"], "frequency_hz": nf["omega"] / (2 * math.pi)}
        if nf["l1"] is None:
            data.update(l1=None, c1=None, hopf_type="undetermined", reason=nf["reason"])
        else:
            kind = ("degenerate" if nf["degenerate"] else
                    "subcritical" if nf["l1"] > 0 else "supercritical")
            data.update(l1=nf["l1"], c1=[nf["c1"].real, nf["c1"].imag], hopf_type=kind)
        return data, abs(z.real) <= 1e-8 * abs(z)


def equilibria(problem, param: str, stop: float, start=None, settings=None, *,
               params: dict | None = None, x0=None, on_point=None,
               output: str | None = None, checkpoint_seconds: float = 2.0,
               resume: "Branch | str | None" = None,
               eigenvalues: "int | str" = "auto", events: dict | None = None) -> Branch:
    """Continue equilibria of ``problem`` in ``param`` up to ``stop``.

    Parameters
    ----------
    problem : a :class:`Problem`, or a file path / ``module:attr`` / built-in name.
    param : the continued parameter.
    stop : the parameter value where the branch ends.
    start : ``None`` (start from ``problem.x0`` at the problem's parameter values), a
        :class:`SpecialPoint` of a saved branch (restart there; at a ``BP``, switch onto the other
        branch), or a state vector.
    settings : :class:`Settings` (or a dict of its fields).
    params : parameter overrides (checked by name, must be finite).
    on_point : ``callback(index, point)`` for each stored point (progress displays).
    output : the branch file ``NAME.h5``, written when the run ends; while it runs (every
        ``checkpoint_seconds``) and when it is interrupted the branch is in ``NAME.partial.h5``
        (contin.io: atomic writes, a lock, never a partial file over a complete one).
    resume : a branch (or its file; ``NAME.h5`` finds ``NAME.partial.h5``) whose run was
        interrupted, failed or hit max_steps: continue from its last point, with its tangent,
        step size and settings (those given in ``settings`` win), and return the whole branch.
    eigenvalues : ``"all"``, a number ``k`` (the ``k`` rightmost eigenvalues by Arnoldi, for large
        systems: stability and the Hopf/fold test functions then use those, so ``k`` must exceed
        the number of unstable eigenvalues by at least 2 to see the next crossing), or ``"auto"``
        (all up to 400 states, else 12).
    events : user events ``{NAME: g}``, ``g(x, p) -> float`` with ``x`` the state and ``p`` the
        parameter values by name: where ``g`` changes sign along the branch a special point of
        type ``NAME`` is located (as LP, H, BP are), stored and labelled ``NAME1``, ``NAME2``, ...
        (a restart label). Names must not be built-in types and must not end in a digit.

    Returns a :class:`Branch` of kind ``"equilibria"``. Its ``status`` says why it ended
    (``completed``, ``bound``, ``left_window``, ``max_steps``, ``newton_failed``, ``diverged``,
    ``interrupted``; ``docs/cli.md``, exit statuses), with a ``message``; what was computed up
    to there is kept.

    >>> eq = equilibria("lorenz", "r", stop=30.0)        # doctest: +SKIP
    >>> eq.special("H", 1).data["l1"]                      # doctest: +SKIP
    """
    require_x64()
    problem = load_problem(problem)
    events = check_events(events)
    switching = False
    old = (resumable(resume, "equilibria", problem.name, param, problem=problem)
           if resume is not None else None)
    at: dict = {}
    if old is not None:
        at = {k: v for k, v in old.params.items() if k != param}
        at[param] = float(old.values[-1])
        start = None
        x0 = old.x[-1]
    if isinstance(start, SpecialPoint):
        sp = start
        unknown = [k for k in sp.params if k not in problem.params]
        if unknown:
            raise InputError(f"{sp.label} belongs to a problem with parameters {unknown} that "
                             f"{problem.name!r} does not have")
        at = dict(sp.params)
        x_start = np.asarray(sp.x, dtype=float)
        switching = sp.type == "BP"
        if switching and sp.param and sp.param != param:
            raise InputError(f"{sp.label} is a branch point in {sp.param!r}; switch branches in "
                             f"{sp.param!r}, not {param!r}")
    else:
        x_start = problem.x0 if start is None else np.asarray(start, dtype=float).ravel()
        if x0 is not None:
            x_start = np.asarray(x0, dtype=float).ravel()
    req = checked_request(problem, param, stop, at=at, params=params,
                          settings=settings if old is None else {})
    problem, stop, p0 = req.problem, req.stop, req.start_value
    settings = resumed_settings(old, settings) if old is not None else req.settings
    if x_start.shape != (problem.n,) or not np.all(np.isfinite(x_start)):
        raise InputError(f"start state must be {problem.n} finite numbers, got {x_start.tolist()}")
    bad = problem.outside_bounds(x_start, x_start)
    if bad:
        raise InputError(f"the start state is outside the range where {problem.name} is "
                         f"defined: {bad}")
    direction = settings.direction if settings.direction is not None else (1 if stop > p0 else -1)
    if (stop - p0) * direction < 0 and not switching:
        raise InputError(
            f"the stop value {param}={stop:g} is already passed: the branch starts at "
            f"{param}={p0:g} and goes {'up' if direction > 0 else 'down'} (direction={direction:+d});"
            f" give a stop on the other side or the opposite direction")
    span = abs(stop - p0)
    settings = settings.resolved(span)
    if eigenvalues == "auto":
        n_eig = None if problem.n <= 400 else 12
    elif eigenvalues == "all":
        n_eig = None
    elif isinstance(eigenvalues, int) and eigenvalues > 0:
        n_eig = eigenvalues
    else:
        raise InputError(f"eigenvalues must be 'auto', 'all' or a positive integer, not "
                         f"{eigenvalues!r}")
    with (RunOutput(output, checkpoint_seconds, resuming=old is not None) if output
          else contextlib.nullcontext()) as out:
        curve = EquilibriumCurve(problem, req.k, n_eig, events)
        correct = cont.Corrector(curve.fns["correct"], curve, settings)
        u0 = np.concatenate([x_start, [p0]])
        e_p = np.zeros(problem.n + 1)
        e_p[-1] = 1.0

        if old is not None:
            first = correct(u0, old.tangent[-1], 0.0)
            if first is None:
                raise NumericalError("cannot resume: Newton's method does not converge at the last "
                                     "point of the saved branch")
            ignore = ()
            start_reason = old.special_points[0].data.get("reason", "start")
            direction = 1 if (stop - p0) * first.t[-1] >= 0 else -1
        elif switching:
            first = cont.branch_switch(curve.fns["Bu"], curve.args, correct, u0, start.tangent,
                                       start.label)
            if abs(first.t[-1]) > 1e-6:
                first.t = first.t * np.sign(first.t[-1]) * direction
            else:
                # a vertical (pitchfork) branch: the largest state component of the tangent is
                # positive for direction +1 (the default), negative for direction -1
                big = first.t[np.argmax(np.abs(first.t[:-1]))]
                first.t = first.t * np.sign(big) * (settings.direction or 1)
            ignore = ("BP", "LP")  # a pitchfork branch is vertical at the BP: t_p = 0 there
            start_reason = f"branch switch at {start.label}"
        else:
            first = correct(u0, e_p, 0.0)
            if first is None:
                res = float(np.max(np.abs(problem(x_start))))
                if res <= 1e-9 * max(1.0, float(np.max(np.abs(x_start)))):
                    raise NumericalError(_singular_start(problem, param, x_start, p0, res))
                raise NumericalError(
                    f"the start point is not an equilibrium: |f(x0)|_inf = {res:.3e} at "
                    f"{param}={p0:g}, and Newton's method did not converge from it in "
                    f"{settings.max_newton_iter} iterations; give a better x0 (or --x0), or start "
                    f"from a special point of a saved branch")
            first.t = first.t * direction
            ignore = (start.type,) if isinstance(start, SpecialPoint) else ()
            start_reason = f"restart at {start.label}" if isinstance(start, SpecialPoint) else "start"

        window = (min(p0, stop) - settings.span_factor * span, max(p0, stop) + settings.span_factor * span)
        if old is not None:
            window = (min(window[0], float(old.values.min())), max(window[1], float(old.values.max())))
        window, bounds = problem.param_window(param, window)
        meta = dict(problem=problem, param=param, settings=settings)
        on_pt, on_hit = recorder(out, old, lambda pts, hits: _build(
            pts, hits, "interrupted", "partial branch (still running)", start_reason, {},
            **meta), on_point)
        result = cont.run(curve, first, correct, settings, stop, window, ignore_at_start=ignore,
                          on_point=on_pt, on_hit=on_hit,
                          first_ds=float(old.step_size[-1]) if old is not None else None,
                          bounds=bounds)
        branch = _build(result.points, result.hits, result.status, result.message,
                        start_reason, result.stats, **meta)
        if old is not None:
            branch = joined(old, branch)
        if out is not None:
            branch.file = out.finish(branch.save, branch.status == "interrupted")
        return branch


def _singular_start(problem: Problem, param: str, x, p0: float, res: float) -> str:
    """Why Newton's method cannot leave an equilibrium: which Jacobian is singular there."""
    pvec = jnp.asarray(problem.param_vector())
    k = problem.param_names.index(param)
    fx = np.asarray(jax.jacfwd(problem.f)(jnp.asarray(x), pvec))
    fp = np.asarray(jax.jacfwd(problem.f, argnums=1)(jnp.asarray(x), pvec))[:, k]
    s_x = np.linalg.svd(fx, compute_uv=False)
    s_xp = np.linalg.svd(np.column_stack([fx, fp]), compute_uv=False)
    return (f"the start point is an equilibrium (|f(x0)|_inf = {res:.1e} at {param}={p0:g}), but "
            f"the Jacobian [f_x | df/d{param}] is singular there (singular values from "
            f"{s_xp[0]:.1e} down to {s_xp[-1]:.1e}; f_x alone down to {s_x[-1]:.1e}), so the "
            "branch has no "
            f"direction to leave it: a branch point or a degenerate equilibrium. Try another "
            f"start value (--set {param}=...), a start state beside it (--x0), or, at a branch "
            "point located by an earlier run, --start-from FILE:BP1 to switch branches")


def _build(points, hits, status, message, start_reason, stats, *, problem, param, settings):
    n = problem.n
    U = np.array([pt.u for pt in points])
    arrays = {
        "values": U[:, -1],
        "x": U[:, :n],
        "stable": np.array([pt.info["stable"] for pt in points], dtype=bool),
        "n_unstable": np.array([pt.info["n_unstable"] for pt in points], dtype=np.int64),
        "eigenvalues": np.array([pt.info["eigenvalues"] for pt in points], dtype=complex),
        "tangent": np.array([pt.t for pt in points]),
        "newton_iterations": np.array([pt.newton_iterations for pt in points], dtype=np.int64),
        "step_size": np.array([pt.ds for pt in points]),
        "residual_norm": np.array([pt.residual_norm for pt in points]),
    }
    base = dict(problem.params)

    def special(typ, index, data, converged, counter):
        counter[typ] = counter.get(typ, 0) + 1
        params = dict(base)
        params[param] = float(U[index, -1])
        return SpecialPoint(typ, f"{typ}{counter[typ]}", index, params, U[index, :n].copy(),
                            data, converged, tangent=points[index].t.copy(),
                            branch_kind="equilibria", param=param, problem=problem)

    counter: dict = {}
    sps = [special("EP", 0, {"reason": start_reason}, True, counter)]
    for index, hit in hits:
        sps.append(special(hit.type, index, hit.data, hit.converged, counter))
    if len(points) > 1:
        sps.append(special("EP", len(points) - 1, {"reason": message}, status == "completed",
                           counter))
    sps.sort(key=lambda sp: sp.index)
    relabel(sps)  # labels in order along the branch
    return Branch("equilibria", param, arrays, sps, problem=problem, problem_name=problem.name,
                  params=base, state_names=problem.state_names,
                  varying=[param], settings=settings.__dict__, status=status, message=message,
                  stats=stats)
