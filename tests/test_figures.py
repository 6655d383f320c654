"""`contin plot`'s figures, one of each kind, drawn from small real branches (and two
hand-made two-parameter curves): each must show something in every panel, and label its axes
with the units the problem declares.  Then the option language (--state, --measure, --x/--y,
--multipliers, -q/-v) and `contin info` on every kind of file, through the CLI."""

import json
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import contin
from contin.branch import Branch, SpecialPoint
from contin.cli import app

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


# -- what "not blank" means -----------------------------------------------------------------------

def _panels(fig):
    """The data axes of a figure (not colorbars)."""
    return [ax for ax in fig.axes if ax.get_visible() and not hasattr(ax, "_colorbar")
            and ax.get_label() != "<colorbar>"]


def assert_drawn(fig, path, least=3e-4):
    """The PNG differs from the white background over a meaningful fraction, and inside every
    panel (grid lines excluded: only pixels darker than the grid count) something is drawn."""
    from matplotlib.image import imread

    img = imread(str(path))[..., :3]
    H, W = img.shape[:2]
    assert (np.abs(img - 1.0) > 0.02).any(axis=2).mean() > 0.03, f"{path} is nearly blank"
    dark = (img < 0.8).any(axis=2)
    for ax in _panels(fig):
        b = ax.get_position()
        x0, x1 = int(b.x0 * W) + 4, int(b.x1 * W) - 4
        y0, y1 = int((1 - b.y1) * H) + 4, int((1 - b.y0) * H) - 4
        inside = dark[y0:y1, x0:x1]
        assert inside.size and inside.mean() > least, (
            f"{path}: the panel {ax.get_title()!r} ({ax.get_xlabel()!r}) is empty")


def labels(fig):
    return [(ax.get_xlabel(), ax.get_ylabel()) for ax in _panels(fig)]


# -- the branches ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def wheelset(tmp_path_factory, wheelset_branch):
    """The seed wheelset's equilibria in v (H1 at 340.5 m/s) and its cycles from H1 down to
    the fold LPC1 (219.7 m/s) and a little beyond, saved; two-parameter curves through H1 and
    LPC1 in (v, kx) made by hand (their drawing is tested, not their computation)."""
    d = tmp_path_factory.mktemp("wheelset")
    eq = d / "eq.h5"
    wheelset_branch.save(eq)
    po = contin.cycles(wheelset_branch.special("H", 1), 200.0, contin.Settings(max_steps=50),
                       store_orbits=4)
    po.save(d / "po.h5")
    h, lpc = wheelset_branch.special("H", 1), po.special("LPC", 1)
    files = {"eq": str(eq), "po": str(d / "po.h5")}
    for name, kind, start in (("hc", "hopf_curve", h), ("lc", "lpc_curve", lpc)):
        kx = np.linspace(1e7, 5e6, 12)
        v = start.params["v"] * (kx / 1e7) ** (0.6 if kind == "hopf_curve" else 0.4)
        files[name] = str(d / f"{name}.h5")
        _curve(kind, ["v", "kx"], np.column_stack([v, kx]), wheelset_branch,
               gh=6 if kind == "hopf_curve" else None).save(files[name])
    return files


def _curve(kind, varying, P, like, gh=None):
    """A two-parameter curve (``param_values`` in ``varying``'s order) of ``like``'s problem."""
    n = len(P)
    arrays = {"values": P[:, 1].astype(float), "x": np.zeros((n, like.x.shape[1])),
              "param_values": P.astype(float), "stable": np.ones(n, bool)}
    if kind == "hopf_curve":
        arrays["l1"] = np.linspace(0.2, -0.5, n)
    params = dict(like.params)
    sps = []
    for label, t, i in (("EP1", "EP", 0), ("GH1", "GH", gh), ("EP2", "EP", n - 1)):
        if i is None:
            continue
        p = dict(params, **{varying[0]: float(P[i, 0]), varying[1]: float(P[i, 1])})
        sps.append(SpecialPoint(t, label, i, p, np.zeros(like.x.shape[1]), varying=varying,
                                param=varying[1], branch_kind=kind))
    return Branch(kind, varying[1], arrays, sps, problem_name=like.problem_name,
                  identity=like.identity, params=params, state_names=like.state_names,
                  varying=varying, units=like.units)


