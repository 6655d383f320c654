"""The figure of a design (``contin design --figure``): the objective along the search, and for
one varied parameter the seed's design chart — the linear and nonlinear critical speeds against
it, the Hopf type shaded (supercritical green, subcritical red), the optimum marked; for two, the
search's path in their plane with the Bautin curve. The data come from :mod:`contin.design`
(this module computes nothing: figures sit below the workflows)."""

from __future__ import annotations

import numpy as np

from .plot_common import pyplot, save_and_close, tidy
from .units import label


def _type_spans(xs, l1):
    """``[(a, b, subcritical)]``: the stretches of one Hopf type, their ends where l1 changes
    sign interpolated linearly between the grid points."""
    ok = np.isfinite(l1)
    x, l = xs[ok], l1[ok]
    if x.size == 0:
        return []
    cuts = [x[0]]
    for i in range(len(x) - 1):
        if l[i] * l[i + 1] < 0:
            cuts.append(x[i] - l[i] * (x[i + 1] - x[i]) / (l[i + 1] - l[i]))
    cuts.append(x[-1])
    spans = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        mid = np.interp(0.5 * (a + b), x, l)
        spans.append((a, b, bool(mid > 0)))
    return spans


def _bautin_contour(ax, result, xa, xb, l1, stop):
    """The Hopf type on a grid of the design plane: subcritical shaded, the Bautin curve l1 = 0
    drawn, the grid points without a Hopf point below ``stop`` grey."""
    if np.any(l1 > 0):
        ax.contourf(xa, xb, np.where(np.isfinite(l1), l1, np.nan), levels=[0, np.inf],
                    colors=["tab:red"], alpha=0.12)
    if np.any(np.isnan(l1)):
        ax.contourf(xa, xb, np.isnan(l1).astype(float), levels=[0.5, 1.5], colors=["0.85"])
        u = result.units.get(result.param, "")
        ax.plot([], [], "s", color="0.85", label=f"no Hopf point below {stop:g} {u}".rstrip())
    if np.any(l1 > 0) and np.any(l1 < 0):
        ax.contour(xa, xb, l1, levels=[0.0], colors=["tab:red"], linewidths=1.2)
        ax.plot([], [], "-", color="tab:red", label="l1 = 0 (Bautin); shaded: subcritical")


def design_figure(result, path: str | None, chart=None, plane=None, stop: float = 400.0):
    """``chart``: :func:`contin.design.chart_data` (one varied parameter); ``plane``:
    :func:`contin.design.plane_data` (two, with the supercritical requirement)."""
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.4))
    u = result.units
    hist = result.history
    index = np.arange(1, len(hist) + 1)
    for r in sorted({h.get("search", 0) for h in hist}):   # one line per search
        mine = [i for i, h in enumerate(hist) if h.get("search", 0) == r]
        ax1.plot(index[mine], [hist[i]["objective"] for i in mine], "o-", ms=3,
                 color=f"C{r % 10}")
    ax1.set_xlabel("evaluation")
    kind = "nonlinear" if "nonlinear" in result.maximize else "linear"
    ax1.set_ylabel(f"{kind} critical speed, {label(result.param, u)}")
    ax1.set_title(f"{result.problem}: the search ({result.status}, {result.evaluations} "
                  "evaluations)")
    names = list(result.vary)
    if len(names) == 1:
        name, xs, members, lin, nl, l1 = chart
        for j, member in enumerate(members):
            tag = "".join(f" ({k} = {v:g})" for k, v in member.items())
            color = "tab:blue" if len(members) == 1 else plt.cm.Blues(0.45 + 0.55 * j / (
                len(members) - 1))
            ax2.plot(xs, lin[j], "-", color=color, lw=1.8 if member == (
                result.active_member or {}) else 1.0, label=f"linear critical speed{tag}")
        ax2.plot(xs, nl, "--", color="tab:purple", label="nonlinear critical speed"
                 + "".join(f" ({k} = {v:g})" for k, v in (result.active_member or {}).items()))
        top = np.nanmax(lin) if np.any(np.isfinite(lin)) else 1.0
        # supercritical where every member is
        for a, b, sub in _type_spans(xs, np.nanmax(l1, axis=0)):
            ax2.axvspan(a, b, color="tab:red" if sub else "tab:green", alpha=0.12, lw=0)
        ax2.plot([result.optimum[name]], [result.objective], "k*", ms=13,
                 label=f"optimum {name} = {result.optimum[name]:.6g}")
        ax2.set_xlabel(label(name, u))
        ax2.set_ylabel(label(result.param, u))
        ax2.set_ylim(0, 1.08 * top)
        ax2.set_title("design chart: green supercritical" + (" (all)" if result.over else "")
                      + ", red subcritical")
        ax2.legend(fontsize=8, loc="upper left")
    else:
        a, b = names[:2]
        runs = sorted({h.get("search", 0) for h in hist})
        sc = ax2.scatter([h[a] for h in hist], [h[b] for h in hist],
                         c=[h["objective"] for h in hist], cmap="viridis", s=18, zorder=3)
        for r in runs:   # each search's own path, from its start (square) to its end (circle)
            rows = [h for h in hist if h.get("search", 0) == r]
            ax2.plot([h[a] for h in rows], [h[b] for h in rows], "-", color="0.6", lw=0.8)
            ax2.plot([rows[0][a]], [rows[0][b]], "ks", ms=6, mfc="none",
                     label="starts" if r == runs[0] else None)
        ax2.plot([result.optimum[a]], [result.optimum[b]], "k*", ms=13, label="optimum",
                 zorder=4, clip_on=False)
        if plane is not None:
            _bautin_contour(ax2, result, *plane, stop)
        ax2.set_xlim(*result.vary[a])
        ax2.set_ylim(*result.vary[b])
        ax2.set_xlabel(label(a, u))
        ax2.set_ylabel(label(b, u))
        fig.colorbar(sc, ax=ax2, label=f"{kind} critical speed, {label(result.param, u)}")
        ax2.set_title("the search in the design plane")
        ax2.legend(fontsize=8)
    tidy(ax1, ax2)
    fig.tight_layout()
    save_and_close(fig, path)
    return fig
