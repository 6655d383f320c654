"""``contin.curve`` and ``contin curve``: the two-parameter curve of a point picked by its type,
each checked against a curve known in closed form."""

import json

import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

import contin
from contin import Problem
from contin.cli import app
from contin.errors import InputError


def test_hopf_point_gives_the_hopf_curve_brusselator():
    """Brusselator: Hopf points at B = 1 + A² for every A."""
    eq = contin.equilibria(contin.load_problem("brusselator"), "B", stop=3.0)
    c = contin.curve(eq.special("H", 1), "A", stop=2.0)
    assert c.kind == "hopf_curve" and c.status == "completed"
    df = c.to_dataframe()
    np.testing.assert_allclose(df["B"], 1 + df["A"] ** 2, rtol=1e-9)


def test_fold_gives_the_fold_curve_and_a_fold_of_cycles_the_lpc_curve():
    """mu + b x − x²: folds at mu = −b²/4; the Bautin form's folds of cycles at beta1 =
    −beta2²/4."""
    prob = Problem(lambda x, p: jnp.array([p["mu"] + p["b"] * x[0] - x[0] ** 2, -x[1]]),
                   x0=[2.0, 0.0], params={"mu": 1.0, "b": 1.5}, name="fold_front_test")
    lp = contin.equilibria(prob, "mu", stop=-2.0).special("LP", 1)
    c = contin.curve(lp, "b", stop=2.5)
    assert c.kind == "fold_curve"
    df = c.to_dataframe()
    np.testing.assert_allclose(df["mu"], -df["b"] ** 2 / 4, rtol=1e-9, atol=1e-12)
    bautin = contin.load_problem("bautin").with_params(beta2=1.2)
    h = contin.equilibria(bautin, "beta1", stop=0.5).special("H", 1)
    lpc = contin.cycles(h, stop=-1.0).special("LPC", 1)
    c = contin.curve(lpc, "beta2", stop=1.6)
    assert c.kind == "lpc_curve"
    df = c.to_dataframe()
    np.testing.assert_allclose(df["beta1"], -df["beta2"] ** 2 / 4, rtol=1e-6)


def test_points_without_a_curve_are_refused(tmp_path):
    eq = contin.equilibria(contin.load_problem("brusselator"), "B", stop=3.0)
    with pytest.raises(InputError, match="type EP"):
        contin.curve(eq.special("EP", 1), "A", stop=2.0)
    with pytest.raises(InputError, match="special point"):
        contin.curve("H1", "A", stop=2.0)
    runner = CliRunner()
    eq.save(str(tmp_path / "eq.h5"))
    r = runner.invoke(app, ["curve", f"{tmp_path / 'eq.h5'}:H1", "--param", "A", "--stop", "1.5",
                            "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["kind"] == "hopf_curve"
    r = runner.invoke(app, ["curve", f"{tmp_path / 'eq.h5'}:EP1", "--param", "A", "--stop", "2"])
    assert r.exit_code == 2 and "type EP" in r.output