def _deadband_equilibria():
    """hopf_deadband's origin in mu as contin finds it (stable below H1 at mu = 0), by hand."""
    from contin.problem import load_problem

    prob = load_problem("hopf_deadband")
    mu = np.linspace(-0.5, 0.7, 13)
    params = dict(prob.params)
    sps = [SpecialPoint(t, label, i, dict(params, mu=float(mu[i])), np.zeros(2),
                        param="mu") for t, label, i in (("EP", "EP1", 0), ("H", "H1", 5),
                                                         ("EP", "EP2", 12))]
    arrays = {"values": mu, "x": np.zeros((13, 2)), "stable": mu < 0,
              "eigenvalues": np.array([[m + 1j, m - 1j] for m in mu])}
    return Branch("equilibria", "mu", arrays, sps, problem_name="hopf_deadband",
                  identity=prob.identity, params=params, state_names=prob.state_names,
                  units=prob.units)


@pytest.fixture(scope="module")
def deadband(tmp_path_factory):
    """hopf_deadband (no units): a 3 x 2 (mu, eta) scan, its equilibria in mu (H1 at mu = 0,
    eta = 0.5) and a Hopf curve mu = 0 in (mu, eta), the last two made by hand."""
    from contin.scan import scan

    d = tmp_path_factory.mktemp("deadband")
    sc = str(d / "scan.h5")
    scan("hopf_deadband", x=("mu", -0.2, 0.6, 3), y=("eta", 0.3, 0.6, 2), t_end=80.0,
         transient=40.0, mode="cells", x0=[0.3, 0.0], method="rk4", dt=0.05, path=sc,
         progress=False)
    eq = _deadband_equilibria()
    eq.save(d / "eq.h5")
    eta = np.linspace(0.2, 0.8, 7)
    _curve("hopf_curve", ["mu", "eta"], np.column_stack([np.zeros(7), eta]), eq).save(
        d / "hc.h5")
    _curve("hopf_curve", ["mu", "k"], np.column_stack([np.zeros(7), eta]), eq).save(
        d / "hc_k.h5")
    return {"scan": sc, "eq": str(d / "eq.h5"), "hc": str(d / "hc.h5"),
            "hc_k": str(d / "hc_k.h5")}


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    """A short wheelset speed sweep (six speeds, from a hunting-sized start)."""
    from contin.sweep import save_sweeps, sweep

    prob = contin.load_problem("aki_wheelset")
    up = sweep(prob, "v", np.linspace(250.0, 375.0, 6), 1.0, transient=0.5, x0={"y": 0.02})
    out = str(tmp_path_factory.mktemp("sweep") / "sweep.h5")
    save_sweeps(out, prob, {"up": up})
    return out


# -- one figure of each kind ----------------------------------------------------------------------

def test_equilibrium_diagram(wheelset, tmp_path):
    from contin.plot import plot_branch

    png = tmp_path / "eq.png"
    fig = plot_branch([contin.load(wheelset["eq"])], str(png))
    assert_drawn(fig, png)
    assert labels(fig) == [("", "y (m)"), ("v (m/s)", "max Re λ (1/s)")]
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "eq.h5: equilibria" in texts and "H (Hopf)" in texts
    assert "H1" in [t.get_text() for t in fig.axes[0].texts]


def test_cycles_over_equilibria(wheelset, tmp_path):
    """The cycles' max and min of y beside the equilibrium y, stable solid and unstable dashed,
    the legend naming both files; period, multipliers and orbits in their units."""
    from contin.plot import plot_branch

    eq, po = contin.load(wheelset["eq"]), contin.load(wheelset["po"])
    png = tmp_path / "cyc.png"
    fig = plot_branch([eq, po], str(png))
    assert_drawn(fig, png)
    ax_d, ax_T, ax_mu, ax_o = _panels(fig)
    assert ax_d.get_xlabel() == "v (m/s)" and ax_d.get_ylabel().startswith("y (m)")
    assert ax_T.get_ylabel() == "period (s)"
    assert (ax_mu.get_xlabel(), ax_mu.get_ylabel()) == ("Re μ", "Im μ")
    assert (ax_o.get_xlabel(), ax_o.get_ylabel()) == ("y (m)", "dy (m/s)")
    texts = [t.get_text() for t in ax_d.get_legend().get_texts()]
    assert {"eq.h5: equilibria", "po.h5: cycles", "stable", "unstable"} <= set(texts)
    styles = {(ln.get_color(), ln.get_linestyle()) for ln in ax_d.get_lines() if len(ln.get_xdata())}
    assert ("tab:blue", "-") in styles and ("tab:blue", "--") in styles   # cycles both ways
    assert ("k", "-") in styles and ("k", "--") in styles                 # equilibria both ways
    assert {"H1", "LPC1"} <= {t.get_text() for t in ax_d.texts}
    top = max((ln for ln in ax_d.get_lines() if ln.get_color() == "tab:blue"
               and len(ln.get_ydata())), key=lambda ln: np.max(ln.get_ydata()))
    assert np.max(top.get_ydata()) == pytest.approx(np.max(po.maximum[:, 0]))


