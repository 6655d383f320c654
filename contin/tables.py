"""A branch as a table: the special points (or every point) in named columns with units.

MatCont prints a table of special points, BifurcationKit shows a branch as a table; contin does
both from one list of columns, so that the CLI, ``--columns`` and Python agree:

* ``label``, ``type``, ``stable``;
* every parameter that varies along the branch (both, on a two-parameter curve), in its units;
* a state's value by its name (``y``), its amplitude ``amplitude:NAME`` (cycles: max |x| over
  the orbit), ``period`` and ``frequency`` (cycles: 1/period in Hz when time is in s);
* ``multipliers`` (cycles): the moduli of the leading Floquet multipliers, the trivial one left
  out — raw complex multipliers are in ``--json`` and the file;
* the special points' data (``omega``, ``frequency_hz``, ``l1``, ``re_c1``, ``hopf_type``, ``a``,
  ``l2``, ``theta``, ``surface``, ...).

:func:`columns` lists the names a branch has; :func:`table` gives headers and rows.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError
from .units import frequency_unit, label, time_label, unit

#: data keys shown in their own column where any special point has them (in this order)
DATA_COLUMNS = ("omega", "frequency_hz", "l1", "re_c1", "hopf_type", "a", "l2", "theta",
                "surface")
def _multipliers(branch, sp, i):
    """The point's Floquet multipliers (complex), from the special point's data or the array."""
    if sp is not None and "multipliers" in sp.data:
        return np.array([complex(re, im) for re, im in sp.data["multipliers"]])
    mu = branch.arrays.get("multipliers")
    if mu is None:
        return None
    mu = np.asarray(mu[i])
    return mu[np.isfinite(mu)]


def leading_moduli(mu, k: int = 2) -> list[float]:
    """The ``k`` largest |μ| with the trivial multiplier (the one nearest 1) left out."""
    if mu is None or len(mu) == 0:
        return []
    mu = np.asarray(mu, dtype=complex)
    rest = np.delete(mu, int(np.argmin(np.abs(mu - 1.0))))
    return sorted((float(v) for v in np.abs(rest)), reverse=True)[:k]


def _params(branch) -> list[str]:
    return list(branch.varying) if len(branch.varying) > 1 else [branch.param]


def _param_value(branch, name, sp, i):
    if sp is not None and name in sp.params:
        return float(sp.params[name])
    pv = branch.arrays.get("param_values")
    if pv is not None and pv.ndim == 2 and name in branch.varying:
        return float(pv[i, branch.varying.index(name)])
    return float(branch.values[i])


def default_columns(branch) -> list[str]:
    """What a table of this kind of branch shows unless ``--columns`` says otherwise."""
    cols = ["label"] + _params(branch)
    present = {k for sp in branch.special_points for k in sp.data}
    if branch.kind == "cycles":
        first = branch.state_names[0] if branch.state_names else "x0"
        cols += ["period", "frequency", f"amplitude:{first}", "multipliers", "stable"]
        # the start's Hopf data (omega, type) belong to the equilibrium branch's table
        return cols + [k for k in ("theta", "surface") if k in present]
    if branch.kind == "equilibria":
        cols += ["stable"]
    else:  # a two-parameter curve: its per-point coefficients (l1 along a Hopf curve)
        cols += [k for k in ("omega", "l1") if k in branch.arrays]
    return cols + [k for k in DATA_COLUMNS if k in present and k not in cols]


def possible_columns(kind: str, varying, state_names) -> list[str]:
    """Every column a branch of this kind can show (known before the run, so that a wrong
    ``--columns`` is refused before any work)."""
    varying = list(varying)
    cols = ["label", "type", "stable"] + varying + list(state_names)
    if kind == "cycles":
        cols += ["period", "frequency", "multipliers"] + [f"amplitude:{s}" for s in state_names]
    cols += [k for k in DATA_COLUMNS if k not in cols]
    return cols


def columns(branch) -> list[str]:
    """Every column name this branch can show (``--columns`` takes a comma list of them)."""
    return possible_columns(branch.kind, _params(branch), branch.state_names)


def check_columns(branch_or_kind, names, varying=None, state_names=None) -> list[str]:
    """``names`` (a list or a comma-separated string) checked against the possible columns of
    a branch (or of a kind, with its ``varying`` parameters and ``state_names``); ``None``
    gives the branch's :func:`default_columns`."""
    if isinstance(branch_or_kind, str):
        kind, known = branch_or_kind, possible_columns(branch_or_kind, varying, state_names)
    else:
        if names is None:
            return default_columns(branch_or_kind)
        kind, known = branch_or_kind.kind, columns(branch_or_kind)
    if names is None:
        return []
    if isinstance(names, str):
        names = [s.strip() for s in names.split(",") if s.strip()]
    if not names:
        raise InputError("--columns: give at least one column name")
    low = {c.lower(): c for c in known}
    out = []
    for n in names:
        if n.lower() not in low:
            raise InputError(f"--columns: no column {n!r} for a {kind} branch; choose "
                             f"from {', '.join(known)}")
        out.append(low[n.lower()])
    return out


