"""contin.simulate, contin.classify, contin.sweep, contin.trajectory_files: trajectories,
Poincaré sections, impacts, the classification of motion, sweeps and their files, each against a known answer (analytic, published, or an independent scipy integration)."""

import json
import math
import os

import h5py
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import contin
from contin.errors import InputError
from contin.classify import classify
from contin.simulate import TRACES, simulate
from contin.sweep import SWEEP_FORMAT, load_sweeps, save_sweeps, sweep
from contin.trajectory_files import TRAJECTORY_FORMAT, load_trajectory, save_trajectory

# --- hopf_deadband in numpy, for scipy ----------------------------------------------------------

DB = {"mu": 0.4, "omega": 1.0, "k": 2.0, "eta": 0.5}


def deadband_np(t, x, p=DB):
    r2 = x[0] ** 2 + x[1] ** 2
    dz = x[0] - p["eta"] if x[0] > p["eta"] else (x[0] + p["eta"] if x[0] < -p["eta"] else 0.0)
    return [p["mu"] * x[0] - p["omega"] * x[1] - x[0] * r2,
            p["omega"] * x[0] + p["mu"] * x[1] - x[1] * r2 - p["k"] * dz]


@pytest.fixture(scope="module")
def deadband_run():
    """mu = 0.4 > eta² = 0.25: the cycle (radius ≈ √mu) is pushed by the walls |x| = eta."""
    # tight tolerances: the phase along the cycle is neutral, so its error accumulates
    return simulate("hopf_deadband", 130.0, params={"mu": 0.4}, x0=[0.3, 0.0], transient=40.0,
                    rtol=1e-12, atol=1e-14)


@pytest.fixture(scope="module")
def deadband_scipy():
    wall = lambda t, x: abs(x[0]) - DB["eta"]
    wall.direction = 1
    sec = lambda t, x: deadband_np(t, x)[0]          # the default section: maxima of x
    sec.direction = -1
    return solve_ivp(deadband_np, (0.0, 130.0), [0.3, 0.0], method="DOP853", rtol=1e-12,
                     atol=1e-13, events=[wall, sec])


def test_equilibrium_hopf_normal_form():
    """mu = −1 < 0: the Hopf normal form's origin attracts (rate 1): equilibrium."""
    traj = simulate("hopf_normal_form", 20.0, x0=[0.5, 0.0])
    assert traj.status == "completed" and traj.ok
    m = classify(traj)
    assert m.type == "equilibrium" and m.n is None and m.period is None
    assert np.linalg.norm(traj.x_end) < 1e-7
    assert m.to_dict() == {"type": "equilibrium", "n": None, "period": None, "impacts": {}}


def test_slow_decay_is_not_periodic():
    """mu = −0.05: a slowly decaying spiral (amplitude × e^{−0.05 t}); its section points converge
    to the origin, but that is neither a cycle nor (yet) an equilibrium."""
    m = classify(simulate("hopf_normal_form", 100.0, params={"mu": -0.05}, x0=[0.5, 0.0]))
    assert m.type == "unidentified" and m.hint == "converging"
    assert m.lyapunov == pytest.approx(-0.05, rel=0.2)


def test_deadband_period1_two_wall_impacts(deadband_run, deadband_scipy):
    """Period 1, entering the walls twice per period (x = +eta and x = −eta), as scipy finds."""
    m = classify(deadband_run)
    assert m.type == "periodic" and m.n == 1
    assert m.impacts == {"wall": 2}
    te = deadband_scipy.t_events
    walls = te[0][te[0] > 40.0]
    maxima = te[1][te[1] > 40.0]
    per_period = len(walls) / ((maxima[-1] - maxima[0]) / np.mean(np.diff(maxima)))
    assert round(per_period) == 2
    assert m.period == pytest.approx(np.mean(np.diff(maxima[-4:])), rel=1e-7)
    assert m.to_dict()["impacts"] == {"wall": 2}
    json.dumps(m.to_dict())


