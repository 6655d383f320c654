"""Issue 12: units, readable tables, analyze in words, one option language, progress.

Numbers are checked against independent references: the wheelset's linear critical speed and
hunting frequency against the eigenvalues of its linearisation written out here in NumPy; the
fold of cycles against the lowest speed sampled along the cycle branch; table cells against the
branch's arrays; progress values against the range continued.
"""

import io
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import typer
from scipy.optimize import brentq
from typer.testing import CliRunner

import contin
from contin.cli import app
from contin.errors import InputError
from contin.progress import Progress
from contin.problem import load_problem
from contin.units import label

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def cli(*args, env=None, cwd=None):
    """The console script in a subprocess (stderr is a pipe: not a terminal)."""
    e = dict(os.environ, **(env or {}))
    r = subprocess.run([sys.executable, "-m", "contin.cli", *map(str, args)],
                       capture_output=True, text=True, env=e, cwd=cwd, timeout=600)
    return r.returncode, r.stdout, r.stderr


# -- the wheelset's linearisation, written out independently of contin ----------------------
def _wheelset_matrix(v, p):
    m, I, f11, f22, a, r0 = p["m"], p["I"], p["f11"], p["f22"], p["a"], p["r0"]
    return np.array([
        [0, 1, 0, 0],
        [-2 * p["ky"] / m, -2 * f22 / (m * v), 2 * f22 / m, 0],
        [0, 0, 0, 1],
        [-2 * f11 * a * p["gamma"] / (r0 * I), 0, -2 * p["kx"] * p["L"] ** 2 / I,
         -2 * a**2 * f11 / (I * v)]])


def _linear_critical_speed(p, lo=50.0, hi=400.0):
    rate = lambda v: np.max(np.linalg.eigvals(_wheelset_matrix(v, p)).real)
    v = brentq(rate, lo, hi, xtol=1e-10)
    ev = np.linalg.eigvals(_wheelset_matrix(v, p))
    return v, float(np.max(np.abs(ev.imag))) / (2 * math.pi)


@pytest.fixture(scope="module")
def wheelset_analysis(tmp_path_factory):
    d = tmp_path_factory.mktemp("analysis")
    return contin.analyze("aki_wheelset", prefix=str(d / "ws")), d


# -- units --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["aki_wheelset", "wang_bogie"])
def test_railway_models_declare_every_unit(name):
    p = load_problem(name)
    missing = [k for k in (*p.params, *p.state_names, "t") if k not in p.units]
    assert not missing
    assert p.units["v"] == "m/s" and p.units["t"] == "s"


def test_units_are_checked_when_a_problem_is_made():
    with pytest.raises(InputError, match="units name 'speed'"):
        contin.Problem(lambda x, p: -x, x0=[0.0], params={"v": 1.0}, units={"speed": "m/s"})
    assert load_problem("lorenz").units == {}


def test_units_in_json_file_and_table(tmp_path):
    f = tmp_path / "eq.h5"
    r = invoke("eq", "aki_wheelset", "-p", "v", "--stop", "400", "-o", f, "--json")
    assert r.exit_code == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["units"]["v"] == "m/s" and obj["units"]["kx"] == "N/m"
    assert contin.load(f).units == load_problem("aki_wheelset").units
    r = invoke("eq", "aki_wheelset", "-p", "v", "--stop", "400", "-q")
    assert "v (m/s)" in r.stdout and "frequency (Hz)" in r.stdout and "ω (rad/s)" in r.stdout


# -- analyze in words ---------------------------------------------------------------------
def test_analyze_names_both_critical_speeds_against_independent_references(wheelset_analysis):
    res, d = wheelset_analysis
    v_lin, f_lin = _linear_critical_speed(load_problem("aki_wheelset").params)
    assert res.linear.value == pytest.approx(v_lin, rel=1e-7)
    assert res.linear.frequency == pytest.approx(f_lin, rel=1e-6)
    assert res.linear.label == "H1" and res.linear.file == str(d / "ws_eq.h5")
    po = contin.load(res.nonlinear.file)
    # the fold of cycles is where the speed is lowest along the cycle branch
    assert res.nonlinear.value == pytest.approx(po.values.min(), rel=1e-3)
    assert res.nonlinear.value <= po.values.min() + 1e-9
    k = po.point(res.nonlinear.label).index
    amp = po.amplitude[k][po.state_names.index("y")]
    assert res.nonlinear.amplitude["y"] == pytest.approx(amp, rel=1e-12)
    text = "\n".join(res.sentences())
    assert f"linear critical speed {v_lin:.4g} m/s (Hopf H1 of {d / 'ws_eq.h5'}" in text
    assert "subcritical: hunting can start below it" in text
    assert f"hunting frequency {f_lin:.4g} Hz" in text
    assert (f"nonlinear critical speed (fold of cycles) {res.nonlinear.value:.4g} m/s "
            f"({res.nonlinear.label} of {res.nonlinear.file}") in text
    assert f"cycle amplitude y {amp * 1e3:.3g} mm" in text
    assert "a large disturbance triggers hunting" in text


