"""Figures of brute-force results: two-parameter pattern maps and maximum-impact-velocity maps of
a scan (the seed's Figures 4 and 7), and sweep diagrams — amplitude, Poincaré section points and
impact velocities against the parameter (Figures 5, 8, 12, 14) — with the continuation branches
of the same problem overlaid (stable solid, unstable dashed).

The maps take the parameter-plane drawing of :mod:`contin.plot_plane` (:func:`overlay`), the
sweep diagrams the branch style of :mod:`contin.plot_common`; neither imports this module.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .plot_common import (branch_name, check_figure, draw_branch, pyplot, save_and_close,
                          units_of)
from .plot_plane import overlay, plane_axes
from .units import label as unit_label

#: fixed colours of the classes that are not a periodic pattern (SHM red as in the seed's Fig. 4)
FIXED = {"SHM": "#d62728", "unidentified": "0.6", "failed": "k", "pending": "w"}


def _palette() -> list:
    """Distinct colours for the periodic classes: matplotlib's tab10, then tab20's light
    shades, tab20b and tab20c, without the reds and greys that SHM and unidentified use."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    cols = [to_hex(colormaps["tab10"](i)) for i in (0, 2, 1, 4, 5, 6, 8, 9)]
    cols += [to_hex(colormaps["tab20"](i)) for i in (1, 3, 5, 9, 11, 13, 17, 19)]
    cols += [to_hex(colormaps["tab20b"](i)) for i in range(20) if i not in (12, 13, 14, 15)]
    cols += [to_hex(colormaps["tab20c"](i)) for i in range(16)]
    out = []
    for c in cols:
        if c not in out:
            out.append(c)
    return out

#: sweep directions: the seed draws v increasing in black and decreasing in magenta
DIRECTION_COLORS = {"up": "k", "down": "m"}
#: impact sides: the seed's blue (left, y > 0) and red (right, y < 0); red is drawn first and
#: larger, so that the impacts of a symmetric motion show both colours
SIDE_COLORS = {-1.0: "tab:red", 1.0: "tab:blue"}
SIDE_SIZES = {-1.0: 3.0, 1.0: 1.5}
#: the sides of the second (decreasing) sweep when both directions are drawn
RETURN_SIDE_COLORS = {-1.0: "tab:orange", 1.0: "tab:cyan"}


def draw_impacts(ax, run: dict, surface: str, colors=None, grow: float = 0.0) -> None:
    """The impact velocities on ``surface`` of one sweep run (``load_sweeps``' ``runs[k]``)
    against its parameter values, one colour per wall side (``colors``: {side: colour},
    default :data:`SIDE_COLORS`; ``grow``: added to the marker sizes)."""
    colors = SIDE_COLORS if colors is None else colors
    pts = {sg: ([], []) for sg in colors}
    for v, vel, side in zip(run["values"], run["impact_velocity"].get(surface, []),
                            run["impact_side"].get(surface, [])):
        vel, side = np.asarray(vel, float), np.asarray(side, float)
        if side.size != vel.size:       # a file without sides: one colour
            side = np.ones_like(vel)
        for sg in colors:
            sel = side == sg
            pts[sg][0].append(np.full(sel.sum(), v))
            pts[sg][1].append(vel[sel])
    for sg, col in colors.items():     # red first and larger (SIDE_SIZES)
        if pts[sg][0]:
            ax.plot(np.concatenate(pts[sg][0]), np.concatenate(pts[sg][1]), ".",
                    ms=SIDE_SIZES[sg] + grow, color=col)


def _order(classes) -> list:
    """Periodic classes by period count, then by name; the fixed classes last."""
    per = sorted({c for c in classes if c not in FIXED},
                 key=lambda c: (int(c.split("-")[0]) if c.split("-")[0].isdigit() else 99, c))
    return per + [c for c in FIXED if c in set(classes)]


def class_colors(classes) -> dict:
    """One colour per class, stable across the maps of one figure."""
    out, k, pal = {}, 0, _palette()
    for c in _order(classes):
        if c in FIXED:
            out[c] = FIXED[c]
        else:
            out[c] = pal[k % len(pal)]
            k += 1
    return out


