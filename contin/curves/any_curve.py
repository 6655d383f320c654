"""``curve(start, param, stop)``: the two-parameter curve of a special point, chosen by its type
(``contin curve FILE:LABEL``): a Hopf point's Hopf curve, a fold's fold curve, a fold of
cycles' LPC curve, and at a GH point the LPC curve born there. The per-type fronts
(``hopf_curve``, ``fold_curve``, ``lpc_curve``) stay, and this one hands over to them."""

from __future__ import annotations

from ..errors import InputError
from .fold import fold_curve
from .hopf import hopf_curve
from .lpc import lpc_curve

#: the front of each start type, and the curve kind it makes
FRONTS = {"H": (hopf_curve, "hopf_curve"), "LP": (fold_curve, "fold_curve"),
          "LPC": (lpc_curve, "lpc_curve"), "GH": (lpc_curve, "lpc_curve")}
#: the curve kind of a file -> its front (for resuming)
BY_KIND = {kind: fn for fn, kind in FRONTS.values()}


def front_for(start_type: str, label: str = ""):
    """The two-parameter front for a start point of type ``start_type``, or a clear error."""
    if start_type not in FRONTS:
        raise InputError(f"{label or start_type}: contin continues H, LP, LPC and GH points in two "
                         f"parameters; points of type {start_type} have no two-parameter curve "
                         "here yet")
    return FRONTS[start_type][0]


def curve(start, param: str, stop: float, settings=None, **options):
    """The two-parameter curve of the special point ``start`` in its own parameter and ``param``
    up to ``stop``, by its type (H: Hopf curve; LP: fold curve; LPC, GH: LPC curve); the options
    are those of that front (``log=``, ``method=``, ``output=``, ``resume=``, ...). With
    ``resume=`` a curve file (``start`` None) goes on as the kind it holds."""
    from ..branch import SpecialPoint

    if start is None:
        resume = options.get("resume")
        kind = getattr(resume, "kind", None)
        if kind is None and isinstance(resume, str):
            from ..branch import read_header

            kind = read_header(resume).get("kind")
        if kind not in BY_KIND:
            raise InputError(f"curve: resume needs a two-parameter curve file "
                             f"({', '.join(BY_KIND)}), not {kind!r}")
        return BY_KIND[kind](None, param, stop, settings, **options)
    if not isinstance(start, SpecialPoint):
        raise InputError(f"curve: start must be a special point (branch.point('H1')), not "
                         f"{type(start).__name__}")
    return front_for(start.type, start.label)(start, param, stop, settings, **options)
