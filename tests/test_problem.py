"""`Problem` and problem loading (docs/problem-files.md), float64 enforcement."""

import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import contin
from contin import InputError, Problem, load_problem


def test_builtin_problems_load_by_name():
    names = contin.builtin_problems()
    for name in ("aki_wheelset", "lorenz", "brusselator", "fold", "pitchfork"):
        assert name in names
    p = load_problem("aki_wheelset")
    assert p.n == 4 and p.state_names == ("y", "dy", "psi", "dpsi")
    for k in ("v", "kx", "ky", "alpha_yyy", "beta_psipsipsi", "f11", "f22", "gamma"):
        assert k in p.params
    # the trivial equilibrium and the Z2 symmetry f(-x) = -f(x)
    x = np.array([1e-3, -2e-3, 5e-4, 1e-2])
    assert np.allclose(p(np.zeros(4)), 0.0)
    assert np.allclose(p(-x), -p(x), rtol=1e-14, atol=0)


def test_problem_file_and_module_attr(tmp_path, monkeypatch):
    src = textwrap.dedent("""
        import jax.numpy as jnp
        from contin import Problem

        def vector_field(x, p):
            return jnp.array([p["mu"] * x[0] - x[1], x[0] + p["mu"] * x[1]])

        problem = Problem(vector_field, x0=[0.0, 0.0], params={"mu": -1.0},
                          state=("x", "y"), name="rotation",
                          surfaces={"wall": lambda x, p: x[0] - 1.0},
                          section=(lambda x, p: x[1], +1))
        other = problem.with_params(mu=-2.0)
    """)
    (tmp_path / "rot.py").write_text(src)
    p = load_problem(str(tmp_path / "rot.py"))
    assert p.name == "rotation" and p.params == {"mu": -1.0} and "wall" in p.surfaces
    monkeypatch.syspath_prepend(str(tmp_path))
    q = load_problem("rot:other")
    assert q.params["mu"] == -2.0 and q.source == "rot:other"
    eq = contin.equilibria(p, "mu", stop=1.0)
    (h,) = eq.special("H")
    assert h.params["mu"] == pytest.approx(0.0, abs=1e-12)


def test_problem_validation_errors():
    f = lambda x, p: jnp.array([p["a"] * x[0]])
    with pytest.raises(InputError, match="not a number"):
        Problem(f, x0=[0.0], params={"a": "x"})
    with pytest.raises(InputError, match="non-finite"):
        Problem(f, x0=[np.nan], params={"a": 1.0})
    with pytest.raises(InputError, match="uses parameter 'a'"):
        Problem(f, x0=[0.0], params={"b": 1.0})
    with pytest.raises(InputError, match=r"returns shape \(1,\), expected \(2,\)"):
        Problem(f, x0=[0.0, 0.0], params={"a": 1.0})
    with pytest.raises(InputError, match="2 state names for 1 states"):
        Problem(f, x0=[0.0], params={"a": 1.0}, state=("u", "v"))
    with pytest.raises(InputError, match="does not exist"):
        load_problem("/nonexistent/problem.py")
    with pytest.raises(InputError, match="cannot import module"):
        load_problem("no_such_module_xyz:problem")


def test_float64_is_on_and_enforced():
    assert jax.config.jax_enable_x64
    assert jnp.asarray(1.0).dtype == jnp.float64
    code = ("import contin, jax; jax.config.update('jax_enable_x64', False)\n"
            "contin.equilibria('lorenz', 'r', stop=2.0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "float64" in r.stderr and "jax_enable_x64" in r.stderr


def test_broken_problem_files_are_bad_input(tmp_path, monkeypatch):
    (tmp_path / "np_field.py").write_text(
        "import numpy as np\nfrom contin import Problem\n"
        "problem = Problem(lambda x, p: np.array([float(x[0])]), x0=[0.0], params={'a': 1.0})\n")
    with pytest.raises(InputError, match="cannot be evaluated by JAX.*jax.numpy"):
        load_problem(str(tmp_path / "np_field.py"))
    (tmp_path / "syntax.py").write_text("def f(:\n")
    with pytest.raises(InputError, match="failed to load: SyntaxError"):
        load_problem(str(tmp_path / "syntax.py"))
    # FILE.py:attr without a directory
    (tmp_path / "models.py").write_text(
        "import jax.numpy as jnp\nfrom contin import Problem\n"
        "rot = Problem(lambda x, p: jnp.array([p['a'] * x[0]]), x0=[0.0], params={'a': 1.0})\n")
    monkeypatch.chdir(tmp_path)
    assert load_problem("models.py:rot").params == {"a": 1.0}


def test_a_linear_hopf_is_degenerate_not_supercritical():
    rot = Problem(lambda x, p: jnp.array([p["mu"] * x[0] - x[1], x[0] + p["mu"] * x[1]]),
                  x0=[0.0, 0.0], params={"mu": -1.0}, name="linear_rotation")
    (h,) = contin.equilibria(rot, "mu", stop=1.0).special("H")
    assert h.data["l1"] == 0.0 and h.data["hopf_type"] == "degenerate"
