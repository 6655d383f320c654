"""Parameter planes: two-parameter curves (Hopf, fold, fold of cycles) as lines with their
codim-2 points labelled, and the special points of one-parameter branches at their parameter
values (:func:`plot_curves`); the same drawn over a scan's maps (:func:`overlay`, used by
:mod:`contin.plot_scan`).  Shared style and helpers: :mod:`contin.plot_common`.
"""

from __future__ import annotations

import os

import numpy as np

from .errors import InputError
from .plot_common import (MARKERS, TEXT_COLORS, TYPE_NAMES, branch_name, file_name, pyplot,
                          save_and_close, tidy, type_label, units_of)
from .units import label as unit_label

CURVE_COLORS = {"hopf_curve": "tab:red", "fold_curve": "tab:blue", "lpc_curve": "tab:purple"}
CURVE_NAMES = {"hopf_curve": "Hopf (linear critical speed)", "fold_curve": "fold of equilibria",
               "lpc_curve": "fold of cycles (nonlinear critical speed)"}
SHORT_CURVE_NAMES = {"hopf_curve": "Hopf curve", "fold_curve": "fold curve",
                     "lpc_curve": "fold of cycles"}


def plane_axes(branches, x: str | None = None, y: str | None = None) -> tuple:
    """The parameters ``(x, y)`` of a parameter plane: by default the first two-parameter
    curve's ``(p2, p1)`` (the continued parameter across); else the one-parameter branches'
    continued parameter and ``y``.  Every curve must vary both: a clear error names the one
    that does not."""
    curves = [b for b in branches if b.kind.endswith("_curve")]
    if curves:
        p1, p2 = curves[0].varying[:2]
        if x is None and y is None:
            x, y = p2, p1
        elif x is None:
            x = p1 if y == p2 else p2
        elif y is None:
            y = p2 if x == p1 else p1
    else:
        if y is None:
            raise InputError("a parameter plane needs --y NAME (or a two-parameter curve)")
        x = x or branches[0].param
    if x == y:
        raise InputError(f"--x and --y must be two different parameters, got {x} twice")
    for b in curves:
        if not {x, y} <= set(b.varying):
            raise InputError(f"{file_name(b)} holds a curve in ({', '.join(b.varying)}), not in "
                             f"({x}, {y}): plot curves of the same two parameters together")
    return x, y


def _curve_columns(b, x, y):
    P = np.asarray(b.param_values)
    return P[:, list(b.varying).index(x)], P[:, list(b.varying).index(y)]


def draw_curves(ax, curves, x: str, y: str, seen: set, named: bool = True,
                short: bool = False) -> None:
    """Two-parameter curves as lines in the ``(x, y)`` plane, their codim-2 points labelled;
    one legend entry per kind (per file with ``named``; ``short`` names for a map's legend)."""
    for b in curves:
        X, Y = _curve_columns(b, x, y)
        color = CURVE_COLORS.get(b.kind, "k")
        lab = (SHORT_CURVE_NAMES if short else CURVE_NAMES).get(b.kind, b.kind)
        key = (b.kind, branch_name(b)) if named else b.kind
        text = (f"{os.path.basename(b.file)}: {lab}" if named and getattr(b, "file", None)
                else lab)
        ax.plot(X, Y, color=color, lw=2, label=text if key not in seen else None)
        seen.add(key)
        for sp in b.special_points:
            if sp.type == "EP":
                continue
            marker, mc = MARKERS.get(sp.type, ("o", "k"))
            ax.plot(X[sp.index], Y[sp.index], marker=marker, color=mc, ms=8, ls="none",
                    label=type_label(sp.type) if sp.type not in seen else None, zorder=4)
            seen.add(sp.type)
            ax.annotate(sp.label, (X[sp.index], Y[sp.index]), textcoords="offset points",
                        xytext=(6, 6), fontsize=9, color=TEXT_COLORS.get(mc, mc), zorder=5)


def draw_points(ax, branches, x: str, y: str, seen: set) -> None:
    """The special points (not the end points) of one-parameter branches as labelled markers
    at their ``(x, y)`` parameter values (a point records every parameter)."""
    for b in branches:
        for sp in b.special_points:
            if sp.type == "EP":
                continue
            missing = [p for p in (x, y) if p not in sp.params]
            if missing:
                raise InputError(f"{file_name(b)}: {sp.label} records no value of "
                                 f"{', '.join(missing)}")
            px, py = float(sp.params[x]), float(sp.params[y])
            marker, mc = MARKERS.get(sp.type, ("o", "k"))
            ax.plot(px, py, marker=marker, color=mc, ms=9, ls="none", mec="k", mew=0.8,
                    label=type_label(sp.type) if sp.type not in seen else None, zorder=6)
            seen.add(sp.type)
            ax.annotate(sp.label, (px, py), textcoords="offset points", xytext=(6, 6),
                        fontsize=9, color="k", zorder=7,
                        bbox=dict(boxstyle="round,pad=0.15", fc="w", ec="none", alpha=0.7))


