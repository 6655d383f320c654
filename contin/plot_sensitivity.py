"""The tornado figure of a sensitivity (``contin sensitivity --figure``): one bar per parameter,
its elasticity ``(p/v)·dv/dp`` for the critical parameter (and, at a Hopf point, the derivative
of l1 scaled the same way), sorted by size, so that the parameter that moves the critical speed
most is on top."""

from __future__ import annotations

import numpy as np

from .plot_common import pyplot, save_and_close, tidy


def tornado(sens, path: str | None = None, top: int = 15):
    """Draw ``sens`` (a :class:`~contin.sensitivity.Sensitivity`) as a tornado chart of the
    elasticities of its first critical parameter (the ``top`` largest); with ``l1`` a second
    panel of ``p·dl1/dp`` (the change of l1 per relative change of p). Returns the figure."""
    plt = pyplot()
    q = sens.critical[0]
    rows = [r for r in sens.rows(q) if r[2] is not None][:top][::-1]
    panels = 2 if "l1" in sens.derivatives else 1
    fig, axes = plt.subplots(1, panels, figsize=(5.2 * panels, 0.42 * max(len(rows), 3) + 1.6),
                             squeeze=False)
    names = [r[0] for r in rows]
    y = np.arange(len(rows))
    ax = axes[0, 0]
    el = np.array([r[2] for r in rows])
    ax.barh(y, el, color=np.where(el >= 0, "tab:blue", "tab:red"))
    ax.set_yticks(y, names)
    ax.axvline(0.0, color="k", lw=0.8)
    u = sens.units.get(q, "")
    ax.set_xlabel(f"elasticity of {q} = {sens.values[q]:.6g}{' ' + u if u else ''}\n"
                  f"(p/{q})·d{q}/dp: % change of {q} per % change of p")
    ax.set_title(f"{sens.problem} {sens.label}: what moves {q}")
    if panels == 2:
        ax2 = axes[0, 1]
        d = sens.derivatives["l1"]
        s = np.array([sens.params[p] * d[p] for p in names])
        ax2.barh(y, s, color=np.where(s <= 0, "tab:green", "tab:orange"))
        ax2.set_yticks(y, names)
        ax2.axvline(0.0, color="k", lw=0.8)
        ax2.set_xlabel(f"p·dl1/dp (l1 = {sens.values['l1']:.4g}; < 0 supercritical)\n"
                       "change of l1 per relative change of p")
        ax2.set_title("l1: green towards supercritical")
        tidy(ax, ax2)
    else:
        tidy(ax)
    fig.tight_layout()
    save_and_close(fig, path)
    return fig
