"""The generic engine: it follows any curve (not only equilibria), locates zeros of test
functions precisely, and never recompiles a step."""


import jax.numpy as jnp
import numpy as np
import pytest

import contin
from contin import continuation as cont
from contin.continuation import Settings
from contin.curves.base import Curve
from contin.curves.detect import Singularity


class Circle(Curve):
    """The circle x² + y² = R², continued in y; the turning points in y are at (0, ±R)."""

    param_name = "y"
    param_index = 1
    n_state = 1

    def __init__(self, radius):
        self.args = {"R": jnp.asarray(radius)}

    def monitored(self):
        return {"ty": lambda pt: float(pt.t[1])}

    def singularities(self):
        return (Singularity("LP", ("ty",), confirm=lambda pt: ({"x": float(pt.u[0])}, True)),)

    @staticmethod
    def residual(u, args):
        return jnp.array([u[0] ** 2 + u[1] ** 2 - args["R"] ** 2])

    def describe(self, pt):
        return {}


CIRCLE_CORRECTOR = cont.make_corrector(Circle.residual, "test-circle")


def test_engine_follows_a_curve_that_is_not_an_equilibrium_branch():
    radius = 2.0
    curve = Circle(radius)
    settings = Settings(ds=0.05, ds_max=0.2, max_steps=400).resolved(1.0)
    correct = cont.Corrector(CIRCLE_CORRECTOR, curve, settings)
    start = correct(np.array([radius, 0.0]), np.array([0.0, 1.0]))
    # stop at y = -1 after going round the top: the window is wide enough for the whole circle
    run = cont.run(curve, start, correct, settings, stop=-1.0, window=(-10, 10))
    assert run.status == "completed"
    U = np.array([p.u for p in run.points])
    assert np.allclose(U[:, 0] ** 2 + U[:, 1] ** 2, radius**2, atol=1e-10)
    turns = [h.point.u for _, h in run.hits]
    assert len(turns) == 1  # the turn at (0, R); the one at (0, -R) lies beyond the stop
    top = turns[0]
    assert top[1] == pytest.approx(radius, abs=1e-10) and top[0] == pytest.approx(0.0, abs=1e-5)
    assert U[-1, 1] == pytest.approx(-1.0, abs=1e-12)


def test_a_step_never_recompiles(wheelset_branch):
    """One compile per problem and curve kind: other parameter values, another continued
    parameter, other tolerances and step sizes reuse the compiled step."""
    before = dict(cont.trace_counts)
    assert before.get("equilibria-correct:aki_wheelset") == 1
    contin.equilibria("aki_wheelset", "v", stop=350.0, params={"kx": 3e6, "ky": 4e6},
                      settings=Settings(newton_tol=1e-11, ds=1.0, max_newton_iter=7))
    contin.equilibria("aki_wheelset", "kx", stop=2e7, params={"v": 100.0})
    after = dict(cont.trace_counts)
    assert after.get("equilibria-correct:aki_wheelset") == 1
    for key in ("equilibria-B:aki_wheelset", "equilibria-C:aki_wheelset"):
        assert after.get(key, 0) == before.get(key, 0) <= 1


def test_step_size_adapts_and_stays_in_bounds(wheelset_branch):
    s = wheelset_branch.settings
    ds = wheelset_branch.step_size[1:]
    assert np.all(ds <= s["ds_max"] * (1 + 1e-12)) and np.all(ds > 0)
    assert ds.max() > ds.min() * 2  # it grew from ds towards ds_max
    assert np.all(wheelset_branch.newton_iterations[1:] >= 1)
