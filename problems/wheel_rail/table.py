"""``ContactTable``: a wheel-rail contact table against the wheelset lateral displacement, with a
twice-continuously differentiable JAX evaluation (quintic spline).

Columns (SI units): y (m, wheelset lateral displacement, positive to the left), r_L, r_R (rolling
radii, m), delta_L, delta_R (contact angles, rad, wheelset frame, positive towards the track
centre), phi_w (wheelset roll angle, rad, positive = left side up), a_L, a_R (Hertz semi-axes
along the rolling direction, m), b_L, b_R (lateral semi-axes, m), C11_*, C22_*, C23_*, C33_*
(Kalker's dimensionless creep coefficients: f11 = G a b C11, f22 = G a b C22,
f23 = G (ab)^1.5 C23, f33 = G (ab)^2 C33).

Spline: per column a degree-5 interpolating B-spline (``scipy.interpolate.make_interp_spline``,
k = 5, not-a-knot ends; C4 inside the range) converted to piecewise-polynomial coefficients held
as jnp arrays and evaluated with ``jnp.searchsorted`` + Horner, so ``jax.grad``/``jacfwd`` work.
Outside [y_min, y_max] the end polynomials are extrapolated -- keep y inside the table.

Smoothing (``smooth=sigma`` in m): a raw table with a jump (the tread -> flange two-point contact
switch) would make the interpolating quintic ring. With ``smooth`` set, every column is first
replaced by a Gaussian-weighted local *linear* regression (kernel exp(-(y-y_j)^2 / 2 sigma^2),
evaluated at the table's own nodes): jumps become erf-like ramps of width ~2 sigma, linear trends
and the symmetry of a symmetric table are preserved, and the interpolating quintic through the
smoothed samples no longer overshoots once sigma is a few grid steps. ``raw`` keeps the
unsmoothed columns.

The shipped tables are this package's data and their paths live here (:data:`DEFAULT_CSV`,
:data:`WIDE_CSV`); :mod:`.build` computes them. This module reads and evaluates tables only: it
imports nothing of the geometry.
"""

from __future__ import annotations

import csv
import math
import os

import numpy as np

from contin.errors import InputError

COLUMNS = ("y", "r_L", "r_R", "delta_L", "delta_R", "phi_w", "a_L", "a_R", "b_L", "b_R",
           "C11_L", "C11_R", "C22_L", "C22_R", "C23_L", "C23_R", "C33_L", "C33_R")
VALUE_COLUMNS = COLUMNS[1:]
MIN_ROWS = 8

_HERE = os.path.dirname(os.path.abspath(__file__))
#: the shipped table: S1002 on UIC60 1:40, gauge 1435 mm (``geometry.GAUGE``)
DEFAULT_CSV = os.path.join(_HERE, "s1002_uic60.csv")
#: the bogie's table: the gauge widened to ``geometry.WIDE_GAUGE`` (flange contact at 9.1 mm)
WIDE_CSV = os.path.join(_HERE, "s1002_uic60_wide.csv")


def _local_linear_smooth(y, v, sigma):
    """Gaussian-weighted local linear regression of v(y) evaluated at the nodes y."""
    out = np.empty_like(v)
    for i, yi in enumerate(y):
        w = np.exp(-0.5 * ((y - yi) / sigma) ** 2)
        X = np.stack([np.ones_like(y), y - yi], axis=1)
        WX = X * w[:, None]
        coef = np.linalg.solve(X.T @ WX, WX.T @ v)
        out[i] = coef[0]
    return out


