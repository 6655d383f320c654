"""Collocation's mesh (contin/orbits/collocation_mesh.py) and its branches with period doubling:
the adaptive mesh against a stiff relaxation oscillation whose period scipy's Radau gives, and
Rössler's period doubling by collocation against shooting and the brute-force value."""

import math
import warnings

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import contin
from contin.orbits import collocation_mesh as cm
from contin.orbits import method_from_settings

# problems/rossler.py: PD of the period-1 orbit (brute force, tests/test_cycles.py)
C_PD1, T_PD1 = 2.8324450318, 5.7698200167
MU_VDP = 10.0


def _vdp(x, p):
    return jnp.array([x[1], p["mu"] * (1 - x[0] ** 2) * x[1] - x[0]])


def _radau_orbit(mu):
    """A point on van der Pol's limit cycle (a maximum of x) and its period, by scipy's Radau
    (rtol 1e-12) between two successive maxima of x."""
    ev = lambda t, x: x[1]
    ev.direction = -1
    jac = lambda t, x: [[0.0, 1.0], [-2 * mu * x[0] * x[1] - 1, mu * (1 - x[0] ** 2)]]
    s = solve_ivp(lambda t, x: [x[1], mu * (1 - x[0] ** 2) * x[1] - x[0]],
                  (0, 8 * mu), [2.0, 0.0], method="Radau", rtol=1e-12, atol=1e-12,
                  events=ev, jac=jac)
    te, xe = s.t_events[0], s.y_events[0]
    assert te[-1] - te[-2] == pytest.approx(te[-2] - te[-3], rel=1e-9)
    return xe[-1], te[-1] - te[-2]


@pytest.fixture(scope="module")
def van_der_pol():
    """Van der Pol at mu = 10 (a relaxation oscillation: slow drifts and fast jumps)."""
    prob = contin.Problem(_vdp, x0=[2.0, 0.0], params={"mu": MU_VDP}, state=("x", "y"),
                          name="van_der_pol_test")
    return (prob, *_radau_orbit(MU_VDP))


def test_adapted_mesh_resolves_a_relaxation_oscillation(van_der_pol):
    """On 40 intervals a uniform mesh misses the period by more than 1 %; the adapted mesh
    (equidistributed, fixed) gets it to 1e-5 — better than a uniform mesh of 80 intervals."""
    prob, x0, T = van_der_pol
    uniform = contin.Collocation(ntst=40)
    y = uniform.corrected(prob, x0, T)
    assert abs(uniform.period(y, 2) - T) > 1e-2 * T
    fine = contin.Collocation(ntst=80)
    err_80 = abs(fine.period(fine.corrected(prob, x0, T), 2) - T)
    adapted = uniform.adapted(prob, x0, T)
    assert adapted.ntst == 40 and adapted.mesh is not None
    h = np.diff(adapted.tau)
    assert h.min() < 0.1 * h.max()                       # intervals crowd at the jumps
    ya = adapted.corrected(prob, x0, T)
    err = abs(adapted.period(ya, 2) - T)
    assert err < 1e-5 * T and err < 1e-2 * err_80
    # the adapted method keeps its mesh through files and period doubling
    assert contin.Collocation.from_settings(adapted.to_settings()) == adapted
    d = adapted.doubled()
    assert d.ntst == 80 and np.allclose(d.tau[:41], adapted.tau / 2)


@pytest.mark.filterwarnings("ignore:the trivial Floquet multiplier")
def test_a_branch_keeps_its_adapted_mesh(van_der_pol):
    """The adapted mesh, chosen at the start, serves the whole branch: from mu = 10 to 10.5 the
    period stays within 1e-5 of Radau's at the end."""
    prob, x0, T = van_der_pol
    method = contin.Collocation(ntst=40).adapted(prob, x0, T)
    po = contin.cycles_from_orbit(prob, x0, T, "mu", stop=10.5, method=method)
    assert po.status == "completed" and po.values[-1] == pytest.approx(10.5, abs=1e-12)
    assert method_from_settings(po.settings) == method
    _, T_end = _radau_orbit(10.5)
    assert po.period[-1] == pytest.approx(T_end, rel=1e-5)
    # the other multiplier is tiny (strongly damped); the trivial one shows the discretisation error
    assert np.max(po.trivial_error) < 1e-4


def test_equidistribution_of_a_known_density():
    """For x = exp(-((s - 0.5)/0.05)²) the new intervals are narrowest at the peak, and the
    mesh spans [0, 1] in increasing order."""
    ntst, ncol = 30, 4
    tau = np.linspace(0, 1, ntst + 1)
    s = cm.node_positions(tau, ncol)
    X = np.exp(-((s - 0.5) / 0.05) ** 2)[:, None]
    new = cm.equidistributed(X, tau, ncol)
    assert new[0] == 0 and new[-1] == 1 and np.all(np.diff(new) > 0)
    h = np.diff(new)
    mid = 0.5 * (new[1:] + new[:-1])
    assert h[np.argmin(np.abs(mid - 0.5))] < 0.5 * np.max(h)
    assert np.max(h) > 2 * (1 / ntst) * 0.5


def test_rossler_period_doubling_by_collocation_agrees_with_shooting():
    warnings.simplefilter("ignore", RuntimeWarning)
    eq = contin.equilibria("rossler", "c", stop=0.3)
    h = eq.special("H", 1)
    po = contin.cycles(h, stop=3.2, method=contin.Collocation(ntst=40))
    ref = contin.cycles(h, stop=3.2, method=contin.Shooting(steps=1600))
    (pd,), (pd_ref,) = po.special("PD"), ref.special("PD")
    assert pd.converged and pd_ref.converged
    assert pd.params["c"] == pytest.approx(pd_ref.params["c"], rel=1e-6)
    assert pd.params["c"] == pytest.approx(C_PD1, rel=1e-6)
    assert pd.data["period"] == pytest.approx(pd_ref.data["period"], rel=1e-7)
    assert pd.data["period"] == pytest.approx(T_PD1, rel=1e-7)
    mu = np.asarray(pd.data["multipliers"])
    mu = mu[..., 0] + 1j * mu[..., 1] if mu.ndim == 2 else mu
    assert np.min(np.abs(mu + 1)) < 1e-7
    i = pd.index
    assert np.all(po.stable[:i]) and np.all(po.n_unstable[i + 1:] == 1)
    assert not {sp.type for sp in po.special_points} & {"LPC", "NS"}
    assert np.max(po.trivial_error) < 1e-8
