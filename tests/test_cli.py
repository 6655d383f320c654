"""The ``contin`` command: docs/cli.md (JSON output, exit statuses, messages)."""

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

import contin
from contin.cli import app

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, list(args))


def test_eq_json_contract(tmp_path):
    out = tmp_path / "eq.h5"
    r = invoke("eq", "aki_wheelset", "--param", "v", "--stop", "400", "-o", str(out), "--json")
    assert r.exit_code == 0, r.stderr
    obj = json.loads(r.stdout)  # exactly one JSON object on stdout
    assert obj["kind"] == "equilibria" and obj["problem"] == "aki_wheelset"
    assert obj["param"] == "v" and obj["file"] == str(out) and obj["n_points"] > 2
    hopf = [sp for sp in obj["special_points"] if sp["type"] == "H"]
    assert len(hopf) == 1
    d = hopf[0]["data"]
    assert {"omega", "l1", "c1"} <= set(d) and d["l1"] > 0 and len(d["c1"]) == 2
    assert set(hopf[0]) >= {"type", "label", "index", "params", "x", "data"}
    assert contin.load(out).special("H", 1).params["v"] == pytest.approx(hopf[0]["params"]["v"])


def test_eq_set_changes_the_hopf_type():
    r = invoke("eq", "aki_wheelset", "--param", "v", "--stop", "400", "--set", "kx=1e6", "--json")
    assert r.exit_code == 0, r.stderr
    (h,) = [sp for sp in json.loads(r.stdout)["special_points"] if sp["type"] == "H"]
    assert h["params"]["kx"] == 1e6 and h["data"]["l1"] < 0


def test_restart_from_file_label_and_plot(tmp_path):
    o = tmp_path / "o.h5"
    assert invoke("eq", "lorenz", "-p", "r", "--stop", "30", "-o", str(o), "-q").exit_code == 0
    c = tmp_path / "c.h5"
    r = invoke("eq", "lorenz", "-p", "r", "--stop", "30", "--start-from", f"{o}:BP1",
               "-o", str(c), "--json")
    assert r.exit_code == 0, r.stderr
    types = [sp["type"] for sp in json.loads(r.stdout)["special_points"]]
    assert "H" in types
    png = tmp_path / "fig.png"
    r = invoke("plot", str(o), str(c), "-o", str(png))
    assert r.exit_code == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_analyze_reports_hopf_type_and_writes_files(tmp_path):
    prefix = tmp_path / "wheelset"
    r = invoke("analyze", "aki_wheelset", "-o", str(prefix), "--json")
    assert r.exit_code == 0, r.stderr
    obj = json.loads(r.stdout)
    (h,) = obj["hopf"]
    assert h["type"] == "subcritical" and 300 < h["v"] < 400 and h["frequency_hz"] > 0
    assert (tmp_path / "wheelset_eq.h5").exists() and (tmp_path / "wheelset_eq.png").exists()
    # the cycles from H1 turn back at a fold of cycles below the Hopf speed
    (lpc,) = h["lpc"]
    assert 20 < lpc["v"] < h["v"] and contin.load(h["cycles_file"]).kind == "cycles"
    r = invoke("analyze", "aki_wheelset", "-o", str(prefix), "--set", "kx=1e6")
    assert r.exit_code == 0 and "supercritical" in r.stdout