def test_measures_amplitude_and_norm(wheelset):
    """--measure amplitude: the cycles' max |y| (Branch.amplitude), |y| of the equilibria;
    norm: of the amplitude vector, the states' mixed units said so; --y amplitude is the same
    as --measure amplitude (amplitude is not a parameter)."""
    from contin.plot import plot_branch

    eq, po = contin.load(wheelset["eq"]), contin.load(wheelset["po"])
    fig = plot_branch([eq, po], state="y", measure="amplitude")
    ax = fig.axes[0]
    assert ax.get_ylabel() == "amplitude of y (m)"
    ys = np.concatenate([ln.get_ydata() for ln in ax.get_lines() if ln.get_color() == "tab:blue"])
    assert ys.min() >= 0 and ys.max() == pytest.approx(po.amplitude[:, 0].max())
    alias = plot_branch([eq, po], state="y", y="amplitude")
    assert alias.axes[0].get_ylabel() == "amplitude of y (m)"
    fig = plot_branch([eq, po], measure="norm")
    assert "norm" in fig.axes[0].get_ylabel() and "mixed units" in fig.axes[0].get_ylabel()
    ys = np.concatenate([ln.get_ydata() for ln in fig.axes[0].get_lines()
                         if ln.get_color() == "tab:blue"])
    assert ys.max() == pytest.approx(np.linalg.norm(po.amplitude, axis=1).max())


def test_two_parameter_curves_with_branch_points(wheelset, tmp_path):
    """Curves in (kx, v) by default (the continued parameter across), H1 and LPC1 of the
    one-parameter branches at their (kx, v); --x v swaps the axes."""
    from contin.plot import plot_curves

    bs = [contin.load(wheelset[k]) for k in ("hc", "lc", "eq", "po")]
    png = tmp_path / "curves.png"
    fig = plot_curves(bs, str(png))
    assert_drawn(fig, png)
    assert labels(fig) == [("", "v (m/s)"), ("kx (N/m)", "l1 along the Hopf curve")]
    ax = fig.axes[0]
    assert {"H1", "LPC1", "GH1"} <= {t.get_text() for t in ax.texts}
    h1 = next(t for t in ax.texts if t.get_text() == "H1")
    assert h1.xy == pytest.approx((1e7, bs[2].point("H1").params["v"]))
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "hc.h5: Hopf (linear critical speed)" in legend
    fig = plot_curves(bs, x="v")
    assert fig.axes[-1].get_xlabel() == "v (m/s)" and fig.axes[0].get_ylabel() == "kx (N/m)"


def test_multipliers_on_the_unit_circle(wheelset, tmp_path):
    """At LPC1 (label case-insensitive): the unit circle, the trivial multiplier and the critical
    one both at 1; at the equilibria's H1 the eigenvalues ±iω on the imaginary axis (1/s)."""
    from contin.plot import plot_multipliers

    png = tmp_path / "mu.png"
    fig = plot_multipliers([contin.load(wheelset["po"])], "lpc1", str(png))
    assert_drawn(fig, png)
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("Re μ", "Im μ")
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    circle = lines["unit circle"]
    assert np.hypot(circle.get_xdata(), circle.get_ydata()) == pytest.approx(1.0)
    crit = next(ln for k, ln in lines.items() if k.startswith("critical"))
    assert crit.get_xdata()[0] == pytest.approx(1.0, abs=1e-4)
    assert any(k.startswith("trivial") for k in lines)
    fig = plot_multipliers([contin.load(wheelset["eq"])], "H1")
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("Re λ (1/s)", "Im λ (1/s)")
    crit = next(ln for ln in ax.get_lines() if ln.get_label().startswith("critical"))
    omega = contin.load(wheelset["eq"]).point("H1").data["omega"]
    assert sorted(crit.get_ydata()) == pytest.approx([-omega, omega], rel=1e-6)
    assert np.abs(crit.get_xdata()).max() < 1e-6 * omega