def test_analyze_cli_speaks_and_json_carries_the_critical_speeds(tmp_path):
    r = invoke("analyze", "aki_wheelset", "-o", tmp_path / "w", "--json")
    assert r.exit_code == 0, r.stderr
    obj = json.loads(r.stdout)
    v_lin, _ = _linear_critical_speed(load_problem("aki_wheelset").params)
    assert obj["linear_critical_speed"]["value"] == pytest.approx(v_lin, rel=1e-7)
    assert obj["nonlinear_critical_speed"]["label"] == "LPC1"
    assert obj["units"]["v"] == "m/s" and any("nonlinear critical speed" in s
                                              for s in obj["summary"])
    r = invoke("analyze", "aki_wheelset", "-o", tmp_path / "s", "--set", "kx=1e6")
    assert r.exit_code == 0, r.stderr
    p = dict(load_problem("aki_wheelset").params, kx=1e6)
    v_sup, _ = _linear_critical_speed(p)
    assert f"linear critical speed {v_sup:.4g} m/s" in r.stdout
    assert "supercritical" in r.stdout and "nonlinear critical speed = linear" in r.stdout


def test_analyze_bad_state_and_figure_refused_before_work(tmp_path):
    r = invoke("analyze", "aki_wheelset", "-o", tmp_path / "w", "--state", "nosuch")
    assert r.exit_code == 2 and "--state" in r.stderr
    r = invoke("analyze", "aki_wheelset", "-o", tmp_path / "w", "--figure", tmp_path / "f.txt")
    assert r.exit_code == 2 and "--figure" in r.stderr
    assert not list(tmp_path.iterdir())


# -- tables -------------------------------------------------------------------------------
def _table_rows(text):
    """The cells of a rich table's body rows (│-separated)."""
    rows = []
    for line in text.splitlines():
        if line.startswith("│"):
            rows.append([c.strip() for c in line.strip("│").split("│")])
    return rows


def test_periodic_table_shows_period_frequency_amplitude_and_moduli(wheelset_analysis):
    _, d = wheelset_analysis
    cols = "label,v,period,frequency,amplitude:psi,multipliers"
    po_file = d / "po_table.h5"
    r = invoke("po", f"{d / 'ws_eq.h5'}:h1", "--stop", "200", "--columns", cols, "-o", po_file)
    assert r.exit_code == 0, r.stderr
    for h in ("v (m/s)", "period (s)", "frequency (Hz)", "amplitude psi (rad)", "|μ| leading"):
        assert h in r.stdout
    po = contin.load(po_file)
    lpc = po.special("LPC", 1)
    (row,) = [c for c in _table_rows(r.stdout) if c[0] == "LPC1"]
    T = po.period[lpc.index]
    assert float(row[2]) == pytest.approx(T, rel=1e-6)
    assert float(row[3]) == pytest.approx(1 / T, rel=1e-6)
    assert float(row[4]) == pytest.approx(po.amplitude[lpc.index][2], rel=1e-6)
    mu = np.array([complex(a, b) for a, b in lpc.data["multipliers"]])
    rest = np.sort(np.abs(np.delete(mu, np.argmin(np.abs(mu - 1)))))[::-1]
    assert [float(x) for x in row[5].split(",")] == pytest.approx(rest[:2], rel=1e-3)
    headers, rows = po.table(cols.split(","))
    assert headers[2] == "period (s)" and rows[po.labels().index("LPC1")][2] == T


def test_a_wrong_column_is_refused_before_the_run(tmp_path):
    f = tmp_path / "eq.h5"
    r = invoke("eq", "aki_wheelset", "-p", "v", "--stop", "400", "--columns", "label,speed",
               "-o", f)
    assert r.exit_code == 2 and "no column 'speed'" in r.stderr and "label" in r.stderr
    assert not f.exists()


def test_two_parameter_table_shows_both_parameters(wheelset_analysis):
    _, d = wheelset_analysis
    f = d / "hc.h5"
    r = invoke("hopf-curve", f"{d / 'ws_eq.h5'}:H1", "-p", "kx", "--stop", "1e6", "-o", f)
    assert r.exit_code == 0, r.stderr
    assert "v (m/s)" in r.stdout and "kx (N/m)" in r.stdout and "l1" in r.stdout
    hc = contin.load(f)
    (row,) = [c for c in _table_rows(r.stdout) if c[0] == "GH1"]
    gh = hc.special("GH", 1)
    assert float(row[1]) == pytest.approx(gh.params["v"], rel=1e-6)
    assert float(row[2]) == pytest.approx(gh.params["kx"], rel=1e-6)


