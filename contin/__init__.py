"""contin: numerical continuation and bifurcation analysis on JAX.

Problems are JAX-differentiable vector fields ``f(x, p)``; every derivative comes from autodiff.
JAX runs in float64 whenever contin is imported.

>>> import contin
>>> eq = contin.equilibria("lorenz", "r", stop=30.0)      # doctest: +SKIP
>>> eq.special("H", 1)                                    # doctest: +SKIP
"""

from . import _x64  # noqa: F401  (enables float64 before anything else touches JAX)
from ._x64 import require_x64
from ._problems_path import register as _register_problems

_register_problems()

from ._version import __version__

from .branch import Branch, SpecialPoint, load
from .continuation import Settings
from .curves import (curve, cycles, cycles_from_orbit, equilibria, fold_curve, hopf_curve,
                     lpc_curve)
from .errors import ContinError, InputError, NumericalError
from .export_cache import enable_cache
from .orbits import Collocation, OrbitMethod, Shooting
from .problem import Problem, builtin_problems, load_problem
from .sensitivity import Sensitivity, sensitivity
from .critical_speed import critical_speed
from .design import DesignResult, design
from .status import Status
from .workflows import analyze, hopf_type

__all__ = [
    "Branch", "Collocation", "DesignResult", "critical_speed", "design", "ContinError", "InputError", "NumericalError", "OrbitMethod", "Problem",
    "Sensitivity", "Settings", "Shooting", "SpecialPoint", "Status", "analyze", "builtin_problems", "cycles",
    "cycles_from_orbit", "enable_cache", "equilibria",
    "fold_curve", "hopf_curve", "hopf_type", "lpc_curve", "load", "load_problem", "sensitivity",
    "require_x64",
]