def _edges(v):
    v = np.asarray(v, float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def file_units(identity, declared=None, branches=()) -> dict:
    """The units to label a scan's or sweep's axes with: those the file declares, else those of
    the overlaid branches, else a built-in problem's own (nothing else is ever loaded)."""
    if declared:
        return dict(declared)
    got = units_of(branches)
    if got:
        return got
    if isinstance(identity, str):
        import json

        try:
            identity = json.loads(identity)
        except ValueError:
            identity = None
    if isinstance(identity, dict) and identity.get("kind") == "builtin":
        from .problem import load_builtin

        try:
            return dict(getattr(load_builtin(str(identity.get("name"))), "units", {}) or {})
        except Exception:  # a label is never a reason to fail
            return {}
    return {}


def _map_axes(res, x, y) -> bool:
    """Whether the maps are drawn transposed: ``--x``/``--y`` must name the scan's two
    parameters (either way round)."""
    axes = (res.x_param, res.y_param)
    for opt, name in (("--x", x), ("--y", y)):
        if name is not None and name not in axes:
            raise InputError(f"{opt} {name!r}: the scan's axes are {res.x_param} and "
                             f"{res.y_param}")
    swap = (x == res.y_param) or (y == res.x_param)
    if x is not None and y is not None and x == y:
        raise InputError(f"--x and --y must be two different parameters, got {x} twice")
    return swap


def plot_scan(res, path: str | None = None, maps: str = "both", title: str | None = None, *,
              branches=(), x: str | None = None, y: str | None = None):
    """Pattern map(s) (one colour per class, legend with the class names) and contour maps of
    the largest impact velocity per impact surface (NaN cells — failed, pending — left blank).
    ``maps``: ``"patterns"``, ``"impacts"`` or ``"both"``.  ``branches``: drawn on every map —
    two-parameter curves in the scan's two parameters as lines, the special points of
    one-parameter branches as labelled markers at their parameter values.  ``x``/``y``: the
    scan's parameters, to choose which goes across (default the scan's own).  Returns the
    figure."""
    plt = pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    if maps not in ("patterns", "impacts", "both"):
        raise InputError(f"maps must be 'patterns', 'impacts' or 'both', got {maps!r}")
    check_figure(path)
    swap = _map_axes(res, x, y)
    px, py = (res.y_param, res.x_param) if swap else (res.x_param, res.y_param)
    vx, vy = (res.y_values, res.x_values) if swap else (res.x_values, res.y_values)
    name = res.definition.get("problem")
    for b in branches:
        if name and b.problem_name != name:
            raise InputError(f"{b.file or 'a branch'} is a branch of {b.problem_name!r}; the "
                             f"scan is of {name!r}")
    units = file_units(res.problem_identity, getattr(res, "units", None)
                       or res.definition.get("units"), branches)
    if branches:  # every curve in the scan's plane: checked before anything is drawn
        if any(b.kind.endswith("_curve") for b in branches):
            plane_axes([b for b in branches if b.kind.endswith("_curve")], px, py)

    def grid_of(a):
        return a.T if swap else a

    pats = res.patterns() if maps != "impacts" else {}
    surfs = [s for s in res.impact_surfaces if s in res.surfaces] if maps != "patterns" else []
    n_cols = max(len(pats), len(surfs), 1)
    n_rows = (1 if pats else 0) + (1 if surfs else 0)
    if n_rows == 0:
        raise InputError("the scan has no pattern and no impact surface to draw")
    fig, axes = plt.subplots(n_rows, n_cols, figsize=((7.4 if branches else 6.2) * n_cols,
                                                      4.6 * n_rows),
                             squeeze=False, constrained_layout=True)
    xe, ye = _edges(vx), _edges(vy)
    xl, yl = unit_label(px, units), unit_label(py, units)
    row = 0
    legend_kw = dict(fontsize=7, frameon=False, title="continuation", title_fontsize=7)
    first_map = True
    if pats:
        allc = [c for v in pats.values() for c in v.ravel()]
        colors = class_colors(allc)
        names = list(colors)
        cmap = ListedColormap([colors[c] for c in names])
        for j, (key, grid) in enumerate(pats.items()):
            ax = axes[row, j]
            idx = np.vectorize(names.index)(grid).astype(float)
            ax.pcolormesh(xe, ye, grid_of(idx), cmap=cmap, vmin=-0.5, vmax=len(names) - 0.5,
                          shading="flat")
            ax.set_title(f"{key.replace('_', ' ')}: motion patterns")
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            present = [c for c in names if np.any(grid == c)]
            ax.add_artist(ax.legend(handles=[Patch(facecolor=colors[c], edgecolor="0.3",
                                                   label=c) for c in present],
                                    fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0),
                                    frameon=False, title="motion", title_fontsize=7))
            if branches:  # the legend beside the first map, under the classes
                _overlay_map(ax, branches, px, py, (xe[0], xe[-1]), (ye[0], ye[-1]),
                             dict(legend_kw, loc="lower left", bbox_to_anchor=(1.0, 0.0))
                             if first_map else None)
                first_map = False
        for j in range(len(pats), n_cols):
            axes[row, j].set_visible(False)
        row += 1
    if surfs:
        for j, s in enumerate(surfs):
            ax = axes[row, j]
            V = grid_of(res.max_impact_velocity[..., res.surfaces.index(s)])
            Vm = np.ma.masked_invalid(V)
            if np.ma.count(Vm) and np.nanmax(V) > 0:
                from matplotlib.ticker import MaxNLocator

                levels = MaxNLocator(11).tick_values(0.0, float(np.nanmax(V)))
                if vx.size > 1 and vy.size > 1:
                    cs = ax.contourf(vx, vy, Vm, levels=levels, cmap="viridis")
                    ax.contour(vx, vy, Vm, levels=levels[1::2], colors="k", linewidths=0.4)
                else:
                    cs = ax.pcolormesh(xe, ye, Vm, cmap="viridis", shading="flat")
                # beside its map (not beyond the pattern maps' legends in the same column)
                fig.colorbar(cs, cax=ax.inset_axes([1.03, 0.0, 0.045, 1.0]),
                             label=f"max impact velocity on {s}")
            else:
                ax.text(0.5, 0.5, f"no impacts on {s}", ha="center", va="center",
                        transform=ax.transAxes)
            ax.set_title(f"{s}: largest impact velocity")
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            if branches:  # the contours span the cell centres
                lims = ((vx[0], vx[-1]), (vy[0], vy[-1])) if vx.size > 1 and vy.size > 1 else (
                    (xe[0], xe[-1]), (ye[0], ye[-1]))
                _overlay_map(ax, branches, px, py, *lims,
                             dict(legend_kw, loc="upper center", bbox_to_anchor=(0.5, -0.14),
                                  ncol=3) if first_map else None)
                first_map = False
        for j in range(len(surfs), n_cols):
            axes[row, j].set_visible(False)
    fig.suptitle(title or f"{res.definition['problem']}: scan over ({px}, {py}), "
                 f"{res.definition['mode']} mode"
                 + (f" ({res.definition['direction']})" if res.definition["mode"] == "rows"
                    else "")
                 + (", continuation overlaid" if branches else ""))
    save_and_close(fig, path)
    return fig