# -- one option language ------------------------------------------------------------------
def test_direction_words_and_the_deprecated_numbers(tmp_path):
    r = invoke("eq", "aki_wheelset", "-p", "v", "--stop", "10", "--direction", "down", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["special_points"][-1]["params"]["v"] == pytest.approx(10)
    r = invoke("eq", "aki_wheelset", "-p", "v", "--stop", "10", "--direction", "-1", "-q")
    assert r.exit_code == 0 and "deprecated" in r.stderr and "--direction down" in r.stderr
    r = invoke("eq", "aki_wheelset", "-p", "v", "--stop", "10", "--direction", "sideways")
    assert r.exit_code == 2 and "up or down" in r.stderr


def test_window_grammar(wheelset_analysis):
    _, d = wheelset_analysis
    eq = f"{d / 'ws_eq.h5'}:H1"
    r = invoke("po", eq, "--stop", "200", "--window", "kx=1:2")
    assert r.exit_code == 2 and "v=LO:HI" in r.stderr
    r = invoke("po", eq, "--stop", "200", "--window", "v=300:200")
    assert r.exit_code == 2 and "LO < HI" in r.stderr
    r = invoke("po", eq, "--stop", "200", "--window", "300,345", "--json")
    assert r.exit_code == 0 and "deprecated" in r.stderr
    obj = json.loads(r.stdout)
    assert obj["status"] == "left_window" and "300" in obj["message"]


def test_version():
    code, out, _ = cli("--version")
    assert code == 0 and out.strip() == f"contin {contin.__version__}"


def test_every_subcommand_has_quiet_verbose_and_two_examples():
    cmd = typer.main.get_command(app)
    for name, sub in cmd.commands.items():
        opts = {o for p in sub.params for o in p.opts}
        assert {"-q", "--quiet", "-v", "--verbose"} <= opts, name
        r = invoke(name, "--help")
        assert r.exit_code == 0
        tail = r.stdout.split("Examples", 1)
        assert len(tail) == 2, name
        assert len(re.findall(r"^\s*contin " + re.escape(name), tail[1], re.M)) >= 2, name


# -- progress -----------------------------------------------------------------------------
def test_progress_lines_with_eta_and_quiet():
    s = io.StringIO()
    with Progress("po", param="v", start=100.0, stop=200.0, units={"v": "m/s"}, every=0,
                  stream=s) as prog:
        for i, v in enumerate((110.0, 150.0, 190.0)):
            prog.update(step=i + 1, value=v)
    lines = s.getvalue().splitlines()
    assert len(lines) == 3 and lines[1].startswith("contin po: step 2, v=150 m/s; 50%")
    assert all("ETA ~" in line for line in lines)
    s = io.StringIO()
    with Progress("po", param="v", start=1.0, stop=2.0, quiet=True, every=0, stream=s) as prog:
        prog.update(step=1, value=1.5)
    assert s.getvalue() == ""
    s = io.StringIO()  # lines are rate-limited: none before `every` seconds have passed
    with Progress("sweep", total=10, every=3600, stream=s) as prog:
        for k in range(10):
            prog.update(done=k + 1)
    assert s.getvalue() == ""


def test_a_long_step_is_not_silent():
    """The first step compiles the model (minutes for the bogie): the watchdog says so."""
    import time

    s = io.StringIO()
    with Progress("po", param="v", start=1.0, stop=2.0, every=0.1, stream=s):
        time.sleep(0.35)
    text = s.getvalue()
    assert "compiles the model" in text and "still working" in text
    n = text.count("\n")
    time.sleep(0.3)
    assert s.getvalue().count("\n") == n  # the watchdog stops with the run


def test_progress_in_a_log_for_cycles_and_curves(wheelset_analysis):
    _, d = wheelset_analysis
    env = {"CONTIN_PROGRESS_EVERY": "0"}
    f = d / "po_log.h5"
    code, out, err = cli("po", f"{d / 'ws_eq.h5'}:H1", "--stop", "200", "-o", f, env=env)
    assert code == 0, err
    lines = [l for l in err.splitlines() if l.startswith("contin po: step")]
    assert len(lines) > 10 and "ETA" in err and "contin po:" not in out
    vs = np.array([float(re.search(r"v=([-0-9.e+]+) m/s", l).group(1)) for l in lines])
    values = contin.load(f).values  # every reported speed is one of the branch's, in m/s
    assert np.all(np.min(np.abs(vs[:, None] - values[None, :]), axis=1) <= 1e-5 * vs)
    code, out, err = cli("hopf-curve", f"{d / 'ws_eq.h5'}:H1", "-p", "kx", "--stop", "1e6",
                         env=env)
    assert code == 0, err
    ks = [float(x) for x in re.findall(r"kx=([-0-9.e+]+) N/m", err)]
    assert ks and all(1e6 * (1 - 1e-9) <= k <= 1e7 * (1 + 1e-9) for k in ks)  # not log10
    code, out, err = cli("po", f"{d / 'ws_eq.h5'}:H1", "--stop", "200", "-q", env=env)
    assert code == 0 and "contin po:" not in err


# -- simulate and sweep -------------------------------------------------------------------
def test_dopri5_reports_progress_from_inside_its_loop_without_changing_it():
    from contin.simulate import simulate

    kw = dict(x0=[1.0, 1.0, 1.0])
    plain = simulate("lorenz", 300.0, **kw)
    seen = []
    watched = simulate("lorenz", 300.0, on_progress=lambda t, T: seen.append((t, T)), **kw)
    assert np.array_equal(plain.x, watched.x) and plain.stats == watched.stats
    ts = [t for t, _ in seen]
    assert all(T == 300.0 for _, T in seen)
    assert ts == sorted(ts) and ts[0] == 0.0 and ts[-1] == pytest.approx(300.0)
    # one report every 256 accepted steps from inside the loop, one at the start and the end
    assert len(ts) == plain.stats["n_steps"] // 256 + 2 and len(ts) > 4



def test_planar_transient_is_not_chaos_and_says_what_to_raise():
    r = invoke("simulate", "bautin", "--set", "beta1=0.01", "--x0", "0.001,0", "--t-end", "150",
               "--transient", "80", "--json")
    assert r.exit_code == 0, r.stderr
    m = json.loads(r.stdout)["motion"]
    assert m["type"] == "unidentified" and m["hint"] == "transient"
    assert "--t-end" in m["suggestion"] and "--transient" in m["suggestion"]
    r = invoke("simulate", "bautin", "--set", "beta1=0.01", "--x0", "0.001,0", "--t-end", "150",
               "--transient", "80")
    assert "unidentified (transient)" in r.stdout and "raise --t-end" in r.stdout
    code, _, err = cli("simulate", "bautin", "--set", "beta1=0.01", "--x0", "0.001,0",
                       "--t-end", "150", "--transient", "80", env={"CONTIN_PROGRESS_EVERY": "0"})
    assert code == 0 and "contin simulate:" in err and "t=150 s" not in err  # bautin: no units
    assert re.search(r"contin simulate: .*t=150\b", err)


def test_sweep_direction_down_starts_at_the_top():
    r = invoke("sweep", "bautin", "--over", "beta1=-0.4:0.1:3", "--t-end", "50",
               "--transient", "20", "--x0", "0.001,0", "--direction", "down", "--json")
    assert r.exit_code == 0, r.stderr
    obj = json.loads(r.stdout)
    assert "down" in obj and "up" not in obj
    assert [m["beta1"] for m in obj["down"]] == pytest.approx([0.1, -0.15, -0.4])
    text = invoke("sweep", "bautin", "--over", "beta1=-0.4:0.1:3", "--t-end", "50",
                  "--transient", "20", "--x0", "0.001,0", "--direction", "down").stdout
    order = [float(x) for x in re.findall(r"beta1=([-0-9.e+]+)", text)]
    assert order == pytest.approx([0.1, -0.15, -0.4])


def test_nonlinear_critical_speed_is_the_lowest_stable_fold():
    """On a branch with several folds the nonlinear critical speed is the fold where the
    lowest stable cycle is — not the first fold, nor a fold between unstable cycles."""
    from types import SimpleNamespace

    from contin.workflows import _lowest_stable_fold

    v = np.array([150.0, 120.0, 95.0, 110.0, 100.0, 89.0, 130.0])
    stable = np.array([False, False, True, True, False, True, True])
    lpcs = [{"label": f"LPC{k}", "v": v[i], "frequency_hz": 1.0 + k, "amplitude": {}}
            for k, i in ((1, 2), (2, 3), (3, 5))]
    po = SimpleNamespace(values=v, stable=stable)
    got = _lowest_stable_fold(po, {"lpc": lpcs, "cycles_file": "po.h5"}, "v")
    assert (got.label, got.value, got.frequency) == ("LPC3", 89.0, 4.0)
    po = SimpleNamespace(values=v, stable=np.zeros(7, bool))
    assert _lowest_stable_fold(po, {"lpc": lpcs, "cycles_file": "po.h5"}, "v") is None
    stable2 = stable.copy()
    stable2[5] = False   # the lowest stable cycle (95 m/s, LPC1) ...
    po = SimpleNamespace(values=v, stable=stable2)
    assert _lowest_stable_fold(po, {"lpc": lpcs, "cycles_file": "po.h5"}, "v").label == "LPC1"
