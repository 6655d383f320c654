"""Bifurcation diagrams of branches: stable thick and solid, unstable thin and dashed, special
points marked (one colour and legend entry per type) and labelled, axes labelled with the units
the files declare (:mod:`contin.units`).

Figures: :func:`plot_branch` (one-parameter diagrams of equilibria and cycles, several files
overlaid), :func:`plot_curves` (two-parameter curves, and special points of one-parameter
branches, in a parameter plane), :func:`plot_multipliers` (Floquet multipliers or eigenvalues
at a special point), :func:`plot_phase` (orbits of a cycle branch in a state plane).
"""

from __future__ import annotations

import os

import numpy as np

from .errors import InputError
from .units import label as unit_label
from .units import time_label, unit

MARKERS = {"H": ("o", "tab:red"), "LP": ("s", "tab:blue"), "BP": ("D", "tab:green"),
           "EP": ("x", "0.3"), "LPC": ("s", "tab:purple"), "PD": ("^", "tab:orange"),
           "NS": ("v", "tab:brown"), "BPC": ("D", "tab:olive"), "GR": ("*", "tab:pink"),
           "GH": ("P", "tab:cyan"), "BT": ("X", "k"), "ZH": ("h", "k"), "CP": ("p", "k")}
#: annotation text in a darker shade where a marker colour is pale on white
TEXT_COLORS = {"tab:cyan": "darkcyan", "tab:pink": "mediumvioletred", "tab:olive": "olive",
               "tab:orange": "chocolate", "0.3": "0.2"}
#: what a special point type is, for legends
TYPE_NAMES = {"H": "Hopf", "LP": "fold", "BP": "branch point", "EP": "end point",
              "LPC": "fold of cycles", "PD": "period doubling", "NS": "Neimark-Sacker",
              "BPC": "branch point of cycles", "GR": "grazing", "GH": "generalised Hopf",
              "BT": "Bogdanov-Takens", "ZH": "zero-Hopf", "CP": "cusp"}
#: one colour per branch, in the order of the files
BRANCH_COLORS = ["k", "tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown",
                 "tab:olive", "tab:cyan"]
#: the vertical measures of a one-parameter diagram (``contin plot --measure``)
MEASURES = ("value", "amplitude", "norm")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path, dpi=130):
    """Write the figure atomically (contin.plot_scan.save_figure) and close it."""
    if path:
        from .plot_scan import save_figure

        save_figure(fig, path, dpi=dpi)
        _pyplot().close(fig)


def _segments(stable):
    """Index ranges ``[i0, i1]`` of constant stability. A segment starts at the last point of the
    previous one, so the piece between a bifurcation point and the next point gets the new style."""
    segs, i0 = [], 0
    for i in range(1, len(stable)):
        if stable[i] != stable[i - 1]:
            segs.append((i0, i - 1, bool(stable[i - 1])))
            i0 = i - 1
    segs.append((i0, len(stable) - 1, bool(stable[-1])))
    return segs


def _draw(ax, xs, ys, stable, color, label=None):
    for i0, i1, st in _segments(stable):
        ax.plot(xs[i0:i1 + 1], ys[i0:i1 + 1], color=color,
                lw=2.2 if st else 1.0, ls="-" if st else "--",
                label=label if (label and i0 == 0) else None)


def _mark(ax, branch, ys, seen, xs=None, annotate=True):
    """Special points of ``branch`` at ``(xs, ys)[index]`` (default xs: its values), one
    legend entry per type (``seen`` holds the types already in the legend)."""
    xs = branch.values if xs is None else xs
    for sp in branch.special_points:
        marker, color = MARKERS.get(sp.type, ("o", "k"))
        lab = _type_label(sp.type) if sp.type not in seen else None
        seen.add(sp.type)
        ax.plot(xs[sp.index], ys[sp.index], marker=marker, color=color, ms=7, ls="none",
                label=lab, mfc="none" if sp.type == "EP" else color, zorder=4)
        if annotate and sp.type != "EP":
            ax.annotate(sp.label, (xs[sp.index], ys[sp.index]), textcoords="offset points",
                        xytext=(5, 6), fontsize=9, color=TEXT_COLORS.get(color, color),
                        zorder=5)


