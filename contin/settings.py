"""The continuation engine's options (:class:`Settings`): step sizes, Newton's tolerances, what
ends a branch. Validated when built, so a bad value is an error before any work starts."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .errors import InputError


@dataclass(frozen=True)
class Settings:
    """Options of the continuation engine (validated when built).

    Step sizes are in arclength units of ``u = (state, parameter)``; ``None`` means "derived from
    the distance between the start and the stop value" (``ds = span/200``, ``ds_max = span/25``,
    ``ds_min = 1e-12 span``).
    """

    ds: float | None = None
    ds_min: float | None = None
    ds_max: float | None = None
    max_steps: int = 1000
    newton_tol: float = 1e-10        # Newton stops when |du|_inf <= newton_tol (1 + |u|_inf)
    max_newton_iter: int = 10
    fast_newton_iter: int = 3        # grow the step after a step that took at most this many
    grow: float = 1.4
    shrink: float = 0.5
    max_turn: float = 0.3            # radians: larger turns of the tangent in one step are rejected
    max_jump: float = 1.0            # corrections farther than max_jump * ds are rejected
    locate_tol: float = 1e-13        # relative arclength tolerance for locating special points
    max_locate_iter: int = 80
    detect: bool = True              # locate special points
    direction: int | str | None = None  # 'up'/'down' (+1/-1): initial sense of the parameter; None: towards stop
    x_bound: float = 1e8             # the branch ends (failure) where |x|_inf exceeds this
    span_factor: float = 1.0         # parameter window beyond [start, stop], in units of |stop-start|

    def __post_init__(self):
        for name in ("ds", "ds_min", "ds_max"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise InputError(f"settings: {name} must be a positive number, got {v}")
        if self.max_steps < 1:
            raise InputError(f"settings: max_steps must be >= 1, got {self.max_steps}")
        if not (0 < self.newton_tol < 1e-2):
            raise InputError(f"settings: newton_tol must be in (0, 1e-2), got {self.newton_tol}")
        if self.max_newton_iter < 1:
            raise InputError("settings: max_newton_iter must be >= 1")
        if not (0 < self.shrink < 1) or self.grow < 1:
            raise InputError("settings: need 0 < shrink < 1 <= grow")
        for name in ("max_jump", "max_turn", "locate_tol", "x_bound"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"settings: {name} must be a positive number, got {v}")
        if not (math.isfinite(self.span_factor) and self.span_factor >= 0):
            raise InputError(f"settings: span_factor must be >= 0, got {self.span_factor}")
        if self.fast_newton_iter < 0 or self.max_locate_iter < 1:
            raise InputError("settings: need fast_newton_iter >= 0 and max_locate_iter >= 1")
        if self.direction in ("up", "down"):  # the CLI's words (object.__setattr__: frozen)
            object.__setattr__(self, "direction", 1 if self.direction == "up" else -1)
        if self.direction not in (None, 1, -1):
            raise InputError(f"settings: direction must be 'up', 'down' (+1, -1) or None, got "
                             f"{self.direction!r}")

    def replace(self, **kw) -> "Settings":
        return dataclasses.replace(self, **kw)

    def resolved(self, span: float) -> "Settings":
        span = abs(span) if span and math.isfinite(span) else 1.0
        ds_max = self.ds_max if self.ds_max is not None else span / 25
        ds = self.ds if self.ds is not None else min(span / 200, ds_max)
        ds_min = self.ds_min if self.ds_min is not None else 1e-12 * max(span, 1e-300)
        if not ds_min <= ds <= ds_max:
            raise InputError(f"settings: need --ds-min <= --ds <= --ds-max (ds_min <= ds <= ds_max), "
                             f"got {ds_min}, {ds}, {ds_max}")
        return self.replace(ds=ds, ds_min=ds_min, ds_max=ds_max)