def test_phase_portrait(wheelset, tmp_path):
    from contin.plot import plot_phase

    png = tmp_path / "phase.png"
    fig = plot_phase(contin.load(wheelset["po"]), "y", "dy", at=[230.0, 300.0], path=str(png))
    assert_drawn(fig, png)
    assert labels(fig) == [("y (m)", "dy (m/s)")]
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert len(texts) == 2 and all(t.startswith("v = ") and " m/s" in t for t in texts), texts


def test_scan_map_with_branches_overlaid(deadband, tmp_path):
    """`contin plot scan.h5 eq.h5 hc.h5`: the Hopf curve in (mu, eta) as a line on every map,
    H1 as a labelled marker at its (mu, eta); --x eta transposes the maps."""
    from contin.plot_scan import plot_scan
    from contin.scan_files import load_scan

    res = load_scan(deadband["scan"])
    bs = [contin.load(deadband[k]) for k in ("eq", "hc")]
    png = tmp_path / "map.png"
    fig = plot_scan(res, str(png), branches=bs)
    assert_drawn(fig, png)
    maps = _panels(fig)
    assert len(maps) == 2 and all(lab == ("mu", "eta") for lab in labels(fig))
    for ax in maps:
        line = next(ln for ln in ax.get_lines() if ln.get_color() == "tab:red"
                    and len(ln.get_xdata()) > 1)
        assert np.all(line.get_xdata() == 0.0) and line.get_ydata()[-1] == pytest.approx(0.8)
        h1 = next(t for t in ax.texts if t.get_text() == "H1")
        assert h1.xy == pytest.approx((0.0, 0.5))
    r = invoke("plot", deadband["scan"], deadband["eq"], deadband["hc"], "--x", "eta", "-o",
               tmp_path / "t.png")
    assert r.exit_code == 0, r.output
    r = invoke("plot", deadband["scan"], deadband["eq"], deadband["hc"], "-o", tmp_path / "m.png",
               "-q")
    assert r.exit_code == 0 and "figure written" not in r.stderr, r.output
    r = invoke("plot", deadband["scan"], deadband["hc_k"], "-o", tmp_path / "k.png")
    assert r.exit_code == 2 and "hc_k.h5 holds a curve in (mu, k)" in r.stderr
    r = invoke("plot", deadband["scan"], "--x", "k", "-o", tmp_path / "k.png")
    assert r.exit_code == 2 and "scan's axes are mu and eta" in r.stderr


def test_sweep_diagram_with_units(sweep_file, wheelset, tmp_path):
    from contin.plot_scan import plot_sweep
    from contin.sweep import load_sweeps

    png = tmp_path / "sweep.png"
    bs = [contin.load(wheelset["eq"]), contin.load(wheelset["po"])]
    fig = plot_sweep(load_sweeps(sweep_file), bs, str(png), state="y")
    assert_drawn(fig, png)
    assert fig.axes[0].get_ylabel() == "amplitude max |y| (m)"
    assert fig.axes[-1].get_xlabel() == "v (m/s)"
    # the section is y = 0 (rising): the panel shows dy there instead of zeros
    assert fig.axes[1].get_ylabel().startswith("dy (m/s)")
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "continuation, po.h5: cycles" in texts
    r = invoke("plot", sweep_file, wheelset["po"], "--measure", "norm", "-o", tmp_path / "n.png")
    assert r.exit_code == 2 and "amplitude" in r.stderr


# -- the option language through the CLI ----------------------------------------------------------

def _one_line_error(r):
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("contin: "), r.stderr
    return lines[0]


def test_plot_option_errors(wheelset, tmp_path):
    """Bad input is exit 2 with one line saying what is wrong and what there is."""
    o = ["-o", tmp_path / "f.png"]
    msg = _one_line_error(invoke("plot", wheelset["po"], "--multipliers", "XX", *o))
    assert "'XX'" in msg and "LPC1" in msg
    msg = _one_line_error(invoke("plot", wheelset["eq"], wheelset["po"], "--state", "nope", *o))
    assert "nope" in msg and "y, dy, psi, dpsi" in msg
    msg = _one_line_error(invoke("plot", wheelset["eq"], "--x", "nope", *o))
    assert "not a parameter" in msg
    msg = _one_line_error(invoke("plot", wheelset["eq"], "--x", "kx", *o))
    assert "continued parameter v" in msg
    msg = _one_line_error(invoke("plot", wheelset["eq"], "--measure", "size", *o))
    assert "value, amplitude, norm" in msg
    msg = _one_line_error(invoke("plot", wheelset["eq"], "--y", "amplitude", "--measure",
                                 "norm", *o))
    assert "disagree" in msg
    msg = _one_line_error(invoke("plot", wheelset["hc"], "--state", "y", *o))
    assert "one-parameter" in msg
    msg = _one_line_error(invoke("plot", wheelset["po"], "--at", "300", *o))
    assert "--phase" in msg
    msg = _one_line_error(invoke("plot", wheelset["hc"], wheelset["lc"], "--x", "v", "--y", "m",
                                 *o))
    assert "hc.h5 holds a curve in (v, kx)" in msg