@pytest.mark.parametrize("args, code, message", [
    (["eq", "nosuch", "-p", "v", "--stop", "1"], 2, "unknown problem 'nosuch'"),
    (["eq", "aki_wheelset", "-p", "speed", "--stop", "1"], 2, "unknown parameter 'speed'"),
    (["eq", "aki_wheelset", "-p", "v", "--stop", "400", "--set", "kx=abc"], 2, "not a number"),
    (["eq", "aki_wheelset", "-p", "v", "--stop", "400", "--set", "kx=nan"], 2, "finite"),
    (["eq", "aki_wheelset", "-p", "v", "--stop", "400", "--set", "kxx=1"], 2, "unknown parameter"),
    (["eq", "aki_wheelset", "-p", "v", "--stop", "400", "--set", "kx"], 2, "NAME=VALUE"),
    (["eq", "aki_wheelset", "-p", "v", "--stop", "10", "--direction", "1"], 2, "already passed"),
    (["eq", "fold", "-p", "mu", "--stop", "1", "--set", "mu=-1", "--x0", "0,0"], 1,
     "not an equilibrium"),
    (["eq", "lorenz", "-p", "r", "--stop", "30", "--start-from", "missing.h5:H1"], 2,
     "does not exist"),
    (["eq", "lorenz", "-p", "r", "--stop", "30", "--start-from", "nolabel"], 2, "FILE:LABEL"),
])
def test_bad_input_exit_status_and_message(args, code, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = invoke(*args)
    assert r.exit_code == code, (r.stdout, r.stderr)
    assert message in r.stderr


def test_unknown_label_in_file(tmp_path):
    o = tmp_path / "o.h5"
    assert invoke("eq", "lorenz", "-p", "r", "--stop", "30", "-o", str(o), "-q").exit_code == 0
    r = invoke("eq", "lorenz", "-p", "r", "--stop", "30", "--start-from", f"{o}:H3")
    assert r.exit_code == 2 and "no special point labelled 'H3'" in r.stderr


def test_numerical_failure_writes_the_partial_branch(tmp_path):
    prob = tmp_path / "wall.py"
    prob.write_text(
        "import jax.numpy as jnp\nfrom contin import Problem\n"
        "problem = Problem(lambda x, p: jnp.array([x[0] - jnp.sqrt(1.0 - p['mu'])]),"
        " x0=[1.0], params={'mu': 0.0}, name='wall')\n")
    out = tmp_path / "wall.h5"
    r = invoke("eq", str(prob), "-p", "mu", "--stop", "2", "--ds-min", "1e-6", "-o", str(out),
               "--json")
    assert r.exit_code == 1 and "Newton's method failed" in r.stderr
    b = contin.load(out)
    assert b.status == "newton_failed" and len(b) > 5 and b.values.max() < 1.0


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "contin.cli", "problems"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and "aki_wheelset" in r.stdout.split()


def test_resume_an_interrupted_run(tmp_path):
    out = tmp_path / "c.h5"
    o = tmp_path / "o.h5"
    assert invoke("eq", "lorenz", "-p", "r", "--stop", "30", "-o", str(o), "-q").exit_code == 0
    r = invoke("eq", "lorenz", "-p", "r", "--stop", "30", "--start-from", f"{o}:BP1",
               "--max-steps", "10", "-o", str(out), "-q")
    assert r.exit_code == 0 and len(contin.load(out)) == 10
    r = invoke("eq", "lorenz", "-p", "r", "--stop", "30", "--resume", "-o", str(out), "--json")
    assert r.exit_code == 0, r.stderr
    obj = json.loads(r.stdout)
    assert [sp["label"] for sp in obj["special_points"]] == ["EP1", "H1", "EP2"]
    r = invoke("eq", "lorenz", "-p", "r", "--stop", "30", "--resume")
    assert r.exit_code == 2 and "--resume needs -o" in r.stderr


def test_po_from_a_hopf_label(tmp_path):
    eq = tmp_path / "eq.h5"
    assert invoke("eq", "hopf_normal_form", "-p", "mu", "--stop", "1", "-o", str(eq),
                  "-q").exit_code == 0
    po = tmp_path / "po.h5"
    r = invoke("po", f"{eq}:H1", "--stop", "0.5", "-o", str(po), "--json")
    assert r.exit_code == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["kind"] == "cycles" and obj["param"] == "mu"
    b = contin.load(po)
    # Hopf normal form with a = -0.5: r² = mu / 0.5 (see problems/hopf_normal_form.py)
    assert b.amplitude[-1, 0] == pytest.approx((0.5 / 0.5) ** 0.5, rel=1e-6)
    assert "orbits" in b.arrays
    png = tmp_path / "po.png"
    assert invoke("plot", str(eq), str(po), "-o", str(png)).exit_code == 0
    assert png.stat().st_size > 10_000
    r = invoke("po", f"{eq}:EP1", "--stop", "0.5")
    assert r.exit_code == 2 and "start from an H" in r.stderr


BPC_PROBLEM = '''
import jax.numpy as jnp
from contin import Problem

def f(x, p):
    # a cycle of radius sqrt(mu + 1) in (x0, x1) and a pitchfork in x2 (Z2: x2 -> -x2):
    # the symmetric cycle has a multiplier exp(2 pi (mu - 1/2)): BPC at mu = 1/2 exactly
    mu = p["mu"]
    r2 = x[0] ** 2 + x[1] ** 2
    return jnp.array([(mu + 1) * x[0] - x[1] - x[0] * r2, x[0] + (mu + 1) * x[1] - x[1] * r2,
                      (mu - 0.5) * x[2] - x[2] ** 3])

problem = Problem(f, x0=[0.0, 0.0, 0.0], params={"mu": -1.5}, name="cycle_pitchfork")
'''


def test_branch_switch_at_a_saved_bpc(tmp_path):
    src = tmp_path / "cp.py"
    src.write_text(BPC_PROBLEM)
    eq, po, asym = (tmp_path / n for n in ("eq.h5", "po.h5", "asym.h5"))
    assert invoke("eq", str(src), "-p", "mu", "--stop", "-0.5", "-o", str(eq), "-q").exit_code == 0
    # a user's problem is never loaded from the file: it is named again with --problem
    r = invoke("po", f"{eq}:H1", "--stop", "1", "-o", str(po), "--json")
    assert r.exit_code == 2 and "--problem" in r.stderr
    r = invoke("po", f"{eq}:H1", "--stop", "1", "-o", str(po), "--json", "--problem", str(src))
    assert r.exit_code == 0, r.stderr
    (bpc,) = [sp for sp in json.loads(r.stdout)["special_points"] if sp["type"] == "BPC"]
    assert bpc["params"]["mu"] == pytest.approx(0.5, rel=1e-8) and bpc["converged"]
    r = invoke("po", f"{po}:BPC1", "--stop", "1", "-o", str(asym), "-q", "--problem", str(src))
    assert r.exit_code == 0, r.stderr
    b = contin.load(asym)
    assert b.values[-1] == pytest.approx(1.0)
    assert abs(b.x[-1, 2]) > 0.5
    assert b.x[1:, 2] ** 2 == pytest.approx(b.values[1:] - 0.5, abs=1e-8)   # x2 = ±sqrt(mu - 1/2)


@pytest.mark.slow
def test_hopf_type_study_across_kx(tmp_path):
    prefix = tmp_path / "study"
    r = invoke("hopf-type", "aki_wheelset", "--over", "kx=1e6:1e9", "-o", str(prefix), "--json")
    assert r.exit_code == 0, r.stderr
    obj = json.loads(r.stdout)
    (gh,) = obj["gh"]
    assert 5e6 < gh["params"]["kx"] < 7e6 and gh["data"]["l2"] is not None
    (limit,) = obj["hopf_limit"]
    assert limit == pytest.approx(1.12924e7, rel=1e-4)
    types = {row["type"] for row in obj["table"]}
    assert types == {"subcritical", "supercritical"}
    for row in obj["table"]:
        assert (row["type"] == "subcritical") == (row["kx"] > gh["params"]["kx"])
        if "v_lpc" in row:
            assert row["v_lpc"] <= row["v_hopf"] * (1 + 1e-6)
    for f in obj["files"] + [obj["figure"]]:
        assert (tmp_path / f).exists() or __import__("os").path.exists(f)
    r = invoke("plot", *obj["files"], "-o", str(tmp_path / "curves.png"))
    assert r.exit_code == 0, r.stderr


def test_two_parameter_bad_input(tmp_path):
    eq = tmp_path / "eq.h5"
    assert invoke("eq", "aki_wheelset", "-p", "v", "--stop", "400", "-o", str(eq),
                  "-q").exit_code == 0
    r = invoke("hopf-curve", f"{eq}:H1", "--param", "v", "--stop", "100")
    assert r.exit_code == 2 and "must differ" in r.stderr
    r = invoke("hopf-curve", f"{eq}:H1", "--param", "kx", "--stop", "-1e6", "--log")
    assert r.exit_code == 2 and "zero or negatives" in r.stderr
    r = invoke("hopf-curve", f"{eq}:EP1", "--param", "kx", "--stop", "1e6")
    assert r.exit_code == 2 and "H special point" in r.stderr
    r = invoke("hopf-type", "aki_wheelset", "--over", "kx=abc")
    assert r.exit_code == 2 and "NAME=LO:HI" in r.stderr
    r = invoke("hopf-type", "aki_wheelset", "--over", "v=1:2")
    assert r.exit_code == 2 and "other than" in r.stderr


def test_simulate_json_contract_and_file(tmp_path):
    """`contin simulate`: the motion object of docs/simulation.md, the trajectory file, bad
    input -> 2.
    The dead-band normal form at mu = 0.4 (> eta² = 0.25) settles on a period-1 cycle that hits
    each wall once per period: 2 entering crossings of |x| - eta."""
    import h5py

    out = tmp_path / "traj.h5"
    r = invoke("simulate", "hopf_deadband", "--set", "mu=0.4", "--x0", "0.3,0", "--t-end", "200",
               "--transient", "100", "-o", str(out), "--json")
    assert r.exit_code == 0, r.output
    obj = json.loads(r.stdout)
    m = obj["motion"]
    assert m["type"] == "periodic" and m["n"] == 1 and m["impacts"] == {"wall": 2}
    assert m["period"] > 2 * 3.14159  # the walls slow the cycle down (omega = 1 without them)
    with h5py.File(out) as h:
        assert h.attrs["kind"] == "trajectory" and h.attrs["status"] == "completed"
        assert json.loads(h.attrs["motion"]) == m
        assert h["impacts/wall/velocity"].shape[0] > 10
    assert invoke("simulate", "hopf_deadband", "--t-end", "-1").exit_code == 2
    assert invoke("simulate", "hopf_deadband", "--t-end", "5", "--set", "nu=1").exit_code == 2


def test_sweep_both_ways_flags_coexistence(tmp_path):
    """`contin sweep --both` on the Bautin normal form: coexistence exactly on [-1/4, 0] (the
    fold of cycles and the Hopf point, both included: the sweeps pass them slowly)."""
    import h5py

    out = tmp_path / "sweep.h5"
    r = invoke("sweep", "bautin", "--over", "beta1=-0.4:0.1:11", "--t-end", "150",
               "--transient", "80", "--both", "--x0", "0.001,0", "--kick", "1e-3", "-o",
               str(out), "--json")
    assert r.exit_code == 0, r.output
    obj = json.loads(r.stdout)
    assert obj["coexistence"] == pytest.approx([-0.25, -0.2, -0.15, -0.1, -0.05, 0.0], abs=1e-12)
    assert [m["type"] for m in obj["down"]][:3] == ["periodic"] * 3
    with h5py.File(out) as h:
        assert h.attrs["kind"] == "sweep" and h["coexistence"].shape == (11,)
    assert invoke("sweep", "bautin", "--over", "beta1=0.1:-0.4:5", "--t-end", "1").exit_code == 2
    assert invoke("sweep", "bautin", "--over", "nope=0:1:3", "--t-end", "1").exit_code == 2


def test_plot_phase_portraits_with_the_wall_lines(tmp_path):
    """`contin plot FILE --phase x,y`: orbits of a cycle branch with the switching surfaces that
    depend on x alone drawn as lines (hopf_deadband: the walls x = ±eta)."""
    from contin.plot_points import _surface_lines
    from contin.problem import load_problem

    eq, po = tmp_path / "eq.h5", tmp_path / "po.h5"
    assert invoke("eq", "hopf_deadband", "--param", "mu", "--stop", "0.5", "-o",
                  str(eq)).exit_code == 0
    r = invoke("po", f"{eq}:H1", "--stop", "0.4", "-o", str(po), "--ds-max", "0.05", "-q")
    assert r.exit_code == 0, r.output
    fig = tmp_path / "phase.png"
    r = invoke("plot", str(po), "--phase", "x,y", "--at", "0.1,0.3,0.4", "-o", str(fig))
    assert r.exit_code == 0, r.output
    assert fig.stat().st_size > 10_000
    prob = load_problem("hopf_deadband")
    lines = _surface_lines(prob, 0, prob.params, 1.0)
    assert sorted(v for v, _ in lines) == pytest.approx([-0.5, 0.5], abs=1e-3)
    assert invoke("plot", str(po), "--phase", "x").exit_code == 2
