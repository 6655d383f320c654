"""The seams of issue 13: user events (located like built-in special points), orbit methods as
objects (Shooting(segments=4) gives the default's fold of cycles), cycles from a user's orbit, the
cusp of cycles on an LPC curve, the declared singularity matrix and the Status enum."""

import math

import numpy as np
import pytest

import contin
from contin import Settings, Shooting
from contin.curves.detect import BUILTIN_TYPES, Singularity, engine_tests
from contin.expressions import parse_event

TWO_PI = 2 * math.pi


def event(text, problem, cycle):
    p = contin.load_problem(problem)
    return parse_event(text, params=p.param_names, states=p.state_names, cycle=cycle,
                       builtin_types=BUILTIN_TYPES)


# -- user events on equilibria ---------------------------------------------------------------------

def test_equilibrium_events_are_located_stored_and_restart_labels(tmp_path):
    """fold: x = √mu exactly. The event x − 0.5 (an expression) is at mu = 0.25; the event
    mu − 0.7 (a Python callable) at mu = 0.7 — both to 1e-8 in the parameter."""
    events = {"HALF": event("HALF=x-0.5", "fold", cycle=False),
              "MU_": lambda x, p: p["mu"] - 0.7}
    eq = contin.equilibria("fold", "mu", stop=0.1, events=events, output=str(tmp_path / "f.h5"))
    (half,) = eq.special("HALF")
    (mu_,) = eq.special("MU_")
    assert half.label == "HALF1" and mu_.label == "MU_1"
    assert half.params["mu"] == pytest.approx(0.25, abs=1e-8)
    assert half.x[0] == pytest.approx(0.5, abs=1e-8)
    assert mu_.params["mu"] == pytest.approx(0.7, abs=1e-8)
    assert half.converged and abs(half.data["value"]) < 1e-8
    # along the branch in the order of the arclength (mu decreasing from 1)
    assert eq.labels().index("MU_1") < eq.labels().index("HALF1")
    # stored in the file, and a restart label
    saved = contin.load(str(tmp_path / "f.h5"))
    assert saved.point("HALF1").params["mu"] == pytest.approx(0.25, abs=1e-8)
    again = contin.equilibria("fold", "mu", stop=0.2, start=saved.point("HALF1"))
    assert again.values[0] == pytest.approx(0.25, abs=1e-8)


def test_event_names_are_checked():
    for name, why in (("H", "built-in"), ("lpc", "built-in"), ("V300", "digit"), ("", "empty")):
        with pytest.raises(contin.InputError, match=why):
            contin.equilibria("fold", "mu", stop=0.1, events={name: lambda x, p: 1.0})
    with pytest.raises(contin.InputError, match="callable"):
        contin.equilibria("fold", "mu", stop=0.1, events={"HALF": 0.5})


# -- user events on cycles -------------------------------------------------------------------------

def test_cycle_events_on_period_amplitude_and_section_point():
    """hopf_normal_form (a = −0.5, b = 0.3, ω = 2): the cycles are circles r² = −mu/a = 2 mu with
    angular speed ω + b r², so the period is T = 2π/(2 + 0.6 mu) and max |x| = r. The events
    amplitude_x = 0.3 and x0_x = 0.3 (x at the section point, the maxima of x) are at mu = 0.045,
    the event T = 3 at mu = (2π/3 − 2)/0.6 — each to 1e-8 in mu."""
    eq = contin.equilibria("hopf_normal_form", "mu", stop=1.0)
    events = {"AMP": event("AMP=amplitude_x-0.3", "hopf_normal_form", cycle=True),
              "SLOW": lambda c, p: c.T - 3.0,
              "XS": lambda c, p: c.x0[0] - 0.3}
    po = contin.cycles(eq.special("H", 1), stop=0.3, events=events)
    assert po.status == "completed"
    mu_amp = 0.045
    mu_slow = (TWO_PI / 3 - 2) / 0.6
    for label, mu in (("AMP1", mu_amp), ("XS1", mu_amp), ("SLOW1", mu_slow)):
        sp = po.point(label)
        assert sp.params["mu"] == pytest.approx(mu, abs=1e-8), label
        assert sp.converged
    assert po.point("SLOW1").data["period"] == pytest.approx(3.0, abs=1e-9)
    # the branch's own amplitude (the max over the integration grid) agrees to its resolution
    i = po.point("AMP1").index
    assert po.amplitude[i, 0] == pytest.approx(0.3, rel=1e-4)


# -- orbit methods: Shooting(segments=4) reproduces the default's LPC -------------------------------

@pytest.fixture(scope="module")
def wheelset_lpcs(wheelset_branch):
    h = wheelset_branch.special("H", 1)
    settings = Settings(max_steps=60)
    one = contin.cycles(h, stop=200.0, settings=settings)
    four = contin.cycles(h, stop=200.0, settings=settings, method=Shooting(segments=4))
    return h, one, four


