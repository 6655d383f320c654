"""Bifurcation diagrams of branches: stable thick and solid, unstable thin and dashed, special
points marked (one colour and legend entry per type) and labelled.
"""

from __future__ import annotations

import numpy as np

MARKERS = {"H": ("o", "tab:red"), "LP": ("s", "tab:blue"), "BP": ("D", "tab:green"),
           "EP": ("x", "0.3"), "LPC": ("s", "tab:purple"), "PD": ("^", "tab:orange"),
           "NS": ("v", "tab:brown"), "BPC": ("D", "tab:olive"), "GR": ("*", "tab:pink"),
           "GH": ("P", "tab:cyan"), "BT": ("X", "k"), "ZH": ("h", "k"), "CP": ("p", "k")}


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


def _pick_state(branch) -> int:
    spread = np.ptp(branch.x, axis=0)
    return int(np.argmax(spread)) if np.any(spread > 0) else 0


def _draw(ax, xs, ys, stable, color, label=None):
    for i0, i1, st in _segments(stable):
        ax.plot(xs[i0:i1 + 1], ys[i0:i1 + 1], color=color,
                lw=2.2 if st else 1.0, ls="-" if st else "--",
                label=label if (label and i0 == 0) else None)


def _mark(ax, branch, ys, seen):
    xs = branch.values
    for sp in branch.special_points:
        marker, color = MARKERS.get(sp.type, ("o", "k"))
        lab = sp.type if sp.type not in seen else None
        seen.add(sp.type)
        ax.plot(xs[sp.index], ys[sp.index], marker=marker, color=color, ms=7, ls="none",
                label=lab, mfc="none" if sp.type == "EP" else color)
        if sp.type != "EP":
            ax.annotate(sp.label, (xs[sp.index], ys[sp.index]), textcoords="offset points",
                        xytext=(5, 6), fontsize=9, color=color)


def _state_index(b0, state):
    if isinstance(state, str):
        if state not in b0.state_names:
            from .errors import InputError

            raise InputError(f"unknown state {state!r}; states: {', '.join(b0.state_names)}")
        return b0.state_names.index(state)
    if state is None:
        return _pick_state(b0)
    return int(state)


def plot_branch(branches, path: str | None = None, state: "str | int | None" = None,
                title: str | None = None):
    """Draw branches. Equilibria only: a state against the parameter and the largest real part of
    the eigenvalues (the stability margin). With a cycle branch: the bifurcation diagram (equilibria
    and the cycles' maximum and minimum of the state), the period, the Floquet multipliers in the
    complex plane with the unit circle, and stored orbits in phase space. Returns the figure."""
    if not isinstance(branches, (list, tuple)):
        branches = [branches]
    if any(b.kind.endswith("_curve") for b in branches):
        return plot_curves([b for b in branches if b.kind.endswith("_curve")], path, title)
    if any(b.kind == "cycles" for b in branches):
        return _plot_cycles(branches, path, state, title)
    return _plot_equilibria(branches, path, state, title)


