"""Wheel-rail contact package: Hertz, Kalker, S1002/UIC60 geometry, ContactTable."""

import csv

import numpy as np
import pytest

import contin  # noqa: F401  (float64)
import jax

from contin.errors import InputError
from contin.problems.wheel_rail import (COLUMNS, ContactTable, compute_table, default_table,
                                        equivalent_conicity, kalker_coefficients, semi_axes)
from contin.problems.wheel_rail import kalker
from contin.problems.wheel_rail.table import DEFAULT_CSV

E, NU, N = 2.1e11, 0.3, 55860.0
ESTAR = E / (2 * (1 - NU ** 2))


# ----------------------------------------------------------------------------- Hertz
def test_hertz_circular_closed_form():
    for R in (0.05, 0.3, 0.46):
        A = B = 1 / (2 * R)
        a, b = semi_axes(A, B, N, E=E, nu=NU)
        ref = (3 * N * R / (4 * ESTAR)) ** (1 / 3)       # Johnson eq. (4.22)
        assert a == pytest.approx(ref, rel=1e-12) and b == pytest.approx(ref, rel=1e-12)
    # nearly circular goes through the elliptic branch, continuous with the closed form
    a, b = semi_axes(1.0, 1.0 + 1e-6, N)
    ref = (3 * N * 0.5 / (4 * ESTAR)) ** (1 / 3)
    assert a == pytest.approx(ref, rel=1e-6) and b == pytest.approx(ref, rel=1e-6)


def test_hertz_ellipse_load_scaling_and_ratio():
    A, B = 1.09, 0.25                       # wheel tread on a crown: b (lateral) is the major axis
    a1, b1 = semi_axes(A, B, N)
    a8, b8 = semi_axes(A, B, 8 * N)
    assert a8 / a1 == pytest.approx(2.0, rel=1e-12) and b8 / b1 == pytest.approx(2.0, rel=1e-12)
    assert b1 > a1
    g = a1 / b1
    from scipy.special import ellipe, ellipk
    m = 1 - g * g
    assert (ellipk(m) - ellipe(m)) / (ellipe(m) / g ** 2 - ellipk(m)) == pytest.approx(B / A,
                                                                                       rel=1e-10)
    # Johnson's approximation b/a ~ (A/B)^(-2/3) for moderate ratios (within a few per cent)
    assert g == pytest.approx((B / A) ** (2 / 3), rel=0.05)
    # swapping the curvatures swaps the axes
    a2, b2 = semi_axes(B, A, N)
    assert a2 == pytest.approx(b1, rel=1e-12) and b2 == pytest.approx(a1, rel=1e-12)


# ----------------------------------------------------------------------------- Kalker
def test_kalker_reproduces_table_nodes_at_nu_025():
    c = kalker_coefficients(kalker.AOB_NODES, nu=0.25)
    np.testing.assert_allclose(c["C11"], kalker.C11_TABLE[1], rtol=1e-12)
    np.testing.assert_allclose(c["C22"], kalker.C22_TABLE[1], rtol=1e-12)
    np.testing.assert_allclose(c["C23"], kalker.C23_TABLE[1], rtol=1e-12)
    assert "C33" not in c                     # only tabulated at nu = 0.3
    # spot values of Kalker Table E.3 (references.md): a/b = 0.5 and b/a = 0.5, nu = 0.25
    d = kalker_coefficients(np.array([0.5, 2.0]), nu=0.25)
    np.testing.assert_allclose(d["C11"], [3.62, 5.10], rtol=1e-12)
    np.testing.assert_allclose(d["C23"], [0.929, 2.62], rtol=1e-12)


