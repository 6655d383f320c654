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

import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import continuation as cont
from ..continuation import Point
from ..defining_systems import bt_rows, hopf_rows
from ..normal_forms import (hopf_coefficients, hopf_terms, multilinear,
                             second_lyapunov_coefficient)
from ..problem import Problem
from .detect import Singularity
from .two_parameter import (DOC_FILES, CurveRequest, TwoParameterCurve, continue_curve,
                            first_point, traced_parameters)


def _compiled(problem: Problem):
    def build():
        f, n = problem.f, problem.n

        def residual(u, args):
            x, qr, qi = u[:n], u[n:2 * n], u[2 * n:3 * n]
            omega = u[3 * n] * args["w0"]
            _, pvec = traced_parameters(args, u[3 * n + 1], u[3 * n + 2])
            return hopf_rows(lambda y: f(y, pvec), x, qr, qi, omega, args["c"])

        forms = {k: multilinear(f, k, f"hopf-curve-D{k}:{problem.name}") for k in range(2, 6)}
        return {"residual": residual,
                "correct": cont.make_corrector(residual, f"hopf-curve-correct:{problem.name}"),
                "jac": jax.jit(jax.jacfwd(f)), "forms": forms,
                "hopf_terms": hopf_terms(forms[2], forms[3], f"hopf-curve-c1:{problem.name}")}

    return problem.cached("hopf_curve", build)


class HopfCurve(TwoParameterCurve):
    """Hopf points of ``problem`` in the parameters ``(p1, p2)``; ``u = (x, q_r, q_i, ω/ω0, s1,
    s2)``. Special points: GH — ``re_c1`` changes sign; ZH — ``det A``; BT — ``ω → 0`` (the curve
    ends there)."""

    kind = "hopf_curve"
    start_type = "H"
    point_word = "Hopf point"
    what = "Hopf curve"

    def __init__(self, req: CurveRequest, c, p1_max: float, w0: float = 1.0):
        self._init_parameters(req, 3 * req.problem.n + 2, p1_max)
        self.w0 = float(w0)
        self.fns = _compiled(req.problem)
        self._set_c(c)
        self._det_scale = None

    def monitored(self) -> dict:
        return {"re_c1": self._gh_value, "det": self._zh_value, "omega": self._bt_value}

    def singularities(self) -> tuple:
        return (Singularity("GH", ("re_c1",), confirm=self._gh_confirm),
                Singularity("ZH", ("det",), confirm=self._zh_confirm),
                Singularity("BT", ("omega",), confirm=self._bt_confirm))

    def _set_c(self, c):
        c = np.asarray(c, float)
        self.args = {**self.parameter_args(), "w0": np.asarray(float(self.w0)),
                     "c": c / (c @ c)}

    def accept(self, pt: Point) -> None:
        self._set_c(pt.u[self.n:2 * self.n])

    def omega(self, u) -> float:
        """ω in rad per time unit (the unknown is ω/ω0, of order one like the rest of u)."""
        return float(u[3 * self.n]) * self.w0

    def describe(self, pt: Point) -> dict:
        n = self.n
        x, omega = pt.u[:n], self.omega(pt.u)
        pvec = self.pvec_at(pt.u)
        A = np.asarray(self.fns["jac"](x, pvec))
        lam = np.linalg.eigvals(A)
        info = {"eigenvalues": lam, "omega": omega, "A": A, "stable": False, "n_unstable": 0}
        if abs(omega) > 1e-10:
            nf = hopf_coefficients(A, x, pvec, self.fns["hopf_terms"], abs(omega))
            info["c1"] = nf["c1"]
            info["l1"] = nf["l1"]
        else:
            info["c1"] = info["l1"] = None
        return info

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

    @classmethod
    def begin(cls, req: CurveRequest, p1_max: float | None = None):
        problem, start = req.problem, req.start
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
        p1_0 = req.p1_start
        p1_max = p1_max if p1_max is not None else 1e4 * max(abs(p1_0), 1.0)
        curve = cls(req, q.real, p1_max, w0=omega0)
        u0 = np.concatenate([x, q.real, q.imag, [1.0, req.s1(p1_0), req.s_start]])
        first = first_point(curve, u0, f"Newton's method did not converge on the Hopf curve at "
                            f"{start.label}; is it a simple Hopf point?")
        return curve, first

    def finish(self, result):
        bts = [(i, h) for i, h in result.hits if h.type == "BT"]
        if bts:
            # ω → 0: the Hopf curve ends at the Bogdanov–Takens point, where it meets the fold curve
            # (ω ≡ 0 solves the same equations). Keep the curve up to the BT, located exactly by
            # Newton's method on the BT system from the last Hopf point before it.
            i_bt = bts[0][0]
            result.points = result.points[: i_bt + 1]
            result.hits = [(i, h) for i, h in result.hits if i <= i_bt]
            before = result.points[i_bt - 1] if i_bt > 0 else result.points[i_bt]
            refined = _refine_bt(self, before)
            if refined is not None:
                bt_pt = result.points[i_bt]
                bt_pt.u = refined
                bt_pt.info = self.describe(bt_pt)
                result.hits[-1][1].converged = True
                result.hits[-1][1].data.update(omega=0.0)
            p1v, p2v = self.params_at(result.points[-1].u)
            result.status = "completed"
            result.message = (f"ω → 0 at a Bogdanov–Takens point (BT) at {self.p1}={p1v:.8g}, "
                              f"{self.p2}={p2v:.8g}: the Hopf curve ends there")
        return result

    def arrays(self, points) -> dict:
        return {"omega": np.array([pt.info["omega"] for pt in points]),
                "l1": np.array([np.nan if pt.info["l1"] is None else pt.info["l1"]
                                for pt in points]),
                "re_c1": np.array([np.nan if pt.info["c1"] is None else pt.info["c1"].real
                                   for pt in points]),
                "eigenvalues": np.array([pt.info["eigenvalues"] for pt in points],
                                        dtype=complex)}

    @classmethod
    def resume_start(cls, old, problem, params):
        return {"omega": float(old.omega[-1])}, None


