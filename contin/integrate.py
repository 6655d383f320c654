"""JAX integrators for autonomous systems ``x' = f(x, args)``: fixed-step explicit Runge–Kutta maps
(RK4, and the Dormand–Prince 5th-order formula used with fixed steps) and adaptive Dormand–Prince
5(4) with error control and Hairer's continuous (dense) output. Compiled, float64, differentiable in
forward mode (``jax.jvp`` through ``lax`` loops), ``vmap``-able.

Why contin has its own rather than using diffrax:

* Shooting needs the flow map ``φ(x0, T; p)`` to be a *smooth* function of ``(x0, T, p)``: a fixed
  number of steps of size ``T/N`` gives exactly that, so Newton's method and the continuation's
  test functions see no step-selection noise, and its JVPs are the exact derivatives of the discrete
  map (the monodromy matrix the Floquet multipliers come from).
* Non-smooth models (flange contact) must step *exactly onto* switching surfaces and record each
  crossing; the adaptive loop below keeps each step's dense output in hand (``_dense``) so the
  surface-stepping of a later issue is one more stage of the same loop body, not a new solver.
* The core stays small (numpy, scipy, jax): no equinox/diffrax dependency. ``benchmarks/
  bench_integrate.py`` compares accuracy and speed with diffrax.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

# -- tableaus ------------------------------------------------------------------------------------

RK4_A = ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0))
RK4_B = (1 / 6, 1 / 3, 1 / 3, 1 / 6)

DP_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
DP_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0)
DP_BHAT = (5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40)
# Hairer, Nørsett & Wanner, Solving ODEs I, dense output of DOPRI5 (routine CONTD5)
DP_D = (-12715105075 / 11282082432, 0.0, 87487479700 / 32700410799, -10690763975 / 1880347072,
        701980252875 / 199316789632, -1453857185 / 822651844, 69997945 / 29380423)

METHODS = ("rk4", "dopri5")


def _stages(f, x, h, args, A, k1=None):
    ks = [f(x, args) if k1 is None else k1]
    for row in A[1:]:
        xi = x + h * sum(a * k for a, k in zip(row, ks) if a != 0.0)
        ks.append(f(xi, args))
    return ks


def _tableau(method: str):
    if method == "rk4":
        return RK4_A, RK4_B
    if method == "dopri5":
        return DP_A[:6], DP_B[:6]
    raise ValueError(f"unknown method {method!r}; choose one of {METHODS}")


def rk_step(f: Callable, x, h, args, method: str = "rk4", k1=None, looped: bool = False):
    """One explicit Runge–Kutta step of size ``h`` (``k1``: the first stage, if already known);
    ``looped``: the stages as a ``fori_loop`` that writes ``f`` once — a quarter of the code to
    compile where a large ``f`` (the bogie's) is inlined many times (:func:`event_step`)."""
    A, B = _tableau(method)
    if not looped:
        ks = _stages(f, x, h, args, A, k1=k1)
        return x + h * sum(b * k for b, k in zip(B, ks) if b != 0.0)
    s = len(B)
    Am = jnp.asarray(np.array([list(r) + [0.0] * (s - len(r)) for r in A]), dtype=x.dtype)
    ks = jnp.zeros((s,) + x.shape, dtype=x.dtype)
    ks = ks if k1 is None else ks.at[0].set(k1)
    ks = jax.lax.fori_loop(0 if k1 is None else 1, s,
                           lambda i, ks: ks.at[i].set(f(x + h * (Am[i] @ ks), args)), ks)
    return x + h * (jnp.asarray(B, dtype=x.dtype) @ ks)


# -- switching surfaces ----------------------------------------------------------------------------
#
# A problem's switching surfaces are the zero sets of ``g(x, args) -> (k,)``; ``f`` is smooth on
# each side.  A fixed step that ends across a surface is split at the crossing time τ: a
# safeguarded Newton iteration on ``g_j = 0`` along the step's cubic Hermite interpolant, refined
# by two Newton steps on the Runge–Kutta step of size τ (it lands on the surface to rounding),
# the last differentiated implicitly (``dτ = −∂g/∂(x, p) / (dg/dτ)``), so JVPs of the flow
# include the crossing time's dependence on the state and parameters: the monodromy matrix of
# an orbit with flange contact is the exact derivative of the discrete flow.  The first stage
# after a crossing is evaluated on the surface, its derivative a hair inside the side the flow
# enters (``f`` is continuous there, its Jacobian is not).


def initial_sides(f: Callable, g: Callable, x, args):
    """``±1`` per surface: the side of each surface the state is on (on a surface: the side the
    flow moves into)."""
    gv = g(x, args)
    slope = jax.jvp(lambda y: g(y, args), (x,), (f(x, args),))[1]
    return jnp.where(gv > 0, 1.0, jnp.where(gv < 0, -1.0, jnp.where(slope >= 0, 1.0, -1.0)))


def _bracketed_root(G, lo, hi, glo, tau, iters: int = 10):
    """Zero of ``G`` in ``[lo, hi]`` (``G(lo)`` has sign of ``glo``, ``G(hi)`` the other one):
    Newton's method, bisection when it leaves the bracket.  Returns the root (no derivative)."""

    def body(_, c):
        lo, hi, tau = c
        G0, dG = jax.jvp(G, (tau,), (jnp.ones_like(tau),))
        left = jnp.sign(G0) == jnp.sign(glo)
        lo = jnp.where(left, tau, lo)
        hi = jnp.where(left, hi, tau)
        new = tau - G0 / jnp.where(dG == 0, jnp.inf, dG)
        ok = (new > lo) & (new < hi) & jnp.isfinite(new)
        tau = jnp.where(G0 == 0, tau, jnp.where(ok, new, 0.5 * (lo + hi)))
        return lo, hi, tau

    _, _, tau = jax.lax.fori_loop(0, iters, body, (lo, hi, tau))
    return jax.lax.stop_gradient(tau)


def _implicit(G, tau_star):
    """The root ``τ*`` of ``G`` with its implicit derivative ``−∂G / (dG/dτ)``."""
    Gv = G(tau_star)
    dG = jax.jvp(G, (tau_star,), (jnp.ones_like(tau_star),))[1]
    return tau_star - Gv / jax.lax.stop_gradient(jnp.where(dG == 0, jnp.inf, dG))


class Crossings(NamedTuple):
    """Surface crossings inside one step (``K`` slots; ``surface == -1``: unused)."""

    dt: jnp.ndarray        # (K,) time from the step's start
    surface: jnp.ndarray   # (K,) index into the problem's surfaces
    direction: jnp.ndarray  # (K,) +1: g increases through zero, -1: decreases
    x: jnp.ndarray         # (K, n) state on the surface


def _no_crossings(x, K):
    return Crossings(jnp.zeros(K), -jnp.ones(K, dtype=jnp.int32), jnp.zeros(K),
                     jnp.zeros((K,) + x.shape))


def event_step(f: Callable, g: Callable, x, sides, h, args, method: str = "rk4",
               max_crossings: int = 3):
    """One step of size ``h`` that stops exactly on every switching surface it crosses.

    Returns ``(x(t + h), sides, Crossings)``.  Each surface is crossed at most once per step
    (one crossed twice within a step, near grazing, is taken as not crossed; ``sides`` is
    re-synchronised at the next step)."""
    x1 = rk_step(f, x, h, args, method, looped=True)
    g_end = g(x1, args)
    # a side that disagrees clearly with the state (a missed double crossing) is corrected
    g_now = g(x, args)
    wrong = (g_now * sides < 0) & (jnp.abs(g_now) > 1e-10 * (jnp.abs(g_now) + jnp.abs(g_end)))
    sides = jnp.where(wrong, -sides, sides)
    K = max_crossings

    def smooth(_):
        return x1, sides, _no_crossings(x, K)

    def through(_):
        def cond(c):
            return c[3] > 0

        def body(c):
            x, g0, sides, rem, entering, used, count, rec = c
            # first stage: f(x); right after a crossing its derivative is taken a hair inside
            # the side the flow enters (x_n = x otherwise, and k1 is plainly f(x))
            sg = jax.lax.stop_gradient
            sga = jax.tree_util.tree_map(sg, args)
            fx = f(sg(x), sga)     # its value only (the derivative is fn's)
            nudge = jnp.where(entering, 1e-10 * rem, 0.0)
            fn = f(x + sg(nudge * fx), args)
            k1 = fx + fn - sg(fn)
            step = lambda tau: rk_step(f, x, tau, args, method, k1=k1, looped=True)
            xe = step(rem)
            ge = g(xe, args)
            crossed = (ge * sides < 0) & ~used & (count < K)
            frac = jnp.where(crossed, g0 / jnp.where(g0 == ge, 1.0, g0 - ge), jnp.inf)
            j = jnp.argmin(frac)
            hit = jnp.any(crossed)
            def locate(_):
                # the crossing on the cubic Hermite interpolant of the sub-step, one Newton
                # correction on the Runge–Kutta step, then the correction that carries the
                # implicit derivative dτ = −∂g_j/(dg_j/dτ); all but that last on stop-gradient
                # inputs (no derivative traced)
                xa, fa, xb, hr = sg(x), fx, sg(xe), sg(rem)
                fe = f(xb, sga)

                def hermite(tau):
                    th = tau / hr
                    return ((2 * th**3 - 3 * th**2 + 1) * xa
                            + (th**3 - 2 * th**2 + th) * hr * fa
                            + (-2 * th**3 + 3 * th**2) * xb + (th**3 - th**2) * hr * fe)

                Gj = lambda tau: g(hermite(tau), sga)[j]
                tau0 = jnp.clip(sg(frac[j]), 0.0, 1.0) * rem
                tau_star = _bracketed_root(Gj, jnp.zeros_like(hr), hr, sides[j], tau0)
                step_sg = lambda tau: rk_step(f, xa, tau, sga, method, k1=sg(k1), looped=True)

                def newton(i, c):   # i = 1: only dx/dτ, dg/dτ at the corrected root
                    tau, _, _ = c
                    xs, dxs = jax.jvp(step_sg, (tau,), (jnp.ones_like(tau),))
                    gs, dgs = jax.jvp(lambda z: g(z, sga), (xs,), (dxs,))
                    den = jnp.where(dgs[j] == 0, jnp.inf, dgs[j])
                    return jnp.where(i == 0, jnp.clip(tau - gs[j] / den, 0.0, hr), tau), dxs, den

                tau_star, dxs, den = jax.lax.fori_loop(
                    0, 2, newton, (tau_star, jnp.zeros_like(x), jnp.ones_like(tau_star)))
                # (the term d(dx/dτ)·corr of its derivative, corr at rounding level, is dropped)
                xs = step(tau_star)
                gs = g(xs, args)
                corr = -gs[j] / den
                dgs = jax.jvp(lambda z: g(z, sga), (sg(xs),), (dxs,))[1]
                return tau_star + corr, xs + dxs * corr, gs + dgs * corr

            # the last sub-step of a step (nothing more crossed) skips the search
            tau, xs, gs_c = jax.lax.cond(hit, locate, lambda _: (rem, xe, ge), None)
            slot = jnp.minimum(count, K - 1)
            rec = Crossings(
                jnp.where(hit, rec.dt.at[slot].set(h - rem + tau), rec.dt),
                jnp.where(hit, rec.surface.at[slot].set(j.astype(jnp.int32)), rec.surface),
                jnp.where(hit, rec.direction.at[slot].set(-sides[j]), rec.direction),
                jnp.where(hit, rec.x.at[slot].set(xs), rec.x))
            x_new = jnp.where(hit, xs, xe)
            g_new = jnp.where(hit, gs_c.at[j].set(0.0), ge)
            rem_new = jnp.where(hit, rem - tau, 0.0 * rem)
            sides = jnp.where(hit, sides.at[j].multiply(-1.0), sides)
            used = jnp.where(hit, used.at[j].set(True), used)
            return (x_new, g_new, sides, rem_new, hit, used, count + hit.astype(count.dtype), rec)

        init = (x, g_now, sides, jnp.asarray(h, dtype=x.dtype), jnp.asarray(False),
                jnp.zeros(sides.shape, dtype=bool), jnp.asarray(0), _no_crossings(x, K))
        xN, _, sidesN, _, _, _, _, rec = jax.lax.while_loop(cond, body, init)
        return xN, sidesN, rec

    hit_any = jnp.any(g_end * sides < 0)
    return jax.lax.cond(hit_any, through, smooth, None)


def event_step_batched(f: Callable, g: Callable, X, S, h, P, method: str = "rk4",
                       max_crossings: int = 3, group: int = 4):
    """:func:`event_step` for a batch of ``B`` independent states ``X (B, n)`` with sides
    ``S (B, k)`` and arguments ``P`` (leading axis ``B``).

    ``jax.vmap(event_step)`` would turn its ``cond`` into a select: every lane would pay for the
    crossing search (root finding and two extra Runge–Kutta steps) at every step.  Here all lanes
    take the plain step together; only when some lane changed the side of a surface are those
    lanes gathered, ``group`` at a time, and re-stepped by :func:`event_step` itself (the same
    arithmetic as one lane alone), then scattered back.
    """
    B = X.shape[0]
    K = max_crossings
    step = jax.vmap(lambda x, p: rk_step(f, x, h, p, method))
    gv = jax.vmap(g)
    X1 = step(X, P)
    G1, G0 = gv(X1, P), gv(X, P)
    wrong = (G0 * S < 0) & (jnp.abs(G0) > 1e-10 * (jnp.abs(G0) + jnp.abs(G1)))
    S1 = jnp.where(wrong, -S, S)
    pending = jnp.any(G1 * S1 < 0, axis=1)
    empty = jax.vmap(lambda x: _no_crossings(x, K))(X)
    G = min(int(group), B)
    if G == 1:   # one lane at a time: event_step itself, its conds stay conds
        def one(x, s, p):
            r = event_step(f, g, x[0], s[0], h, jax.tree_util.tree_map(lambda v: v[0], p),
                           method, K)
            return jax.tree_util.tree_map(lambda v: v[None], r)
    else:
        one = jax.vmap(lambda x, s, p: event_step(f, g, x, s, h, p, method, K))

    def through(_):
        def cond(c):
            return jnp.any(c[0])

        def body(c):
            pend, Xo, So, rec = c
            idx = jnp.argsort(~pend, stable=True)[:G]
            valid = pend[idx]
            take = lambda a: jax.tree_util.tree_map(lambda v: v[idx], a)
            xn, sn, rn = one(X[idx], S[idx], take(P))

            def put(big, small):
                m = valid.reshape((G,) + (1,) * (small.ndim - 1))
                return big.at[idx].set(jnp.where(m, small, big[idx]))

            Xo, So = put(Xo, xn), put(So, sn)
            rec = jax.tree_util.tree_map(put, rec, rn)
            return pend.at[idx].set(False), Xo, So, rec

        return jax.lax.while_loop(cond, body, (pending, X1, S1, empty))[1:]

    return jax.lax.cond(jnp.any(pending), through, lambda _: (X1, S1, empty), None)


def trajectory_batched(f: Callable, X0, T, P, n_steps: int, method: str = "rk4", surfaces=None,
                       group: int = 4):
    """:func:`trajectory` (with ``crossings=True``) for a batch ``X0 (B, n)``, ``P`` (leading
    axis ``B``): states ``(B, n_steps + 1, n)`` and per-step :class:`Crossings` with leading axes
    ``(B, n_steps)``; crossings are stepped as by :func:`event_step_batched`."""
    h = T / n_steps
    S0 = jax.vmap(lambda x, p: initial_sides(f, surfaces, x, p))(X0, P)

    def body(c, _):
        X, S = c
        X1, S1, rec = event_step_batched(f, surfaces, X, S, h, P, method, group=group)
        return (X1, S1), (X1, rec)

    _, (xs, recs) = jax.lax.scan(body, (X0, S0), None, length=n_steps)
    xs = jnp.concatenate([X0[None], xs])
    swap = lambda a: jnp.swapaxes(a, 0, 1)
    return swap(xs), jax.tree_util.tree_map(swap, recs)


def flow(f: Callable, x0, T, args, n_steps: int, method: str = "rk4", surfaces=None):
    """``φ(x0, T)``: ``n_steps`` fixed steps of size ``T/n_steps`` (smooth in ``x0``, ``T``, args);
    with ``surfaces`` (``g(x, args) -> (k,)``) the steps stop exactly on each crossing."""
    h = T / n_steps
    if surfaces is None:
        return jax.lax.fori_loop(0, n_steps, lambda i, x: rk_step(f, x, h, args, method), x0)
    sides = initial_sides(f, surfaces, x0, args)

    body = lambda i, c: event_step(f, surfaces, c[0], c[1], h, args, method)[:2]
    return jax.lax.fori_loop(0, n_steps, body, (x0, sides))[0]


def trajectory(f: Callable, x0, T, args, n_steps: int, method: str = "rk4", surfaces=None,
               crossings: bool = False):
    """States at ``t_i = i T / n_steps``, ``i = 0..n_steps``: an ``(n_steps + 1, n)`` array.

    With ``surfaces`` and ``crossings=True`` also the :class:`Crossings` of every step (arrays
    with a leading axis of ``n_steps``; crossing times measured from each step's start).
    """
    h = T / n_steps
    if surfaces is None:
        def body(x, _):
            x1 = rk_step(f, x, h, args, method)
            return x1, x1

        _, xs = jax.lax.scan(body, x0, None, length=n_steps)
        return jnp.concatenate([x0[None], xs])

    def body_s(c, _):
        x, s = c
        x1, s, rec = event_step(f, surfaces, x, s, h, args, method)
        return (x1, s), (x1, rec)

    _, (xs, recs) = jax.lax.scan(body_s, (x0, initial_sides(f, surfaces, x0, args)), None,
                                 length=n_steps)
    xs = jnp.concatenate([x0[None], xs])
    return (xs, recs) if crossings else xs


# -- adaptive Dormand–Prince 5(4) with dense output --------------------------------------------

class Solution(NamedTuple):
    """Result of :func:`solve`: final state, states at ``ts``, work counters, surface crossings."""

    t: jnp.ndarray          # final time reached
    x: jnp.ndarray          # state at that time
    ts: jnp.ndarray         # requested output times
    xs: jnp.ndarray         # states at ts (NaN where not reached)
    n_steps: jnp.ndarray    # accepted steps
    n_rejected: jnp.ndarray
    nfev: jnp.ndarray
    status: jnp.ndarray     # 0 success, 1 max_steps reached, 2 step size underflow (a state
    #                         that stays non-finite when retried, or a problem too stiff)
    crossings: "Crossings | None" = None  # surface crossings (``dt`` is the absolute time)
    n_crossings: jnp.ndarray | None = None  # how many happened (only the first slots are kept)


def _dense(x0, x1, ks, h):
    """Hairer's continuous extension on one step: a function of θ in [0, 1]."""
    r2 = x1 - x0
    r3 = h * ks[0] - r2
    r4 = r2 - h * ks[6] - r3
    r5 = h * sum(d * k for d, k in zip(DP_D, ks) if d != 0.0)
    return lambda th: x0 + th * (r2 + (1 - th) * (r3 + th * (r4 + (1 - th) * r5)))


def solve(f: Callable, x0, t_end, args, *, ts=None, rtol: float = 1e-9, atol: float = 1e-12,
          h0=None, max_steps: int = 100_000, surfaces=None, max_crossings: int = 256,
          report: Callable | None = None, report_every: int = 256) -> Solution:
    """Integrate from ``t = 0`` to ``t_end`` with adaptive DOPRI5; states at ``ts`` by dense output.

    ``report(t)``: a host function called (``jax.debug.callback``) every ``report_every``
    accepted steps with the time reached — progress from inside the one compiled loop, which
    leaves the steps, and so the solution, exactly as without it.

    ``surfaces``: optional ``g(x, args) -> (k,)``.  An accepted step that changes the side of a
    surface is cut at the crossing, located on the step's dense output by Newton's method (with
    bisection as a safeguard); the solution steps exactly onto the surface, records the crossing
    (time, state, surface index, direction) and goes on from there.  The first ``max_crossings``
    crossings are kept.

    Step-size decisions are taken out of differentiation (``stop_gradient``): JVPs are those of the
    discrete map with the chosen steps (crossing times are differentiated implicitly).
    """
    x0 = jnp.asarray(x0, dtype=jnp.float64)
    t_end = jnp.asarray(t_end, dtype=jnp.float64)
    ts = jnp.zeros((0,)) if ts is None else jnp.asarray(ts, dtype=jnp.float64)
    n_out = ts.shape[0]
    k1 = f(x0, args)
    if h0 is None:
        scale = atol + rtol * jnp.abs(x0)
        d0 = jnp.sqrt(jnp.mean((x0 / scale) ** 2))
        d1 = jnp.sqrt(jnp.mean((k1 / scale) ** 2))
        h0 = jnp.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / d1)
    h0 = jnp.minimum(jnp.asarray(h0, dtype=jnp.float64), t_end)
    # a field that is not finite at the start (e.g. outside a contact table): fail at once
    h0 = jnp.where(jnp.all(jnp.isfinite(k1)), h0, jnp.nan)
    xs0 = jnp.full((n_out,) + x0.shape, jnp.nan)
    use_s = surfaces is not None
    if use_s:
        sides0 = initial_sides(f, surfaces, x0, args)
        ev0 = (sides0, jnp.zeros(sides0.shape, dtype=bool), _no_crossings(x0, max_crossings),
               jnp.asarray(0))
    else:
        ev0 = ()

    def cond(s):
        t, x, k1, h, xs, j, nst, nrej, nfev, status, ev = s
        return (t < t_end) & (status == 0) & jnp.isfinite(h)

    def crossing(t, x, x1, k1_next, h, interp, accept, ev):
        """Cut the step at the first surface crossed: (h_eff, x_end, k1_end, ev, nfev)."""
        sides, fresh, rec, count = ev
        g0, ge = surfaces(x, args), surfaces(x1, args)
        wrong = (g0 * sides < 0) & ~fresh & (jnp.abs(g0) > 1e-10 * (jnp.abs(g0) + jnp.abs(ge)))
        sides = jnp.where(wrong & accept, -sides, sides)
        crossed = accept & (ge * sides < 0) & ~fresh
        hit = jnp.any(crossed)

        def cut(_):
            frac = jnp.where(crossed, g0 / jnp.where(g0 == ge, 1.0, g0 - ge), jnp.inf)
            jj = jnp.argmin(frac)
            G = lambda th: surfaces(interp(th), args)[jj]
            th = _bracketed_root(G, jnp.asarray(0.0), jnp.asarray(1.0), sides[jj],
                                 jnp.clip(jax.lax.stop_gradient(frac[jj]), 0.0, 1.0))
            th = _implicit(G, th)
            xs_ = interp(th)
            slot = jnp.minimum(count, max_crossings - 1)
            keep = count < max_crossings
            rec2 = Crossings(
                jnp.where(keep, rec.dt.at[slot].set(t + th * h), rec.dt),
                jnp.where(keep, rec.surface.at[slot].set(jj.astype(jnp.int32)), rec.surface),
                jnp.where(keep, rec.direction.at[slot].set(-sides[jj]), rec.direction),
                jnp.where(keep, rec.x.at[slot].set(xs_), rec.x))
            return (th * h, xs_, f(xs_, args), (sides.at[jj].multiply(-1.0),
                                                jnp.zeros_like(fresh).at[jj].set(True),
                                                rec2, count + 1))

        def keep_step(_):
            return h, x1, k1_next, (sides, jnp.where(accept, jnp.zeros_like(fresh), fresh), rec,
                                    count)

        return jax.lax.cond(hit, cut, keep_step, None)

    def body(s):
        t, x, k1, h, xs, j, nst, nrej, nfev, status, ev = s
        h = jax.lax.stop_gradient(jnp.minimum(h, t_end - t))
        ks = _stages(f, x, h, args, DP_A, k1=k1)
        x1 = x + h * sum(b * k for b, k in zip(DP_B, ks) if b != 0.0)
        ks.append(f(x1, args))
        err_vec = h * sum((b - bh) * k for b, bh, k in zip(DP_B + (0.0,), DP_BHAT, ks))
        scale = atol + rtol * jnp.maximum(jnp.abs(x), jnp.abs(x1))
        err = jax.lax.stop_gradient(jnp.sqrt(jnp.mean((err_vec / scale) ** 2)))
        finite = jnp.all(jnp.isfinite(x1))
        accept = (err <= 1.0) & finite
        factor = jnp.clip(0.9 * jnp.where(err > 0, err, 1e-10) ** (-0.2), 0.2, 5.0)
        h_new = jax.lax.stop_gradient(jnp.where(finite, h * factor, 0.25 * h))
        # outputs inside (t, t + h] from this step's dense output
        interp = _dense(x, x1, ks, h)
        if use_s:
            h_eff, x_end, k1_end, ev = crossing(t, x, x1, ks[6], h, interp, accept, ev)
        else:
            h_eff, x_end, k1_end = h, x1, ks[6]

        def save(c):
            xs, j = c
            th = (ts[j] - t) / h
            return xs.at[j].set(interp(th)), j + 1

        def more(c):
            xs, j = c
            return (j < n_out) & accept & (ts[jnp.minimum(j, n_out - 1)] <= t + h_eff)

        xs, j = jax.lax.while_loop(more, save, (xs, j)) if n_out else (xs, j)
        t = jnp.where(accept, t + h_eff, t)
        x = jnp.where(accept, x_end, x)
        k1 = jnp.where(accept, k1_end, k1)
        nst = nst + accept.astype(nst.dtype)
        nrej = nrej + (~accept).astype(nrej.dtype)
        status = jnp.where(nst + nrej >= max_steps, 1, status)
        status = jnp.where(h_new < 1e-14 * jnp.maximum(jnp.abs(t), 1.0), 2, status)
        if report is not None:
            due = accept & (nst % report_every == 0)
            jax.lax.cond(due, lambda tt: jax.debug.callback(report, tt), lambda tt: None,
                         jax.lax.stop_gradient(t))
        return t, x, k1, h_new, xs, j, nst, nrej, nfev + 6, status, ev

    zero = jnp.asarray(0)
    init = (jnp.asarray(0.0), x0, k1, h0, xs0, zero, zero, zero, jnp.asarray(1), zero, ev0)
    t, x, _, _, xs, _, nst, nrej, nfev, status, ev = jax.lax.while_loop(cond, body, init)
    status = jnp.where(jnp.all(jnp.isfinite(k1)), status, 2)  # k1: the field at x0
    if use_s:
        return Solution(t, x, ts, xs, nst, nrej, nfev, status, ev[2], ev[3])
    return Solution(t, x, ts, xs, nst, nrej, nfev, status)


def make_flow(f: Callable, n_steps: int, method: str = "rk4", surfaces=None):
    """A ``(x0, T, args) -> φ(x0, T)`` closure with the step count and method fixed."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {METHODS}")
    return lambda x0, T, args: flow(f, x0, T, args, n_steps, method, surfaces)


def order_estimate(errors, steps) -> float:
    """Observed convergence order from errors at two or more step counts (least squares)."""
    return float(-np.polyfit(np.log(np.asarray(steps, float)), np.log(np.asarray(errors)), 1)[0])
