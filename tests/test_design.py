"""The suspension optimiser (contin.design, contin design) on the seed wheelset, against
independent references: the Bautin (GH) point that the Hopf curve locates by its own test function
(where the optimum under "supercritical" must sit), the Hopf type of the re-located optimum, and
the fold of cycles of a cycle branch; the same optimum from three starts."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import contin
from contin.cli import app
from contin.design import design
from contin.errors import InputError


@pytest.fixture(scope="module")
def wheelset():
    return contin.load_problem("aki_wheelset")


def gh_kx(prob):
    """k_x of the Bautin point on the Hopf curve in (v, kx) of ``prob`` (its GH test function)."""
    h = contin.equilibria(prob.with_params(kx=2e6), "v", stop=400.0).special("H", 1)
    return contin.hopf_curve(h, "kx", stop=1e7).special("GH", 1).params["kx"]


def test_supercritical_optimum_over_kx_is_the_bautin_point_from_three_starts(wheelset):
    """Raising kx raises v_H and l1 alike (docs/design.md): the best supercritical design is the
    GH point, k_x = 6.019e6 N/m, whichever the start."""
    results = [design(wheelset, vary={"kx": (1e6, 1e7)}, require=["supercritical"],
                      start={"kx": s}) for s in (2e6, 5e6, 9e6)]
    kx = [r.optimum["kx"] for r in results]
    assert all(r.status == "converged" for r in results)
    np.testing.assert_allclose(kx, kx[0], rtol=1e-6)
    assert kx[0] == pytest.approx(gh_kx(wheelset), rel=1e-6)
    r = results[0]
    assert any("Bautin" in a for a in r.active) and not any("bound" in a for a in r.active)
    h = contin.equilibria(wheelset.with_params(kx=kx[0]), "v", stop=400.0).special("H", 1)
    assert r.objective == pytest.approx(h.params["v"], rel=1e-9)
    assert r.critical_speeds["linear"] == pytest.approx(h.params["v"], rel=1e-9)
    assert abs(h.data["l1"]) < 1e-6 and abs(r.l1) < 1e-6
    assert r.evaluations == len(r.history) and r.evaluations >= 2


def test_two_parameters_optimum_on_a_bound_and_the_bautin_curve(wheelset):
    """kx and ky together: ky at its upper bound (a stiffer lateral spring lowers l1) and kx at
    that ky's Bautin point; the same optimum from three starts."""
    box = {"kx": (1e6, 1e7), "ky": (1e6, 1e7)}
    results = [design(wheelset, vary=box, require="supercritical", start=s)
               for s in ({"kx": 2e6, "ky": 2e6}, {"kx": 5e6, "ky": 8e6}, {"kx": 9e6, "ky": 4e6})]
    assert all(r.status == "converged" for r in results)
    for key in ("kx", "ky"):
        np.testing.assert_allclose([r.optimum[key] for r in results], results[0].optimum[key],
                                   rtol=1e-6)
    r = results[0]
    assert r.optimum["ky"] == pytest.approx(1e7, rel=1e-9)
    assert "ky = upper bound 1e+07" in r.active
    assert r.optimum["kx"] == pytest.approx(gh_kx(wheelset.with_params(ky=1e7)), rel=1e-6)
    assert r.objective > design(wheelset, vary={"kx": (1e6, 1e7)},
                                require="supercritical").objective


def test_nonlinear_critical_speed_unconstrained_and_an_infeasible_box(wheelset):
    """Without a requirement the nonlinear critical speed (the LPC beyond the GH point) grows up
    to the kx bound; a box where every Hopf point is subcritical is infeasible."""
    r = design(wheelset, "nonlinear_critical_speed", {"kx": (6.5e6, 1e7)})
    assert r.status == "converged" and "kx = upper bound 1e+07" in r.active
    eq = contin.equilibria(wheelset, "v", stop=400.0)
    lpc = contin.cycles(eq.special("H", 1), stop=100.0).special("LPC", 1)
    assert r.critical_speeds["nonlinear"] == pytest.approx(lpc.params["v"], rel=1e-8)
    assert r.objective == r.critical_speeds["nonlinear"] < r.critical_speeds["linear"]
    bad = design(wheelset, vary={"kx": (8e6, 1e7)}, require="supercritical")
    assert bad.status == "infeasible" and bad.l1 > 0


@pytest.mark.slow
def test_robust_design_over_the_conicity(wheelset):
    """The smallest critical speed over gamma in {0.1, 0.2, 0.3}: the slowest member is reported,
    and the supercritical requirement is active at the member whose Hopf type binds."""
    r = design(wheelset, vary={"kx": (1e6, 1e7)}, require="supercritical",
               over={"gamma": (0.1, 0.3, 3)})
    assert r.status == "converged" and r.active_member == {"gamma": 0.3}
    kx = r.optimum["kx"]
    speeds, l1s = [], []
    for g in (0.1, 0.2, 0.3):
        h = contin.equilibria(wheelset.with_params(kx=kx, gamma=g), "v",
                              stop=400.0).special("H", 1)
        speeds.append(h.params["v"])
        l1s.append(h.data["l1"])
    assert r.objective == pytest.approx(min(speeds), rel=1e-9)
    assert max(l1s) == pytest.approx(0.0, abs=1e-6) and max(l1s) == pytest.approx(r.l1, abs=1e-9)
    assert any("gamma = 0.1" in a for a in r.active)