def _type_label(t: str) -> str:
    return f"{t} ({TYPE_NAMES[t]})" if t in TYPE_NAMES else t


def branch_name(b) -> str:
    """The legend name of a branch: its file's name and kind (``eq.h5: equilibria``)."""
    kind = b.kind.replace("_", " ")
    return f"{os.path.basename(b.file)}: {kind}" if getattr(b, "file", None) else kind


def _fname(b) -> str:
    """The file a branch was read from (its kind for one made in Python)."""
    return (os.path.basename(b.file) if getattr(b, "file", None)
            else f"the {b.kind.replace('_', ' ')} branch")


def _names(b) -> tuple:
    return tuple(b.state_names) or tuple(f"x{i}" for i in range(np.shape(b.x)[1]))


def units_of(branches) -> dict:
    """The units the branches declare, merged (the first file wins)."""
    out: dict = {}
    for b in branches:
        for k, v in (getattr(b, "units", None) or {}).items():
            out.setdefault(k, v)
    return out


def _state_index(b0, state):
    if isinstance(state, str):
        names = _names(b0)
        if state not in names:
            raise InputError(f"--state {state!r}: unknown state of {b0.problem_name or 'the branch'}; "
                             f"its states are {', '.join(names)}")
        return names.index(state)
    if state is None:
        return _pick_state(b0)
    return int(state)


def _pick_state(branch) -> int:
    spread = np.ptp(branch.x, axis=0)
    return int(np.argmax(spread)) if np.any(spread > 0) else 0


def default_state(branches) -> int:
    """The state a one-parameter diagram shows without ``--state``: with a cycle branch the
    first state (a mechanical model's first displacement); with equilibria only, the state that
    varies most along the first branch."""
    if any(b.kind == "cycles" for b in branches):
        return 0
    return _pick_state(branches[0])


def _cycle_extent(b, si):
    """The cycles' maximum and minimum of state ``si`` over the orbit (± the amplitude for
    files without them)."""
    if "maximum" in b.arrays and "minimum" in b.arrays:
        return np.asarray(b.maximum)[:, si], np.asarray(b.minimum)[:, si]
    a = np.asarray(b.amplitude)[:, si]
    return a, -a


def measure_curves(b, measure: str, si: int) -> list:
    """The curves a branch draws in a one-parameter diagram, the first carrying the special
    points: ``value`` — an equilibrium's state, the cycles' maximum and minimum of it;
    ``amplitude`` — ``|x_state|``, the cycles' ``max |x_state|``; ``norm`` — ``‖x‖``, the
    cycles' norm of the amplitude vector."""
    if b.kind == "cycles":
        if measure == "value":
            return list(_cycle_extent(b, si))
        amp = np.asarray(b.amplitude)
        return [amp[:, si] if measure == "amplitude" else np.linalg.norm(amp, axis=1)]
    x = np.asarray(b.x)
    if measure == "value":
        return [x[:, si]]
    return [np.abs(x[:, si]) if measure == "amplitude" else np.linalg.norm(x, axis=1)]


def measure_label(measure: str, state: str, names, units, cycles: bool) -> str:
    """The vertical axis label of a one-parameter diagram, with the state's unit."""
    if measure == "value":
        return unit_label(state, units) + (" — cycles: max and min" if cycles else "")
    if measure == "amplitude":
        return f"amplitude of {unit_label(state, units)}"
    us = {unit(units, n) for n in names}
    tail = f" ({us.pop()})" if len(us) == 1 and "" not in us else (
        " (mixed units)" if len(us) > 1 else "")
    return ("norm of the state" + (" (cycles: of the amplitude vector)" if cycles else "")
            + tail)