def _overlay_map(ax, branches, px, py, xlim, ylim, legend_kw) -> None:
    """The branches drawn on a map (with their legend where ``legend_kw``), the map's extent
    kept: a curve may run beyond it."""
    overlay(ax, branches, px, py, legend=legend_kw is not None, **(legend_kw or {}))
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)


def _branch_curve(branch, i: int):
    """The continuation counterpart of a sweep's amplitude ``max |x_i|``: the cycles' stored
    amplitude, or ``|x_i|`` of an equilibrium."""
    if branch.kind == "cycles":
        return np.asarray(branch.amplitude)[:, i]
    return np.abs(np.asarray(branch.x)[:, i])


def _section_points(data: dict) -> np.ndarray:
    n = len(data["state_names"])
    P = [np.asarray(p).reshape(-1, n) for r in data["runs"].values() for p in r["section"]]
    return np.concatenate(P) if P else np.zeros((0, n))


def _section_state(data: dict, i: int) -> int:
    """The state drawn on the section panel: ``i``, unless the section is that state's zero
    (the wheelset's ``y = 0``), where it is always 0 — then the next state (``dy``: a
    mechanical model lists each velocity after its displacement, as the orbit panels read it)."""
    P = _section_points(data)
    if not len(P) or len(data["state_names"]) < 2:
        return i
    amp = np.concatenate([np.asarray(r["amplitude"]) for r in data["runs"].values()])
    scale = max(float(np.nanmax(np.abs(amp[:, i]))) if amp.size else 0.0, 1e-300)
    if np.nanmax(np.abs(P[:, i])) > 1e-8 * scale:
        return i
    return (i + 1) % len(data["state_names"])