def header(branch, name: str) -> str:
    """A column's header with its unit: ``v (m/s)``, ``period (s)``, ``amplitude y (m)``."""
    u = branch.units
    if name == "period":
        return time_label("period", u)
    if name == "frequency" or name == "frequency_hz":
        fu = frequency_unit(u) or "1/time"
        return f"frequency ({fu})"
    if name == "omega":
        tu = unit(u, "t")
        return f"ω (rad/{tu})" if tu else "ω (rad/time)"
    if name == "multipliers":
        return "|μ| leading"
    if name.startswith("amplitude:"):
        s = name.split(":", 1)[1]
        return f"amplitude {label(s, u)}"
    return label(name, u)


def value(branch, name: str, i: int, sp=None):
    """The value of column ``name`` at point ``i`` (``sp``: the special point there, if any)."""
    if name == "label":
        return sp.label if sp is not None else ""
    if name == "type":
        return sp.type if sp is not None else ""
    if name == "stable":
        st = branch.arrays.get("stable")
        return None if st is None else bool(st[i])
    if name in _params(branch) or name == branch.param:
        return _param_value(branch, name, sp, i)
    if name in branch.state_names:
        x = sp.x if sp is not None else branch.x[i]
        return float(x[branch.state_names.index(name)])
    if name in ("period", "frequency"):
        per = branch.arrays.get("period")
        T = (sp.data.get("period") if sp is not None else None)
        if T is None and per is not None:
            T = float(per[i])
        if T is None:
            return None
        return float(T) if name == "period" else 1.0 / float(T)
    if name.startswith("amplitude:"):
        amp = branch.arrays.get("amplitude")
        s = name.split(":", 1)[1]
        return None if amp is None else float(amp[i][branch.state_names.index(s)])
    if name == "multipliers":
        return leading_moduli(_multipliers(branch, sp, i))
    if sp is not None and name in sp.data:
        return sp.data[name]
    arr = branch.arrays.get(name)  # a per-point coefficient (l1, omega along a curve)
    if arr is not None and arr.ndim == 1 and len(arr) == len(branch):
        return arr[i].item()
    return None


def fmt(v) -> str:
    """A cell: numbers to 7 significant digits, lists joined, missing as an en dash."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (list, tuple)):
        return ", ".join(f"{x:.4g}" if isinstance(x, float) else fmt(x) for x in v) or "–"
    if isinstance(v, (float, np.floating)):
        return "nan" if not math.isfinite(v) else f"{float(v):.7g}"
    return str(v)


def table(branch, names=None, points: str = "special"):
    """``(headers, rows)``: one row per special point (``points="special"``) or per point
    (``"all"``) in the columns ``names`` (default :func:`default_columns`); raw values."""
    cols = check_columns(branch, names)
    if points == "special":
        idx = [(sp.index, sp) for sp in branch.special_points]
    elif points == "all":
        by = {}
        for sp in branch.special_points:
            by.setdefault(sp.index, sp)
        idx = [(i, by.get(i)) for i in range(len(branch))]
    else:
        raise InputError(f"points must be 'special' or 'all', got {points!r}")
    rows = [[value(branch, c, i, sp) for c in cols] for i, sp in idx]
    return [header(branch, c) for c in cols], rows


def notes(branch) -> list[str]:
    """One line per end point: why the branch started or ended there."""
    return [f"{sp.label}: {sp.data['reason']}" for sp in branch.special_points
            if sp.type == "EP" and sp.data.get("reason")]
