"""Defining systems of special points: ``G(z, pvec, a) = 0`` with ``z`` the point's unknowns (the
state or orbit, eigenvectors or null vectors, the critical parameters) and ``a`` fixed
normalisation vectors, so that ``G_z`` is non-singular at a simple special point of its type.

They are what the implicit function theorem needs (:mod:`contin.sensitivity`): ``dz/dp =
−G_z⁻¹ G_p``. :func:`defining_system` builds the system of a located special point (its
unknowns started from the point, the normalisation vectors taken there). The row builders (``fold_rows``, ``hopf_rows``, ``bt_rows``) are shared with the
two-parameter curves, which continue the same systems.

| type | unknowns ``z`` | equations |
| --- | --- | --- |
| LP | ``x, w, v`` | ``f = 0, A w = 0, c·w = 1`` |
| H | ``x, q_r, q_i, ω, v`` | ``f = 0, A q = iω q, c·q_r = 1, c·q_i = 0`` |
| BP (symmetric) | ``x, w, v`` | LP's rows and ``P_a x = 0`` (least squares: it is a fold of the branch restricted to the symmetric subspace) |
| GH | H's and a second parameter | H's rows and ``Re c1 = 0`` |
| BT | ``x, q0, q1, v1, v2`` | ``f = 0, A q0 = 0, A q1 = q0, c·q0 = 1, c·q1 = 0`` |
| LPC | ``y, w, v`` (``y = (x0, T)``) | ``R(y) = 0, R_y w = 0, c·w = 1`` |
| PD | ``y, q, v`` | ``R = 0, M q = −q, c·q = 1`` |
| NS | ``y, q_r, q_i, θ, v`` | ``R = 0, M q = e^{iθ} q, c·q_r = 1, c·q_i = 0`` |
| BPC (symmetric) | ``y, q, v`` | ``R = 0, S M½ q = −q, c·q = 1`` (``M½`` the half-period map's Jacobian) |

``R`` is the single-shooting residual ``[φ(x0, T) − x0 ; (x0 − x_r)·f(x_r)]`` and ``M =
∂φ/∂x0`` the monodromy matrix, both through the branch's own integrator (steps, scheme, the
switching surfaces stepped onto exactly), so that a cycle point here is the point of the same
discrete map the branch located. The module is long because it holds one system per point type
(ten of them), each short; they share the row builders and the shooting pieces above them.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InputError

#: special-point types with a defining system here
SUPPORTED = ("LP", "H", "BP", "GH", "BT", "LPC", "PD", "NS", "BPC", "GR")


# -- rows shared with the two-parameter curves ----------------------------------------------------
def fold_rows(g, x, w, c):
    """``f = 0, A w = 0, c·w = 1`` for ``g = f(·, p)`` (``A w`` by one JVP)."""
    return jnp.concatenate([g(x), jax.jvp(g, (x,), (w,))[1], (c @ w - 1.0)[None]])


def hopf_rows(g, x, qr, qi, omega, c):
    """``f = 0, A q_r + ω q_i = 0, A q_i − ω q_r = 0, c·q_r = 1, c·q_i = 0`` (``A q = iω q``)."""
    Aqr = jax.jvp(g, (x,), (qr,))[1]
    Aqi = jax.jvp(g, (x,), (qi,))[1]
    return jnp.concatenate([g(x), Aqr + omega * qi, Aqi - omega * qr,
                            jnp.stack([c @ qr - 1.0, c @ qi])])


def bt_rows(g, x, v, w, c):
    """``f = 0, A v = 0, A w = v, c·v = 1, c·w = 0``: a double zero eigenvalue (Bogdanov–Takens)."""
    Av = jax.jvp(g, (x,), (v,))[1]
    Aw = jax.jvp(g, (x,), (w,))[1]
    return jnp.concatenate([g(x), Av, Aw - v, jnp.stack([c @ v - 1.0, c @ w])])


# -- the first Lyapunov coefficient as a differentiable function -----------------------------------
def _real_form(g, x, *vs):
    """The ``len(vs)``-th derivative of ``g`` at ``x`` along the real directions ``vs``."""
    h = g
    for v in vs[:-1]:
        h = (lambda k, d: (lambda z: jax.jvp(k, (z,), (d,))[1]))(h, v)
    return jax.jvp(h, (x,), (vs[-1],))[1]


def complex_form(g, x, *vs):
    """A real multilinear form on complex vectors, by expanding each into its real and imaginary
    parts: the ``2^k`` real forms in one vmapped pass (one trace, not ``2^k``)."""
    combos = list(itertools.product(*[((v.real, 1.0), (v.imag, 1j)) for v in vs]))
    stacks = [jnp.stack([c[i][0] for c in combos]) for i in range(len(vs))]
    factors = jnp.asarray([np.prod([c[i][1] for i in range(len(vs))]) for c in combos])
    forms = jax.vmap(lambda *d: _real_form(g, x, *d))(*stacks)
    return factors @ forms.astype(factors.dtype)


def first_lyapunov(g, x, omega, border):
    """``c1`` (complex) of ``g = f(·, p)`` at a Hopf point ``x`` with frequency ``omega``,
    differentiable in ``x``, ``omega`` and the parameters inside ``g`` (to fourth derivatives of f).

    ``q`` and the adjoint ``p`` come from bordered solves with the fixed vectors of ``border``
    (``qb, qc`` for ``q``; ``pb, pc`` for ``p``), never from ``eig``, whose phase and scaling
    jump from one call to the next: ``[[A − iω, qb], [qc^H, 0]] (q, s) = (0, 1)``, then ``|q| = 1``;
    ``[[Aᵀ + iω, pb], [pc^H, 0]] (p, s) = (0, 1)``, then ``⟨p, q⟩ = 1``. ``c1`` does not depend on
    the phase the borders give ``q`` (``q → e^{iα} q`` takes ``p → e^{iα} p``)."""
    n = x.shape[0]
    A = jax.jacfwd(g)(x).astype(jnp.complex128)
    eye = jnp.eye(n, dtype=jnp.complex128)
    e = jnp.zeros(n + 1, dtype=jnp.complex128).at[n].set(1.0)

    def bordered(M, b, c):
        K = jnp.block([[M, b[:, None]], [jnp.conj(c)[None, :], jnp.zeros((1, 1), M.dtype)]])
        return jnp.linalg.solve(K, e)[:n]

    q = bordered(A - 1j * omega * eye, border["qb"], border["qc"])
    q = q / jnp.sqrt(jnp.vdot(q, q).real)
    p = bordered(A.T + 1j * omega * eye, border["pb"], border["pc"])
    p = p / jnp.conj(jnp.vdot(p, q))
    qb = jnp.conj(q)
    h11 = jnp.linalg.solve(A, complex_form(g, x, q, qb))
    h20 = jnp.linalg.solve(2j * omega * eye - A, complex_form(g, x, q, q))
    return 0.5 * jnp.vdot(p, complex_form(g, x, q, q, qb) - 2 * complex_form(g, x, q, h11)
                          + complex_form(g, x, qb, h20))


def hopf_borders(A: np.ndarray, omega: float) -> dict:
    """Fixed bordering vectors for :func:`first_lyapunov` at a Hopf point with Jacobian ``A``: the
    eigenvectors ``q0`` (``A q0 = iω q0``) and ``p0`` (``Aᵀ p0 = −iω p0``) of ``eig`` at this one
    point (``qb = p0, qc = q0``; ``pb = q0, pc = p0``)."""
    lam, V = np.linalg.eig(A)
    q0 = V[:, int(np.argmin(np.abs(lam - 1j * omega)))]
    lam, V = np.linalg.eig(A.T)
    p0 = V[:, int(np.argmin(np.abs(lam + 1j * omega)))]
    return {"qb": jnp.asarray(p0), "qc": jnp.asarray(q0), "pb": jnp.asarray(q0),
            "pc": jnp.asarray(p0)}


def eigenvector(A: np.ndarray, target: complex):
    """``(q, c)``: the eigenvector of ``A`` whose eigenvalue is nearest ``target``, normalised as
    :func:`hopf_rows` wants: ``c = Re q`` scaled so that ``c·q_r = 1`` and ``c·q_i = 0`` (the
    phase chosen so that ``q_r ⊥ q_i``; for a real eigenvector ``c·q = 1``)."""
    lam, V = np.linalg.eig(A)
    q = V[:, int(np.argmin(np.abs(lam - target)))]
    q = q / np.linalg.norm(q)
    phase = 0.5 * np.arctan2(-2 * (q.real @ q.imag), (q.real @ q.real) - (q.imag @ q.imag))
    q = q * np.exp(1j * phase)
    c = q.real / (q.real @ q.real)
    return q / (c @ q), c


@dataclasses.dataclass
class DefiningSystem:
    """A point's system ``G(z, pvec, a)``: the unknowns ``z`` (refined by :func:`solve`), the
    parameter vector, the fixed arguments ``a``, where the critical parameters and the other
    quantities sit in ``z`` (an index) or how they are computed (``(z, pvec, a) -> scalar``)."""

    key: tuple
    G: Callable
    z: np.ndarray
    pvec: np.ndarray
    a: dict
    critical: dict
    quantities: dict
    least_squares: bool = False


# -- the systems of each point type --------------------------------------------------------------
def _with(pvec, k, values):
    return pvec.at[k].set(values)


def _jacobian(problem, x, pvec) -> np.ndarray:
    jac = problem.cached("sensitivity-jac", lambda: jax.jit(jax.jacfwd(problem.f)))
    return np.asarray(jac(jnp.asarray(x, float), jnp.asarray(pvec)))


def _lp(problem, x, pvec, k, v):
    n = problem.n
    U, s, Vt = np.linalg.svd(_jacobian(problem, x, pvec))
    w = Vt[-1]
    c = w / (w @ w)

    def G(z, p, a):
        pp = _with(p, a["k"], z[2 * n:])
        return fold_rows(lambda y: problem.f(y, pp), z[:n], z[n:2 * n], a["c"])

    return DefiningSystem(("LP",), G, np.concatenate([x, w, [v]]), pvec,
                          {"k": jnp.asarray([k]), "c": jnp.asarray(c)}, {}, {})


def _symmetric_bp(problem, x, pvec, k, v, label):
    """A branch point that persists because of a symmetry: LP's rows and ``P_a x = 0``."""
    S = problem.symmetry
    if S is None:
        raise InputError(f"{label}: a branch point persists under parameter changes only when a "
                         "symmetry forces it; this problem declares none (symmetry=), so the BP "
                         "moves off the branch and has no sensitivity")
    n = problem.n
    w_, V = np.linalg.eigh(0.5 * (S + S.T)) if np.allclose(S, S.T) else np.linalg.eig(S)
    Pa = np.real(V[:, np.real(w_) < 0]).T
    if Pa.shape[0] == 0 or np.max(np.abs(Pa @ x)) > 1e-8 * (1 + np.max(np.abs(x))):
        raise InputError(f"{label}: the equilibrium is not symmetric (S x ≠ x), so this branch "
                         "point is not forced by the symmetry and has no sensitivity")
    base = _lp(problem, x, pvec, k, v)

    def G(z, p, a):
        return jnp.concatenate([base.G(z, p, a), a["Pa"] @ z[:n]])

    return dataclasses.replace(base, key=("BP",), G=G, a={**base.a, "Pa": jnp.asarray(Pa)},
                               least_squares=True)