def _param_names(branches) -> set:
    out: set = set()
    for b in branches:
        out |= set(b.params) | set(b.varying) | {b.param}
    return out


def plot_branch(branches, path: str | None = None, state: "str | int | None" = None,
                title: str | None = None, *, measure: str | None = None,
                x: str | None = None, y: str | None = None):
    """Draw branches, several files overlaid in one diagram.

    One-parameter branches (equilibria, cycles): ``measure`` (:data:`MEASURES`, default
    ``value``) of ``state`` (default :func:`default_state`) against the continued parameter.
    Equilibria only: with the largest real part of the eigenvalues below (the stability margin).
    With a cycle branch: also the period, the Floquet multipliers in the complex plane with the
    unit circle, and the stored orbits.  ``x``/``y`` name parameters only: ``x`` must be the
    continued one; a ``y`` parameter (or any two-parameter curve among the branches) draws the
    parameter plane instead (:func:`plot_curves`).  ``y`` in :data:`MEASURES` that is not a
    parameter is taken as ``measure``.  Returns the figure."""
    if not isinstance(branches, (list, tuple)):
        branches = [branches]
    branches = list(branches)
    params = _param_names(branches)
    if y is not None and y in MEASURES and y not in params:
        if measure is not None and measure != y:
            raise InputError(f"--y {y} and --measure {measure} disagree: give one of them")
        measure, y = y, None
    if measure is not None and measure not in MEASURES:
        raise InputError(f"--measure {measure!r}: expected one of {', '.join(MEASURES)}")
    for opt, name in (("--x", x), ("--y", y)):
        if name is not None and name not in params:
            raise InputError(f"{opt} {name!r} is not a parameter of the files; their "
                             f"parameters are {', '.join(sorted(params))}")
    curves = [b for b in branches if b.kind.endswith("_curve")]
    if curves or y is not None:
        for opt, v in (("--measure", measure), ("--state", state)):
            if v is not None:
                raise InputError(f"{opt} applies to one-parameter diagrams; this figure is the "
                                 "parameter plane of --x and --y")
        return plot_curves(branches, path, title, x=x, y=y)
    ones = branches
    cont = {b.param for b in ones}
    if len(cont) > 1:
        raise InputError("the branches are continued in different parameters ("
                         + ", ".join(f"{_fname(b)} in {b.param}" for b in ones)
                         + "): plot them separately")
    (param,) = cont
    if x is not None and x != param:
        raise InputError(f"--x {x}: the horizontal axis of a one-parameter diagram is the "
                         f"continued parameter {param}; --x {x} --y NAME draws the special "
                         "points in a parameter plane")
    measure = measure or "value"
    si = _state_index(ones[0], state) if state is not None else default_state(ones)
    if any(b.kind == "cycles" for b in ones):
        return _plot_cycles(ones, path, si, measure, title)
    return _plot_equilibria(ones, path, si, measure, title)


def _branch_legend(ax, handles_first=(), fontsize=8):
    """The diagram's legend, above the axes (never over a branch): the branches by file, then
    stable / unstable, then the special point types."""
    ax.plot([], [], color="0.3", ls="-", lw=2.2, label="stable")
    ax.plot([], [], color="0.3", ls="--", lw=1.0, label="unstable")
    h, lab = ax.get_legend_handles_labels()
    order = sorted(range(len(lab)), key=lambda k: (0 if h[k] in handles_first else
                                                  1 if lab[k] in ("stable", "unstable") else 2))
    ax.legend([h[k] for k in order], [lab[k] for k in order], fontsize=fontsize,
              loc="lower left", bbox_to_anchor=(0.0, 1.01, 1.0, 0.2), mode="expand",
              ncol=2 if len(lab) <= 8 else 3, borderaxespad=0.0, frameon=False)