def test_deadband_impact_times_and_velocities_match_scipy(deadband_run, deadband_scipy):
    """Impact times, states and ġ = d|x|/dt at the wall against scipy DOP853 with events."""
    imp = deadband_run.impacts["wall"]
    te, ye = deadband_scipy.t_events[0], deadband_scipy.y_events[0]
    sel = te > 40.0
    te, ye = te[sel], ye[sel]
    assert len(imp.t) == len(te) >= 4
    np.testing.assert_allclose(imp.t, te, rtol=0, atol=1e-7)
    np.testing.assert_allclose(imp.x, ye, rtol=0, atol=1e-7)
    v_scipy = np.array([np.sign(y[0]) * deadband_np(0.0, y)[0] for y in ye])
    assert np.all(v_scipy > 0)
    np.testing.assert_allclose(imp.velocity, v_scipy, rtol=1e-6)
    assert np.all(imp.direction == 1)
    # section points: the maxima of x after the transient
    ts = deadband_scipy.t_events[1]
    np.testing.assert_allclose(deadband_run.section_times, ts[ts > 40.0], atol=1e-7)


def test_rk4_matches_dopri5(deadband_run):
    """The seeds' fixed-step RK4 (dt = 0.005) through the walls gives the same impacts."""
    traj = simulate("hopf_deadband", 130.0, params={"mu": 0.4}, x0=[0.3, 0.0], transient=40.0,
                    method="rk4", dt=0.005)
    assert traj.status == "completed"
    a, b = traj.impacts["wall"], deadband_run.impacts["wall"]
    assert len(a.t) == len(b.t)
    np.testing.assert_allclose(a.t, b.t, atol=1e-6)
    np.testing.assert_allclose(a.velocity, b.velocity, rtol=1e-5)
    m = classify(traj, tol=1e-5)
    assert m.type == "periodic" and m.n == 1 and m.impacts == {"wall": 2}


ROSSLER_SEC = (lambda x, p: x[0], +1)   # x = 0 crossed upwards (y < 0 there)


def test_rossler_period_doubling_no_recompile():
    """Rössler, a = b = 0.2: period 1 at c = 2.5, period 2 at c = 3.3 (first PD at c = 2.8324,
    second at 3.8374; problems/rossler.py).  The second parameter value does not recompile."""
    kw = dict(x0=[1.0, -3.0, 0.0], transient=300.0, section=ROSSLER_SEC)
    m1 = classify(simulate("rossler", 450.0, params={"c": 2.5}, **kw))
    n_traces = TRACES["rossler"]
    m2 = classify(simulate("rossler", 450.0, params={"c": 3.3}, **kw))
    assert TRACES["rossler"] == n_traces          # traced parameters: no recompilation
    assert m1.type == "periodic" and m1.n == 1
    assert m2.type == "periodic" and m2.n == 2
    # the doubled orbit's period is about twice the single one (both ≈ 5.8 per loop)
    assert 1.9 < m2.period / m1.period < 2.1


def test_lorenz_chaotic():
    """Lorenz r = 28: chaotic, largest Lyapunov exponent 0.9056 (Sprott, Chaos and Time-Series
    Analysis, 2003, table A.3)."""
    traj = simulate("lorenz", 100.0, params={"r": 28.0}, x0=[1.0, 1.0, 20.0], transient=20.0)
    m = classify(traj)
    assert m.type == "unidentified" and m.hint == "chaotic"
    assert m.lyapunov == pytest.approx(0.9056, rel=0.3)
    d = m.to_dict()
    assert d["n"] is None and d["hint"] == "chaotic"
    assert "suggestion" not in d and not m.data["drift"]["drifting"]


# --- Poincaré–Bendixson and drift: motions that have not settled ---------------------------------

SLOW = dict(params={"beta1": 0.01}, x0=[0.001, 0.0], transient=80.0)   # issue 12's case


def test_planar_slow_growth_is_transient():
    """Bautin, beta1 = 0.01 from r = 0.001: r' ≈ beta1 r, a spiral still growing at rate 0.01
    (the origin's eigenvalues beta1 ± i).  A planar autonomous motion is never chaotic or
    quasi-periodic (Poincaré–Bendixson): unidentified, hint "transient", with the suggestion to
    run longer.  Its Lyapunov estimate is the growth rate of the spiral (0.01), not chaos."""
    m = classify(simulate("bautin", 150.0, **SLOW))
    assert m.type == "unidentified" and m.hint == "transient"
    assert m.lyapunov == pytest.approx(0.01, rel=0.05)
    d = m.to_dict()
    assert d["hint"] == "transient" and d["suggestion"] == m.suggestion
    assert m.suggestion.startswith("the motion has not settled: raise --t-end or --transient (")
    assert "Poincaré–Bendixson" in m.suggestion
    json.dumps(d)


