"""contin.classify.periodic_orbit: the cycle a simulation settled on, as the start of a periodic
branch, checked against independent periods (analytic, and a cycle continued from a Hopf point
by contin.cycles), against the flow itself (the guess closes after one period), and refused,
with the reason, for motions that are not cycles.  Also the problem's motion-labelling hook."""

import math
import types

import numpy as np
import pytest

import contin
from contin.classify import OrbitGuess, classify, periodic_orbit
from contin.errors import InputError
from contin.simulate import simulate
from contin.trajectory_files import load_trajectory, save_trajectory

#: the Poincaré section x = eta crossed upwards: every crossing lies on the wall |x| = eta
WALL_SECTION = (lambda x, p: x[0] - p["eta"], +1)


def closure(guess: OrbitGuess) -> float:
    """``|φ(x0, T) − x0| / |x0|``: how well the guess closes after one period."""
    end = simulate(guess.problem, guess.period, x0=guess.x0, params=guess.params).x_end
    return float(np.linalg.norm(end - guess.x0) / np.linalg.norm(guess.x0))


@pytest.fixture(scope="module")
def wall_run():
    """hopf_deadband, mu = 0.4 > eta² = 0.25: a cycle pushed by the walls |x| = eta (period 1,
    two wall impacts), sectioned on the wall itself."""
    traj = simulate("hopf_deadband", 130.0, params={"mu": 0.4}, x0=[0.3, 0.0], transient=40.0,
                    section=WALL_SECTION)
    return traj, classify(traj)


def test_hopf_normal_form_cycle_has_the_analytic_period():
    """mu = 1, a = −0.5, b = 0.3, omega = 2: the stable cycle r² = −mu/a = 2 turns at
    omega + b r² = 2.6, period 2π/2.6 exactly; the guess closes on itself after that time."""
    traj = simulate("hopf_normal_form", 60.0, params={"mu": 1.0}, x0=[0.1, 0.0], transient=40.0)
    g = periodic_orbit(traj)
    assert g.n == 1
    assert g.period == pytest.approx(2 * math.pi / 2.6, rel=1e-8)
    assert np.linalg.norm(g.x0) == pytest.approx(math.sqrt(2.0), rel=1e-7)
    assert g.params == {"mu": 1.0, "omega": 2.0, "a": -0.5, "b": 0.3}
    assert g.problem is traj.problem and g.x0.dtype == float and not g.x0.flags.writeable
    assert closure(g) < 1e-8
    assert g.reason.startswith("period-1 cycle of the simulation of hopf_normal_form: 1 return "
                               "to the section, period 2.417")
    with pytest.raises(AttributeError):
        g.period = 1.0                       # frozen


def test_brusselator_period_matches_the_cycle_continued_from_hopf():
    """The Brusselator (A = 1) has its Hopf point at B = 2; the cycle branch that contin.cycles
    continues from it to B = 2.3 (shooting, not simulation) gives the reference period there."""
    eq = contin.equilibria("brusselator", "B", stop=2.5)
    po = contin.cycles(eq.special("H", 1), stop=2.3)
    B, T_ref = float(po.values[-1]), float(po.period[-1])
    assert B == pytest.approx(2.3)
    traj = simulate("brusselator", 250.0, params={"B": B}, x0=[1.2, 2.0], transient=200.0)
    g = periodic_orbit(traj)
    assert g.n == 1 and g.params["B"] == B
    assert g.period == pytest.approx(T_ref, rel=1e-7)
    assert closure(g) < 1e-7


def test_period_two_motion_gives_n_2():
    """Two uncoupled oscillators with omega2/omega1 = 3/2: a cycle of the torus that returns to
    the section y1 = 0 twice per period, 4π exactly."""
    traj = simulate("sim_torus", 300.0, params={"omega2": 1.5}, x0=[1.0, 0.0, 1.0, 0.0],
                    transient=50.0)
    g = periodic_orbit(traj)
    assert g.n == 2
    assert g.period == pytest.approx(4 * math.pi, rel=1e-8)
    assert closure(g) < 1e-7
    assert g.reason.startswith("period-2 cycle of the simulation of sim_torus: 2 returns to the "
                               "section, period 12.57")


@pytest.mark.parametrize("name,t_end,kw,words", [
    ("hopf_normal_form", 20.0, dict(x0=[0.5, 0.0]), "settled on an equilibrium"),
    ("hopf_normal_form", 100.0, dict(params={"mu": -0.05}, x0=[0.5, 0.0]),
     "still approaching an attractor"),
    ("sim_torus", 300.0, dict(x0=[1.0, 0.0, 1.0, 0.0], transient=50.0), "quasi-periodic"),
    ("lorenz", 100.0, dict(params={"r": 28.0}, x0=[1.0, 1.0, 20.0], transient=20.0),
     "chaotic"),
    ("brusselator", 30.0, dict(params={"B": 2.3}, x0=[1.2, 2.0]), "too few returns"),
])
def test_a_motion_that_is_not_a_cycle_is_refused(name, t_end, kw, words):
    """Equilibrium, converging, quasi-periodic (torus, λ = 0), chaotic (Lorenz, λ ≈ 0.9) and a
    run too short to tell: one line that says why and what to do."""
    traj = simulate(name, t_end, **kw)
    with pytest.raises(InputError) as e:
        periodic_orbit(traj)
    msg = str(e.value)
    assert words in msg and "\n" not in msg
    assert "a periodic branch needs a periodic orbit" in msg