def _tidy(*axes) -> None:
    """Offsets and scales written as ×10ⁿ (not a bare ``1e7`` beside the unit)."""
    for ax in axes:
        try:
            ax.ticklabel_format(useMathText=True)
        except AttributeError:  # a log axis has no offset to format
            pass


def _diagram(ax, branches, si, measure, units, title):
    """The one-parameter diagram on ``ax``: every branch in its colour (a legend entry naming
    its file), special points marked; returns the legend handles of the branches."""
    seen: set = set()
    first = []
    for j, b in enumerate(branches):
        c = BRANCH_COLORS[j % len(BRANCH_COLORS)]
        curves = measure_curves(b, measure, si)
        for ys in curves:
            _draw(ax, b.values, ys, b.stable, c)
        first.append(ax.plot([], [], color=c, lw=2.2, label=branch_name(b))[0])
        _mark(ax, b, curves[0], seen)
    b0 = branches[0]
    names = _names(b0)
    ax.set_xlabel(unit_label(b0.param, units))
    ax.set_ylabel(measure_label(measure, names[si], names, units,
                                any(b.kind == "cycles" for b in branches)))
    ax.figure.suptitle(title or f"{b0.problem_name}: bifurcation diagram in {b0.param}")
    return first


def _plot_equilibria(branches, path, si, measure, title):
    plt = _pyplot()
    units = units_of(branches)
    has_eigs = all("eigenvalues" in b.arrays for b in branches)
    fig, axes = plt.subplots(2 if has_eigs else 1, 1, figsize=(7.5, 7.0 if has_eigs else 4.8),
                             sharex=True, squeeze=False, layout="constrained")
    axes = axes[:, 0]
    first = _diagram(axes[0], branches, si, measure, units, title)
    axes[0].set_xlabel("")
    _branch_legend(axes[0], first)
    if has_eigs:
        seen = {sp.type for b in branches for sp in b.special_points}  # in the top legend
        for j, b in enumerate(branches):
            margin = np.max(np.asarray(b.eigenvalues).real, axis=1)
            _draw(axes[1], b.values, margin, b.stable, BRANCH_COLORS[j % len(BRANCH_COLORS)])
            _mark(axes[1], b, margin, seen)
        axes[1].axhline(0.0, color="0.6", lw=0.8)
        tu = unit(units, "t")
        axes[1].set_ylabel("max Re λ" + (f" (1/{tu})" if tu else ""))
    axes[-1].set_xlabel(unit_label(branches[0].param, units))
    for ax in axes:
        ax.grid(alpha=0.3)
    _tidy(*axes)
    _save(fig, path)
    return fig