def test_multiple_shooting_reproduces_the_wheelset_fold_of_cycles(wheelset_lpcs):
    """Two orbit methods (1 and 4 segments, the same 400 RK4 steps per period, so the same
    discrete flow) give the same fold of cycles: v_LPC to 1e-6 m/s, period and start point too."""
    _, one, four = wheelset_lpcs
    a, b = one.special("LPC", 1), four.special("LPC", 1)
    assert a.converged and b.converged
    assert b.params["v"] == pytest.approx(a.params["v"], abs=1e-6)
    assert b.data["period"] == pytest.approx(a.data["period"], rel=1e-7)
    assert four.settings["shooting_segments"] == 4 and four.settings["orbit_method"] == "shooting"
    assert four.u.shape[1] == 4 * 4 + 2
    # the start points differ in phase; the amplitudes (max over the integration grid, whose
    # phase differs too) agree to the grid's resolution
    np.testing.assert_allclose(four.amplitude[b.index], one.amplitude[a.index], rtol=1e-4)


def test_a_branch_from_a_user_orbit_reaches_the_same_fold(wheelset_lpcs):
    """A state and a period guessed near the large stable hunting cycle (the stable orbit of the
    default branch nearest 300 m/s — 240 m/s on this 60-step branch — moved by 0.1 % and with its
    period 0.5 % off): Newton corrects it, and the branch continued down in v folds at the default
    branch's LPC to 1e-6 m/s."""
    _, one, _ = wheelset_lpcs
    i = int(np.argmin(np.abs(one.values - 300.0) + 1e9 * ~one.stable))
    x0 = one.x[i] * 1.001
    T = one.period[i] * 1.005
    po = contin.cycles_from_orbit("aki_wheelset", x0, T, "v", stop=150.0,
                                  params={"v": float(one.values[i])},
                                  settings=Settings(max_steps=80))
    assert po.special_points[0].data["reason"].startswith("a given orbit")
    lpc = po.special("LPC", 1)
    assert lpc.converged
    assert lpc.params["v"] == pytest.approx(one.special("LPC", 1).params["v"], abs=1e-6)
    # the corrected first orbit is the default branch's orbit at that speed
    assert po.period[0] == pytest.approx(one.period[i], rel=1e-8)


def test_cycles_from_orbit_refuses_what_is_not_a_cycle():
    with pytest.raises(contin.NumericalError, match="did not converge onto a periodic orbit"):
        contin.cycles_from_orbit("bautin", [0.3, 0.0], 2.0, "beta1", stop=-0.3,
                                 params={"beta1": -0.2, "beta2": 1.0})
    with pytest.raises(contin.InputError, match="positive"):
        contin.cycles_from_orbit("bautin", [0.9, 0.0], -1.0, "beta1", stop=-0.3)
    with pytest.raises(contin.InputError, match="2 finite numbers"):
        contin.cycles_from_orbit("bautin", [0.9, np.nan], 6.0, "beta1", stop=-0.3)
    with pytest.raises(contin.InputError, match="unknown parameter"):
        contin.cycles_from_orbit("bautin", [0.9, 0.0], 6.0, "beta3", stop=-0.3)


def test_cycles_from_orbit_on_the_bautin_normal_form():
    """bautin (beta2 = 1): the outer cycle r² = (1 + √(1 + 4 beta1))/2 from a rough guess at
    beta1 = −0.1 (r = 0.95, T = 6.0); continued down it folds at beta1 = −1/4 (exact)."""
    po = contin.cycles_from_orbit("bautin", [0.95, 0.0], 6.0, "beta1", stop=0.1,
                                  params={"beta1": -0.1}, settings=Settings(direction="down"))
    r2 = (1 + math.sqrt(1 - 0.4)) / 2
    assert po.x[0, 0] ** 2 + po.x[0, 1] ** 2 == pytest.approx(r2, rel=1e-8)
    assert po.period[0] == pytest.approx(TWO_PI, rel=1e-8)
    assert po.special("LPC", 1).params["beta1"] == pytest.approx(-0.25, abs=1e-7)
    # past the fold the inner cycle shrinks onto the origin at the Hopf point beta1 = 0: the
    # branch ends there (no spurious fold where it would pass through the equilibrium)
    assert [sp.type for sp in po.special_points] == ["EP", "LPC", "EP"]
    assert po.status == "completed" and "reached a Hopf point" in po.message
    assert "beta1=" in po.message and abs(float(po.message.split("beta1=")[1].split()[0])) < 1e-6


# -- LPC curves: the cusp of cycles -------------------------------------------------------------

def test_lpc_curve_detects_the_cusp_of_cycles():
    """cusp_of_cycles: the fold curves (beta1, beta2) = (−2 s³, 3 s²) meet in a cusp of cycles at
    beta1 = beta2 = 0 on the circle r = 1 (exact; the RK4 orbit differs by its O(h⁴) error)."""
    eq = contin.equilibria("cusp_of_cycles", "beta1", stop=0.0)
    po = contin.cycles(eq.special("H", 1), stop=1.0)
    lpc1 = po.special("LPC", 1)
    assert lpc1.params["beta1"] == pytest.approx(2 * 0.4**3, abs=1e-7)     # s = −0.4
    curve = contin.lpc_curve(lpc1, "beta2", stop=-0.1)
    (cpc,) = curve.special("CPC")
    assert cpc.converged
    assert abs(cpc.params["beta1"]) < 1e-7 and abs(cpc.params["beta2"]) < 1e-6
    assert np.hypot(*cpc.x) == pytest.approx(1.0, abs=1e-6)
    # along the curve beta1 = −2 s³, beta2 = 3 s² with s = r² − 1
    s = curve.x[:, 0] ** 2 + curve.x[:, 1] ** 2 - 1
    np.testing.assert_allclose(curve.param_values[:, 1], 3 * s**2, atol=1e-6)
    np.testing.assert_allclose(curve.param_values[:, 0], -2 * s**3, atol=1e-6)


