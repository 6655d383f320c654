"""The :class:`Curve` protocol every continued curve implements, and the front door that checks a
request once (:func:`checked_request`).

The engine (:func:`contin.continuation.run`) asks a curve for exactly what is declared here: the
index of the continued coordinate in ``u``, its name, how many leading components of ``u`` are
states, ``describe`` (host-side data per point), its monitored test functions and special points
(:mod:`contin.curves.detect`), and three hooks with defaults — ``accept`` (after each accepted
step: e.g. a new phase condition), ``check`` (an ending the engine cannot see: ``(Status,
message)`` or None) and ``shown`` (the continued coordinate as the user reads it, e.g. undoing a
log10 scale). No ``hasattr`` probing: a curve that forgets ``describe`` fails when it is built.

A request (problem, parameter, stop, parameter overrides, settings) is resolved and checked once,
at the front door, into a :class:`Request`; the curves receive it and never re-validate.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import ClassVar

from ..continuation import Point, Settings
from ..errors import InputError
from .detect import engine_tests


class Curve(abc.ABC):
    """A curve ``F(u) = 0`` for the engine: subclasses set ``problem``, ``param_name``,
    ``param_index``, ``n_state``, ``args`` (traced arguments of the corrector) and ``fns``
    (compiled functions, ``fns["correct"]`` the corrector), and implement :meth:`describe`."""

    #: the branch kind it produces (``"equilibria"``, ``"cycles"``, ``"hopf_curve"``, ...)
    kind: ClassVar[str] = ""

    param_name: str
    param_index: int
    n_state: int

    @abc.abstractmethod
    def describe(self, pt: Point) -> dict:
        """Host-side data of a converged point (eigenvalues, multipliers, stability, ...)."""

    def monitored(self) -> dict:
        """The named scalar test functions the engine monitors for sign changes,
        ``{name: value(pt)}`` (not ``tests``: a name pytest would take for a test)."""
        return {}

    def singularities(self) -> tuple:
        """The special points, declared (:class:`~contin.curves.detect.Singularity`)."""
        return ()

    @property
    def test_functions(self) -> list:
        """The engine's test functions: built once from :meth:`monitored` and
        :meth:`singularities`."""
        if getattr(self, "_engine_tests", None) is None:
            self._engine_tests = engine_tests(self.monitored(), self.singularities())
        return self._engine_tests

    def accept(self, pt: Point) -> None:
        """Called after every accepted step (default: nothing)."""

    def check(self, pt: Point):
        """An ending the engine cannot see, ``(status, message)``, or None (default)."""
        return None

    def shown(self, value: float) -> float:
        """The continued coordinate as the user reads it (default: itself)."""
        return value


@dataclass(frozen=True)
class Request:
    """A checked request: the problem with every parameter value applied, the continued
    parameter and its index, the stop value, the start value and the settings."""

    problem: object
    param: str
    k: int
    stop: float
    start_value: float
    settings: Settings


def coerce_settings(settings) -> Settings:
    """``None``, a dict of fields or a :class:`Settings`."""
    if settings is None:
        return Settings()
    if isinstance(settings, dict):
        return Settings(**settings)
    if not isinstance(settings, Settings):
        raise InputError(f"settings must be a contin.Settings or a dict, not "
                         f"{type(settings).__name__}")
    return settings


def finite_number(value, what: str) -> float:
    """``value`` as a finite float, else one clear line naming ``what``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{what} must be finite, got {v}")
    return v


def checked_request(problem, param: str, stop, *, at: dict | None = None,
                    params: dict | None = None, settings=None,
                    allow_same: bool = False) -> Request:
    """Resolve and check a continuation request once: the problem (a :class:`Problem`, path,
    ``module:attr`` or built-in name), ``param`` one of its parameters, ``at`` the parameter
    values of a start point (names the problem lacks are refused), ``params`` the user's
    overrides (applied last), a finite ``stop`` inside the parameter's domain and different from
    the start value (unless ``allow_same``)."""
    from ..problem import load_problem

    problem = load_problem(problem)
    problem.check_param(param)
    values = {}
    if at:
        values.update({k: v for k, v in at.items() if k in problem.params})
    if params:
        for k in params:
            problem.check_param(k)
        values.update(params)
    if values:
        problem = problem.with_params(**values)
    stop = finite_number(stop, "stop value")
    problem.check_value(param, stop, "the stop value")
    start_value = float(problem.params[param])
    if stop == start_value and not allow_same:
        raise InputError(f"the stop value {param}={stop:g} equals the start value; give another")
    return Request(problem, param, problem.param_names.index(param), stop, start_value,
                   coerce_settings(settings))