def test_x0_is_taken_off_a_switching_surface(wall_run):
    """Every section crossing lies on the wall |x| = eta: x0 is moved along the recorded orbit
    to the nearest sample where |g| is at least 10 × margin (1e-3) of its largest value over the
    period, and the guess still closes after the same period."""
    traj, motion = wall_run
    assert motion.type == "periodic" and motion.n == 1
    assert abs(abs(traj.section_points[-1][0]) - 0.5) < 1e-12      # on the wall
    g = periodic_orbit(traj, motion)
    assert g.period == motion.period
    gap = abs(abs(g.x0[0]) - 0.5)
    assert 1e-2 * 0.5 <= gap < 0.05                 # |g| = ||x| − eta| reaches eta at x = 0
    assert closure(g) < 1e-7
    assert "away from the switching surface wall" in g.reason
    # the sample taken is one of the recorded ones
    assert np.min(np.linalg.norm(traj.x - g.x0, axis=1)) == 0.0


def test_a_guess_from_the_saved_file_equals_the_in_memory_one(wall_run, tmp_path):
    """save_trajectory then load_trajectory: the same x0, period, parameters and n (the
    built-in problem is found by its recorded name, so the surfaces are checked the same way)."""
    traj, motion = wall_run
    path = str(tmp_path / "traj.h5")
    save_trajectory(traj, path, motion)
    a, b = periodic_orbit(traj, motion), periodic_orbit(load_trajectory(path))
    assert np.array_equal(a.x0, b.x0) and a.period == b.period
    assert a.params == b.params and a.n == b.n
    assert b.problem.name == "hopf_deadband" and b.problem.params == a.problem.params
    assert b.reason.startswith(f"period-1 cycle of the simulation {path}: 1 return")
    # a file without its classification needs one
    bare = str(tmp_path / "bare.h5")
    save_trajectory(traj, bare)
    with pytest.raises(InputError, match="holds no classification"):
        periodic_orbit(load_trajectory(bare))
    c = periodic_orbit(load_trajectory(bare), motion.to_dict())
    assert np.array_equal(c.x0, a.x0) and c.period == a.period


def test_bad_input_is_refused(wall_run):
    with pytest.raises(InputError, match="give a Trajectory"):
        periodic_orbit([1.0, 2.0])
    with pytest.raises(InputError, match="margin"):
        periodic_orbit(wall_run[0], wall_run[1], margin=2.0)
    # margin 0: no crossing counts as near a surface
    assert "switching surface" not in periodic_orbit(*wall_run, margin=0.0).reason


def test_problem_motion_label_hook():
    """``Problem(motion_label=...)`` labels a periodic motion; a non-callable is refused; the
    bogie declares its n-p-q per wheelset (nothing in contin names a model)."""
    from contin.problems.hopf_normal_form import hopf_normal_form

    seen = []

    def label(motion, traj):
        seen.append(traj.problem.name)
        return {"loops": f"P{motion.n}"}

    prob = contin.Problem(hopf_normal_form, x0=[0.0, 0.0],
                          params={"mu": 1.0, "omega": 2.0, "a": -0.5, "b": 0.3},
                          name="labelled", motion_label=label)
    assert prob.with_params(mu=0.5).motion_label is label
    m = classify(simulate(prob, 30.0, x0=[0.1, 0.0], transient=20.0))
    assert m.type == "periodic" and m.label == {"loops": "P1"} and seen == ["labelled"]
    with pytest.raises(InputError, match="motion_label"):
        contin.Problem(hopf_normal_form, x0=[0.0, 0.0], params={"mu": 1.0, "omega": 2.0,
                                                                 "a": -0.5, "b": 0.3},
                       motion_label="n-p-q")
    from contin.problems import wang_bogie

    bogie = wang_bogie.problem
    assert bogie.motion_label is wang_bogie.npq_labels
    i1, i2 = bogie.state_names.index("y_w1"), bogie.state_names.index("y_w2")
    x = np.zeros((3, bogie.n))
    x[:, i1], x[:, i2] = [0.01, -0.01, 0.01], [0.01, 0.01, 0.01]
    hits = types.SimpleNamespace(t=np.array([0.1, 0.2, 0.7]), x=x)
    traj = types.SimpleNamespace(problem=bogie, impacts={"flange_1": hits, "flange_2": hits})
    motion = types.SimpleNamespace(n=1, data={"window": (0.0, 0.5), "cycles": 1})
    assert wang_bogie.npq_labels(motion, traj) == {"wheelset_1": "1-1-1", "wheelset_2": "1-2-0"}