# -- the singularity matrix, the Status enum --------------------------------------------------------

def test_singularity_matrix_vanish_and_keep():
    """A row that needs two test functions to change sign and a third to keep it: the engine's
    test function reports a crossing only then."""
    from contin.continuation import Point

    vals = {}
    tests = {name: (lambda pt, name=name: vals[id(pt)][name]) for name in ("a", "b", "c")}
    (tf,) = engine_tests(tests, (Singularity("X", ("a", "b"), keep=("c",)),))
    p0, p1 = (Point(np.zeros(2), np.ones(2), None, 0, 0.0, 0.0) for _ in range(2))
    vals[id(p0)] = {"a": 1.0, "b": 1.0, "c": 1.0}
    for b1, c1, want in ((-1.0, 1.0, True), (1.0, 1.0, False), (-1.0, -1.0, False)):
        vals[id(p1)] = {"a": -1.0, "b": b1, "c": c1}
        assert tf.crossed(p0, p1) is want
    assert tf.value(p1) == -1.0
    with pytest.raises(ValueError, match="unknown test functions"):
        engine_tests(tests, (Singularity("Y", ("zz",)),))


def test_status_is_one_enum_everywhere(tmp_path):
    eq = contin.equilibria("fold", "mu", stop=0.1, output=str(tmp_path / "f.h5"))
    assert eq.status is contin.Status.COMPLETED and eq.status == "completed"
    back = contin.load(str(tmp_path / "f.h5"))
    assert back.status is contin.Status.COMPLETED
    assert not back.status.failed and not back.status.resumable
    assert contin.Status("newton_failed").failed and contin.Status("max_steps").resumable
    assert eq.to_dict()["status"] == "completed"


# -- the CLI: --event, po from an orbit and from a simulation file ---------------------------------

def _cli(*args):
    from typer.testing import CliRunner

    from contin.cli import app

    r = CliRunner().invoke(app, [str(a) for a in args])
    return r.exit_code, r.stdout, r.stderr


def test_cli_events_and_cycles_from_a_simulation(tmp_path, monkeypatch):
    """hopf_normal_form at mu = 0.1: the simulation settles on the cycle r² = 2 mu with period
    2π/(2 + 0.6 mu); `contin po traj.h5` continues it, and the event amplitude_x = 0.6 is at
    mu = 0.18 (r² = 0.36) — the analytic values."""
    import json

    monkeypatch.chdir(tmp_path)
    code, _, err = _cli("simulate", "hopf_normal_form", "--set", "mu=0.1", "--t-end", "200",
                        "--transient", "150", "--x0", "0.44,0", "-o", "traj.h5", "-q")
    assert code == 0, err
    code, out, err = _cli("po", "traj.h5", "--param", "mu", "--stop", "0.3", "--event",
                          "BIG=amplitude_x-0.6", "--json")
    assert code == 0, err
    obj = json.loads(out)
    ep = obj["special_points"][0]
    assert ep["data"]["period"] == pytest.approx(TWO_PI / 2.06, rel=1e-8)
    assert "simulation" in ep["data"]["reason"] or "traj.h5" in ep["data"]["reason"]
    (big,) = [sp for sp in obj["special_points"] if sp["type"] == "BIG"]
    assert big["label"] == "BIG1" and big["params"]["mu"] == pytest.approx(0.18, abs=1e-8)
    # a PROBLEM with --x0 and --period; a FILE:LABEL never takes them; bad events are exit 2
    code, out, err = _cli("po", "hopf_normal_form", "--x0", "0.45,0", "--period", "3",
                          "--param", "mu", "--set", "mu=0.1", "--stop", "0.2", "--json")
    assert code == 0, err
    assert json.loads(out)["special_points"][0]["data"]["period"] == \
        pytest.approx(TWO_PI / 2.06, rel=1e-8)
    for args, why in ((("po", "traj.h5:H1", "--x0", "1,0", "--stop", "1"), "--x0"),
                      (("po", "hopf_normal_form", "--param", "mu", "--stop", "1"), "--period"),
                      (("po", "traj.h5", "--stop", "1"), "--param"),
                      (("eq", "fold", "--param", "mu", "--stop", "0.1", "--event", "SLOW=T-1"),
                       "only for cycles"),
                      (("eq", "fold", "--param", "mu", "--stop", "0.1", "--event",
                        "X_=__import__('os')"), "X_")):
        code, _, err = _cli(*args)
        assert code == 2 and why in err and len(err.strip().splitlines()) == 1, (args, err)
