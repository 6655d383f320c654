"""Wheel-rail contact for the railway models: S1002 wheel on UIC60 rail (1:40, 1435 mm gauge).

Offline (numpy/scipy): profiles, contact-point search, Hertz ellipses, Kalker coefficients, the
precomputed table ``s1002_uic60.csv``. Online (JAX): :class:`ContactTable` ``.evaluate(y)``,
twice continuously differentiable in the lateral displacement. See docs/wheel-rail-contact.md.

Modules, each importing only those before it: ``profiles`` (the S1002 and UIC60 curves),
``geometry`` (contact-point search), ``hertz``, ``kalker``, ``creep`` (contact mechanics),
``table`` (``ContactTable`` and the shipped CSV files), ``build`` (geometry + Hertz + Kalker into
a table; the regeneration command).
"""

from .build import compute_table
from .geometry import contact_geometry, equivalent_conicity, solve_wheelset
from .hertz import curvature_sums, ellipse_ratio, semi_axes
from .kalker import kalker_coefficients
from .profiles import s1002, uic60_point
from .table import COLUMNS, ContactTable, default_table

__all__ = [
    "COLUMNS", "ContactTable", "compute_table", "contact_geometry", "curvature_sums",
    "default_table", "ellipse_ratio", "equivalent_conicity", "kalker_coefficients", "s1002",
    "semi_axes", "solve_wheelset", "uic60_point",
]
