"""Orthogonal collocation (contin.Collocation) as the second orbit method: the Hopf normal form's
cycles against their closed form, the wheelset's fold of cycles against fine shooting, the
method through a branch file and a resume, and ``contin po --method collocation``."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

import contin
from contin.cli import app
from contin.orbits import METHODS, method_from_settings

# the unknowns are weighted node values (their norm is the orbit's integral norm), so the engine's
# default step sizes serve collocation as they serve shooting
FAST = contin.Settings()


def _hopf_checks(po, tol=1e-8):
    """Hopf normal form (a = -0.5, b = 0.3, ω = 2): r² = -mu/a = 2 mu, frequency ω + b r² =
    2 + 0.6 mu; in polar r' = mu r + a r³, so the radial eigenvalue is mu + 3 a r² = -2 mu and
    the non-trivial multiplier exp(-2 mu T)."""
    mu = po.values
    assert len(po) > 5 and mu[-1] == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(po.period, 2 * math.pi / (2 + 0.6 * mu), rtol=0, atol=tol)
    np.testing.assert_allclose(np.sum(po.x**2, axis=1), 2 * mu, rtol=0, atol=tol)
    m = po.multipliers
    rows = np.arange(len(m))
    triv = m[rows, np.argmin(np.abs(m - 1), axis=1)]
    other = m[rows, np.argmax(np.abs(m - 1), axis=1)]
    assert np.max(np.abs(triv - 1)) < tol
    np.testing.assert_allclose(other, np.exp(-2 * mu * po.period), rtol=0, atol=tol)


@pytest.fixture(scope="module")
def hopf_eq():
    return contin.equilibria("hopf_normal_form", "mu", stop=1.0)


def test_hopf_normal_form_cycles_match_the_closed_form(hopf_eq):
    method = contin.Collocation(ntst=20)
    po = contin.cycles(hopf_eq.special("H", 1), stop=0.3, settings=FAST, method=method)
    assert po.status == "completed"
    assert po.settings["orbit_method"] == "collocation"
    assert method.size(2) == 20 * 4 * 2 + 1 and po.u.shape[1] == method.size(2) + 1
    _hopf_checks(po)
    assert np.all(po.stable[1:])


def test_wheelset_fold_of_cycles_matches_fine_shooting(wheelset_branch):
    h = wheelset_branch.special("H", 1)
    settings = contin.Settings(max_steps=60)
    ref = contin.cycles(h, stop=200.0, settings=settings, method=contin.Shooting(steps=1600))
    po = contin.cycles(h, stop=200.0, settings=settings, method=contin.Collocation(ntst=20))
    (lpc_ref,) = ref.special("LPC")
    (lpc,) = po.special("LPC")
    assert lpc.converged and lpc_ref.converged
    v, v_ref = lpc.params["v"], lpc_ref.params["v"]
    assert v == pytest.approx(v_ref, rel=1e-6)
    assert v == pytest.approx(219.6739, abs=1e-4)     # AUTO-07p
    i = lpc.index
    assert np.all(po.n_unstable[:i] == 1) and np.all(po.stable[i + 1:])
    np.testing.assert_allclose(lpc.data["period"], lpc_ref.data["period"], rtol=1e-6)
    # the trivial multiplier: 1 to 1e-8 except at the fold itself (a double multiplier 1 there)
    assert np.max(np.delete(po.trivial_error, i)) < 1e-8
    assert po.trivial_error[i] < 1e-5
    # the multipliers of one orbit against fine shooting's: correct shooting's orbit by collocation
    k = 20
    v = float(ref.values[k])
    method = contin.Collocation(ntst=20)
    prob = contin.load_problem("aki_wheelset")
    y = method.corrected(prob, ref.x[k], ref.period[k], {"v": v})
    assert method.period(y, 4) == pytest.approx(ref.period[k], rel=1e-8)
    mu = method.multipliers(method.compiled(prob, "gmres"), None, y,
                            prob.param_vector({**prob.params, "v": v}), 4)
    mu_ref = ref.multipliers[k]
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(mu_ref), rtol=1e-7, atol=1e-9)


def test_collocation_round_trips_through_a_branch_file(hopf_eq, tmp_path):
    method = contin.Collocation(ntst=20, ncol=4)
    part = contin.cycles(hopf_eq.special("H", 1), stop=0.3,
                         settings=contin.Settings(ds_max=0.2, max_steps=12), method=method)
    assert part.status == "max_steps" and part.values[-1] < 0.3
    path = tmp_path / "po.h5"
    part.save(path)
    back = contin.load(path)
    assert METHODS["collocation"] is contin.Collocation
    assert method_from_settings(back.settings) == method
    po = contin.cycles(None, 0.3, resume=str(path))
    assert po.settings["orbit_method"] == "collocation"
    assert method_from_settings(po.settings) == method
    assert po.values[-1] == pytest.approx(0.3, abs=1e-12)
    _hopf_checks(po)


def test_cli_po_method_collocation(hopf_eq, tmp_path):
    runner = CliRunner()
    eq = tmp_path / "eq.h5"
    hopf_eq.save(eq)
    out = tmp_path / "po.h5"
    r = runner.invoke(app, ["po", f"{eq}:H1", "--stop", "0.3", "--method", "collocation",
                            "--ntst", "20", "--ncol", "4", "--ds-max", "0.2", "-o", str(out),
                            "--json"])
    assert r.exit_code == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["kind"] == "cycles"
    ends = [sp for sp in obj["special_points"] if sp["type"] == "EP"]
    assert len(ends) == 2
    for sp in ends:
        mu = sp["params"]["mu"]
        assert sp["data"]["period"] == pytest.approx(2 * math.pi / (2 + 0.6 * mu), abs=1e-8)
    assert ends[-1]["params"]["mu"] == pytest.approx(0.3, abs=1e-12)
    b = contin.load(out)
    assert method_from_settings(b.settings) == contin.Collocation(ntst=20, ncol=4)
    r = runner.invoke(app, ["po", f"{eq}:H1", "--stop", "0.3", "--method", "collocation",
                            "--segments", "2"])
    assert r.exit_code == 2 and "--ntst" in r.stderr


def test_collocation_refuses_bad_options():
    # (switching surfaces are handled: tests/test_collocation_surfaces.py)
    with pytest.raises(contin.InputError, match="ntst"):
        contin.Collocation(ntst=1)
    with pytest.raises(contin.InputError, match="ncol"):
        contin.Collocation(ncol=1)
    assert contin.Collocation(ntst=10).doubled() == contin.Collocation(ntst=20)


@pytest.mark.slow
def test_lpc_curve_from_a_collocation_branch_finds_the_exact_cusp_of_cycles():
    """cusp_of_cycles: the folds of cycles (beta1, beta2) = (-2 s³, 3 s²), s = r² - 1, meet in a
    cusp of cycles at beta1 = beta2 = 0 (exact); the LPC curve runs on collocation's dense path."""
    eq = contin.equilibria("cusp_of_cycles", "beta1", stop=0.0)
    po = contin.cycles(eq.special("H", 1), stop=1.0, method=contin.Collocation(ntst=20))
    lpc1 = po.special("LPC", 1)
    assert lpc1.params["beta1"] == pytest.approx(2 * 0.4**3, abs=1e-9)     # s = -0.4
    curve = contin.lpc_curve(lpc1, "beta2", stop=-0.1)
    (cpc,) = curve.special("CPC")
    assert cpc.converged
    assert abs(cpc.params["beta1"]) < 1e-9 and abs(cpc.params["beta2"]) < 1e-9
    s = curve.x[:, 0] ** 2 + curve.x[:, 1] ** 2 - 1
    np.testing.assert_allclose(curve.param_values[:, 1], 3 * s**2, atol=1e-8)
    np.testing.assert_allclose(curve.param_values[:, 0], -2 * s**3, atol=1e-8)