def _plot_cycles(branches, path, si, measure, title):
    plt = _pyplot()
    units = units_of(branches)
    cyc = [b for b in branches if b.kind == "cycles"]
    c0 = cyc[0]
    names = _names(c0)
    fig, axes = plt.subplots(2, 2, figsize=(12, 9.5), layout="constrained")
    ax_d, ax_T, ax_mu, ax_o = axes.ravel()
    first = _diagram(ax_d, branches, si, measure, units, title)
    _branch_legend(ax_d, first, fontsize=7)
    colour = {id(b): BRANCH_COLORS[j % len(BRANCH_COLORS)] for j, b in enumerate(branches)}
    sc = None
    seen = {sp.type for b in branches for sp in b.special_points}
    for b in cyc:
        c = colour[id(b)]
        _draw(ax_T, b.values, b.period, b.stable, c)
        _mark(ax_T, b, b.period, seen)
        mu = np.asarray(b.multipliers)
        ok = np.isfinite(mu)
        sc = ax_mu.scatter(mu.real[ok], mu.imag[ok],
                           c=np.repeat(b.values, mu.shape[1]).reshape(mu.shape)[ok], s=6,
                           cmap="viridis")
        for sp in b.special_points:
            if sp.type != "EP" and "multipliers" in sp.data:
                z = np.array(sp.data["multipliers"], dtype=float)
                marker, color = MARKERS.get(sp.type, ("o", "k"))
                ax_mu.plot(z[:, 0], z[:, 1], marker=marker, color=color, ls="none", ms=7,
                           mfc="none", label=sp.label)
        if "orbits" in b.arrays and len(b.orbit_index):
            oi = b.orbit_index
            sj = (si + 1) % len(names)
            for k, idx in enumerate(oi):
                orb = b.orbits[k]
                ax_o.plot(orb[:, si], orb[:, sj], color=plt.cm.viridis(k / max(len(oi) - 1, 1)),
                          lw=1.6 if b.stable[idx] else 0.9, ls="-" if b.stable[idx] else "--",
                          label=f"{b.param} = {b.values[idx]:.4g} {unit(units, b.param)}".rstrip()
                          if k in (0, len(oi) - 1) else None)
            ax_o.set_xlabel(unit_label(names[si], units))
            ax_o.set_ylabel(unit_label(names[sj], units))
            ax_o.legend(fontsize=7)
    if not any("orbits" in b.arrays for b in cyc):
        ax_o.text(0.5, 0.5, "no orbits stored\n(contin po ... --store-orbits K)",
                  ha="center", va="center", transform=ax_o.transAxes)
    th = np.linspace(0, 2 * np.pi, 400)
    ax_mu.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8)
    ax_mu.set_aspect("equal", adjustable="datalim")
    ax_mu.set_xlabel("Re μ")
    ax_mu.set_ylabel("Im μ")
    if sc is not None:
        fig.colorbar(sc, ax=ax_mu, label=unit_label(c0.param, units), shrink=0.8)
    if ax_mu.get_legend_handles_labels()[0]:
        ax_mu.legend(fontsize=7, loc="lower left")
    ax_mu.set_title("Floquet multipliers")
    ax_T.set_ylabel(time_label("period", units))
    ax_T.set_xlabel(unit_label(c0.param, units))
    ax_T.set_title("period of the cycles")
    ax_o.set_title("stored orbits")
    for ax in (ax_d, ax_T, ax_mu, ax_o):
        ax.grid(alpha=0.3)
    _tidy(ax_d, ax_T, ax_o)
    _save(fig, path, dpi=120)
    return fig


# -- parameter planes --------------------------------------------------------------------------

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
            raise InputError(f"{_fname(b)} holds a curve in ({', '.join(b.varying)}), not in "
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
                    label=_type_label(sp.type) if sp.type not in seen else None, zorder=4)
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
                raise InputError(f"{_fname(b)}: {sp.label} records no value of "
                                 f"{', '.join(missing)}")
            px, py = float(sp.params[x]), float(sp.params[y])
            marker, mc = MARKERS.get(sp.type, ("o", "k"))
            ax.plot(px, py, marker=marker, color=mc, ms=9, ls="none", mec="k", mew=0.8,
                    label=_type_label(sp.type) if sp.type not in seen else None, zorder=6)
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
    plt = _pyplot()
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
    _tidy(*axes[:1])
    fig.tight_layout()
    _save(fig, path, dpi=120)
    return fig


# -- multipliers and eigenvalues at a special point ---------------------------------------------

def _at_label(branches, label: str) -> list:
    """``(branch, point)`` for every equilibrium or cycle branch with a point of that label
    (case-insensitive), else one error line listing the labels there are."""
    found, where = [], []
    for b in branches:
        if b.kind not in ("equilibria", "cycles"):
            where.append(f"{_fname(b)} is a {b.kind.replace('_', ' ')}")
            continue
        sp = next((p for p in b.special_points if p.label.lower() == str(label).lower()), None)
        if sp is None:
            where.append(f"{_fname(b)} has {', '.join(b.labels()) or 'none'}")
        else:
            found.append((b, sp))
    if not found:
        raise InputError(f"--multipliers {label}: no equilibrium or cycle branch has a special "
                         f"point labelled {label!r} (" + "; ".join(where) + ")")
    return found


