"""Special points declared, not found by if-chains: the singularity matrix and the test functions
that several curves share.

A curve names its scalar test functions (``{"tp": ..., "bp": ...}``) and declares each special
point as a :class:`Singularity`: which test functions change sign there (``vanish``; the first
is located), which must keep their sign in the same step (``keep``), and how a located zero is
confirmed (its normal-form data) — MatCont's singularity matrix (Dhooge, Govaerts, Kuznetsov,
ACM TOMS 29, 2003), one row per special point. :func:`engine_tests` turns the declaration into
the engine's :class:`~contin.continuation.TestFunction` objects.

User events (``events={"V300": g}``) are singularities too: :func:`event_singularities`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..continuation import Point, TestFunction
from ..errors import InputError

#: every special-point type contin computes: user events may not take these names
BUILTIN_TYPES = frozenset({"EP", "LP", "H", "BP", "LPC", "PD", "NS", "BPC", "GR", "GH", "BT",
                           "ZH", "CP", "CPC"})


@dataclass(frozen=True)
class Singularity:
    """One row of the singularity matrix: the special point ``type`` is where every test function
    in ``vanish`` changes sign and none in ``keep`` does. ``confirm(pt)`` returns ``(data,
    converged)`` or ``None`` to reject the zero; ``crossed(p0, p1)`` is a geometric check beside
    the matrix (e.g. a complex pair, not a real one, crossed the axis)."""

    type: str
    vanish: tuple
    keep: tuple = ()
    confirm: Callable | None = None
    crossed: Callable | None = None


def _changed(a: float, b: float) -> bool:
    return a * b < 0 or (b == 0.0 and a != 0.0)


def engine_tests(tests: dict, singularities) -> list:
    """The engine's test functions for these singularities (in their order: ties in arclength
    keep it)."""
    out = []
    for s in singularities:
        unknown = [t for t in (*s.vanish, *s.keep) if t not in tests]
        if unknown:
            raise ValueError(f"singularity {s.type} names unknown test functions {unknown}")
        others, keep = s.vanish[1:], s.keep

        def crossed(p0, p1, s=s, others=others, keep=keep):
            if any(not _changed(tests[t](p0), tests[t](p1)) for t in others):
                return False
            if any(_changed(tests[t](p0), tests[t](p1)) for t in keep):
                return False
            return s.crossed(p0, p1) if s.crossed is not None else True

        out.append(TestFunction(s.type, tests[s.vanish[0]], s.confirm,
                                crossed if (others or keep or s.crossed) else None))
    return out


# -- user events ------------------------------------------------------------------------------

def check_events(events) -> dict:
    """``{name: g}`` checked: callables, names that are not built-in types and do not end in a
    digit (the label is ``NAME`` + k)."""
    from ..expressions import check_event_name

    if events is None:
        return {}
    if not isinstance(events, dict):
        raise InputError(f"events must be a dict {{name: g}}, not {type(events).__name__}")
    for name, g in events.items():
        check_event_name(name, BUILTIN_TYPES)
        if not callable(g):
            raise InputError(f"event {name!r}: g must be callable, not {type(g).__name__}")
    return dict(events)


def event_singularities(events: dict, arguments: Callable,
                        data: Callable | None = None) -> tuple[dict, list]:
    """Test functions and singularities of user events; ``arguments(pt)`` gives ``(a, p)`` for
    ``g(a, p)`` (the state or the cycle's view, and the parameter values by name); ``data(pt)``
    what the curve stores with each of its special points (e.g. a cycle's period). A value that
    is not a finite number is no sign change (``nan``)."""
    tests, sings = {}, []
    for name, g in events.items():
        def value(pt, g=g, name=name):
            a, p = arguments(pt)
            try:
                v = float(g(a, p))
            except (ArithmeticError, ValueError):
                return math.nan
            except Exception as e:  # noqa: BLE001  (a user's function: one clear line)
                raise InputError(f"event {name!r} failed: {type(e).__name__}: {e}") from None
            return v

        def confirm(pt, value=value):
            out = dict(data(pt)) if data is not None else {}
            out["value"] = value(pt)
            return out, True

        key = f"event:{name}"
        tests[key] = value
        sings.append(Singularity(name, (key,), confirm=confirm))
    return tests, sings


# -- shared test-function helpers ---------------------------------------------------------------

def eig_scale(lam) -> float:
    return max(1.0, float(np.max(np.abs(lam)))) if lam.size else 1.0


def complex_mask(z) -> np.ndarray:
    """Eigenvalues (multipliers) that are not real, relative to the spectrum's size."""
    return np.abs(z.imag) > 1e-9 * eig_scale(z) if z.size else z.real > 0


def pair_crossed(lam0, lam1, side) -> bool:
    """Whether a complex eigenvalue (Im > 0) changed the sign of ``side(z)`` between two points:
    each one at the second point is matched to the nearest at the first (small steps)."""
    up0 = lam0[complex_mask(lam0) & (lam0.imag > 0)]
    up1 = lam1[complex_mask(lam1) & (lam1.imag > 0)]
    if up0.size == 0 or up1.size == 0:
        return False
    for z in up1:
        z0 = up0[np.argmin(np.abs(up0 - z))]
        if side(z) * side(z0) <= 0:
            return True
    return False


def sign_product_pairs(z: np.ndarray, cmask: np.ndarray, pair_value) -> float:
    """Sign of ``∏_{i<j} pair_value(z_i, z_j)`` from its real factors (conjugate pairs give
    ``pair_value(z, z̄)``; mixed factors come in conjugate couples and are positive)."""
    sign = 1.0
    for z1 in z[cmask & (z.imag > 0)]:
        sign *= 1.0 if pair_value(z1, np.conj(z1)).real >= 0 else -1.0
    real = z[~cmask].real
    for i in range(real.size):
        for j in range(i + 1, real.size):
            sign *= 1.0 if pair_value(real[i], real[j]) >= 0 else -1.0
    return sign


class BorderedDeterminant:
    """The branch-point test function ``det [F_u; tᵀ]`` with each row scaled to unit length, the
    scales frozen at the first point (a smooth multiple of the determinant along the branch; it
    changes sign at a simple branch point, not at a fold, because ``t`` turns continuously)."""

    def __init__(self, floor: float = 1e-8):
        self.floor = floor
        self.scale = None

    def _scales(self, J) -> np.ndarray:
        if self.scale is None:
            r = np.linalg.norm(J, axis=1)
            top = float(np.max(r)) if r.size else 0.0
            floor = max(self.floor * top, 1e-300)
            self.scale = np.append(np.where(r > floor, r, max(top, 1.0)), 1.0)
        return self.scale

    def value(self, pt: Point) -> float:
        M = np.vstack([pt.J, pt.t[None, :]]) / self._scales(pt.J)[:, None]
        sign, logdet = np.linalg.slogdet(M)
        return float(sign * math.exp(logdet)) if math.isfinite(logdet) else 0.0

    def smallest(self, pt: Point) -> float:
        """The smallest singular value of the scaled ``F_u`` relative to the largest (zero at a
        branch point): the confirmation."""
        s = np.linalg.svd(pt.J / self._scales(pt.J)[:-1, None], compute_uv=False)
        return float(s[-1] / max(s[0], 1.0))
