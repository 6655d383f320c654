"""The orbit methods contin knows by the name a branch file records (``settings["orbit_method"]``):
a resumed branch, or an LPC curve started from a saved cycle branch, rebuilds its method here.
A new method adds itself to :data:`METHODS`."""

from __future__ import annotations

from ..errors import InputError
from .base import OrbitMethod
from .collocation import Collocation
from .shooting import Shooting

#: name in files -> the method's class
METHODS = {"shooting": Shooting, "collocation": Collocation}


def method_from_settings(settings: dict) -> OrbitMethod:
    """The orbit method a branch file records (files from before methods were objects: shooting)."""
    name = settings.get("orbit_method", "shooting")
    if name not in METHODS:
        raise InputError(f"unknown orbit method {name!r} in the branch file; known: "
                         f"{', '.join(METHODS)}")
    return METHODS[name].from_settings(settings)