def test_planar_settled_cycles_stay_periodic():
    """Run long enough, the same planar problems settle on their cycles: the Hopf normal form at
    mu = 1 (|x|² = −mu/a = 2, period 2π/(omega + b |x|²) = 2π/2.6) and Bautin at beta1 = 0.01
    (r² = (1 + √(1 + 4 beta1))/2, period 2π); no suggestion on a settled motion."""
    tr = simulate("hopf_normal_form", 60.0, params={"mu": 1.0}, x0=[0.1, 0.0], transient=40.0)
    m = classify(tr)
    assert m.type == "periodic" and m.n == 1 and m.suggestion is None
    assert m.period == pytest.approx(2 * math.pi / 2.6, rel=1e-8)
    assert np.max(np.abs(tr.x[:, 0])) == pytest.approx(math.sqrt(2.0), rel=1e-6)
    tr = simulate("bautin", 600.0, params={"beta1": 0.01}, x0=[0.001, 0.0], transient=500.0)
    m = classify(tr)
    assert m.type == "periodic" and m.n == 1 and "suggestion" not in m.to_dict()
    assert m.period == pytest.approx(2 * math.pi, rel=1e-8)
    assert np.max(np.abs(tr.x[:, 0])) == pytest.approx(math.sqrt((1 + math.sqrt(1.04)) / 2),
                                                       rel=1e-5)


def test_sweep_motions_follow_poincare_bendixson():
    """The sweep classifies each value as classify does: issue 12's value is transient; its
    on_value hook sees (i, value, motion) for each value in the sweep's order."""
    seen = []
    sw = sweep("bautin", "beta1", [0.01, -0.5], 150.0, transient=80.0, x0=[0.001, 0.0],
               on_value=lambda i, v, m: seen.append((i, v, m)))
    assert [(i, v) for i, v, _ in seen] == [(0, 0.01), (1, -0.5)]
    assert [m for _, _, m in seen] == sw.motions
    assert sw.motions[0].hint == "transient" and sw.motions[0].suggestion
    assert sw.motions[1].type == "equilibrium"
    assert sw.summary()[0]["hint"] == "transient"


def _bautin_z(x, p):
    """Bautin (x, y) with a decoupled decaying z' = −z: three states, the same slow spiral."""
    import jax.numpy as jnp

    r2 = x[0] ** 2 + x[1] ** 2
    g = p["beta1"] + p["beta2"] * r2 - r2 ** 2
    return jnp.array([g * x[0] - x[1], x[0] + g * x[1], -x[2]])


def test_drift_in_three_dimensions_is_transient():
    """n = 3 (Poincaré–Bendixson does not apply): the slow Bautin spiral with a decaying third
    state still says "transient", by the drift test: the extent grows steadily, at the spiral's
    rate beta1 = 0.01 (the exponent comes from that drift); without the Lyapunov exponent too."""
    prob = contin.Problem(_bautin_z, x0=[0.0, 0.0, 0.0], params={"beta1": 0.01, "beta2": 1.0},
                          state=("x", "y", "z"), name="bautin_z")
    tr = simulate(prob, 150.0, x0=[0.001, 0.0, 0.5], transient=80.0)
    for m in (classify(tr), classify(tr, lyap=False)):
        assert m.type == "unidentified" and m.hint == "transient"
        assert m.data["drift"]["drifting"]
        assert m.data["drift"]["rate"] == pytest.approx(0.01, rel=0.05)
        assert "grows steadily" in m.suggestion and "--t-end" in m.suggestion


def test_chaotic_rossler_is_not_a_drift():
    """Rössler a = b = 0.2, c = 5.7: chaotic (largest exponent 0.0714, Sprott 2003, table A.3).
    Its extent happens to shrink over the four quarters (by 13 %), but below the drift factor
    and far slower than λ: still chaotic (λ from 150 time units only: within 50 %)."""
    m = classify(simulate("rossler", 450.0, params={"c": 5.7}, x0=[1.0, -3.0, 0.0],
                          transient=300.0, section=ROSSLER_SEC))
    assert m.type == "unidentified" and m.hint == "chaotic" and m.suggestion is None
    assert not m.data["drift"]["drifting"]
    assert abs(m.data["drift"]["rate"]) < 0.1 * m.lyapunov
    assert m.lyapunov == pytest.approx(0.0714, rel=0.5)