def test_plot_cli_quiet_verbose_and_the_main_entry(wheelset, tmp_path):
    """-q: no "figure written to"; -v: a line per file read; contin.cli.main turns a usage
    error into exit 2 and one line."""
    from contin.cli import main

    png = tmp_path / "a.png"
    r = invoke("plot", wheelset["eq"], wheelset["po"], "--measure", "amplitude", "--state",
               "y", "-o", png, "-v")
    assert r.exit_code == 0, r.output
    assert f"figure written to {png}" in r.stderr
    assert "read " + wheelset["po"] + ": cycles of aki_wheelset in v" in r.stderr
    r = invoke("plot", wheelset["po"], "--multipliers", "LPC1", "-o", tmp_path / "m.png", "-q")
    assert r.exit_code == 0 and r.stderr == "", r.output
    r = invoke("plot", wheelset["eq"], "--y", "kx", "-o", tmp_path / "plane.png", "-q")
    assert r.exit_code == 0, r.output   # H1 in the (v, kx) plane
    with pytest.raises(SystemExit) as e:
        main(["plot", wheelset["eq"], "--no-such-option"])
    assert e.value.code == 2


@pytest.mark.parametrize("command", ["plot", "info", "problems"])
def test_help_has_two_examples_and_quiet_verbose(command):
    r = invoke(command, "--help")
    assert r.exit_code == 0
    assert "Examples" in r.stdout and r.stdout.count(f"contin {command}") >= 2
    assert "--quiet" in r.stdout and "--verbose" in r.stdout


# -- contin info on every kind of file ------------------------------------------------------------

def test_info_shows_units_of_every_kind(wheelset, deadband, sweep_file, tmp_path):
    """Branch files show the units they store (an older file without them: {}); scan and sweep
    files are read (validated) and show theirs ({} where the file has none)."""
    r = invoke("info", wheelset["po"])
    assert r.exit_code == 0, r.output
    info = json.loads(r.stdout)
    assert info["units"]["v"] == "m/s" and info["units"]["t"] == "s"
    old = tmp_path / "old.h5"
    with open(wheelset["eq"], "rb") as f:
        old.write_bytes(f.read())
    with h5py.File(old, "a") as h:
        del h.attrs["units"]
    info = json.loads(invoke("info", old).stdout)
    assert info["units"] == {} and info["kind"] == "equilibria"
    for f, kind in ((deadband["scan"], "scan"), (sweep_file, "sweep")):
        r = invoke("info", f)
        assert r.exit_code == 0, r.output
        info = json.loads(r.stdout)
        assert info["kind"] == kind and isinstance(info["units"], dict)
        assert info["problem_identity"]["kind"] == "builtin"
        assert "units" not in info["attributes"]
    info = json.loads(invoke("info", sweep_file, "-v").stdout)
    assert "up/amplitude" in info["datasets"]
    r = invoke("problems", "-v")
    assert r.exit_code == 0 and "aki_wheelset" in r.stdout and "wheelset" in r.stdout.split(
        "aki_wheelset", 1)[1].splitlines()[0]


# -- the docs' figures ----------------------------------------------------------------------------

@pytest.mark.slow
def test_make_figures_script(tmp_path):
    """docs/figures/make_figures.py draws its seven figures, none blank."""
    from matplotlib.image import imread

    script = os.path.join(os.path.dirname(__file__), "..", "docs", "figures", "make_figures.py")
    r = subprocess.run([sys.executable, script, "--out", str(tmp_path), "--work",
                        str(tmp_path / "work")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    names = ["plot_equilibria", "plot_cycles", "plot_curves", "plot_phase", "plot_multipliers",
             "plot_scan_overlay", "plot_sweep"]
    for n in names:
        img = imread(str(tmp_path / f"{n}.png"))[..., :3]
        assert (np.abs(img - 1.0) > 0.02).any(axis=2).mean() > 0.03, n