def _bt_system(f, n: int) -> dict:
    """The Bogdanov–Takens system ``G(z, args, c)`` and its Jacobian, compiled once per problem:
    the curve's parameters (``args``) and the normalisation ``c`` are traced arguments, so every
    curve and every BT point reuses them without baking in the first one's."""
    def G(z, args, c):
        xx, vv, ww = z[:n], z[n:2 * n], z[2 * n:3 * n]
        _, pvec = traced_parameters(args, z[3 * n], z[3 * n + 1])
        return bt_rows(lambda y: f(y, pvec), xx, vv, ww, c)

    return {"G": jax.jit(G), "J": jax.jit(jax.jacfwd(G))}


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
    args, c = curve.args, jnp.asarray(c)
    fns = curve.problem.cached("bt_refine", lambda: _bt_system(f, n))
    z = np.concatenate([x, v, w, u[-2:]])
    for _ in range(30):
        g = np.asarray(fns["G"](jnp.asarray(z), args, c))
        try:
            dz = np.linalg.solve(np.asarray(fns["J"](jnp.asarray(z), args, c)), g)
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


def hopf_curve(start, param: str, stop: float, settings=None, *, log: bool | None = None,
               problem=None, p1_max: float | None = None, on_point=None,
               output: str | None = None, checkpoint_seconds: float = 2.0, resume=None,
               trust_changed_problem: bool = False):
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
    return continue_curve(HopfCurve, start, param, stop, settings, log=log, problem=problem,
                          on_point=on_point, output=output,
                          checkpoint_seconds=checkpoint_seconds, resume=resume,
                          trust_changed_problem=trust_changed_problem, p1_max=p1_max)


hopf_curve.__doc__ = (hopf_curve.__doc__ or "") + DOC_FILES