def _critical(z: np.ndarray, cycle: bool) -> tuple:
    """Indices ``(trivial, critical)``: for multipliers the trivial one (nearest 1) and those
    nearest the unit circle among the rest; for eigenvalues those nearest the imaginary axis."""
    trivial = [int(np.argmin(np.abs(z - 1.0)))] if cycle and len(z) else []
    rest = np.array([k for k in range(len(z)) if k not in trivial], dtype=int)
    if not rest.size:
        return trivial, []
    d = np.abs(np.abs(z[rest]) - 1.0) if cycle else np.abs(z[rest].real)
    scale = 1.0 if cycle else max(1.0, float(np.max(np.abs(z))))
    crit = rest[d <= d.min() + 1e-6 * scale]
    return trivial, [int(k) for k in crit]


def _fmt(z: complex, pm: bool = False) -> str:
    """``0.0906``, ``-38.86 + 117.9i`` (``±`` for a conjugate pair with ``pm``); an imaginary
    part below 1e-6 of the modulus is round-off and not written."""
    z = complex(z)
    if abs(z.imag) < 1e-6 * max(1.0, abs(z)):
        return f"{z.real:.4g}"
    sign = "±" if pm else ("+" if z.imag > 0 else "−")
    return f"{z.real:.4g} {sign} {abs(z.imag):.4g}i"


def _listing(zs) -> str:
    """The values, a conjugate pair written once with ``±`` (a double real value twice)."""
    zs = [complex(z) for z in zs]
    out, used = [], set()
    for k, z in enumerate(zs):
        if k in used:
            continue
        used.add(k)
        real = abs(z.imag) < 1e-6 * max(1.0, abs(z))
        partner = None if real else next(
            (j for j in range(k + 1, len(zs)) if j not in used
             and abs(zs[j] - z.conjugate()) <= 1e-9 * max(1.0, abs(z))), None)
        if partner is not None:
            used.add(partner)
        out.append(_fmt(z, pm=partner is not None))
    return ", ".join(out)


