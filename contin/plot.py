"""One-parameter bifurcation diagrams (:func:`plot_branch`): equilibria and cycles against the
continued parameter, several files overlaid, stable thick and solid, unstable thin and dashed,
special points marked (one colour and legend entry per type) and labelled, axes labelled with
the units the files declare (:mod:`contin.units`); with cycles also the period, the multipliers
and the stored orbits, with equilibria the stability margin.

This is also the front door of the branch figures: :func:`plot_curves` (parameter planes,
:mod:`contin.plot_plane`, which :func:`plot_branch` hands two-parameter curves to),
:func:`plot_multipliers` and :func:`plot_phase` (:mod:`contin.plot_points`) are importable from
here.  Scan maps and sweep diagrams: :mod:`contin.plot_scan`.  Shared style and helpers:
:mod:`contin.plot_common`.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .plot_common import (MARKERS, branch_name, draw_branch, file_name, mark_points,
                          pick_state, pyplot, save_and_close, state_index, state_names, tidy,
                          units_of)
from .plot_plane import plot_curves
from .plot_points import plot_multipliers, plot_phase
from .units import label as unit_label
from .units import time_label, unit

__all__ = ["MEASURES", "default_state", "measure_curves", "measure_label", "plot_branch",
           "plot_curves", "plot_multipliers", "plot_phase"]

#: one colour per branch, in the order of the files
BRANCH_COLORS = ["k", "tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown",
                 "tab:olive", "tab:cyan"]
#: the vertical measures of a one-parameter diagram (``contin plot --measure``)
MEASURES = ("value", "amplitude", "norm")


def default_state(branches) -> int:
    """The state a one-parameter diagram shows without ``--state``: with a cycle branch the
    first state (a mechanical model's first displacement); with equilibria only, the state that
    varies most along the first branch."""
    if any(b.kind == "cycles" for b in branches):
        return 0
    return pick_state(branches[0])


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
                         + ", ".join(f"{file_name(b)} in {b.param}" for b in ones)
                         + "): plot them separately")
    (param,) = cont
    if x is not None and x != param:
        raise InputError(f"--x {x}: the horizontal axis of a one-parameter diagram is the "
                         f"continued parameter {param}; --x {x} --y NAME draws the special "
                         "points in a parameter plane")
    measure = measure or "value"
    si = state_index(ones[0], state) if state is not None else default_state(ones)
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


def _diagram(ax, branches, si, measure, units, title):
    """The one-parameter diagram on ``ax``: every branch in its colour (a legend entry naming
    its file), special points marked; returns the legend handles of the branches."""
    seen: set = set()
    first = []
    for j, b in enumerate(branches):
        c = BRANCH_COLORS[j % len(BRANCH_COLORS)]
        curves = measure_curves(b, measure, si)
        for ys in curves:
            draw_branch(ax, b.values, ys, b.stable, c)
        first.append(ax.plot([], [], color=c, lw=2.2, label=branch_name(b))[0])
        mark_points(ax, b, curves[0], seen)
    b0 = branches[0]
    names = state_names(b0)
    ax.set_xlabel(unit_label(b0.param, units))
    ax.set_ylabel(measure_label(measure, names[si], names, units,
                                any(b.kind == "cycles" for b in branches)))
    ax.figure.suptitle(title or f"{b0.problem_name}: bifurcation diagram in {b0.param}")
    return first


def _plot_equilibria(branches, path, si, measure, title):
    plt = pyplot()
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
            draw_branch(axes[1], b.values, margin, b.stable, BRANCH_COLORS[j % len(BRANCH_COLORS)])
            mark_points(axes[1], b, margin, seen)
        axes[1].axhline(0.0, color="0.6", lw=0.8)
        tu = unit(units, "t")
        axes[1].set_ylabel("max Re λ" + (f" (1/{tu})" if tu else ""))
    axes[-1].set_xlabel(unit_label(branches[0].param, units))
    for ax in axes:
        ax.grid(alpha=0.3)
    tidy(*axes)
    save_and_close(fig, path)
    return fig


def _plot_cycles(branches, path, si, measure, title):
    plt = pyplot()
    units = units_of(branches)
    cyc = [b for b in branches if b.kind == "cycles"]
    c0 = cyc[0]
    names = state_names(c0)
    fig, axes = plt.subplots(2, 2, figsize=(12, 9.5), layout="constrained")
    ax_d, ax_T, ax_mu, ax_o = axes.ravel()
    first = _diagram(ax_d, branches, si, measure, units, title)
    _branch_legend(ax_d, first, fontsize=7)
    colour = {id(b): BRANCH_COLORS[j % len(BRANCH_COLORS)] for j, b in enumerate(branches)}
    sc = None
    seen = {sp.type for b in branches for sp in b.special_points}
    for b in cyc:
        c = colour[id(b)]
        draw_branch(ax_T, b.values, b.period, b.stable, c)
        mark_points(ax_T, b, b.period, seen)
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
    tidy(ax_d, ax_T, ax_o)
    save_and_close(fig, path, dpi=120)
    return fig