def test_bad_design_requests(wheelset):
    with pytest.raises(InputError, match="maximize"):
        design(wheelset, "speed", {"kx": (1e6, 1e7)})
    with pytest.raises(InputError, match="unknown requirement"):
        design(wheelset, vary={"kx": (1e6, 1e7)}, require="stable")
    with pytest.raises(InputError, match="lo < hi"):
        design(wheelset, vary={"kx": (1e7, 1e6)})
    with pytest.raises(InputError, match="outside"):
        design(wheelset, vary={"kx": (1e6, 1e7)}, start={"kx": 2e7})
    with pytest.raises(InputError, match="speed"):
        design(wheelset, vary={"v": (1.0, 2.0)})
    with pytest.raises(InputError, match="unknown"):
        design(wheelset, vary={"kz": (1.0, 2.0)})


def test_cli_design_json_file_figure_and_exit_codes(tmp_path):
    runner = CliRunner()
    r = runner.invoke(app, ["design", "aki_wheelset", "--vary", "kx=1e6:1e7", "--require",
                            "supercritical", "--json", "-o", str(tmp_path / "d.h5"),
                            "--figure", str(tmp_path / "d.png")])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert {"status", "optimum", "objective", "critical_speeds", "l1", "active", "evaluations",
            "history"} <= set(out)
    assert out["status"] == "converged"
    assert out["optimum"]["kx"] == pytest.approx(6.0190518e6, rel=1e-7)
    assert out["units"]["kx"] == "N/m" and len(out["history"]) == out["evaluations"]
    import h5py

    with h5py.File(tmp_path / "d.h5") as f:
        assert f.attrs["kind"] == "design"
        assert json.loads(f.attrs["optimum"])["kx"] == out["optimum"]["kx"]
        assert f["history/kx"].shape == (out["evaluations"],)
    assert (tmp_path / "d.png").stat().st_size > 10_000
    r = runner.invoke(app, ["design", "aki_wheelset", "--vary", "kx=8e6:1e7", "--require",
                            "supercritical"])
    assert r.exit_code == 1 and "infeasible" in r.stdout
    r = runner.invoke(app, ["design", "aki_wheelset", "--vary", "kx=1e6"])
    assert r.exit_code == 2
    r = runner.invoke(app, ["design", "aki_wheelset", "--vary", "kx=1e6:1e7", "-o", "d.txt"])
    assert r.exit_code == 2


@pytest.mark.slow
def test_bogie_design_of_two_primary_stiffnesses():
    """The seed bogie at mu = 0.12: the linear critical speed over k1x and k1y has two local
    optima; four starts find the better, at the corner (k1x upper, k1y lower bound). Checked
    independently: the objective is the re-located first Hopf point, and finite differences of
    re-located points there point out of the box (a KKT point of the bounds)."""
    prob = contin.load_problem("wang_bogie")
    box = {"k1x": (2e6, 1.5e7), "k1y": (1e6, 1e7)}
    r = design(prob, vary=box, stop=300.0, starts=4, report_nonlinear=False)  # (cycles: minutes)
    assert r.status == "converged" and len(r.ends) == 4
    assert r.optimum == pytest.approx({"k1x": 1.5e7, "k1y": 1e6}, rel=1e-9)
    assert r.objective == max(e["objective"] for e in r.ends)

    def v_h(**kw):
        eq = contin.equilibria(prob.with_params(**kw), "v", stop=300.0)
        return eq.special("H", 1).params["v"]

    assert r.objective == pytest.approx(v_h(**r.optimum), rel=1e-9)
    assert v_h(k1x=1.5e7 * (1 - 1e-3), k1y=1e6) < r.objective
    assert v_h(k1x=1.5e7, k1y=1e6 * (1 + 1e-3)) < r.objective


def test_margin_in_the_problems_state_scale(wheelset):
    """``l1 s² ≤ −margin`` with s the problem's declared state scale: the optimum moves below the
    Bautin point to where l1 = −margin/s² exactly (checked on the re-located Hopf point)."""
    prob = wheelset.with_params()
    prob.state_scale = 0.01          # as Problem(state_scale=0.01) declares it (m)
    r = design(prob, vary={"kx": (1e6, 1e7)}, require="supercritical", margin=1e-6)
    assert r.status == "converged" and r.l1 == pytest.approx(-1e-6 / 0.01**2, rel=1e-6)
    h = contin.equilibria(prob.with_params(kx=r.optimum["kx"]), "v", stop=400.0).special("H", 1)
    assert h.data["l1"] == pytest.approx(-0.01, rel=1e-6)
    assert r.optimum["kx"] < 6.0190518e6
    with pytest.raises(InputError, match="state_scale"):
        contin.Problem(lambda x, p: -x, x0=[0.0], params={"a": 1.0}, state_scale=-1.0)