def test_kalker_nu_03_quadratic_and_c33_nodes():
    c = kalker_coefficients(kalker.AOB_NODES, nu=0.3)
    np.testing.assert_allclose(c["C33"], kalker.C33_NU03, rtol=1e-12)
    w = kalker.nu_weights(0.3)
    np.testing.assert_allclose(c["C11"], w @ kalker.C11_TABLE, rtol=1e-12)
    assert np.all(c["C11"] > kalker.C11_TABLE[1]) and np.all(c["C11"] < kalker.C11_TABLE[2])
    # continuous at the table ends into the asymptotes
    e = kalker_coefficients(np.array([10 * (1 - 1e-9), 10 * (1 + 1e-9)]), nu=0.3)
    assert e["C11"][0] == pytest.approx(e["C11"][1], rel=1e-6)


# ----------------------------------------------------------------------------- geometry
def test_equivalent_conicity_of_a_cone_is_its_slope():
    y = np.linspace(-0.012, 0.012, 97)
    assert equivalent_conicity(y, 2 * y * 0.05, 0.003) == pytest.approx(0.05, rel=1e-6)


def test_equivalent_conicity_s1002_uic60():
    """S1002 / UIC60 (60E1) 1:40, gauge 1435 mm, flange-back 1360 mm, new profiles.

    Reference: equivalent conicity at 3 mm amplitude of new S1002 wheels on new 60E1 rails
    inclined 1:40 at nominal gauge is reported in the range 0.15 ... 0.25 (EN 15302 /
    Polach, 'Characteristic parameters of nonlinear wheel/rail contact geometry', VSD 48 (2010)
    suppl., which shows strongly amplitude-dependent, decreasing conicity for this pair).
    NOTE: the exact published figure could not be retrieved in the session that wrote this
    test; the band (and the decreasing trend from 1 mm to 4 mm) is what is asserted.
    """
    t = default_table()
    dr = t.raw["r_L"] - t.raw["r_R"]
    lam = equivalent_conicity(t.raw["y"], dr, np.array([1e-3, 3e-3, 4e-3]))
    assert 0.15 < lam[1] < 0.25
    assert lam[0] > lam[1] > lam[2]


def test_table_symmetry():
    r = default_table().raw
    rev = slice(None, None, -1)
    np.testing.assert_allclose(r["y"], -r["y"][rev], atol=1e-15)
    for k in ("r", "delta", "a", "b", "C11", "C22", "C23", "C33"):
        np.testing.assert_allclose(r[f"{k}_L"], r[f"{k}_R"][rev], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r["phi_w"], -r["phi_w"][rev], atol=1e-12)
    i = np.argmin(np.abs(r["y"] - 0.003))
    assert r["r_L"][i] > r["r_R"][i] and r["phi_w"][i] > 0
    assert np.all(r["delta_L"] > 0) and np.all(r["delta_R"] > 0)


def test_regenerated_rows_equal_shipped_csv():
    shipped = default_table().raw
    idx = np.array([0, 24, 46, 48, 56, 74, 84, 96])       # -12, -6, -0.5, 0, 2, 6.5, 9, 12 mm
    new = compute_table(y=shipped["y"][idx])
    for k in COLUMNS:
        np.testing.assert_allclose(new[k], shipped[k][idx], rtol=1e-8, atol=1e-12, err_msg=k)


def test_wide_gauge_table_of_the_bogie():
    """The bogie's table (gauge 1440.7 mm) regenerates, and its flange contact starts at the
    seed's flange clearance, 9.1 mm: the contact angle jumps onto the flank (> 1 rad) between
    9.0 and 9.25 mm, not before."""
    from contin.problems.wheel_rail.geometry import WIDE_GAUGE
    from contin.problems.wheel_rail.table import WIDE_CSV

    shipped = ContactTable.from_csv(WIDE_CSV).raw
    idx = np.array([0, 48, 59, 84, 85, 96])              # -12, 0, 2.75, 9, 9.25, 12 mm
    new = compute_table(y=shipped["y"][idx], gauge=WIDE_GAUGE)
    for k in COLUMNS:
        np.testing.assert_allclose(new[k], shipped[k][idx], rtol=1e-8, atol=1e-12, err_msg=k)
    y, d = shipped["y"], shipped["delta_L"]
    first_flank = y[np.argmax(d > 1.0)]
    assert 9.0e-3 < first_flank <= 9.25e-3 + 1e-12


