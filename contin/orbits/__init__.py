"""Orbit methods: how periodic orbits become unknowns and residuals (:class:`OrbitMethod`)."""

from .base import OrbitMethod
from .collocation import Collocation
from .registry import METHODS, method_from_settings
from .shooting import Shooting

__all__ = ["Collocation", "METHODS", "OrbitMethod", "Shooting", "method_from_settings"]
