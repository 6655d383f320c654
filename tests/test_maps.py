"""`contin scan` and the brute-force figures: the scan command's JSON and file (resumed, not
recomputed), its bad input, the pattern and impact-velocity maps drawn from the cells they show,
and sweep diagrams whose simulated amplitudes sit on the overlaid continuation branch."""

import json
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from contin.cli import app
from contin.scan_files import load_scan

runner = CliRunner()

# hopf_deadband: the cycle of radius √mu (omega = 1) hits the walls |x| = eta = 0.5 once each
# per period for mu > eta² = 0.25; the origin attracts for mu < 0.
SCAN = ["scan", "hopf_deadband", "--x", "mu=-0.2:0.6:3", "--y", "k=1:2:2", "--t-end", "160",
        "--transient", "100", "--dt", "0.02", "--x0", "0.3,0", "--mode", "cells"]


def invoke(*args):
    return runner.invoke(app, list(args))


@pytest.fixture(scope="module")
def scan_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("scan") / "scan.h5"
    r = invoke(*SCAN, "-o", str(out), "--json")
    assert r.exit_code == 0, r.output
    return out, json.loads(r.stdout)


def test_scan_cli_json_file_and_resume(scan_file):
    """The summary counts the analytic classes (SHM for mu < 0, P1 without impacts at mu = 0.2,
    P1 with two wall impacts at mu = 0.6, in both rows); the file holds them; running the same
    command again resumes a finished scan: it computes nothing and reports the same."""
    out, obj = scan_file
    assert obj["kind"] == "scan" and obj["cells"] == obj["done"] == 6 and obj["failed"] == 0
    assert obj["patterns"] == {"motion": {"SHM": 2, "P1": 2, "P1 (wall 2)": 2}}
    assert obj["x"] == {"param": "mu", "lo": -0.2, "hi": 0.6, "count": 3}
    assert obj["max_impact_velocity"]["wall"] > 0
    res = load_scan(str(out))
    assert res.complete and res.impact_surfaces == ["wall"]
    assert list(res.patterns()["motion"][0]) == ["SHM", "P1", "P1 (wall 2)"]
    r = invoke(*SCAN, "-o", str(out), "--json")
    assert r.exit_code == 0, r.output
    again = json.loads(r.stdout)
    assert again["patterns"] == obj["patterns"] and "0/6" not in r.stderr
    assert load_scan(str(out)).equal(res)