def _hopf(problem, x, pvec, k, v, omega, with_l1: bool = True):
    n = problem.n
    A = _jacobian(problem, x, pvec)
    q, c = eigenvector(A, 1j * omega)
    borders = hopf_borders(A, omega)

    def G(z, p, a):
        pp = _with(p, a["k"], z[3 * n + 1:])
        return hopf_rows(lambda y: problem.f(y, pp), z[:n], z[n:2 * n], z[2 * n:3 * n],
                            z[3 * n], a["c"])

    def l1(z, p, a):
        pp = _with(p, a["k"], z[3 * n + 1:])
        c1 = first_lyapunov(lambda y: problem.f(y, pp), z[:n], z[3 * n], a["border"])
        return c1.real / z[3 * n]

    z = np.concatenate([x, q.real, q.imag, [omega, v]])
    quantities = {"omega": 3 * n}
    if with_l1:   # not where l1 is undefined (a field that is not C³ at the point)
        quantities["l1"] = l1
    return DefiningSystem(("H",), G, z, pvec,
                          {"k": jnp.asarray([k]), "c": jnp.asarray(c), "border": borders},
                          {}, quantities)


def _gh(problem, x, pvec, ks, vs, omega):
    """H's rows with both parameters unknown, and ``Re c1 = 0``."""
    base = _hopf(problem, x, pvec, ks[0], vs[0], omega)
    n = problem.n

    def G(z, p, a):
        pp = _with(p, a["k"], z[3 * n + 1:])
        c1 = first_lyapunov(lambda y: problem.f(y, pp), z[:n], z[3 * n], a["border"])
        return jnp.concatenate([base.G(z, p, a), c1.real[None]])

    return DefiningSystem(("GH",), G, np.concatenate([base.z, [vs[1]]]), pvec,
                          {**base.a, "k": jnp.asarray(list(ks))}, {}, {"omega": 3 * n})


