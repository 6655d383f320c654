"""Orbit methods: how periodic orbits become unknowns and residuals (:class:`OrbitMethod`)."""

from .base import OrbitMethod, method_from_settings
from .shooting import Shooting

__all__ = ["OrbitMethod", "Shooting", "method_from_settings"]
