"""Curves continued by the engine, one file each on one :class:`~contin.curves.base.Curve`
protocol: equilibria, cycles, and the two-parameter curves of Hopf points, folds and folds of
cycles on one driver (:mod:`~contin.curves.two_parameter`), and ``curve``, which picks among
them by the start point's type."""

from .any_curve import curve
from .cycle_start import cycles, cycles_from_orbit
from .equilibrium import equilibria
from .fold import fold_curve
from .hopf import hopf_curve
from .lpc import lpc_curve

__all__ = ["curve", "cycles", "cycles_from_orbit", "equilibria", "fold_curve", "hopf_curve", "lpc_curve"]