def plot_sweep(data: dict, branches=(), path: str | None = None, state: str | None = None,
               title: str | None = None, *, x: str | None = None,
               measure: str | None = None):
    """A sweep diagram from :func:`contin.sweep.load_sweeps`: (a) the amplitude ``max |x|``
    of ``state`` per value, with the continuation ``branches`` (equilibria and cycles of the
    same problem and parameter) overlaid, stable solid and unstable dashed; (b) the Poincaré
    section points of ``state`` (where the section is ``state = 0``, of the next state: ``dy``
    for ``y``); then one panel per impact surface with the impact velocities
    (blue: positive side, red: negative side).  Sweeps up in black, down in magenta.  ``x``
    (checked): the swept parameter; ``measure``: ``amplitude`` only (what a sweep records)."""
    plt = pyplot()
    check_figure(path)
    names = data["state_names"]
    if x is not None and x != data["param"]:
        raise InputError(f"--x {x!r}: a sweep diagram's horizontal axis is the swept parameter "
                         f"{data['param']}")
    if measure not in (None, "amplitude"):
        raise InputError(f"--measure {measure}: a sweep diagram draws the amplitude max |x| the "
                         "sweep recorded (--measure amplitude)")
    if state is None:
        amp = np.concatenate([r["amplitude"] for r in data["runs"].values()])
        state = names[int(np.nanargmax(np.nanmax(amp, axis=0)))] if amp.size else names[0]
    if state not in names:
        raise InputError(f"--state {state!r}: the sweep's states are {', '.join(names)}")
    i = names.index(state)
    units = file_units(data.get("problem_identity"), data.get("units"), branches)
    for b in branches:
        if b.problem_name != data["problem"] or b.param != data["param"]:
            raise InputError(f"branch of {b.problem_name!r} in {b.param!r} cannot be overlaid on "
                             f"a sweep of {data['problem']!r} in {data['param']!r}")
    surfs = [s for s in data["impact_surfaces"]
             if any(s in r["impact_velocity"] for r in data["runs"].values())]
    n = 2 + len(surfs)
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.6 * n), sharex=True, squeeze=False,
                             constrained_layout=True)
    axes = axes[:, 0]
    param = data["param"]
    js = _section_state(data, i)
    ms = 1.5 if len(_section_points(data)) > 500 else 3.0  # a cloud fine, a few points visible
    for k, r in data["runs"].items():
        c = DIRECTION_COLORS.get(k, "k")
        # both ways: the sweep up larger, so that it shows around the sweep down where they agree
        axes[0].plot(r["values"], r["amplitude"][:, i], "o",
                     ms=4.5 if k == "up" and len(data["runs"]) > 1 else 3, color=c,
                     label=f"simulation, {param} {'increasing' if k == 'up' else 'decreasing'}")
        for v, P in zip(r["values"], r["section"]):
            P = np.asarray(P).reshape(-1, len(names))
            if len(P):
                axes[1].plot(np.full(len(P), v), P[:, js], ",", color=c, ms=1)
                axes[1].plot(np.full(len(P), v), P[:, js], ".", color=c, ms=ms)
        two = len(data["runs"]) > 1 and k == "down"
        for ax, s in zip(axes[2:], surfs):
            draw_impacts(ax, r, s, RETURN_SIDE_COLORS if two else SIDE_COLORS)
    for b in branches:
        col = "tab:green" if b.kind == "equilibria" else "tab:purple"
        draw_branch(axes[0], np.asarray(b.values), _branch_curve(b, i), np.asarray(b.stable), col,
              label=f"continuation, {branch_name(b)}")
    su = units.get(state)
    axes[0].set_ylabel(f"amplitude max |{state}|" + (f" ({su})" if su else ""))
    axes[0].legend(fontsize=7, loc="best")
    axes[1].set_ylabel(f"{unit_label(names[js], units)}\non the section"
                       + (f" ({state} = 0)" if js != i else ""))
    for ax, s in zip(axes[2:], surfs):
        ax.set_ylabel(f"impact velocity\n{s}")
    vals = np.concatenate([np.asarray(r["values"], float) for r in data["runs"].values()])
    if branches and vals.size and np.ptp(vals) > 0:  # the sweep's range: branches run beyond
        pad = 0.03 * np.ptp(vals)
        axes[-1].set_xlim(vals.min() - pad, vals.max() + pad)
    axes[-1].set_xlabel(unit_label(param, units))
    fig.suptitle(title or f"{data['problem']}: sweep in {param}"
                 + (" (stable continuation solid, unstable dashed)" if branches else ""))
    save_and_close(fig, path)
    return fig
