"""Units of a problem's parameters, states and time, for tables, JSON, files and plot axes.

A problem declares ``units={"v": "m/s", "kx": "N/m", "y": "m", "t": "s"}``: parameter and state
names map to unit strings, and the key ``"t"`` is the time unit (periods, ``--t-end``); names
without a unit are dimensionless or undeclared (validation problems may declare none). contin
never converts units: every number is in the units the problem declares (SI for the railway
models), and these strings only label them.
"""

from __future__ import annotations

from typing import Mapping

#: the key of the time unit in a units mapping
TIME = "t"


def check_units(units, names) -> dict:
    """``units`` as a ``{name: str}`` dict whose keys are ``names`` or ``"t"``, else a clear
    error (a typo in a problem file is found when it is loaded, not in a plot label)."""
    from .errors import InputError

    out = {}
    known = set(names) | {TIME}
    for k, v in dict(units or {}).items():
        if k not in known:
            raise InputError(f"Problem: units name {k!r}, which is neither a parameter, a state "
                             f"nor 't' (time); the names are {', '.join(sorted(known))}")
        if not isinstance(v, str):
            raise InputError(f"Problem: the unit of {k!r} must be a string, got {v!r}")
        out[str(k)] = v.strip()
    return out


def unit(units: Mapping[str, str] | None, name: str) -> str:
    """The unit of ``name`` ('' when undeclared or dimensionless)."""
    return (units or {}).get(name, "")


def label(name: str, units: Mapping[str, str] | None) -> str:
    """``"v (m/s)"``: a name with its unit, for table headers and plot axes."""
    u = unit(units, name)
    return f"{name} ({u})" if u else name


def time_label(what: str, units: Mapping[str, str] | None) -> str:
    """``"period (s)"``: a time-valued quantity with the problem's time unit."""
    u = unit(units, TIME)
    return f"{what} ({u})" if u else what


def frequency_unit(units: Mapping[str, str] | None) -> str:
    """``"Hz"`` where time is in seconds, else ``"1/<time unit>"`` (or ``""``)."""
    u = unit(units, TIME)
    return "Hz" if u == "s" else (f"1/{u}" if u else "")