def overlay(ax, branches, x: str, y: str, legend: bool = True, **legend_kw) -> None:
    """Two-parameter curves in ``(x, y)`` as lines and the special points of one-parameter
    branches as labelled markers, on an existing map (``contin plot scan.h5 eq.h5 hc.h5``)."""
    curves = [b for b in branches if b.kind.endswith("_curve")]
    ones = [b for b in branches if not b.kind.endswith("_curve")]
    if curves:
        plane_axes(curves, x, y)  # every curve in (x, y), else one clear error
    h0 = len(ax.get_legend_handles_labels()[0])
    seen: set = set()
    draw_curves(ax, curves, x, y, seen, short=True)
    draw_points(ax, ones, x, y, seen)
    if legend:
        h, lab = ax.get_legend_handles_labels()
        if len(h) > h0:
            ax.legend(h[h0:], lab[h0:], **legend_kw)


def plot_curves(branches, path: str | None = None, title: str | None = None, *,
                x: str | None = None, y: str | None = None):
    """Two-parameter curves in a parameter plane (default: the second parameter across), codim-2
    points labelled, and the special points of any one-parameter branches given at their
    parameter values; with a Hopf curve, l1 along it with the subcritical stretches shaded."""
    plt = pyplot()
    if not isinstance(branches, (list, tuple)):
        branches = [branches]
    curves = [b for b in branches if b.kind.endswith("_curve")]
    ones = [b for b in branches if not b.kind.endswith("_curve")]
    x, y = plane_axes(branches, x, y)
    units = units_of(branches)
    hopf = [b for b in curves if b.kind == "hopf_curve"]
    fig, axes = plt.subplots(2 if hopf else 1, 1, figsize=(8, 7.5 if hopf else 4.8),
                             sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [3, 2]} if hopf else None)
    axes = axes[:, 0]
    ax = axes[0]
    seen: set = set()
    draw_curves(ax, curves, x, y, seen)
    draw_points(ax, ones, x, y, seen)
    # where a Hopf curve ends at a limit of its continued parameter (no Hopf beyond it)
    for b in curves:
        ep = b.special_points[-1] if b.special_points else None
        if ep is None or "limit" not in ep.data:
            continue
        lim = ep.data["limit"]
        across = b.param == x
        (ax.axvline if across else ax.axhline)(lim, color="0.4", ls=":", lw=1)
        ax.annotate(f"no Hopf beyond {b.param} = {lim:.5g}",
                    (lim, 0.4) if across else (0.4, lim),
                    xycoords=("data", "axes fraction") if across else ("axes fraction", "data"),
                    textcoords="offset points", xytext=(-4, 0) if across else (0, 4),
                    ha="right" if across else "center", va="center" if across else "bottom",
                    fontsize=8, rotation=90 if across else 0)
    limited = [b for b in curves if b.special_points and "limit" in b.special_points[-1].data]
    if limited:
        # the Hopf curve runs off to infinity at the limit: keep the finite part readable
        p1 = limited[0].varying[0]
        cols = [np.asarray(b.param_values)[:, list(b.varying).index(p1)] for b in curves]
        finite = np.concatenate([c for c, b in zip(cols, curves) if b.kind != "hopf_curve"]
                                + [c[:1] for c, b in zip(cols, curves) if b.kind == "hopf_curve"])
        lo_, hi_ = np.nanmin(np.concatenate(cols)), np.nanmax(finite)
        (ax.set_ylim if p1 == y else ax.set_xlim)(lo_ / 1.5 if lo_ > 0 else lo_, 3 * hi_)
    logs = set()
    for b in curves:
        if b.settings.get("log"):
            logs.add(b.param)
        if b.settings.get("log1"):
            logs.add(b.varying[0])
    if x in logs:
        ax.set_xscale("log")
    if y in logs:
        ax.set_yscale("log")
    ax.set_ylabel(unit_label(y, units))
    ax.margins(x=0.04, y=0.08)
    h, lab = ax.get_legend_handles_labels()
    if h:  # the curves first, then the point types
        order = sorted(range(len(lab)), key=lambda k: lab[k].split(" (")[0] in TYPE_NAMES)
        ax.legend([h[k] for k in order], [lab[k] for k in order], fontsize=8, loc="best")
    ax.grid(alpha=0.3, which="both")
    b0 = branches[0]
    ax.set_title(title or f"{b0.problem_name}: curves in ({x}, {y})")
    if hopf:
        ax2 = axes[1]
        for b in hopf:
            X, _ = _curve_columns(b, x, y)
            l1 = np.asarray(b.l1)
            ax2.plot(X, l1, color="tab:red", lw=1.8)
            ax2.fill_between(X, 0, l1, where=l1 > 0, color="tab:red", alpha=0.15,
                             label="subcritical (l1 > 0)" if b is hopf[0] else None)
            ax2.fill_between(X, 0, l1, where=l1 < 0, color="tab:green", alpha=0.15,
                             label="supercritical (l1 < 0)" if b is hopf[0] else None)
            for sp in b.special("GH"):
                ax2.plot(X[sp.index], 0.0, "P", color="tab:cyan", ms=9)
                ax2.annotate(sp.label, (X[sp.index], 0.0), textcoords="offset points",
                             xytext=(6, 6), fontsize=9)
        ax2.axhline(0, color="0.5", lw=0.8)
        ax2.set_ylabel("l1 along the Hopf curve")
        ax2.set_yscale("symlog", linthresh=1e-2)
        ax2.legend(fontsize=8)
        ax2.grid(alpha=0.3, which="both")
    axes[-1].set_xlabel(unit_label(x, units))
    tidy(*axes[:1])
    fig.tight_layout()
    save_and_close(fig, path, dpi=120)
    return fig