class ContactTable:
    """Contact-parameter table vs. wheelset lateral displacement.

    Build with :meth:`from_csv` or :meth:`from_arrays`; evaluate with :meth:`evaluate`.
    ``require_range`` (m): the y column must reach at least -require_range .. +require_range.
    ``smooth`` (m or None): Gaussian local-linear smoothing width (see module docstring).
    """

    def __init__(self, columns, *, require_range=None, smooth=None, source="arrays"):
        self.source = source
        self.raw = self._validate(columns, require_range, source)
        self.smooth = smooth
        y = self.raw["y"]
        if smooth is not None:
            if not (isinstance(smooth, (int, float)) and math.isfinite(smooth) and smooth > 0):
                raise InputError(f"{source}: smooth must be a positive length in m, got {smooth!r}")
            self.data = {"y": y.copy()}
            for k in VALUE_COLUMNS:
                self.data[k] = _local_linear_smooth(y, self.raw[k], float(smooth))
        else:
            self.data = {k: v.copy() for k, v in self.raw.items()}
        self._build_spline()

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _validate(columns, require_range, source):
        if not isinstance(columns, dict):
            raise InputError(f"{source}: expected a dict of columns, got {type(columns).__name__}")
        missing = [c for c in COLUMNS if c not in columns]
        if missing:
            raise InputError(f"{source}: missing column(s) {', '.join(missing)}; a contact table "
                             f"needs the columns {', '.join(COLUMNS)}")
        out = {}
        n = None
        for c in COLUMNS:
            try:
                v = np.asarray(columns[c], dtype=float).reshape(-1)
            except (TypeError, ValueError) as e:
                raise InputError(f"{source}: column {c} is not numeric ({e})") from None
            if n is None:
                n = v.size
            elif v.size != n:
                raise InputError(f"{source}: column {c} has {v.size} rows, column y has {n}")
            bad = np.nonzero(~np.isfinite(v))[0]
            if bad.size:
                raise InputError(f"{source}: column {c}, row {bad[0] + 1}: value {v[bad[0]]} is "
                                 f"not finite (NaN or inf)")
            out[c] = v
        if n < MIN_ROWS:
            raise InputError(f"{source}: only {n} rows; a contact table needs at least "
                             f"{MIN_ROWS} rows for the quintic spline")
        y = out["y"]
        dec = np.nonzero(np.diff(y) <= 0)[0]
        if dec.size:
            i = dec[0]
            raise InputError(f"{source}: column y is not strictly increasing at row {i + 2} "
                             f"(y = {y[i + 1]!r} after {y[i]!r})")
        if require_range is not None:
            r = float(require_range)
            if y[0] > -r or y[-1] < r:
                raise InputError(f"{source}: column y covers [{y[0]:.6g}, {y[-1]:.6g}] m, which "
                                 f"does not cover the required range [-{r:.6g}, {r:.6g}] m")
        return out

    @classmethod
    def from_arrays(cls, columns, *, require_range=None, smooth=None):
        """Table from a dict {column name: 1-D array} in SI units."""
        return cls(columns, require_range=require_range, smooth=smooth, source="arrays")

    @classmethod
    def from_csv(cls, path, *, require_range=None, smooth=None):
        """Table from a CSV file with a header row naming the columns (any order; extra
        columns ignored). Row numbers in error messages count data rows from 1."""
        path = os.fspath(path)
        if not os.path.exists(path):
            raise InputError(f"contact table {path!r} does not exist")
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
        if not rows:
            raise InputError(f"{path}: empty file; expected a header row {','.join(COLUMNS)}")
        header = [h.strip() for h in rows[0]]
        cols = {}
        for j, name in enumerate(header):
            vals = []
            for i, r in enumerate(rows[1:]):
                cell = r[j].strip() if j < len(r) else ""
                try:
                    vals.append(float(cell))
                except ValueError:
                    raise InputError(f"{path}: column {name}, row {i + 1}: {cell!r} is not a "
                                     f"number") from None
            cols[name] = vals
        return cls(cols, require_range=require_range, smooth=smooth, source=path)

    def to_csv(self, path):
        """Write the raw (unsmoothed) columns with a header row, full float64 precision."""
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(COLUMNS)
            for i in range(self.raw["y"].size):
                w.writerow([repr(float(self.raw[c][i])) for c in COLUMNS])

    # ------------------------------------------------------------------ spline
    def _build_spline(self):
        from scipy.interpolate import PPoly, make_interp_spline

        y = self.data["y"]
        coefs = []
        for k in VALUE_COLUMNS:
            pp = PPoly.from_spline(make_interp_spline(y, self.data[k], k=5))
            # drop the zero-length intervals at the repeated end knots
            keep = np.nonzero(np.diff(pp.x) > 0)[0]
            x = pp.x[np.r_[keep, keep[-1] + 1]]
            coefs.append(pp.c[:, keep])
        self._x = x
        self._c = np.stack(coefs)        # (ncol, 6, nint), highest power first
        self._jx = None

    def _jax_arrays(self):
        if self._jx is None:
            import contin  # noqa: F401  (float64)
            import jax
            import jax.numpy as jnp

            with jax.ensure_compile_time_eval():     # concrete even if first called under jit
                self._jx = (jnp.asarray(self._x), jnp.asarray(self._c))
        return self._jx

    @property
    def y_min(self):
        """Smallest tabulated y (m)."""
        return float(self.raw["y"][0])

    @property
    def y_max(self):
        """Largest tabulated y (m)."""
        return float(self.raw["y"][-1])

    def evaluate(self, y):
        """All value columns at lateral displacement ``y`` (m): dict of JAX values (C4 in y)."""
        import jax.numpy as jnp

        x, c = self._jax_arrays()
        y = jnp.asarray(y, dtype=x.dtype)
        i = jnp.clip(jnp.searchsorted(x, y, side="right") - 1, 0, x.shape[0] - 2)
        t = y - x[i]
        ci = c[:, :, i]                  # (ncol, 6, ...)
        v = ci[:, 0]
        for k in range(1, c.shape[1]):
            v = v * t + ci[:, k]
        return {name: v[j] for j, name in enumerate(VALUE_COLUMNS)}

    def evaluate_numpy(self, y):
        """Same as :meth:`evaluate` with numpy (for plotting/tests)."""
        y = np.asarray(y, dtype=float)
        i = np.clip(np.searchsorted(self._x, y, side="right") - 1, 0, self._x.size - 2)
        t = y - self._x[i]
        ci = self._c[:, :, i]
        v = ci[:, 0]
        for k in range(1, self._c.shape[1]):
            v = v * t + ci[:, k]
        return {name: v[j] for j, name in enumerate(VALUE_COLUMNS)}

    def __repr__(self):
        return (f"ContactTable({self.source!r}, rows={self.raw['y'].size}, "
                f"y=[{self.y_min:g}, {self.y_max:g}] m, smooth={self.smooth})")


def default_table(*, smooth=None, require_range=None):
    """The shipped S1002/UIC60 1:40 table (:data:`DEFAULT_CSV`, computed by
    ``python -m contin.problems.wheel_rail --write``)."""
    return ContactTable.from_csv(DEFAULT_CSV, smooth=smooth, require_range=require_range)
