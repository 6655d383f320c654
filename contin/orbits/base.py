"""The :class:`OrbitMethod` protocol: how a periodic orbit becomes a vector of unknowns and a
residual, and how its Floquet multipliers are read off.

The cycle curve (:mod:`contin.curves.cycle`) and the fold-of-cycles curve
(:mod:`contin.curves.lpc`) know only this protocol; :class:`contin.Shooting` is the first
implementation and :class:`contin.Collocation` the second. The continuation vector of a cycle is
``u = (y, p)`` with ``y`` the method's ``size(n)`` orbit unknowns (their layout is the method's
business) and ``p`` the continued parameter; the residual has ``size(n)`` rows (the orbit's
equations and one phase condition), so ``R_y`` is square, as the LPC curve needs.

A method is a frozen dataclass of its options: it is passed by value (``method=Shooting(...)``,
as diffrax passes ``solver=`` and BifurcationKit a ``ShootingProblem``), compared by value, and
stored in branch files as ``{prefix}_{option}`` settings so that a resume rebuilds it.
"""

from __future__ import annotations

import abc
import dataclasses

import numpy as np


class OrbitMethod(abc.ABC):
    """A way to compute periodic orbits (shooting, collocation): a frozen dataclass whose options
    include the three every start and ending of a cycle branch reads."""

    #: the name stored in files (``settings["orbit_method"]``)
    name: str = ""
    #: how to make the discretisation finer, in the CLI's and Python's words (for messages)
    refine_hint: str = "a finer discretisation"
    #: the first orbit's amplitude at a Hopf point (None: from l1 and ``hopf_shift``)
    initial_amplitude: "float | None" = None
    #: the relative parameter shift of the first orbit at a Hopf point
    hopf_shift: float = 2e-3
    #: the branch ends (diverged) where the period exceeds this multiple of the first period
    max_period: float = 50.0

    # -- the layout of y ----------------------------------------------------------------------
    @abc.abstractmethod
    def size(self, n: int) -> int:
        """How many orbit unknowns ``y`` a system of ``n`` states has (the period included)."""

    @abc.abstractmethod
    def period(self, y: np.ndarray, n: int) -> float:
        """The period ``T`` (time units) held in ``y``."""

    @abc.abstractmethod
    def start_point(self, y: np.ndarray, n: int) -> np.ndarray:
        """The orbit's state at its phase origin (the branch's ``x``)."""

    @abc.abstractmethod
    def unknowns(self, fns: dict, x0, period: float, pvec, n: int) -> np.ndarray:
        """``y`` of the orbit through ``x0`` with period ``period`` (e.g. the segments' starts)."""

    @abc.abstractmethod
    def hopf_guess(self, x_star, q, eps: float, period: float) -> tuple[np.ndarray, np.ndarray]:
        """``y`` of the small orbit ``x* + 2ε Re(q e^{iωt})`` near a Hopf point, and the direction
        (in ``y``) along which the first Newton correction is bordered."""

    @abc.abstractmethod
    def push(self, w: np.ndarray, n: int) -> np.ndarray:
        """A direction in ``y`` that moves the phase origin along the state direction ``w``
        (switching onto the period-doubled orbit)."""

    # -- the phase condition's reference ---------------------------------------------------------
    @abc.abstractmethod
    def reference_args(self, fns: dict, y: np.ndarray, pvec, n: int) -> dict:
        """The traced arguments of the residual that describe the reference orbit ``y`` of the
        phase condition (the previous orbit); the cycle curve sets them after every accepted
        step, next to ``p`` and ``k``."""

    def reference_at(self, fns: dict, x0, period: float, pvec, n: int) -> dict:
        """:meth:`reference_args` of the orbit through ``x0`` with period ``period`` (where a
        branch starts: only a state and a period are known)."""
        return self.reference_args(fns, self.unknowns(fns, x0, period, pvec, n), pvec, n)

    # -- compiled functions and multipliers -----------------------------------------------------
    @abc.abstractmethod
    def compiled(self, problem, linear: str) -> dict:
        """The compiled functions of this method on ``problem`` (shared, built once): ``residual``
        ``R(u, args)``, ``correct`` (the engine's corrector), ``Bu`` (second derivative, branch
        switching), ``orbit(x0, T, pvec)`` (the trajectory over one period), ``extent(x0, T,
        pvec)`` (min and max of each state), ``f`` and ``jac`` of the vector field; ``summary``
        when the problem has switching surfaces."""

    @abc.abstractmethod
    def linear_for(self, unknowns: int) -> str:
        """The linear solver of the corrector (``"dense"`` or ``"gmres"``) for this many unknowns."""

    @abc.abstractmethod
    def multipliers(self, fns: dict, J, y: np.ndarray, pvec, n: int) -> np.ndarray:
        """The Floquet multipliers of the orbit ``y`` (largest modulus first), from the dense
        Jacobian ``J`` of the residual when the corrector formed one (else ``None``)."""

    @abc.abstractmethod
    def monodromy(self, J, n: int) -> np.ndarray:
        """The monodromy matrix ``∂φ(x0, T)/∂x0`` from the dense Jacobian of the residual."""

    @abc.abstractmethod
    def doubled(self) -> "OrbitMethod":
        """The method for orbits of twice the period (switching at a period doubling)."""

    # -- the orbit itself (defaults: the flow from the start point) -------------------------------
    def summary(self, fns: dict, y: np.ndarray, pvec, n: int):
        """``(lohi, extremes)`` of the orbit ``y`` computed from its own unknowns (per-state min
        and max ``(2, n)``, per surface ``[max g, min g]`` or None), or None: the cycle curve
        then integrates the flow from the start point (``summary``/``extent`` of ``fns``)."""
        return None

    def trajectory(self, fns: dict, y: np.ndarray, pvec, n: int) -> np.ndarray:
        """The orbit over one period, ``(steps + 1, n)`` (default: the flow from its start)."""
        import jax.numpy as jnp

        return np.asarray(fns["orbit"](jnp.asarray(self.start_point(y, n)),
                                       self.period(y, n), jnp.asarray(pvec)))

    def relaid(self, problem, fns: dict, y: np.ndarray, pvec, n: int):
        """``(method, origin)`` when the orbit ``y`` needs another layout of the unknowns (a
        collocation mesh whose pieces end at switching-surface crossings), else None; the
        branch then goes on with ``method`` from ``method.carried(self, u, origin, ...)``."""
        return None

    # -- options in files -----------------------------------------------------------------------
    prefix: str = ""

    def to_settings(self) -> dict:
        """The options as branch-file settings, ``{prefix}_{field}``."""
        out = {f"{self.prefix}_{k}": v for k, v in dataclasses.asdict(self).items()}
        out["orbit_method"] = self.name
        return out

    @classmethod
    def from_settings(cls, settings: dict) -> "OrbitMethod":
        """The method recorded in a branch file's settings (unknown keys ignored)."""
        names = {f.name for f in dataclasses.fields(cls)}
        p = f"{cls.prefix}_"
        return cls(**{k[len(p):]: v for k, v in settings.items()
                      if k.startswith(p) and k[len(p):] in names})
