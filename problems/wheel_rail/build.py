"""Building the contact tables offline: per lateral displacement y, the contact geometry
(:mod:`.geometry`), then the Hertz ellipses (:mod:`.hertz`) and Kalker's coefficients
(:mod:`.kalker`), as the columns of a :class:`~.table.ContactTable`; and the command that
regenerates the shipped tables, ``python -m contin.problems.wheel_rail [--wide] --write``.

It sits above the other modules: it imports them and none of them imports it (only the package
front and the ``python -m`` entry points do), so the geometry never needs the table and the
table never needs the geometry.
"""

from __future__ import annotations

import argparse

import numpy as np

from .geometry import GAUGE, WIDE_GAUGE, contact_geometry, equivalent_conicity, track_gauge
from .hertz import curvature_sums, semi_axes
from .kalker import kalker_coefficients
from .table import DEFAULT_CSV, WIDE_CSV, ContactTable


def default_grid():
    """y from -12 mm to +12 mm in 0.25 mm steps (m)."""
    return np.round(np.arange(-48, 49) * 0.25e-3, 12)


def compute_table(y=None, normal_load=55860.0, nu=0.3, E=2.1e11, gauge=GAUGE):
    """Full contact table (geometry + Hertz + Kalker) as a dict of column arrays (SI units);
    ``gauge``: the track gauge (m)."""
    if y is None:
        y = default_grid()
    with track_gauge(gauge):
        g = contact_geometry(y)
    out = {k: g[k] for k in ("y", "r_L", "r_R", "delta_L", "delta_R", "phi_w")}
    for side in ("L", "R"):
        A, B = curvature_sums(g[f"r_{side}"], g[f"delta_{side}"], g[f"kw_{side}"],
                              g[f"kr_{side}"])
        a, b = semi_axes(A, B, normal_load, E=E, nu=nu)
        c = kalker_coefficients(a / b, nu=nu)
        out[f"a_{side}"], out[f"b_{side}"] = a, b
        for k in ("C11", "C22", "C23", "C33"):
            out[f"{k}_{side}"] = c[k]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description="Regenerate the S1002/UIC60 contact table.")
    p.add_argument("--write", action="store_true", help=f"write {DEFAULT_CSV}")
    p.add_argument("--out", default=None)
    p.add_argument("--gauge", type=float, default=GAUGE, help="track gauge (m)")
    p.add_argument("--wide", action="store_true",
                   help=f"the bogie's table: gauge {WIDE_GAUGE} m, written to {WIDE_CSV}")
    args = p.parse_args(argv)

    gauge = WIDE_GAUGE if args.wide else args.gauge
    args.out = args.out or (WIDE_CSV if args.wide else DEFAULT_CSV)
    tab = ContactTable.from_arrays(compute_table(gauge=gauge))
    if args.write:
        tab.to_csv(args.out)
        print(f"wrote {args.out} ({len(tab.raw['y'])} rows)")
    lam = equivalent_conicity(tab.raw["y"], tab.raw["r_L"] - tab.raw["r_R"], 0.003)
    print(f"equivalent conicity at 3 mm amplitude: {lam:.4f}")


if __name__ == "__main__":
    main()