def plot_multipliers(branches, label: str, path: str | None = None, title: str | None = None):
    """At the special point ``label`` (case-insensitive) of each branch that has one: a cycle
    branch's Floquet multipliers in the complex plane with the unit circle, the trivial one and
    the critical ones (nearest the circle) highlighted; an equilibrium branch's eigenvalues with
    the imaginary axis, the critical ones (nearest it) highlighted.  Returns the figure."""
    plt = _pyplot()
    if not isinstance(branches, (list, tuple)):
        branches = [branches]
    found = _at_label(branches, label)
    fig, axes = plt.subplots(1, len(found), figsize=(6.4 * len(found), 6.8), squeeze=False,
                             layout="constrained")
    for ax, (b, sp) in zip(axes[0], found):
        units = units_of([b])
        cycle = b.kind == "cycles"
        if cycle and "multipliers" in sp.data:
            zz = np.array(sp.data["multipliers"], dtype=float).reshape(-1, 2)
            z = zz[:, 0] + 1j * zz[:, 1]
        elif cycle:
            z = np.asarray(b.multipliers)[sp.index]
        else:
            z = np.asarray(b.eigenvalues)[sp.index]
        z = z[np.isfinite(z)]
        trivial, crit = _critical(z, cycle)
        other = [k for k in range(len(z)) if k not in trivial and k not in crit]
        pv = sp.params.get(b.param, b.values[sp.index])
        where = f"{b.param} = {pv:.6g} {unit(units, b.param)}".rstrip()
        tu = unit(units, "t")
        if cycle:
            th = np.linspace(0, 2 * np.pi, 400)
            ax.plot(np.cos(th), np.sin(th), color="0.5", lw=1.0, label="unit circle")
            lim = max(1.25, 1.1 * float(np.max(np.abs(z)))) if len(z) else 1.25
            big = np.abs(z) > 4.0
            if big.any():  # far outside: drawn on the border, their moduli written there
                lim = max(1.25, 1.1 * float(np.max(np.abs(z[~big])))) if (~big).any() else 1.25
            show = np.where(np.abs(z) > lim, z / np.abs(z) * lim * 0.95, z)
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal")
            sym, xl, yl = "μ", "Re μ", "Im μ"
        else:
            show = z
            ax.axvline(0.0, color="0.5", lw=1.0, label="imaginary axis")
            sym = "λ"
            xl = "Re λ" + (f" (1/{tu})" if tu else "")
            yl = "Im λ" + (f" (1/{tu})" if tu else "")
        ax.axhline(0.0, color="0.8", lw=0.6, zorder=0)
        if other:
            ax.plot(show[other].real, show[other].imag, "o", color="0.35", ms=7, ls="none",
                    label="other" if cycle else "other eigenvalues")
        if trivial:
            ax.plot(show[trivial].real, show[trivial].imag, "o", mfc="none", mec="tab:blue",
                    mew=1.8, ms=13, ls="none", label=f"trivial (μ = {_fmt(z[trivial[0]])})")
        if crit:
            what = "critical" if sp.type != "EP" else "nearest the " + (
                "circle" if cycle else "axis")
            ax.plot(show[crit].real, show[crit].imag, "*", color="tab:red", ms=15, ls="none",
                    label=f"{what}: " + _listing(z[crit]))
        for k in range(len(z)):
            if cycle and abs(z[k]) > lim:
                ax.annotate(f"|μ| = {abs(z[k]):.3g}", (show[k].real, show[k].imag),
                            textcoords="offset points", xytext=(-8, 8), fontsize=8, ha="right")
        if not cycle and len(z):
            r = float(np.max(np.abs(z))) or 1.0
            ax.set_xlim(min(-0.1 * r, 1.15 * float(np.min(z.real))),
                        max(0.1 * r, 1.15 * float(np.max(z.real))))
            ax.set_ylim(-1.15 * max(float(np.max(np.abs(z.imag))), 0.1 * r),
                        1.15 * max(float(np.max(np.abs(z.imag))), 0.1 * r))
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
        kind = "Floquet multipliers" if cycle else "eigenvalues"
        ax.set_title(title or f"{b.problem_name}: {kind} at {sp.label}\n({branch_name(b)}, "
                     f"{where})", fontsize=10)
        listing = _listing(sorted(z, key=lambda v: -abs(v))[:8])
        # below the axes, so that it never hides a multiplier; its title lists them all
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2,
                  frameon=False, title=f"{sym} = {listing}", title_fontsize=8)
    _save(fig, path)
    return fig


# -- phase portraits ------------------------------------------------------------------------------

def _surface_lines(problem, i: int, params: dict, span: float) -> list:
    """``(value, name)`` of switching surfaces that depend on state ``i`` alone, as lines
    ``x_i = value`` within ``[-span, span]`` (e.g. the flange contacts ``y_w = ±η``)."""
    import jax
    import jax.numpy as jnp

    if not problem.surfaces:
        return []
    pv = jnp.asarray(problem.param_vector(params))
    rng = np.random.default_rng(0)
    probes = [jnp.asarray(rng.normal(size=problem.n) * span) for _ in range(3)]
    grads = [np.asarray(jax.jacfwd(problem.g)(x, pv)) for x in probes]  # (k, n) each
    ts = np.linspace(-span, span, 4001)
    lines = []
    for j, name in enumerate(problem.surface_names):
        others = np.delete(np.stack([G[j] for G in grads]), i, axis=1)
        if np.any(np.abs(others) > 0) or not any(G[j, i] != 0 for G in grads):
            continue
        X = np.zeros((ts.size, problem.n))
        X[:, i] = ts
        vals = np.asarray(jax.vmap(lambda x: problem.g(x, pv)[j])(jnp.asarray(X)))
        neg = vals < 0
        for k in np.nonzero(neg[:-1] != neg[1:])[0]:  # a zero sample counts once
            t0 = ts[k] - vals[k] * (ts[k + 1] - ts[k]) / (vals[k + 1] - vals[k])
            lines.append((float(t0), name))
    return lines