def _plot_equilibria(branches, path, state, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b0 = branches[0]
    si = _state_index(b0, state)
    has_eigs = all("eigenvalues" in b.arrays for b in branches)
    fig, axes = plt.subplots(2 if has_eigs else 1, 1, figsize=(7.5, 6.5 if has_eigs else 4.2),
                             sharex=True, squeeze=False)
    axes = axes[:, 0]
    seen: set = set()
    colors = ["k", "tab:blue", "tab:green", "tab:purple", "tab:brown"]
    for j, b in enumerate(branches):
        ys = b.x[:, si]
        _draw(axes[0], b.values, ys, b.stable, colors[j % len(colors)])
        _mark(axes[0], b, ys, seen)
        if has_eigs:
            margin = np.max(b.eigenvalues.real, axis=1)
            _draw(axes[1], b.values, margin, b.stable, colors[j % len(colors)])
            _mark(axes[1], b, margin, set(seen))
    names = b0.state_names or tuple(f"x{i}" for i in range(b0.x.shape[1]))
    axes[0].set_ylabel(names[si])
    axes[0].plot([], [], "k-", lw=2.2, label="stable")
    axes[0].plot([], [], "k--", lw=1.0, label="unstable")
    axes[0].legend(loc="best", fontsize=8, ncol=2)
    axes[0].set_title(title or f"{b0.problem_name}: {b0.kind} in {b0.param}")
    if has_eigs:
        axes[1].axhline(0.0, color="0.6", lw=0.8)
        axes[1].set_ylabel("max Re λ")
    axes[-1].set_xlabel(b0.param)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig


def _plot_cycles(branches, path, state, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cyc = [b for b in branches if b.kind == "cycles"]
    eqs = [b for b in branches if b.kind == "equilibria"]
    c0 = cyc[0]
    si = 0 if state is None else _state_index(c0, state)
    names = c0.state_names or tuple(f"x{i}" for i in range(c0.x.shape[1]))
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    ax_d, ax_T, ax_mu, ax_o = axes.ravel()
    seen: set = set()
    for b in eqs:
        _draw(ax_d, b.values, b.x[:, si], b.stable, "k")
        _mark(ax_d, b, b.x[:, si], seen)
    colors = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown"]
    for j, b in enumerate(cyc):
        c = colors[j % len(colors)]
        _draw(ax_d, b.values, b.maximum[:, si], b.stable, c)
        _draw(ax_d, b.values, b.minimum[:, si], b.stable, c)
        _mark(ax_d, b, b.maximum[:, si], seen)
        _draw(ax_T, b.values, b.period, b.stable, c)
        _mark(ax_T, b, b.period, set(seen))
        mu = b.multipliers
        sc = ax_mu.scatter(mu.real.ravel(), mu.imag.ravel(),
                           c=np.repeat(b.values, mu.shape[1]), s=6, cmap="viridis")
        for sp in b.special_points:
            if sp.type != "EP" and "multipliers" in sp.data:
                z = np.array(sp.data["multipliers"])
                marker, color = MARKERS.get(sp.type, ("o", "k"))
                ax_mu.plot(z[:, 0], z[:, 1], marker=marker, color=color, ls="none", ms=7,
                           mfc="none", label=sp.label)
        if "orbits" in b.arrays:
            oi = b.orbit_index
            sj = (si + 1) % len(names)
            for k, idx in enumerate(oi):
                orb = b.orbits[k]
                ax_o.plot(orb[:, si], orb[:, sj], color=plt.cm.viridis(k / max(len(oi) - 1, 1)),
                          lw=1.6 if b.stable[idx] else 0.9, ls="-" if b.stable[idx] else "--",
                          label=f"{b.param}={b.values[idx]:.4g}" if k in (0, len(oi) - 1) else None)
            ax_o.set_xlabel(names[si])
            ax_o.set_ylabel(names[sj])
            ax_o.legend(fontsize=7)
    if not any("orbits" in b.arrays for b in cyc):
        ax_o.text(0.5, 0.5, "no orbits stored\n(contin po ... --store-orbits K)",
                  ha="center", va="center", transform=ax_o.transAxes)
    th = np.linspace(0, 2 * np.pi, 400)
    ax_mu.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8)
    ax_mu.set_aspect("equal", adjustable="datalim")
    ax_mu.set_xlabel("Re μ")
    ax_mu.set_ylabel("Im μ")
    fig.colorbar(sc, ax=ax_mu, label=c0.param, shrink=0.8)
    if ax_mu.get_legend_handles_labels()[0]:
        ax_mu.legend(fontsize=7, loc="lower left")
    ax_mu.set_title("Floquet multipliers")
    ax_d.plot([], [], "k-", lw=2.2, label="stable")
    ax_d.plot([], [], "k--", lw=1.0, label="unstable")
    ax_d.legend(fontsize=8, ncol=2)
    ax_d.set_ylabel(f"{names[si]} (cycles: max and min)")
    ax_d.set_xlabel(c0.param)
    ax_d.set_title(title or f"{c0.problem_name}: bifurcation diagram in {c0.param}")
    ax_T.set_ylabel("period")
    ax_T.set_xlabel(c0.param)
    ax_T.set_title("period of the cycles")
    ax_o.set_title("orbits")
    for ax in (ax_d, ax_T, ax_mu, ax_o):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig


CURVE_COLORS = {"hopf_curve": "tab:red", "fold_curve": "tab:blue", "lpc_curve": "tab:purple"}
CURVE_NAMES = {"hopf_curve": "Hopf (linear critical speed)", "fold_curve": "fold of equilibria",
               "lpc_curve": "fold of cycles (nonlinear critical speed)"}


def plot_curves(branches, path: str | None = None, title: str | None = None):
    """Two-parameter curves in the parameter plane (second parameter on the x axis), codim-2
    points labelled; with a Hopf curve, l1 along it with the subcritical stretches shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hopf = [b for b in branches if b.kind == "hopf_curve"]
    fig, axes = plt.subplots(2 if hopf else 1, 1, figsize=(8, 7.5 if hopf else 4.5),
                             sharex=True, squeeze=False)
    axes = axes[:, 0]
    ax = axes[0]
    b0 = branches[0]
    p1, p2 = b0.varying
    seen: set = set()
    for b in branches:
        P = b.param_values
        color = CURVE_COLORS.get(b.kind, "k")
        lab = CURVE_NAMES.get(b.kind, b.kind) if b.kind not in seen else None
        seen.add(b.kind)
        ax.plot(P[:, 1], P[:, 0], color=color, lw=2, label=lab)
        for sp in b.special_points:
            if sp.type == "EP":
                continue
            marker, mc = MARKERS.get(sp.type, ("o", "k"))
            ax.plot(P[sp.index, 1], P[sp.index, 0], marker=marker, color=mc, ms=8, ls="none",
                    label=sp.type if sp.type not in seen else None)
            seen.add(sp.type)
            ax.annotate(sp.label, (P[sp.index, 1], P[sp.index, 0]), textcoords="offset points",
                        xytext=(6, 6), fontsize=9, color=mc)
        ep = b.special_points[-1]
        if "limit" in ep.data:
            ax.axvline(ep.data["limit"], color="0.4", ls=":", lw=1)
            ax.annotate(f"no Hopf beyond {p2} = {ep.data['limit']:.5g}", (ep.data["limit"], 0.4),
                        xycoords=("data", "axes fraction"), textcoords="offset points",
                        xytext=(-4, 0), ha="right", va="center", fontsize=8, rotation=90)
    limits = [b.special_points[-1].data["limit"] for b in branches
              if "limit" in b.special_points[-1].data]
    if limits:
        # the Hopf curve runs off to infinity at the limit: keep the finite part readable
        finite = np.concatenate([b.param_values[:, 0] for b in branches if b.kind != "hopf_curve"]
                                + [b.param_values[:1, 0] for b in hopf])
        lo_ = np.nanmin(np.concatenate([b.param_values[:, 0] for b in branches]))
        hi_ = np.nanmax(finite)
        ax.set_ylim(lo_ / 1.5 if lo_ > 0 else lo_, 3 * hi_)
    if any(b.settings.get("log") for b in branches):
        ax.set_xscale("log")
    if any(b.settings.get("log1") for b in branches):
        ax.set_yscale("log")
    ax.set_ylabel(p1)
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3, which="both")
    ax.set_title(title or f"{b0.problem_name}: curves in ({p2}, {p1})")
    if hopf:
        ax2 = axes[1]
        for b in hopf:
            x, l1 = b.param_values[:, 1], b.l1
            ax2.plot(x, l1, color="tab:red", lw=1.8)
            ax2.fill_between(x, 0, l1, where=l1 > 0, color="tab:red", alpha=0.15,
                             label="subcritical (l1 > 0)" if b is hopf[0] else None)
            ax2.fill_between(x, 0, l1, where=l1 < 0, color="tab:green", alpha=0.15,
                             label="supercritical (l1 < 0)" if b is hopf[0] else None)
            for sp in b.special("GH"):
                ax2.plot(x[sp.index], 0.0, "P", color="tab:cyan", ms=9)
                ax2.annotate(sp.label, (x[sp.index], 0.0), textcoords="offset points",
                             xytext=(6, 6), fontsize=9)
        ax2.axhline(0, color="0.5", lw=0.8)
        ax2.set_ylabel("l1 along the Hopf curve")
        ax2.set_yscale("symlog", linthresh=1e-2)
        ax2.legend(fontsize=8)
        ax2.grid(alpha=0.3, which="both")
    axes[-1].set_xlabel(p2)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=120)
        plt.close(fig)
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .errors import InputError
    from .integrate import trajectory
    from .problem import load_problem

    if branch.kind != "cycles":
        raise InputError(f"phase portraits need a cycle branch, not {branch.kind!r}")
    problem = load_problem(problem) if problem is not None else branch.problem
    i, j = _state_index(branch, xstate), _state_index(branch, ystate)
    if at is None:
        idx = [sp.index for sp in branch.special_points]
    else:
        idx = [_point_at(branch, float(a)) for a in at]
    idx = sorted(set(idx))
    steps = steps or int(branch.settings.get("shooting_steps", 400))
    orbit = jax.jit(lambda x0, T, pv: trajectory(problem.f, x0, T, pv, steps, "rk4",
                                                 problem.g_or_none))
    fig, ax = plt.subplots(figsize=(7, 5.5))
    names = branch.state_names
    label_at = {sp.index: sp.label for sp in branch.special_points}
    span = 0.0
    for k, n in enumerate(idx):
        params = dict(branch.params)
        params[branch.param] = float(branch.values[n])
        pv = jnp.asarray(problem.param_vector(params))
        xs = np.asarray(orbit(jnp.asarray(branch.x[n]), float(branch.period[n]), pv))
        span = max(span, float(np.max(np.abs(xs[:, i]))))
        tag = f"{branch.param} = {branch.values[n]:.5g}"
        if n in label_at:
            tag += f" ({label_at[n]})"
        ax.plot(xs[:, i], xs[:, j], color=plt.cm.viridis(k / max(len(idx) - 1, 1)),
                lw=1.5 if branch.stable[n] else 0.9, ls="-" if branch.stable[n] else "--",
                label=tag + ("" if branch.stable[n] else ", unstable"))
    for value, name in _surface_lines(problem, i, dict(branch.params), 1.5 * max(span, 1e-12)):
        ax.axvline(value, color="tab:red", lw=0.8, ls=":")
        ax.annotate(name, (value, 1.0), xycoords=("data", "axes fraction"), fontsize=8,
                    color="tab:red", ha="center", va="bottom")
    ax.set_xlabel(names[i])
    ax.set_ylabel(names[j])
    ax.set_title(title or f"{branch.problem_name}: orbits in ({names[i]}, {names[j]})", pad=14)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig
