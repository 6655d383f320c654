"""Traced functions kept across processes (contin.export_cache): a warm run reads them back and
gives the same numbers; a changed model, a user's file and a damaged entry never reuse a stale
program."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import contin
from contin import export_cache
from contin.continuation import trace_counts
from contin.problem import load_builtin, load_problem

MODEL = """
import jax.numpy as jnp
from contin import Problem

def field(x, p):
    # a fold at mu = 0 on x = 0, and x* = sqrt(mu / c) on the upper branch
    return jnp.array([p["mu"] - {c} * x[0] ** 2, -x[1]])

problem = Problem(field, x0=[{c} ** -0.5, 0.0], params={{"mu": 1.0}}, state=("x", "y"),
                  name="exported_model")
"""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An enabled export cache in a fresh folder; the process's digests recomputed."""
    monkeypatch.setitem(export_cache._state, "dir", None)
    monkeypatch.setitem(export_cache._state, "problems", None)
    export_cache.enable(str(tmp_path / "cache"))
    yield tmp_path / "cache" / "exported"
    export_cache.disable()


def _fresh(name):
    """The built-in problem as a new process sees it: nothing compiled yet."""
    prob = load_builtin(name)
    prob._cache.clear()
    return prob


@pytest.fixture(autouse=True)
def _forget():
    yield
    load_builtin("hopf_normal_form")._cache.clear()  # no wrapped functions outlive the test


def _entries(folder):
    return sorted(os.listdir(folder)) if folder.exists() else []


def test_a_second_load_reads_the_programs_back_and_gives_the_same_numbers(cache):
    export_cache.disable()
    reference = contin.equilibria(_fresh("hopf_normal_form"), "mu", stop=1.0)
    export_cache.enable(str(cache.parent))
    first = contin.equilibria(_fresh("hopf_normal_form"), "mu", stop=1.0)
    written = _entries(cache)
    assert written, "nothing was exported"
    before = sum(trace_counts.values())
    second = contin.equilibria(_fresh("hopf_normal_form"), "mu", stop=1.0)
    assert sum(trace_counts.values()) == before, "the warm run traced again"
    assert _entries(cache) == written
    for branch in (first, second):
        np.testing.assert_array_equal(branch.values, reference.values)
        np.testing.assert_array_equal(branch.x, reference.x)
        assert [s.label for s in branch.special_points] == \
            [s.label for s in reference.special_points]
    # the Hopf point of the normal form is at mu = 0 with l1 = 2a/omega = -0.5 (analytic)
    h = second.point("H1")
    assert abs(h.params["mu"]) < 1e-10
    assert h.data["l1"] == pytest.approx(-0.5, rel=1e-9)


def test_a_users_problem_file_is_never_exported(cache, tmp_path):
    path = tmp_path / "model.py"
    path.write_text(textwrap.dedent(MODEL.format(c="1.0")))
    contin.equilibria(load_problem(str(path)), "mu", stop=2.0)
    assert _entries(cache) == []


def test_a_changed_model_is_a_new_key_never_the_stale_program(cache, tmp_path, monkeypatch):
    """A model file in the built-in folder changes between two runs: the second run must give
    the changed model's numbers (x* = sqrt(mu / c) at the stop value), not the first's."""
    folder = tmp_path / "problems"
    folder.mkdir()
    path = folder / "model.py"

    def run(c):
        path.write_text(textwrap.dedent(MODEL.format(c=c)))
        monkeypatch.setitem(export_cache._state, "problems",
                            (str(folder), export_cache._tree_digest(str(folder), None)))
        prob = load_problem(str(path))
        prob.identity = {"kind": "builtin", "name": "exported_model"}  # as if shipped
        assert export_cache.problem_key(prob) is not None
        branch = contin.equilibria(prob, "mu", stop=2.0)
        return float(branch.x[-1][0]), float(branch.values[-1])

    x1, mu1 = run("1.0")
    n1 = len(_entries(cache))
    assert n1 > 0
    x2, mu2 = run("4.0")
    assert len(_entries(cache)) > n1          # new entries under a new key
    assert x1 == pytest.approx(np.sqrt(mu1 / 1.0), rel=1e-10)
    assert x2 == pytest.approx(np.sqrt(mu2 / 4.0), rel=1e-10)


def test_a_damaged_entry_is_traced_again_and_replaced(cache):
    export_cache.disable()
    reference = contin.equilibria(_fresh("hopf_normal_form"), "mu", stop=1.0)
    export_cache.enable(str(cache.parent))
    contin.equilibria(_fresh("hopf_normal_form"), "mu", stop=1.0)
    for name in _entries(cache):
        (cache / name).write_bytes(b"not an exported program")
    again = contin.equilibria(_fresh("hopf_normal_form"), "mu", stop=1.0)
    np.testing.assert_array_equal(again.values, reference.values)
    assert all((cache / name).read_bytes() != b"not an exported program"
               for name in _entries(cache))


def test_the_folder_digest_sees_every_byte(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "table.npz").write_bytes(b"\x00\x01")
    d0 = export_cache._tree_digest(str(tmp_path), None)
    (tmp_path / "table.npz").write_bytes(b"\x00\x02")
    assert export_cache._tree_digest(str(tmp_path), None) != d0


def test_enable_cache_turns_on_both_caches(tmp_path, monkeypatch):
    import jax

    monkeypatch.setitem(export_cache._state, "dir", None)
    before = jax.config.jax_compilation_cache_dir
    try:
        monkeypatch.setenv("CONTIN_EXPORT_CACHE", "0")
        contin.enable_cache(str(tmp_path / "c"))
        assert not export_cache.enabled()            # the environment keeps exports off
        monkeypatch.setenv("CONTIN_EXPORT_CACHE", "1")
        d = contin.enable_cache(str(tmp_path / "c"))
        assert d == str(tmp_path / "c") and os.path.isdir(d)
        assert jax.config.jax_compilation_cache_dir == d
        assert export_cache.enabled()
    finally:
        jax.config.update("jax_compilation_cache_dir", before)
        export_cache.disable()


def test_the_cli_reads_its_exports_back_and_prints_the_same(tmp_path):
    env = dict(os.environ, CONTIN_CACHE_DIR=str(tmp_path / "cache"), CONTIN_EXPORT_CACHE="1")
    cmd = [sys.executable, "-m", "contin.cli", "eq", "hopf_normal_form", "--param", "mu",
           "--stop", "1", "-q", "--json"]
    runs = []
    for i in range(2):
        p = subprocess.run(cmd + ["-o", str(tmp_path / f"eq{i}.h5")], env=env, text=True,
                           capture_output=True, timeout=300)
        assert p.returncode == 0, p.stderr
        js = json.loads(p.stdout.strip().splitlines()[-1])
        js.pop("file")
        runs.append(js)
        if i == 0:
            written = _entries(tmp_path / "cache" / "exported")
            assert written
    assert runs[0] == runs[1]
    assert _entries(tmp_path / "cache" / "exported") == written   # read back, none added
    h = [s for s in runs[1]["special_points"] if s["type"] == "H"][0]
    assert h["data"]["l1"] == pytest.approx(-0.5, rel=1e-9)       # 2a/omega, analytic
