"""What every contin figure shares: the lazy pyplot import, the atomic writing of a figure, the
style of a branch (stable thick and solid, unstable thin and dashed, one marker and colour per
special point type) and the names, states and units of branches read from files.

The figure modules import this one and nothing imports them back: :mod:`contin.plot`
(one-parameter bifurcation diagrams, and the front door for the others),
:mod:`contin.plot_plane` (parameter planes), :mod:`contin.plot_points` (multipliers and orbits
at chosen points), :mod:`contin.plot_scan` (scan maps and sweep diagrams).  matplotlib is
imported only when a figure is drawn (``import contin`` never imports it).
"""

from __future__ import annotations

import os

import numpy as np

from .errors import InputError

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


def pyplot():
    """matplotlib.pyplot on the file-only Agg backend (imported here, on the first figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def check_figure(path) -> None:
    """Before drawing: a figure can be written at ``path`` (folder, extension)."""
    if path:
        from .io import FIGURE_EXTENSIONS, check_output

        check_output(path, FIGURE_EXTENSIONS, what="figure")


def save_figure(fig, path: str, dpi: int = 130) -> str:
    """Write ``fig`` to ``path`` (``.png``, ``.pdf`` or ``.svg``; the folder checked first)
    atomically: a temporary file renamed over ``path``, so an interrupted or failed drawing
    never leaves half a figure."""
    from .io import FIGURE_EXTENSIONS, atomic_path, check_output

    check_output(path, FIGURE_EXTENSIONS, what="figure")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=os.path.splitext(path)[1][1:].lower())
    return path


def save_and_close(fig, path, dpi=130):
    """Write the figure atomically (:func:`save_figure`) and close it; nothing without a path."""
    if path:
        save_figure(fig, path, dpi=dpi)
        pyplot().close(fig)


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


def draw_branch(ax, xs, ys, stable, color, label=None):
    """A branch's curve ``ys`` against ``xs``: stable stretches thick and solid, unstable
    ones thin and dashed (``label`` on the first stretch)."""
    for i0, i1, st in _segments(stable):
        ax.plot(xs[i0:i1 + 1], ys[i0:i1 + 1], color=color,
                lw=2.2 if st else 1.0, ls="-" if st else "--",
                label=label if (label and i0 == 0) else None)


def mark_points(ax, branch, ys, seen, xs=None, annotate=True):
    """Special points of ``branch`` at ``(xs, ys)[index]`` (default xs: its values), one
    legend entry per type (``seen`` holds the types already in the legend)."""
    xs = branch.values if xs is None else xs
    for sp in branch.special_points:
        marker, color = MARKERS.get(sp.type, ("o", "k"))
        lab = type_label(sp.type) if sp.type not in seen else None
        seen.add(sp.type)
        ax.plot(xs[sp.index], ys[sp.index], marker=marker, color=color, ms=7, ls="none",
                label=lab, mfc="none" if sp.type == "EP" else color, zorder=4)
        if annotate and sp.type != "EP":
            ax.annotate(sp.label, (xs[sp.index], ys[sp.index]), textcoords="offset points",
                        xytext=(5, 6), fontsize=9, color=TEXT_COLORS.get(color, color),
                        zorder=5)


def type_label(t: str) -> str:
    """A legend entry for a special point type: ``H (Hopf)``."""
    return f"{t} ({TYPE_NAMES[t]})" if t in TYPE_NAMES else t


def branch_name(b) -> str:
    """The legend name of a branch: its file's name and kind (``eq.h5: equilibria``)."""
    kind = b.kind.replace("_", " ")
    return f"{os.path.basename(b.file)}: {kind}" if getattr(b, "file", None) else kind


def file_name(b) -> str:
    """The file a branch was read from (its kind for one made in Python)."""
    return (os.path.basename(b.file) if getattr(b, "file", None)
            else f"the {b.kind.replace('_', ' ')} branch")


def state_names(b) -> tuple:
    """The branch's state names (``x0``, ``x1``, ... where the file has none)."""
    return tuple(b.state_names) or tuple(f"x{i}" for i in range(np.shape(b.x)[1]))


def units_of(branches) -> dict:
    """The units the branches declare, merged (the first file wins)."""
    out: dict = {}
    for b in branches:
        for k, v in (getattr(b, "units", None) or {}).items():
            out.setdefault(k, v)
    return out


def state_index(b0, state):
    """The index of ``state`` (a name, an index, or None: the one that varies most)."""
    if isinstance(state, str):
        names = state_names(b0)
        if state not in names:
            raise InputError(f"--state {state!r}: unknown state of "
                             f"{b0.problem_name or 'the branch'}; its states are "
                             f"{', '.join(names)}")
        return names.index(state)
    if state is None:
        return pick_state(b0)
    return int(state)


def pick_state(branch) -> int:
    """The state that varies most along the branch."""
    spread = np.ptp(branch.x, axis=0)
    return int(np.argmax(spread)) if np.any(spread > 0) else 0


def tidy(*axes) -> None:
    """Offsets and scales written as ×10ⁿ (not a bare ``1e7`` beside the unit)."""
    for ax in axes:
        try:
            ax.ticklabel_format(useMathText=True)
        except AttributeError:  # a log axis has no offset to format
            pass
