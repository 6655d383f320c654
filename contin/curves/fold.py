"""Two-parameter continuation of folds (LP) of equilibria, with the cusp (CP), Bogdanov–Takens
(BT) and zero-Hopf (ZH) points on them."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .. import continuation as cont
from ..continuation import Point
from ..defining_systems import fold_rows
from ..normal_forms import complex_form, multilinear
from ..problem import Problem
from .detect import Singularity
from .two_parameter import (DOC_FILES, CurveRequest, TwoParameterCurve, continue_curve,
                            first_point, traced_parameters)


def _fold_compiled(problem: Problem):
    def build():
        f, n = problem.f, problem.n

        def residual(u, args):
            x, w = u[:n], u[n:2 * n]
            _, pvec = traced_parameters(args, u[2 * n], u[2 * n + 1])
            return fold_rows(lambda y: f(y, pvec), x, w, args["c"])

        return {"residual": residual,
                "correct": cont.make_corrector(residual, f"fold-curve-correct:{problem.name}"),
                "jac": jax.jit(jax.jacfwd(f)),
                "B": multilinear(f, 2, f"fold-curve-B:{problem.name}")}

    return problem.cached("fold_curve", build)


class FoldCurve(TwoParameterCurve):
    """Folds of equilibria in ``(p1, p2)``: ``u = (x, w, p1, s2)`` with ``f = 0``, ``A w = 0``,
    ``c·w = 1``. Test functions: CP (cusp: ``a = ½⟨p, B(w, w)⟩ = 0``), BT (Bogdanov–Takens: the
    zero eigenvalue becomes double, ``⟨p, w⟩ = 0`` for the left null vector ``p``), ZH (a pair of
    the other eigenvalues crosses the imaginary axis: sign of ``∏_{i<j}(λ_i + λ_j)`` over them)."""

    kind = "fold_curve"
    start_type = "LP"
    point_word = "fold"
    what = "fold curve"

    def __init__(self, req: CurveRequest, c, p1_max):
        self._init_parameters(req, 2 * req.problem.n + 1, p1_max)
        self.fns = _fold_compiled(req.problem)
        self.refs = None
        self._set_c(c)

    def monitored(self) -> dict:
        return {"a": self._cp_value, "pv": self._fbt_value, "zh": self._fzh_value}

    def singularities(self) -> tuple:
        return (Singularity("CP", ("a",), confirm=self._cp_confirm),
                Singularity("BT", ("pv",), confirm=self._fbt_confirm),
                Singularity("ZH", ("zh",), confirm=self._fzh_confirm))

    def _set_c(self, c):
        c = np.asarray(c, float)
        self.args = {**self.parameter_args(), "c": np.asarray(c / (c @ c))}

    @classmethod
    def begin(cls, req: CurveRequest, p1_max: float | None = None):
        problem, start = req.problem, req.start
        fns = _fold_compiled(problem)
        x = np.asarray(start.x, float)
        A = np.asarray(fns["jac"](jnp.asarray(x), jnp.asarray(problem.param_vector())))
        w = np.linalg.svd(A)[2][-1]
        w = w / (w @ w)
        p1_0 = req.p1_start
        curve = cls(req, w, p1_max if p1_max is not None else 1e4 * max(abs(p1_0), 1.0))
        u0 = np.concatenate([x, w, [req.s1(p1_0), req.s_start]])
        first = first_point(curve, u0, f"Newton's method did not converge on the fold curve at "
                            f"{start.label}; is it a simple fold?")
        return curve, first

    def arrays(self, points) -> dict:
        return {"a": np.array([np.nan if pt.info["a"] is None else pt.info["a"]
                               for pt in points]),
                "eigenvalues": np.array([pt.info["eigenvalues"] for pt in points],
                                        dtype=complex)}

    def accept(self, pt: Point) -> None:
        self._set_c(pt.u[self.n:2 * self.n])

    def describe(self, pt: Point) -> dict:
        n = self.n
        x = pt.u[:n]
        pvec = self.pvec_at(pt.u)
        A = np.asarray(self.fns["jac"](np.asarray(x), np.asarray(pvec)))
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
        Bvv = np.real(complex_form(self.fns["B"], x, np.asarray(pvec), v, v))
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


def fold_curve(start, param: str, stop: float, settings=None, *, log: bool | None = None,
               problem=None, on_point=None, p1_max: float | None = None,
               output: str | None = None, checkpoint_seconds: float = 2.0, resume=None,
               trust_changed_problem: bool = False):
    """Continue a fold (``LP``) of equilibria in its branch's parameter and ``param``.

    Special points: ``CP`` (cusp), ``BT`` (Bogdanov–Takens), ``ZH`` (zero-Hopf), ``EP``.
    Same conventions as :func:`hopf_curve`.
    """
    return continue_curve(FoldCurve, start, param, stop, settings, log=log, problem=problem,
                          on_point=on_point, output=output,
                          checkpoint_seconds=checkpoint_seconds, resume=resume,
                          trust_changed_problem=trust_changed_problem, p1_max=p1_max)


fold_curve.__doc__ = (fold_curve.__doc__ or "") + DOC_FILES
