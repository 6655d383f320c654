"""The seed bogie (``problems/wang_bogie.py``): its linearisation against the hand-derived linear
theory (Kalker creep coefficients and the table's slopes, numpy), the mirror symmetry, an exact
Jacobian at zero creep, the Hopf speed against a root solve of the eigenvalues, l1 where it is
defined and where it is not, the flow's derivative across flange crossings, and bad input."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import contin
from contin.errors import InputError
from contin.integrate import flow, trajectory
from contin.problem import load_problem


@pytest.fixture(scope="module")
def bogie():
    return load_problem("wang_bogie")


def _jac(bogie, x=None, **params):
    p = bogie.with_params(**params)
    x = jnp.zeros(14) if x is None else jnp.asarray(x)
    return np.asarray(jax.jacfwd(bogie.f)(x, jnp.asarray(p.param_vector())))


def test_states_parameters_and_surfaces(bogie):
    assert bogie.n == 14
    assert bogie.state_names[:4] == ("y_w1", "dy_w1", "y_w2", "dy_w2")
    assert bogie.state_names[8:] == ("y_t", "dy_t", "psi_t", "dpsi_t", "phi_t", "dphi_t")
    P = bogie.params
    # the seed's Table 1 and section 2.1.4
    assert (P["mw"], P["Iwz"], P["mt"], P["Itz"], P["k1x"], P["k2y"], P["c2y"]) == \
        (1400.0, 915.0, 3000.0, 2496.0, 10e6, 0.2e6, 3.4e4)
    assert (P["eta"], P["k0"], P["a0"], P["G"]) == (9.1e-3, 146e6, 0.7465, 8.2677e10)
    assert bogie.surface_names == ("flange_1", "flange_2", "saturation_1L", "saturation_1R",
                                   "saturation_2L", "saturation_2R")
    # the flange surfaces are |y_wi| - eta
    g = np.asarray(bogie.g(jnp.zeros(14).at[0].set(0.01).at[2].set(-0.002),
                           jnp.asarray(bogie.param_vector())))
    assert g[:2] == pytest.approx([0.01 - 9.1e-3, 0.002 - 9.1e-3])


def test_centred_equilibrium_and_mirror_symmetry(bogie):
    pv = jnp.asarray(bogie.param_vector())
    assert np.abs(np.asarray(bogie.f(jnp.zeros(14), pv))).max() < 1e-9
    rng = np.random.default_rng(1)
    scale = np.array([4e-3, 0.05] * 2 + [2e-3, 0.02] * 2 + [2e-3, 0.02, 1e-3, 0.01, 1e-3, 0.01])
    for _ in range(5):
        x = jnp.asarray(rng.normal(size=14) * scale)
        fx, fm = np.asarray(bogie.f(x, pv)), np.asarray(bogie.f(-x, pv))
        assert fm == pytest.approx(-fx, rel=1e-9, abs=1e-9 * np.abs(fx).max())


def test_linearisation_matches_linear_creep_theory(bogie):
    """Without the conicity spin the centred equilibrium has zero creep: the Jacobian is Kalker's
    linear theory (no NaN from the saturation's norm), the same for every μ, with the entries
    of the classical linear wheelset model computed here from the table with numpy."""
    J = _jac(bogie, spin=0.0, mu=0.12, v=80.0)
    assert np.all(np.isfinite(J))
    assert J == pytest.approx(_jac(bogie, spin=0.0, mu=0.18, v=80.0), rel=1e-12, abs=1e-9)
    assert J == pytest.approx(_jac(bogie, spin=0.0, mu=1e9, v=80.0), rel=1e-12, abs=1e-9)
    tab = bogie.contacts.table
    c = tab.evaluate_numpy(0.0)
    h = 1e-6  # slopes by central differences of the numpy spline: ~1e-8 relative
    d = {k: (tab.evaluate_numpy(h)[k] - tab.evaluate_numpy(-h)[k]) / (2 * h) for k in c}
    P, v, rc = bogie.params, 80.0, bogie.contacts.r_c
    ab = c["a_L"] * c["b_L"]
    f11, f22 = P["G"] * ab * c["C11_L"], P["G"] * ab * c["C22_L"]
    # lateral creep force from yaw and lateral velocity, both wheels
    assert J[1, 4] == pytest.approx(2 * f22 / P["mw"], rel=1e-9)
    assert J[1, 1] == pytest.approx(-2 * f22 * (1 + c["r_L"] * d["phi_w"]) / (v * P["mw"]),
                                    rel=1e-7)
    # yaw moment from the rolling-radius difference (the conicity)
    assert J[5, 0] == pytest.approx(-P["a0"] * f11 * (d["r_L"] - d["r_R"]) / (rc * P["Iwz"]),
                                    rel=1e-6)
    # gravitational stiffness of the normal forces plus the primary lateral springs
    e0 = c["delta_L"]
    grav = -P["N"] * ((d["delta_L"] + d["phi_w"]) - (d["delta_R"] - d["phi_w"])) / math.cos(e0)**2
    assert J[1, 0] == pytest.approx((grav - 2 * P["k1y"]) / P["mw"], rel=1e-6)
    # the conicity spin (default) gives creep at the equilibrium: the linearisation depends on μ
    assert np.abs(_jac(bogie, mu=0.12, v=80.0) - _jac(bogie, mu=0.18, v=80.0)).max() > 1e-3


@pytest.fixture(scope="module")
def bogie_eq(bogie):
    return contin.equilibria(bogie.with_params(mu=0.12), "v", stop=170.0)


def test_hopf_speed_matches_an_eigenvalue_root_solve(bogie, bogie_eq):
    h = bogie_eq.special("H")
    assert len(h) == 1
    jac = jax.jit(jax.jacfwd(bogie.f))

    def margin(v):
        pv = jnp.asarray(bogie.with_params(mu=0.12, v=v).param_vector())
        return np.max(np.linalg.eigvals(np.asarray(jac(jnp.zeros(14), pv))).real)

    v_root = brentq(margin, 100.0, 170.0, xtol=1e-12)
    assert h[0].params["v"] == pytest.approx(v_root, rel=1e-8)
    assert h[0].data["l1"] is not None and math.isfinite(h[0].data["l1"])
    assert h[0].data["omega"] > 0
    assert bogie_eq.stable[0] and not bogie_eq.stable[-1]


def test_l1_undefined_at_zero_creep(bogie):
    """spin = 0: the Hopf point sits at zero creep, where |F| F makes the field only C¹."""
    eq = contin.equilibria(bogie.with_params(mu=0.12, spin=0.0, v=150.0), "v", stop=180.0)
    h = eq.special("H", 1)
    assert h.data["l1"] is None
    assert "not three times differentiable" in h.data["reason"]
    assert h.data["hopf_type"] == "undetermined"


@pytest.mark.slow
def test_flow_derivative_across_flange_crossings(bogie):
    """0.3 s from a state beyond the flange clearance: JVPs of the flow through the crossings
    against central differences of the same flow."""
    pv = jnp.asarray(bogie.with_params(v=100.0).param_vector())
    x0 = np.zeros(14)
    x0[0], x0[1], x0[2] = 0.0105, -0.05, -0.006
    T, N = 0.3, 600
    F = jax.jit(lambda x: flow(bogie.f, x, T, pv, N, "rk4", bogie.g))
    xs, rec = trajectory(bogie.f, jnp.asarray(x0), T, pv, N, "rk4", bogie.g, crossings=True)
    surf = np.asarray(rec.surface)
    assert np.sum(surf == 0) >= 1  # wheelset 1 leaves flange contact
    assert np.sum(surf >= 2) >= 1  # and a wheel leaves full sliding (saturation switch)
    M = np.asarray(jax.jacfwd(F)(jnp.asarray(x0)))
    scale = np.array([1e-3, 1e-2] * 2 + [1e-3, 1e-2] * 2 + [1e-3, 1e-2] * 3)
    for k in (0, 1, 4, 9):
        e = np.zeros(14)
        e[k] = 1e-4 * scale[k]
        fd = (np.asarray(F(jnp.asarray(x0 + e))) - np.asarray(F(jnp.asarray(x0 - e)))) / (2 * e[k])
        assert M[:, k] == pytest.approx(fd, rel=2e-5, abs=2e-5 * np.abs(M[:, k]).max())


def test_bad_input(bogie):
    with pytest.raises(InputError, match="adhesion"):
        bogie.with_params(mu=0.0)
    with pytest.raises(InputError, match="running speed"):
        bogie.with_params(v=-5.0)
    with pytest.raises(InputError, match="unknown parameter"):
        bogie.with_params(speed=80.0)
    # a stop value outside the admissible range is refused before the run
    with pytest.raises(InputError, match="running speed"):
        contin.equilibria(bogie.with_params(v=20.0), "v", stop=-10.0)
    # outside the contact table the field is NaN, not an extrapolation
    x = jnp.zeros(14).at[0].set(0.0125)
    assert np.isnan(np.asarray(bogie.f(x, jnp.asarray(bogie.param_vector())))[1])


# -- the seed's question by continuation, from the CLI (about ten minutes: the cycle branch has
# ~370 points and compiles for minutes; run with `python -m pytest -m long`) --------------------

@pytest.mark.long
def test_cli_hopf_grazing_order_and_simulation_agree(tmp_path, bogie):
    """`contin eq wang_bogie --set mu=0.12` finds the Hopf point; the cycle branch from it has a
    fold below the Hopf speed and grazes the flanges of wheelset 1 before those of wheelset 2.
    Independent check by simulation (adaptive DOPRI5, not shooting): between the two grazing
    speeds, started 3 % outside the branch's stable cycle, the motion settles on that cycle,
    with flange impacts on wheelset 1 only (1-1-1 / 1-0-0), the same period and amplitude.  (The
    seed's initial state, y_w1 = 9 mm, decays to the equilibrium there: below the subcritical
    Hopf speed the stable equilibrium and the hunting cycle coexist.)
    """
    from typer.testing import CliRunner

    from contin.cli import app
    from contin.plot_points import _point_at
    from contin.classify import classify
    from contin.simulate import simulate

    runner = CliRunner()
    eq_file, po_file = tmp_path / "eq.h5", tmp_path / "po.h5"
    r = runner.invoke(app, ["eq", "wang_bogie", "--param", "v", "--stop", "170", "--set",
                            "mu=0.12", "-o", str(eq_file), "--json"])
    assert r.exit_code == 0, r.output
    obj = json.loads(r.stdout)
    hopf = [sp for sp in obj["special_points"] if sp["type"] == "H"]
    assert len(hopf) == 1 and hopf[0]["data"]["hopf_type"] == "subcritical"
    v_h = hopf[0]["params"]["v"]
    r = runner.invoke(app, ["po", f"{eq_file}:H1", "--stop", "170", "--window", "30,200",
                            "--ds-max", "8", "-o", str(po_file), "--json",
                            "-q"])
    assert r.exit_code == 0, r.output
    po = json.loads(r.stdout)
    sps = po["special_points"]
    gr = {sp["data"]["surface"]: sp["params"]["v"] for sp in sps
          if sp["type"] == "GR" and sp["data"]["surface"].startswith("flange")}
    assert set(gr) == {"flange_1", "flange_2"}
    assert gr["flange_1"] < gr["flange_2"] < v_h  # wheelset 1 first
    lpc = [sp["params"]["v"] for sp in sps if sp["type"] == "LPC"]
    assert lpc and min(lpc) < gr["flange_1"] + 1.0  # the nonlinear critical speed
    branch = contin.load(po_file)
    v = 0.5 * (gr["flange_1"] + gr["flange_2"])
    i = _point_at(branch, v)
    assert branch.stable[i]
    v = float(branch.values[i])
    traj = simulate(bogie, 16.0, params={"mu": 0.12, "v": v}, x0=list(1.03 * branch.x[i]),
                    transient=12.0)
    motion = classify(traj)
    assert motion.type == "periodic" and motion.n == 1
    assert motion.label == {"wheelset_1": "1-1-1", "wheelset_2": "1-0-0"}
    assert motion.impacts["flange_1"] == 2 and motion.impacts["flange_2"] == 0
    assert motion.period == pytest.approx(float(branch.period[i]), rel=1e-4)
    amp = np.max(np.abs(traj.x[:, 0]))
    assert amp == pytest.approx(float(branch.amplitude[i, 0]), rel=2e-3)