def test_scan_cli_bad_input(tmp_path, scan_file):
    out = str(tmp_path / "s.h5")
    base = ["scan", "hopf_deadband", "--t-end", "10", "--dt", "0.1", "-o", out]
    assert invoke(*base, "--x", "mu=0.6:-0.2:3", "--y", "k=1:2:2").exit_code == 2   # reversed
    assert invoke(*base, "--x", "mu=0:1:0", "--y", "k=1:2:2").exit_code == 2        # count 0
    r = invoke(*base, "--x", "nope=0:1:2", "--y", "k=1:2:2")
    assert r.exit_code == 2 and "nope" in r.output
    r = invoke(*base, "--x", "mu=0:1:2", "--y", "k=1:2:2", "--scheduler", "tcp://127.0.0.1:9",
               "--timeout", "1")
    assert r.exit_code == 2 and "scheduler" in r.output.lower()
    # the partial file of another scan is refused, naming what differs
    shutil.copy(scan_file[0], tmp_path / "p.partial.h5")
    r = invoke(*SCAN[:-2], "--mode", "rows", "-o", str(tmp_path / "p.h5"))
    assert r.exit_code == 2 and "mode" in r.output and "partial" in r.output
    r = invoke(*SCAN, "--no-lyapunov", "-o", str(tmp_path / "p.h5"))
    assert r.exit_code == 2 and "classify" in r.output
    # the Lorenz attractor: chaotic with the Lyapunov exponent; without it no such claim
    lz = ["scan", "lorenz", "--x", "r=28:28.5:2", "--y", "sigma=10:10:1", "--t-end", "60",
          "--transient", "20", "--dt", "0.005", "--x0", "1,1,20", "--mode", "cells"]
    r = invoke(*lz, "-o", str(tmp_path / "lz.h5"), "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["hints"] == {"chaotic": 2}
    r = invoke(*lz, "--no-lyapunov", "-o", str(tmp_path / "lz2.h5"), "--json")
    assert r.exit_code == 0, r.output
    hints = json.loads(r.stdout)["hints"]
    assert sum(hints.values()) == 2 and "chaotic" not in hints


def test_pattern_and_impact_maps(scan_file, tmp_path):
    """The pattern map colours every cell with its class's colour (SHM red, the legend names
    each class present once); the impact map is a contour plot of the recorded maxima."""
    from matplotlib.colors import to_rgba

    from contin.plot_scan import FIXED, class_colors, plot_scan

    res = load_scan(str(scan_file[0]))
    fig = plot_scan(res)
    ax_p, ax_v = fig.axes[0], fig.axes[1]
    mesh = ax_p.collections[0]
    grid = res.patterns()["motion"]
    colors = class_colors(grid.ravel())
    names = list(colors)
    drawn = np.asarray(mesh.get_array()).reshape(grid.shape)
    rgba = mesh.cmap(mesh.norm(drawn))
    for iy, ix in np.ndindex(*grid.shape):
        assert names[int(drawn[iy, ix])] == grid[iy, ix]
        assert tuple(rgba[iy, ix]) == pytest.approx(to_rgba(colors[grid[iy, ix]]))
    assert colors["SHM"] == FIXED["SHM"]
    assert sorted(t.get_text() for t in ax_p.get_legend().get_texts()) == sorted(set(
        grid.ravel()))
    assert "wall" in ax_v.get_title()
    r = invoke("plot", str(scan_file[0]), "-o", str(tmp_path / "maps.png"))
    assert r.exit_code == 0, r.output
    assert (tmp_path / "maps.png").stat().st_size > 20_000


def test_sweep_diagram_overlays_continuation(tmp_path):
    """A sweep of hopf_deadband in mu both ways and the continuation of its equilibria and
    cycles: the simulated amplitudes max |x| lie on the cycle branch's amplitude (a second
    method: shooting + continuation), the figure draws both with the branch stable (solid);
    the impact sides are one per wall per period."""
    from contin.branch import load
    from contin.plot_scan import plot_sweep
    from contin.sweep import load_sweeps

    sw, eq, po = (str(tmp_path / f) for f in ("sw.h5", "eq.h5", "po.h5"))
    r = invoke("sweep", "hopf_deadband", "--over", "mu=0.1:0.6:6", "--t-end", "160",
               "--transient", "100", "--both", "--x0", "0.3,0", "-o", sw)
    assert r.exit_code == 0, r.output
    assert invoke("eq", "hopf_deadband", "--param", "mu", "--stop", "0.7", "-o", eq).exit_code == 0
    r = invoke("po", f"{eq}:H1", "--stop", "0.65", "-o", po, "--ds-max", "0.05", "-q")
    assert r.exit_code == 0, r.output
    data, cyc = load_sweeps(sw), load(po)
    up = data["runs"]["up"]
    i = data["state_names"].index("x")
    order = np.argsort(cyc.values)
    # amplitude² is nearly linear in mu (√mu without the walls): interpolate that
    on_branch = np.sqrt(np.interp(up["values"], cyc.values[order],
                                  cyc.amplitude[order, i] ** 2))
    np.testing.assert_allclose(up["amplitude"][:, i], on_branch, rtol=1e-3)
    for v, side in zip(up["values"], up["impact_side"]["wall"]):
        if v > 0.3:
            assert len(side) >= 8 and abs(np.sum(side == 1) - np.sum(side == -1)) <= 1
        else:
            assert len(side) == 0
    fig = plot_sweep(data, [load(eq), cyc], state="x")
    styles = {(ln.get_color(), ln.get_linestyle()) for ln in fig.axes[0].get_lines()}
    assert ("tab:purple", "-") in styles and ("tab:green", "--") in styles
    r = invoke("plot", sw, eq, po, "--state", "x", "-o", str(tmp_path / "sw.png"))
    assert r.exit_code == 0, r.output
    r = invoke("plot", sw, str(tmp_path / "nope.h5"))
    assert r.exit_code == 2


@pytest.mark.slow
def test_bogie_scan_cli_shm_and_grazing_transitions(tmp_path):
    """A (v, mu) scan of the seed's bogie from the CLI (rows swept down in v from the seed's
    initial state, RK4 as the seed) writes its file, and its pattern maps show what the
    continuation of the bogie issue predicts (docs/bogie-hunting.md; tests/test_wang_bogie.py
    recomputes it): below the lowest fold of cycles (88.9 m/s at mu = 0.12, 89.3 at 0.18) only
    the equilibrium is stable — SHM; between that fold and the grazing of wheelset 2's flanges
    (96.6 m/s) the hunting cycle touches wheelset 1's flanges only (grazing at 89.0 m/s): 1-1-1
    for wheelset 1, 1-0-0 for wheelset 2; above it both wheelsets hit: 1-1-1 → the seed's
    1-0-0 → 1-1-1 transition of wheelset 2."""
    out = tmp_path / "vmu.h5"
    r = invoke("scan", "wang_bogie", "--x", "v=80:102:3", "--y", "mu=0.12:0.14:2", "--t-end",
               "8", "--transient", "5", "--dt", "5e-4", "--x0", "y_w1=0.009,dy_w1=0.04",
               "--mode", "rows", "--direction", "down", "--chunk", "2", "-o", str(out),
               "--json")
    assert r.exit_code == 0, r.output
    obj = json.loads(r.stdout)
    assert obj["done"] == 6 and obj["failed"] == 0
    pats = load_scan(str(out)).patterns()
    for iy in range(2):                                   # v = 80, 91, 102
        assert list(pats["wheelset_2"][iy]) == ["SHM", "1-0-0", "1-1-1"]
        assert list(pats["wheelset_1"][iy][:2]) == ["SHM", "1-1-1"]
    r = invoke("plot", str(out), "-o", str(tmp_path / "vmu.png"))
    assert r.exit_code == 0 and (tmp_path / "vmu.png").stat().st_size > 20_000