def test_torus_quasi_periodic_and_resonant():
    """Two uncoupled oscillators: ω2/ω1 = √2 is quasi-periodic (λ = 0); 3/2 is periodic with
    n = 2 and period 2·2π exactly."""
    kw = dict(x0=[1.0, 0.0, 1.0, 0.0], transient=50.0)
    m = classify(simulate("sim_torus", 300.0, **kw))
    assert m.type == "unidentified" and m.hint == "quasi-periodic"
    assert abs(m.lyapunov) < 0.02
    assert m.suggestion is None and not m.data["drift"]["drifting"]
    m2 = classify(simulate("sim_torus", 300.0, params={"omega2": 1.5}, **kw))
    assert m2.type == "periodic" and m2.n == 2
    assert m2.period == pytest.approx(4 * math.pi, rel=1e-8)


def test_diverged_and_max_events(deadband_run):
    """x' = x² from x = 1 blows up at t = 1: status diverged, classified as failed."""
    prob = contin.Problem(lambda x, p: p["a"] * x**2, x0=[1.0], params={"a": 1.0}, name="blowup")
    traj = simulate(prob, 2.0, section=(lambda x, p: x[0] - 3.0, +1))
    assert traj.status == "diverged" and "diverged" in traj.message
    assert traj.t_reached == pytest.approx(1.0, abs=1e-3)
    assert classify(traj).hint == "failed"
    few = simulate("hopf_deadband", 130.0, params={"mu": 0.4}, x0=[0.3, 0.0], transient=40.0,
                   max_events=4)
    assert few.status == "max_events" and "max_events" in few.message


def test_input_errors():
    with pytest.raises(InputError, match="unknown parameter"):
        simulate("lorenz", 1.0, params={"rho": 28.0})
    with pytest.raises(InputError, match="t_end"):
        simulate("lorenz", 0.0)
    with pytest.raises(InputError, match="transient"):
        simulate("lorenz", 1.0, transient=1.0)
    with pytest.raises(InputError, match="components"):
        simulate("lorenz", 1.0, x0=[1.0, 2.0])
    with pytest.raises(InputError, match="non-finite"):
        simulate("lorenz", 1.0, x0=[1.0, float("nan"), 0.0])
    with pytest.raises(InputError, match="unknown state"):
        simulate("lorenz", 1.0, x0={"w": 1.0})
    with pytest.raises(InputError, match="dt"):
        simulate("lorenz", 1.0, method="rk4")


@pytest.mark.parametrize("kw,match", [
    ({"method": "rk4", "dt": 0.0}, "dt"), ({"method": "rk4", "dt": -0.1}, "dt"),
    ({"dt": math.nan}, "dt"), ({"method": "rk4", "dt": math.inf}, "dt"),
    ({"method": "euler"}, "method"), ({"rtol": 0.0}, "rtol"), ({"rtol": math.nan}, "rtol"),
    ({"atol": -1.0}, "atol"), ({"max_events": 0}, "max_events"),
    ({"n_samples": 1}, "n_samples"), ({"max_steps": 0}, "max_steps"),
    ({"transient": -1.0}, "transient"), ({"transient": math.nan}, "transient"),
])
def test_bad_settings(kw, match):
    """Each bad integration setting is one InputError line, before any integration."""
    t_end = kw.pop("t_end", 1.0)
    with pytest.raises(InputError, match=match) as e:
        simulate("lorenz", t_end, **kw)
    assert "\n" not in str(e.value)


def test_trajectory_file_round_trip(deadband_run, tmp_path):
    """save_trajectory writes format_version, the problem's identity (data, no problem_source)
    and the status "completed"; load_trajectory gives the arrays back, checked."""
    path = str(tmp_path / "traj.h5")
    m = classify(deadband_run)
    assert save_trajectory(deadband_run, path, m) == path
    with h5py.File(path) as h:
        assert h.attrs["format_version"] == TRAJECTORY_FORMAT == 2
        assert "problem_source" not in h.attrs
        assert json.loads(h.attrs["problem_identity"])["name"] == "hopf_deadband"
    d = load_trajectory(path)
    assert d["status"] == "completed" and d["motion"] == m.to_dict()
    assert d["problem_identity"]["name"] == "hopf_deadband"
    np.testing.assert_array_equal(d["x"], deadband_run.x)
    np.testing.assert_array_equal(d["impacts"]["wall"]["velocity"],
                                  deadband_run.impacts["wall"].velocity)
    assert d["section_points"].shape == (len(d["section_times"]), 2)
    assert os.listdir(tmp_path) == ["traj.h5"]     # no temporary file left


