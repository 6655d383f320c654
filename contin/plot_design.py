"""The figure of a design (``contin design --figure``): the objective along the search, and for
one varied parameter the seed's design chart — the linear and nonlinear critical speeds against
it, the Hopf type shaded (supercritical green, subcritical red), the optimum marked; for two, the
search's path in their plane."""

from __future__ import annotations

import numpy as np

from .errors import ContinError
from .plot_common import pyplot, save_and_close, tidy
from .units import label


def _chart(result, problem, stop, n: int = 21):
    """On ``n`` values of the one varied parameter: the linear critical speed and l1 of every
    member of a robust design (one row each), and the nonlinear critical speed of the active
    member (the one whose speed is the smallest at the optimum)."""
    from .critical_speed import locator

    (name, (lo, hi)), = result.vary.items()
    xs = np.linspace(lo, hi, n)
    members = ([{result.over["param"]: v} for v in result.over["values"]] if result.over
               else [{}])
    lin, l1 = (np.full((len(members), n), np.nan) for _ in range(2))
    nl = np.full(n, np.nan)
    for j, member in enumerate(members):
        prob = problem.with_params(**member)
        L = locator(prob, [name], "linear", param=result.param, stop=stop)
        active = member == (result.active_member or {})
        N = locator(prob, [name], "nonlinear", param=result.param, stop=stop) if active else None
        for i, x in enumerate(xs):
            try:
                h, _ = L._point(np.array([x]))
                if h is None:
                    continue
                lin[j, i], l1[j, i] = h.params[result.param], h.data.get("l1", np.nan)
                if N is not None:
                    nl[i] = N._point(np.array([x]))[0].params[result.param]
            except ContinError:
                continue
    return name, xs, members, lin, nl, l1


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


def _bautin_contour(ax, result, problem, stop, a, b, n: int = 9):
    """The Hopf type on an ``n × n`` grid of the design plane (the other varied parameters at
    their optimum): subcritical shaded, the Bautin curve l1 = 0 drawn."""
    from .critical_speed import locator

    names = list(result.vary)
    L = locator(problem, names, "linear", param=result.param, stop=stop)
    xa, xb = np.linspace(*result.vary[a], n), np.linspace(*result.vary[b], n)
    l1 = np.full((n, n), np.nan)
    for i, vb in enumerate(xb):
        for j, va in enumerate(xa):
            p = dict(result.optimum, **{a: va, b: vb})
            try:
                h, _ = L._point(np.array([p[k] for k in names]))
            except ContinError:
                continue
            if h is not None and h.data.get("l1") is not None:
                l1[i, j] = h.data["l1"]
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


def design_figure(result, problem, path: str | None, stop: float = 400.0):
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.4))
    u = result.units
    hist = result.history
    ax1.plot(np.arange(1, len(hist) + 1), [h["objective"] for h in hist], "o-", ms=3)
    ax1.set_xlabel("evaluation")
    kind = "nonlinear" if "nonlinear" in result.maximize else "linear"
    ax1.set_ylabel(f"{kind} critical speed, {label(result.param, u)}")
    ax1.set_title(f"{result.problem}: the search ({result.status}, {result.evaluations} "
                  "evaluations)")
    names = list(result.vary)
    if len(names) == 1:
        name, xs, members, lin, nl, l1 = _chart(result, problem, stop)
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
        pa, pb = [h[a] for h in hist], [h[b] for h in hist]
        sc = ax2.scatter(pa, pb, c=[h["objective"] for h in hist], cmap="viridis", s=18)
        ax2.plot(pa, pb, "-", color="0.6", lw=0.8)
        ax2.plot([pa[0]], [pb[0]], "ks", ms=7, label="start")
        ax2.plot([result.optimum[a]], [result.optimum[b]], "k*", ms=13, label="optimum")
        if "supercritical" in result.require and not result.over:
            _bautin_contour(ax2, result, problem, stop, a, b)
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