def _point_at(branch, a: float) -> int:
    """The branch point at parameter ``a``: where the branch passes through ``a`` (it may do so
    several times on a folded branch), the stable passage with the largest orbit first."""
    v = branch.values
    cands = [i if abs(v[i] - a) <= abs(v[i + 1] - a) else i + 1
             for i in range(len(v) - 1) if (v[i] - a) * (v[i + 1] - a) <= 0]
    if not cands:
        return int(np.argmin(np.abs(v - a)))
    size = np.max(branch.amplitude, axis=1) if branch.amplitude is not None else np.zeros(len(v))
    return max(cands, key=lambda i: (bool(branch.stable[i]), float(size[i])))


def plot_phase(branch, xstate: str, ystate: str, at=None, path: str | None = None,
               problem=None, steps: int | None = None, title: str | None = None):
    """Phase portraits of orbits of a cycle branch: ``ystate`` against ``xstate`` at the points
    nearest the parameter values ``at`` (default: the special points), with the switching
    surfaces that depend on ``xstate`` alone drawn as lines (the flanges ``y_w = ±η``)."""
    import jax
    import jax.numpy as jnp

    from .integrate import trajectory
    from .problem import load_problem

    plt = _pyplot()
    if branch.kind != "cycles":
        raise InputError(f"phase portraits need a cycle branch, not {branch.kind!r}")
    i, j = _state_index(branch, xstate), _state_index(branch, ystate)
    problem = load_problem(problem) if problem is not None else branch.problem
    if at is None:
        idx = [sp.index for sp in branch.special_points]
    else:
        idx = [_point_at(branch, float(a)) for a in at]
    idx = sorted(set(idx))
    steps = steps or int(branch.settings.get("shooting_steps", 400))
    orbit = jax.jit(lambda x0, T, pv: trajectory(problem.f, x0, T, pv, steps, "rk4",
                                                 problem.g_or_none))
    units = units_of([branch])
    fig, ax = plt.subplots(figsize=(7, 5.5))
    names = _names(branch)
    label_at = {sp.index: sp.label for sp in branch.special_points}
    span = 0.0
    pu = unit(units, branch.param)
    for k, n in enumerate(idx):
        params = dict(branch.params)
        params[branch.param] = float(branch.values[n])
        pv = jnp.asarray(problem.param_vector(params))
        xs = np.asarray(orbit(jnp.asarray(branch.x[n]), float(branch.period[n]), pv))
        span = max(span, float(np.max(np.abs(xs[:, i]))))
        tag = f"{branch.param} = {branch.values[n]:.5g}" + (f" {pu}" if pu else "")
        if n in label_at:
            tag += f" ({label_at[n]})"
        ax.plot(xs[:, i], xs[:, j], color=plt.cm.viridis(k / max(len(idx) - 1, 1)),
                lw=1.5 if branch.stable[n] else 0.9, ls="-" if branch.stable[n] else "--",
                label=tag + ("" if branch.stable[n] else ", unstable"))
    for value, name in _surface_lines(problem, i, dict(branch.params), 1.5 * max(span, 1e-12)):
        ax.axvline(value, color="tab:red", lw=0.8, ls=":")
        ax.annotate(name, (value, 1.0), xycoords=("data", "axes fraction"), fontsize=8,
                    color="tab:red", ha="center", va="bottom")
    ax.set_xlabel(unit_label(names[i], units))
    ax.set_ylabel(unit_label(names[j], units))
    ax.set_title(title or f"{branch.problem_name}: orbits in ({names[i]}, {names[j]})", pad=14)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path, dpi=120)
    return fig