def _break(path, how):
    if how == "truncated":
        with open(path, "r+b") as f:
            f.truncate(os.path.getsize(path) // 2)
    elif how == "text":
        with open(path, "w") as f:
            f.write("x,y\n1,2\n")
    elif how == "newer":
        with h5py.File(path, "r+") as h:
            h.attrs["format_version"] = 99
    elif how.startswith("del:"):
        with h5py.File(path, "r+") as h:
            del h[how[4:]]
    elif how.startswith("shape:"):
        with h5py.File(path, "r+") as h:
            del h[how[6:]]
            h.create_dataset(how[6:], data=np.zeros((2, 7, 1)))
    elif how.startswith("attr:"):
        with h5py.File(path, "r+") as h:
            del h.attrs[how[5:]]


@pytest.mark.parametrize("how,match", [
    ("truncated", "truncated"), ("text", "not an HDF5 file"), ("newer", "newer contin"),
    ("del:x", "'x' is missing"), ("shape:x_end", "'x_end' has shape"),
    ("del:impacts/wall/velocity", "impacts/wall/velocity"), ("attr:state_names", "state_names"),
])
def test_load_trajectory_damaged(deadband_run, tmp_path, how, match):
    """A damaged trajectory file: one InputError line naming the file."""
    path = str(tmp_path / "traj.h5")
    save_trajectory(deadband_run, path)
    _break(path, how)
    with pytest.raises(InputError, match=match) as e:
        load_trajectory(path)
    assert path in str(e.value) and "\n" not in str(e.value)


def test_load_trajectory_other_kind(tmp_path):
    """A sweep or scan file given where a trajectory is read: named as what it is."""
    path = str(tmp_path / "s.h5")
    sw = sweep("bautin", "beta1", [-0.5, 0.2], 20.0, x0=[0.01, 0.0])
    save_sweeps(path, contin.load_problem("bautin"), {"up": sw})
    with pytest.raises(InputError, match="a sweep file, but a trajectory file is needed"):
        load_trajectory(path)


@pytest.fixture(scope="module")
def small_sweep():
    return sweep("bautin", "beta1", [-0.5, -0.1, 0.2], 60.0, transient=30.0, x0=[0.5, 0.0])


def test_sweep_file_round_trip_and_damage(small_sweep, tmp_path):
    """save_sweeps: format_version, identity, status "completed"; load_sweeps reads it back;
    truncated, text, newer, misshapen or inconsistent files are one InputError line."""
    prob = contin.load_problem("bautin")
    path = str(tmp_path / "sw.h5")
    save_sweeps(path, prob, {"up": small_sweep})
    d = load_sweeps(path)
    assert d["status"] == "completed" and d["runs"]["up"]["status"] == ["completed"] * 3
    assert d["problem_identity"]["name"] == "bautin"
    with h5py.File(path) as h:
        assert h.attrs["format_version"] == SWEEP_FORMAT == 2
    for how, match in [("truncated", "truncated"), ("text", "not an HDF5 file"),
                       ("newer", "newer contin"), ("shape:up/amplitude", "'up/amplitude'"),
                       ("del:up/section/00001", "up/section/00001"),
                       ("del:up", "no sweep run")]:
        save_sweeps(path, prob, {"up": small_sweep})
        _break(path, how)
        with pytest.raises(InputError, match=match) as e:
            load_sweeps(path)
        assert path in str(e.value) and "\n" not in str(e.value), how
    save_sweeps(path, prob, {"up": small_sweep})
    with h5py.File(path, "r+") as h:
        h["up"].attrs["motions"] = json.dumps([{"type": "periodic"}])
    with pytest.raises(InputError, match="motions"):
        load_sweeps(path)


def test_sweep_stops_on_request(monkeypatch):
    """contin.interrupt.stop_requested() polled between values: the sweep returns the values
    done, interrupted = True; the file written from it says "interrupted"."""
    import contin.interrupt
    import contin.sweep as sim

    n = []
    real = sim.simulate

    def counted(*a, **k):
        n.append(1)
        return real(*a, **k)

    monkeypatch.setattr(sim, "simulate", counted)
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: len(n) >= 2)
    sw = sweep("bautin", "beta1", [-0.5, -0.1, 0.2, 0.4], 20.0, x0=[0.5, 0.0])
    assert sw.interrupted and len(n) == 2 and list(sw.values) == [-0.5, -0.1]
    assert len(sw.motions) == len(sw.status) == sw.amplitude.shape[0] == 2


