"""Figures at chosen points of one branch: the Floquet multipliers (cycles) or eigenvalues
(equilibria) at a special point (:func:`plot_multipliers`, ``contin plot --multipliers``) and
the orbits of a cycle branch at parameter values in a state plane (:func:`plot_phase`,
``contin plot --phase``).  Shared style and helpers: :mod:`contin.plot_common`.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .plot_common import (branch_name, file_name, pyplot, save_and_close, state_index,
                          state_names, units_of)
from .units import label as unit_label
from .units import unit

# -- multipliers and eigenvalues at a special point ---------------------------------------------

def _at_label(branches, label: str) -> list:
    """``(branch, point)`` for every equilibrium or cycle branch with a point of that label
    (case-insensitive), else one error line listing the labels there are."""
    found, where = [], []
    for b in branches:
        if b.kind not in ("equilibria", "cycles"):
            where.append(f"{file_name(b)} is a {b.kind.replace('_', ' ')}")
            continue
        sp = next((p for p in b.special_points if p.label.lower() == str(label).lower()), None)
        if sp is None:
            where.append(f"{file_name(b)} has {', '.join(b.labels()) or 'none'}")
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
    plt = pyplot()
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
    save_and_close(fig, path)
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

    plt = pyplot()
    if branch.kind != "cycles":
        raise InputError(f"phase portraits need a cycle branch, not {branch.kind!r}")
    i, j = state_index(branch, xstate), state_index(branch, ystate)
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
    names = state_names(branch)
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
    save_and_close(fig, path, dpi=120)
    return fig