# ----------------------------------------------------------------------------- ContactTable
def _cols(n=12):
    y = np.linspace(-0.013, 0.013, n)
    d = {c: 1.0 + 0.1 * y for c in COLUMNS}
    d["y"] = y
    return d


@pytest.mark.slow
def test_evaluate_reproduces_nodes_and_grad_matches_fd():
    t = default_table()
    i = 60
    v = t.evaluate(t.raw["y"][i])
    for k in ("r_L", "delta_R", "phi_w", "a_L", "C22_R"):
        assert float(v[k]) == pytest.approx(t.raw[k][i], rel=1e-10, abs=1e-14)
    ts = default_table(smooth=5e-4)
    for tab in (t, ts):
        for k in ("r_L", "phi_w", "b_R", "C23_L"):
            f = jax.jit(lambda y, k=k, tab=tab: tab.evaluate(y)[k])
            y0 = 0.00213
            g = float(jax.grad(f)(y0))
            h = 1e-7
            fd = (float(f(y0 + h)) - float(f(y0 - h))) / (2 * h)
            assert g == pytest.approx(fd, rel=1e-5, abs=1e-9)
            g2 = float(jax.grad(jax.grad(f))(y0))
            fd2 = (float(jax.grad(f)(y0 + h)) - float(jax.grad(f)(y0 - h))) / (2 * h)
            assert g2 == pytest.approx(fd2, rel=1e-4, abs=1e-6)


def test_smoothing_keeps_symmetry_and_linear_trends():
    d = _cols(40)
    t = ContactTable.from_arrays(d, smooth=2e-3)
    np.testing.assert_allclose(t.data["r_L"], d["r_L"], rtol=1e-12)
    ts = default_table(smooth=5e-4)
    rev = slice(None, None, -1)
    np.testing.assert_allclose(ts.data["r_L"], ts.data["r_R"][rev], rtol=1e-9)
    assert ts.y_min == pytest.approx(-0.012) and ts.y_max == pytest.approx(0.012)


def test_csv_roundtrip(tmp_path):
    t = ContactTable.from_arrays(_cols())
    p = tmp_path / "t.csv"
    t.to_csv(p)
    u = ContactTable.from_csv(p, require_range=0.0125)
    for k in COLUMNS:
        np.testing.assert_array_equal(u.raw[k], t.raw[k])


@pytest.mark.parametrize("case, match", [
    ("missing", "missing column.*C33_R"),
    ("nan", r"column b_L, row 5.*not finite"),
    ("inf", r"column r_R, row 3.*not finite"),
    ("order", r"column y is not strictly increasing at row 7"),
    ("short", r"only 7 rows"),
    ("range", r"does not cover the required range"),
])
def test_bad_tables_raise_input_error(case, match):
    d = _cols()
    kw = {}
    if case == "missing":
        del d["C33_R"]
    elif case == "nan":
        d["b_L"][4] = np.nan
    elif case == "inf":
        d["r_R"][2] = np.inf
    elif case == "order":
        d["y"][6] = d["y"][5]
    elif case == "short":
        d = {k: v[:7] for k, v in d.items()}
    elif case == "range":
        kw["require_range"] = 0.015
    with pytest.raises(InputError, match=match):
        ContactTable.from_arrays(d, **kw)


def test_bad_csv_cells(tmp_path):
    p = tmp_path / "bad.csv"
    d = _cols()
    with open(p, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for i in range(12):
            w.writerow(["oops" if (i == 3 and c == "delta_L") else d[c][i] for c in COLUMNS])
    with pytest.raises(InputError, match=r"column delta_L, row 4"):
        ContactTable.from_csv(p)
    with pytest.raises(InputError, match="does not exist"):
        ContactTable.from_csv(tmp_path / "none.csv")


def test_shipped_csv_header():
    with open(DEFAULT_CSV) as fh:
        assert next(csv.reader(fh)) == list(COLUMNS)