@pytest.mark.slow
def test_switching_at_rossler_pd_onto_the_doubled_collocation_orbit():
    """Collocation(linear="dense") packs the Jacobian, so a PD switches: the doubled orbit (twice
    the intervals) period-doubles again at the brute-force C_PD2 (tests/test_cycles.py)."""
    import warnings

    warnings.simplefilter("ignore", RuntimeWarning)
    C_PD1, C_PD2 = 2.8324450318, 3.8373581658
    eq = contin.equilibria("rossler", "c", stop=0.3)
    method = contin.Collocation(ntst=30, linear="dense")
    po = contin.cycles(eq.special("H", 1), stop=3.0, method=method)
    pd = po.special("PD", 1)
    assert pd.params["c"] == pytest.approx(C_PD1, rel=1e-8)
    doubled = contin.cycles(po.point("PD1"), stop=4.0, method=method)
    assert method_from_settings(doubled.settings) == contin.Collocation(ntst=60, linear="dense")
    assert doubled.period[0] == pytest.approx(2 * pd.data["period"], rel=1e-3)
    assert doubled.values[0] == pytest.approx(pd.params["c"], abs=0.05)
    (pd2,) = doubled.special("PD")
    assert pd2.converged and pd2.params["c"] == pytest.approx(C_PD2, rel=1e-6)