def _bt(problem, x, pvec, ks, vs):
    n = problem.n
    A = _jacobian(problem, x, pvec)
    U, s, Vt = np.linalg.svd(A)
    v0 = Vt[-1]
    w0 = np.linalg.lstsq(A, v0, rcond=None)[0]
    c = v0 / (v0 @ v0)
    w0 = w0 - (c @ w0) * v0

    def G(z, p, a):
        pp = _with(p, a["k"], z[3 * n:])
        return bt_rows(lambda y: problem.f(y, pp), z[:n], z[n:2 * n], z[2 * n:3 * n], a["c"])

    return DefiningSystem(("BT",), G, np.concatenate([x, v0, w0, vs]), pvec,
                          {"k": jnp.asarray(list(ks)), "c": jnp.asarray(c)}, {}, {})


def _total_steps(method) -> int:
    """The steps of one period as the branch takes them (``m`` segments of ``steps // m``)."""
    m = getattr(method, "segments", 1)
    return m * max(1, method.steps // m)


def _period_map(problem, method):
    """``P(x0, T, pvec, fraction)``: the flow over ``T / fraction`` as the branch integrates it —
    steps of ``T / (m (steps // m))``, the switching surfaces stepped onto (``m`` segments of
    ``steps // m`` steps make the same sequence of steps as one flow)."""
    from .integrate import flow

    total = _total_steps(method)
    g = problem.g_or_none

    def P(x0, T, pvec, fraction=1):
        return flow(problem.f, x0, T / fraction, pvec, total // fraction, method.method, g)

    return P


def _cycle_parts(problem, method):
    """The shooting residual ``R(y, p, a)``, ``M q`` and the compiled start-up pieces (``f``,
    ``R_y``, ``M``, the half-period map and its Jacobian), built once per problem and method."""
    from .integrate import trajectory

    n = problem.n
    P = _period_map(problem, method)

    def R(y, pp, a):
        return jnp.concatenate([P(y[:n], y[n], pp) - y[:n], ((y[:n] - a["xr"]) @ a["fr"])[None]])

    def M_dot(y, pp, q, fraction=1):
        return jax.jvp(lambda s: P(s, y[n], pp, fraction), (y[:n],), (q,))[1]

    def samples(x0, T, pp):
        """The orbit at the branch's steps and every surface function there (GR's start)."""
        xs = trajectory(problem.f, x0, T, pp, _total_steps(method), method.method,
                        problem.g_or_none)[:-1]
        return xs, jax.vmap(lambda x: problem.g(x, pp))(xs)

    def build():
        out = {"f": jax.jit(problem.f),
               "Ry": jax.jit(jax.jacfwd(R)),
               "M": jax.jit(jax.jacfwd(P)),
               "half": jax.jit(lambda x, T, pp: P(x, T, pp, 2)),
               "Mhalf": jax.jit(jax.jacfwd(lambda x, T, pp: P(x, T, pp, 2)))}
        if problem.surfaces:
            out["samples"] = jax.jit(samples)
        return out

    key = ("sensitivity-cycle", getattr(method, "segments", 1), method.steps, method.method)
    return R, M_dot, problem.cached(key, build)


def _cycle(problem, sp, method, typ, pvec, k, v):
    """LPC, PD, NS, BPC and GR: single shooting with the phase condition through the point
    itself."""
    n = problem.n
    R, M_dot, fns = _cycle_parts(problem, method)
    x0, T = np.asarray(sp.x, float), float(sp.data["period"])
    pv = jnp.asarray(pvec)
    fr = np.asarray(fns["f"](jnp.asarray(x0), pv))
    key = (typ, "shooting", getattr(method, "segments", 1), method.steps, method.method)
    a = {"k": jnp.asarray([k]), "xr": jnp.asarray(x0), "fr": jnp.asarray(fr)}
    y0 = np.append(x0, T)
    if typ == "LPC":
        Ry = np.asarray(fns["Ry"](jnp.asarray(y0), pv, a))
        w = np.linalg.svd(Ry)[2][-1]
        a["c"] = jnp.asarray(w / (w @ w))

        def G(z, p, a):
            pp = _with(p, a["k"], z[-1:])
            y, w = z[:n + 1], z[n + 1:2 * n + 2]
            Rw = jax.jvp(lambda s: R(s, pp, a), (y,), (w,))[1]
            return jnp.concatenate([R(y, pp, a), Rw, (a["c"] @ w - 1.0)[None]])

        return DefiningSystem(key, G, np.concatenate([y0, w, [v]]), pvec, a, {},
                              {"period": n})
    if typ == "GR":
        return _grazing(problem, sp, method, R, fns, key, a, y0, v)
    if typ == "BPC":
        return _bpc(problem, sp, method, R, M_dot, fns, key, a, y0, v)
    M = np.asarray(fns["M"](jnp.asarray(x0), T, pv))
    if typ == "PD":
        q, c = eigenvector(M, -1.0)
        a["c"] = jnp.asarray(c)

        def G(z, p, a):
            pp = _with(p, a["k"], z[-1:])
            y, q = z[:n + 1], z[n + 1:2 * n + 1]
            return jnp.concatenate([R(y, pp, a), M_dot(y, pp, q) + q,
                                    (a["c"] @ q - 1.0)[None]])

        return DefiningSystem(key, G, np.concatenate([y0, q.real, [v]]), pvec, a, {},
                              {"period": n})
    theta = sp.data.get("theta")
    if theta is None:   # the complex multiplier nearest the unit circle
        mu = np.linalg.eigvals(M)
        mu = mu[mu.imag > 1e-9]
        theta = float(np.angle(mu[np.argmin(np.abs(np.abs(mu) - 1.0))]))
    theta = abs(float(theta))
    q, c = eigenvector(M, np.exp(1j * theta))
    a["c"] = jnp.asarray(c)

    def G(z, p, a):
        pp = _with(p, a["k"], z[-1:])
        y, qr, qi, th = z[:n + 1], z[n + 1:2 * n + 1], z[2 * n + 1:3 * n + 1], z[3 * n + 1]
        Mqr, Mqi = M_dot(y, pp, qr), M_dot(y, pp, qi)
        co, si = jnp.cos(th), jnp.sin(th)
        return jnp.concatenate([R(y, pp, a), Mqr - co * qr + si * qi, Mqi - si * qr - co * qi,
                                jnp.stack([a["c"] @ qr - 1.0, a["c"] @ qi])])

    z = np.concatenate([y0, q.real, q.imag, [theta, v]])
    return DefiningSystem(key, G, z, pvec, a, {}, {"period": n, "theta": 3 * n + 1})


def _grazing(problem, sp, method, R, fns, key, a, y0, v):
    """A grazing of the surface ``h`` (``sp.data["surface"]``): the orbit, and at an unknown time
    ``t_g`` of it ``h(x(t_g)) = 0`` and ``∇h·f(x(t_g)) = 0`` — tangency, not a sampled extreme
    (only as accurate as the sampling) nor a sign change (which misses a tangency). ``x(t_g)``
    is the flow from ``x0`` over ``t_g`` in a fixed number of steps (about the branch's step size),
    so it is smooth in ``t_g``; ``t_g`` starts at the sampled extreme."""
    from .integrate import flow

    n = problem.n
    name = sp.data.get("surface")
    if name not in problem.surface_names:
        raise InputError(f"{sp.label}: a grazing point needs its surface; "
                         f"{problem.name} has {', '.join(problem.surface_names) or 'none'}")
    j = problem.surface_names.index(name)
    sign = -1.0 if sp.data.get("extreme") == "min" else 1.0
    x0, T, pv = y0[:n], y0[n], jnp.asarray(sp_pvec(sp, problem))
    _, hs = fns["samples"](jnp.asarray(x0), T, pv)
    i = int(np.argmax(sign * np.asarray(hs)[:, j]))
    t_g = max(i, 1) * T / _total_steps(method)
    steps = max(4, i)

    def G(z, p, a):
        pp = _with(p, a["k"], z[-1:])
        y, tg = z[:n + 1], z[n + 1]
        xg = flow(problem.f, y[:n], tg, pp, steps, method.method, problem.g_or_none)
        h, dh = jax.jvp(lambda x: problem.g(x, pp)[j], (xg,), (problem.f(xg, pp),))
        return jnp.concatenate([R(y, pp, a), jnp.stack([h, dh])])

    return DefiningSystem(key + (name, steps), G, np.concatenate([y0, [t_g, v]]),
                          np.asarray(pv), a, {}, {"period": n})


def _bpc(problem, sp, method, R, M_dot, fns, key, a, y0, v):
    """A pitchfork of cycles forced by the symmetry ``S``: for a cycle in ``Fix S`` (``S x(t) =
    x(t)``) a multiplier +1 of ``M`` on the antisymmetric subspace (``B`` its basis, ``q = B r``);
    for a cycle with ``x(t + T/2) = S x(t)`` a multiplier −1 of the half-period map ``S M½``.
    ``R_y`` is singular there (the symmetry-breaking direction), so the rows that keep the orbit
    symmetric are added (``Bᵀ x0 = 0``, or ``S φ(x0, T/2) = x0``) and the system is solved in
    least squares: consistent, because the parameters keep the symmetry."""
    n, S = problem.n, problem.symmetry
    if S is None:
        raise InputError(f"{sp.label}: a branch point of cycles persists under parameter changes "
                         "only when a symmetry forces it; this problem declares none (symmetry=)")
    x0, T, pv = y0[:n], y0[n], jnp.asarray(sp_pvec(sp, problem))
    M = np.asarray(fns["M"](jnp.asarray(x0), T, pv))
    size = 1.0 + float(np.max(np.abs(x0)))
    if float(np.max(np.abs(S @ x0 - x0))) < 1e-8 * size:
        w, V = np.linalg.eig(S)
        B = np.real(V[:, np.real(w) < 0])
        r, c = eigenvector(B.T @ M @ B, 1.0)
        a.update(c=jnp.asarray(c), B=jnp.asarray(B))

        def G(z, p, a):
            pp = _with(p, a["k"], z[-1:])
            y, r = z[:n + 1], z[n + 1:-1]
            q = a["B"] @ r
            return jnp.concatenate([R(y, pp, a), a["B"].T @ (M_dot(y, pp, q) - q),
                                    (a["c"] @ r - 1.0)[None], a["B"].T @ y[:n]])

        return DefiningSystem(key + ("fixed",), G, np.concatenate([y0, r.real, [v]]),
                              np.asarray(pv), a, {}, {"period": n}, least_squares=True)
    x_half = np.asarray(fns["half"](jnp.asarray(x0), T, pv))
    if float(np.max(np.abs(S @ x_half - x0))) > 1e-6 * size:
        raise InputError(f"{sp.label}: the cycle is not symmetric (neither S x(t) = x(t) nor "
                         "x(t + T/2) = S x(t)), so this branch point is not forced by the symmetry "
                         "and has no sensitivity")
    Mh = S @ np.asarray(fns["Mhalf"](jnp.asarray(x0), T, pv))
    P = _period_map(problem, method)
    half = lambda y, pp: P(y[:n], y[n], pp, 2)  # noqa: E731
    q, c = eigenvector(Mh, -1.0)
    a.update(c=jnp.asarray(c), S=jnp.asarray(S))

    def G(z, p, a):
        pp = _with(p, a["k"], z[-1:])
        y, q = z[:n + 1], z[n + 1:2 * n + 1]
        return jnp.concatenate([R(y, pp, a), a["S"] @ M_dot(y, pp, q, 2) + q,
                                (a["c"] @ q - 1.0)[None], a["S"] @ half(y, pp) - y[:n]])

    return DefiningSystem(key + ("half",), G, np.concatenate([y0, q.real, [v]]),
                          np.asarray(pv), a, {}, {"period": n}, least_squares=True)


def sp_pvec(sp, problem) -> np.ndarray:
    """All parameter values of ``sp`` as the problem's vector (defaults for those it lacks)."""
    return problem.param_vector({**problem.params,
                                 **{k: v for k, v in sp.params.items() if k in problem.params}})


def _orbit_method(sp):
    from .orbits import Shooting, method_from_settings

    branch = getattr(sp, "_branch", None)
    method = method_from_settings(branch.settings) if branch is not None else None
    return method if isinstance(method, Shooting) else Shooting()


def defining_system(sp, problem=None) -> DefiningSystem:
    """The defining system of the special point ``sp`` at its located values (not yet refined)."""
    problem = problem if problem is not None else sp.resolved_problem()
    if problem is None:
        raise InputError(f"{sp.label}: the problem it belongs to is unknown; pass problem=")
    if sp.type not in SUPPORTED:
        raise InputError(f"{sp.label}: no sensitivity for points of type {sp.type} (known: "
                         f"{', '.join(SUPPORTED)})")
    names = problem.param_names
    pvec = jnp.asarray(sp_pvec(sp, problem))
    x = np.asarray(sp.x, float)
    critical = list(sp.varying) if sp.varying else [sp.param]
    ks = [names.index(c) for c in critical]
    vs = [float(sp.params[c]) for c in critical]
    two = sp.type in ("GH", "BT")
    if two != (len(critical) == 2):
        raise InputError(f"{sp.label}: a {sp.type} point must come from "
                         + ("a two-parameter curve" if two else "a one-parameter branch"))
    cycle = sp.type in ("LPC", "PD", "NS", "BPC", "GR")
    if cycle != (sp.branch_kind == "cycles"):
        raise InputError(f"{sp.label}: a {sp.type} point of a {sp.branch_kind} branch has no "
                         "defining system here")
    if sp.type == "LP":
        s = _lp(problem, x, pvec, ks[0], vs[0])
    elif sp.type == "BP":
        s = _symmetric_bp(problem, x, pvec, ks[0], vs[0], sp.label)
    elif sp.type == "H":
        omega = sp.data.get("omega")
        if not omega:
            raise InputError(f"{sp.label}: a Hopf point needs its frequency omega")
        s = _hopf(problem, x, pvec, ks[0], vs[0], float(omega),
                  with_l1=sp.data.get("l1") is not None or "l1" not in sp.data)
    elif sp.type == "GH":
        s = _gh(problem, x, pvec, ks, vs, float(sp.data["omega"]))
    elif sp.type == "BT":
        s = _bt(problem, x, pvec, ks, vs)
    else:
        s = _cycle(problem, sp, _orbit_method(sp), sp.type, pvec, ks[0], vs[0])
    n_c = len(critical)
    s.critical = {c: len(s.z) - n_c + i for i, c in enumerate(critical)}
    return s