@pytest.mark.parametrize("kw,match", [
    ({"kick": -1.0}, "kick"), ({"kick": math.nan}, "kick"), ({"t_end": 0.0}, "t_end"),
    ({"transient": 30.0}, "transient"), ({"method": "rk4"}, "fixed step"),
    ({"dt": math.inf}, "dt"), ({"x0": [1.0]}, "components"), ({"values": [0.0, math.nan]},
                                                              "finite"),
    ({"params": {"beta1": 1.0}}, "varies"), ({"x0": {"q": 1.0}}, "unknown state"),
])
def test_sweep_bad_input(monkeypatch, kw, match):
    """Sweep settings are checked before the first value runs."""
    import contin.sweep as sim

    def no_run(*a, **k):
        raise AssertionError("a value ran")

    monkeypatch.setattr(sim, "simulate", no_run)
    args = dict(values=[-0.5, 0.2], t_end=20.0)
    args.update(kw)
    with pytest.raises(InputError, match=match):
        sweep("bautin", "beta1", args.pop("values"), args.pop("t_end"), **args)


def test_motion_label_hook(deadband_run):
    """A problem's ``motion_label(motion, traj)`` gives the label: here the seed's n-p-q on the
    dead-band walls (p: x = +eta, q: x = −eta), one of each per period."""
    def npq(motion, traj):
        t0, t1 = motion.data["window"]
        imp = traj.impacts["wall"]
        x = imp.x[(imp.t >= t0) & (imp.t < t1), 0]
        c = motion.data["cycles"]
        return {"wall": f"{motion.n}-{round(np.sum(x > 0) / c)}-{round(np.sum(x < 0) / c)}"}

    deadband_run.problem.motion_label = npq
    try:
        d = classify(deadband_run).to_dict()
    finally:
        deadband_run.problem.motion_label = None
    assert d["label"] == {"wall": "1-1-1"}


def test_sweeps_up_and_down_flag_the_bautin_bistability():
    """r' = β1 r + β2 r³ − r⁵ (β2 = 1): the equilibrium and the big cycle of radius
    r² = (1 + √(1 + 4β1))/2 coexist for −1/4 < β1 < 0 (between the fold of cycles and the Hopf
    point). Up from the equilibrium the sweep stays on it until the Hopf point; down from the
    cycle it stays on the cycle until the fold: the two disagree exactly in between."""
    from contin.sweep import coexistence, sweep

    vals = np.round(np.arange(-0.40, 0.101, 0.05), 10)
    up = sweep("bautin", "beta1", vals, 150.0, transient=80.0, x0=[1e-3, 0.0], kick=1e-3)
    down = sweep("bautin", "beta1", vals[::-1], 150.0, transient=80.0, x0=[1.0, 0.0], kick=1e-3)
    assert up.direction == "up" and down.direction == "down"
    flags = coexistence(up, down)
    inside = (vals > -0.25 + 1e-9) & (vals < -1e-9)
    outside = (vals < -0.25 - 1e-9) | (vals > 1e-9)
    assert np.all(flags[inside]) and not np.any(flags[outside])
    for v, m, a in zip(down.values, down.motions, down.amplitude[:, 0]):
        if -0.2 - 1e-9 <= v <= 0.1 + 1e-9:
            assert m.type == "periodic" and m.n == 1
            assert a == pytest.approx(np.sqrt((1 + np.sqrt(1 + 4 * v)) / 2), rel=1e-5)
    assert all(m.type == "equilibrium" for v, m in zip(up.values, up.motions) if v <= -0.1)


@pytest.mark.slow
def test_rk4_wobble_is_not_a_subharmonic():
    """Fixed-step RK4 puts the section points of a cycle a few 1e-6 of its extent apart (the
    step grid drifts along the orbit).  On the bogie at v = 104 m/s, mu = 0.18 a 1e-6 tolerance
    finds a spurious period 7 there; the RK4 default (1e-4) classifies the motion as adaptive
    DOPRI5 at rtol 1e-9 does (a second method): period 1, 1-2-2 / 1-1-1."""
    kw = dict(params={"v": 104.0, "mu": 0.18}, x0={"y_w1": 0.009, "dy_w1": 0.04},
              transient=5.0)
    rk = simulate("wang_bogie", 8.0, method="rk4", dt=5e-4, **kw)
    ref = classify(simulate("wang_bogie", 8.0, **kw))
    m = classify(rk)
    assert ref.type == "periodic" and ref.n == 1
    assert m.type == "periodic" and m.n == 1 and m.label == ref.label
    assert m.impacts == ref.impacts
    assert m.period == pytest.approx(ref.period, rel=1e-5)
    assert classify(rk, tol=1e-6).n != 1    # the wobble: what the tight tolerance misreads
