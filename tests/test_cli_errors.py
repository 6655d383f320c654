"""Trust (issue 11): a file never runs code, no command loses a result, every bad input is one
clear line with the right exit code.  Each test names the bad input it covers; the table in
docs/reliability.md lists them all.  Commands run through ``contin.cli.main`` (the console
script's own entry point), so the one-line error format is what is tested."""

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import contin
import contin.interrupt
import contin.scan
import contin.scan_files
import contin.simulate
import contin.sweep
import contin.trajectory_files
from contin.cli import app, main
from contin.io import OutputLock, partial_path

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def cli(capsys, monkeypatch, tmp_path):
    """Run ``contin ARGS`` in ``tmp_path``; returns (exit code, stdout, stderr)."""
    monkeypatch.chdir(tmp_path)

    def run(*args):
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip() and "warning" not in ln]
    assert len(lines) == 1, err
    assert lines[0].startswith("contin: ") and "Traceback" not in err
    return lines[0]


USER_PROBLEM = """
import jax.numpy as jnp
from contin import Problem

def f(x, p):
    return jnp.array([p["mu"] * x[0] - x[1] - x[0] * (x[0]**2 + x[1]**2),
                      x[0] + p["mu"] * x[1] - x[1] * (x[0]**2 + x[1]**2)])

problem = Problem(f, x0=[0.0, 0.0], params={"mu": -1.0}, name="user_hopf")
"""

EVIL = """
open({marker!r}, "w").write("pwned")
import jax.numpy as jnp
from contin import Problem
problem = Problem(lambda x, p: jnp.array([p["r"] * x[0]]), x0=[0.0], params={{"r": 1.0}})
"""


@pytest.fixture(scope="module")
def lorenz_file(tmp_path_factory):
    """A real branch file: Lorenz's origin branch with its BP."""
    path = tmp_path_factory.mktemp("lorenz") / "o.h5"
    contin.equilibria("lorenz", "r", stop=30.0).save(path)
    return path


def _copy(src, dst):
    dst.write_bytes(src.read_bytes())
    return dst


# -- 1. a branch file never executes code --------------------------------------------------------

@pytest.mark.parametrize("version", [1, 2])
def test_a_crafted_file_naming_code_never_runs_it(cli, tmp_path, lorenz_file, version):
    """A file whose problem_source (format 1) or identity (format 2) names a .py file: po,
    eq --start-from, hopf-curve, plot and info never import it; restarts are exit 2."""
    marker = tmp_path / "marker"
    evil = tmp_path / "evil.py"
    evil.write_text(EVIL.format(marker=str(marker)))
    bad = _copy(lorenz_file, tmp_path / "bad.h5")
    with h5py.File(bad, "r+") as h:
        if version == 1:
            h.attrs["format_version"] = 1
            del h.attrs["problem_identity"]
            h.attrs["problem_source"] = str(evil)
        else:
            import hashlib

            h.attrs["problem_identity"] = json.dumps(
                {"kind": "file", "name": "lorenz", "path": str(evil), "attr": "problem",
                 "sha256": hashlib.sha256(evil.read_bytes()).hexdigest()})
        h.attrs["problem_name"] = str(evil)  # the old plot fallback loaded problem_name
    for args in (["po", f"{bad}:BP1", "--stop", "2"],
                 ["hopf-curve", f"{bad}:BP1", "--param", "sigma", "--stop", "20"],
                 ["plot", str(bad), "--phase", "x0,x1", "-o", "p.png"]):
        code, out, err = cli(*args)
        assert code == 2, (args, err)
        one_line(err)
    code, out, err = cli("info", str(bad))
    assert code == 0 and str(evil) in out
    assert not marker.exists()


def test_a_users_problem_is_named_again_and_checked_by_sha256(cli, tmp_path):
    """FILE:LABEL of a user's problem: without --problem exit 2; with it, runs; after the file
    changes, exit 2 naming the SHA-256 unless --trust-changed-problem."""
    src = tmp_path / "user.py"
    src.write_text(USER_PROBLEM)
    code, out, err = cli("eq", src, "-p", "mu", "--stop", "1", "-o", "eq.h5", "-q")
    assert code == 0, err
    code, out, err = cli("po", "eq.h5:H1", "--stop", "0.5", "--max-steps", "5", "-o", "po.h5")
    assert code == 2 and "--problem" in one_line(err)
    code, out, err = cli("po", "eq.h5:H1", "--stop", "0.5", "--max-steps", "5", "-o", "po.h5",
                         "--problem", src, "-q")
    assert code == 0, err
    src.write_text(USER_PROBLEM + "\n# edited\n")
    code, out, err = cli("po", "eq.h5:H1", "--stop", "0.5", "--max-steps", "5", "-o", "po.h5",
                         "--problem", src)
    line = one_line(err)
    assert code == 2 and "SHA-256" in line and "--trust-changed-problem" in line
    code, out, err = cli("po", "eq.h5:H1", "--stop", "0.5", "--max-steps", "5", "-o", "po.h5",
                         "--problem", src, "--trust-changed-problem", "-q")
    assert code == 0, err
    # the Python API: problem= and trust_changed_problem=
    with pytest.raises(contin.InputError, match="SHA-256"):
        contin.load(tmp_path / "eq.h5", problem=str(src))
    b = contin.load(tmp_path / "eq.h5", problem=str(src), trust_changed_problem=True)
    assert b.problem.name == "user_hopf"


def test_old_format_files_keep_built_in_names_and_need_both_flags_for_user_problems(
        cli, tmp_path, lorenz_file):
    """Format-1 files: a built-in problem_source keeps working; a user's needs --problem and
    --trust-changed-problem (no SHA-256 to compare)."""
    old = _copy(lorenz_file, tmp_path / "old.h5")
    with h5py.File(old, "r+") as h:
        h.attrs["format_version"] = 1
        del h.attrs["problem_identity"]
        h.attrs["problem_source"] = "lorenz"
    code, out, err = cli("eq", "lorenz", "-p", "r", "--stop", "30", "--start-from", f"{old}:BP1",
                         "--json")
    assert code == 0, err
    assert [sp["type"] for sp in json.loads(out)["special_points"]] == ["EP", "H", "EP"]
    src = tmp_path / "user.py"
    src.write_text(USER_PROBLEM)
    assert cli("eq", src, "-p", "mu", "--stop", "1", "-o", "u.h5", "-q")[0] == 0
    with h5py.File(tmp_path / "u.h5", "r+") as h:
        h.attrs["format_version"] = 1
        del h.attrs["problem_identity"]
        h.attrs["problem_source"] = str(src)
    code, out, err = cli("po", "u.h5:H1", "--stop", "0.5", "--max-steps", "3", "--problem", src)
    assert code == 2 and "no SHA-256" in one_line(err)
    code, out, err = cli("po", "u.h5:H1", "--stop", "0.5", "--max-steps", "3", "--problem", src,
                         "--trust-changed-problem", "-q")
    assert code == 0, err


def test_info_shows_the_identity_without_importing(cli, tmp_path):
    """contin info FILE: the recorded identity (name, path, SHA-256) of a user's problem."""
    src = tmp_path / "user.py"
    src.write_text(USER_PROBLEM)
    assert cli("eq", src, "-p", "mu", "--stop", "1", "-o", "eq.h5", "-q")[0] == 0
    os.remove(src)  # nothing to import any more: info must not need it
    code, out, err = cli("info", "eq.h5")
    assert code == 0, err
    info = json.loads(out)
    ident = info["problem_identity"]
    assert ident["kind"] == "file" and ident["path"] == str(src) and len(ident["sha256"]) == 64
    assert info["status"] == "completed"


def test_info_reads_every_kind_of_file(cli, tmp_path):
    """contin info on a trajectory, a sweep and a scan file: kind, format and identity."""
    common = ["--t-end", "10", "--x0", "0.1,0"]
    assert cli("simulate", "bautin", *common, "-o", "t.h5")[0] == 0
    assert cli("sweep", "bautin", "--over", "beta1=-0.4:0.1:2", *common, "-o", "sw.h5")[0] == 0
    assert cli("scan", "bautin", "--x", "beta1=-0.5:0.5:2", "--y", "beta2=0.5:1:2", "--t-end",
               "10", "--dt", "0.05", "--mode", "cells", "-o", "sc.h5", "--quiet")[0] == 0
    for f, kind in (("t.h5", "trajectory"), ("sw.h5", "sweep"), ("sc.h5", "scan")):
        code, out, err = cli("info", f)
        info = json.loads(out)
        assert code == 0 and info["kind"] == kind, err
        assert info["problem_identity"]["kind"] == "builtin"
        assert info["problem_identity"]["name"] == "bautin"
        assert info["attributes"]["format_version"] == 2


# -- 2. outputs checked first; complete files never replaced by partial ones -----------------------

@pytest.mark.parametrize("args,what", [
    (["eq", "lorenz", "-p", "r", "--stop", "30", "-o", "missing/eq.h5"], "does not exist"),
    (["eq", "lorenz", "-p", "r", "--stop", "30", "-o", "eq.txt"], "must end in .h5"),
    (["eq", "lorenz", "-p", "r", "--stop", "30", "-o", "eq.partial.h5"], "interrupted runs"),
    (["po", "o.h5:BP1", "--stop", "2", "-o", "missing/po.h5"], "does not exist"),
    (["hopf-curve", "o.h5:BP1", "--param", "b", "--stop", "3", "-o", "missing/c.h5"],
     "does not exist"),
    (["analyze", "lorenz", "-p", "r", "--stop", "30", "-o", "missing/run"], "does not exist"),
    (["analyze", "lorenz", "-p", "r", "--stop", "30", "-o", "run.h5"], "prefix"),
    (["plot", "o.h5", "-o", "fig.h5"], "figure file must end in .png or .pdf or .svg"),
    (["plot", "o.h5", "-o", "missing/fig.png"], "does not exist"),
])
def test_outputs_are_checked_before_any_work(cli, tmp_path, lorenz_file, monkeypatch, args, what):
    """A missing folder or a wrong extension is exit 2 before anything is computed."""
    _copy(lorenz_file, tmp_path / "o.h5")
    def no_work(*a, **k):
        raise AssertionError("computed before checking the output")

    for mod, name in (("contin.curves", "equilibria"), ("contin.curves", "cycles"),
                      ("contin.curves", "hopf_curve")):
        monkeypatch.setattr(sys.modules[mod], name, no_work)
    code, out, err = cli(*args)
    assert code == 2 and what in one_line(err)


def test_an_unwritable_folder_is_refused_first(cli, tmp_path):
    """-o into a folder without write permission: exit 2 at once (skipped as root)."""
    if os.geteuid() == 0:
        pytest.skip("root writes anywhere")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    code, out, err = cli("eq", "lorenz", "-p", "r", "--stop", "30", "-o", ro / "eq.h5")
    assert code == 2 and "not writable" in one_line(err)


def _interrupt_after(monkeypatch, n_calls):
    """Make the engine see a stop request after it has checked ``n_calls`` times."""
    import contin.interrupt

    count = [0]

    def requested():
        count[0] += 1
        return count[0] > n_calls

    monkeypatch.setattr(contin.interrupt, "stop_requested", requested)


def test_an_interrupted_run_keeps_a_partial_file_and_never_replaces_the_complete_one(
        cli, tmp_path, monkeypatch):
    """Interrupt during eq -o eq.h5 where a complete eq.h5 exists: exit 130, eq.h5 unchanged,
    eq.partial.h5 holds the points; a second run without --resume is refused; --resume
    completes, replaces eq.h5 and removes the partial file."""
    assert cli("eq", "lorenz", "-p", "r", "--stop", "30", "-o", "eq.h5", "-q")[0] == 0
    before = (tmp_path / "eq.h5").read_bytes()
    _interrupt_after(monkeypatch, 12)
    code, out, err = cli("eq", "lorenz", "-p", "r", "--stop", "30", "--set", "sigma=11",
                         "-o", "eq.h5", "--json")
    assert code == 130 and "--resume" in err
    assert json.loads(out)["status"] == "interrupted"
    assert (tmp_path / "eq.h5").read_bytes() == before
    part = contin.load(tmp_path / "eq.partial.h5")
    assert part.status == "interrupted" and 5 <= len(part) <= 20
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    code, out, err = cli("eq", "lorenz", "-p", "r", "--stop", "30", "--set", "sigma=11",
                         "-o", "eq.h5")
    assert code == 2 and "--resume" in one_line(err)
    code, out, err = cli("eq", "lorenz", "-p", "r", "--stop", "30", "--set", "sigma=11",
                         "-o", "eq.h5", "--resume", "--json")
    assert code == 0, err
    assert not (tmp_path / "eq.partial.h5").exists()
    full = contin.load(tmp_path / "eq.h5")
    ref = contin.equilibria("lorenz", "r", stop=30.0, params={"sigma": 11.0})
    assert full.params["sigma"] == 11.0 and full.values[-1] == pytest.approx(30.0)
    assert [sp.type for sp in full.special_points] == [sp.type for sp in ref.special_points]
    assert full.special("BP", 1).params["r"] == pytest.approx(1.0, abs=1e-9)  # analytic BP


def test_po_and_hopf_curve_resume_after_an_interrupt(cli, tmp_path, monkeypatch):
    """po --resume and hopf-curve --resume continue interrupted runs to the same special points
    as uninterrupted ones."""
    assert cli("eq", "aki_wheelset", "-p", "v", "--stop", "400", "-o", "eq.h5", "-q")[0] == 0
    _interrupt_after(monkeypatch, 6)
    code, out, err = cli("po", "eq.h5:H1", "--stop", "200", "-o", "po.h5", "-q")
    assert code == 130 and (tmp_path / "po.partial.h5").exists()
    code, out, err = cli("hopf-curve", "eq.h5:H1", "--param", "kx", "--stop", "1e9",
                         "-o", "hc.h5", "-q")
    assert code == 130 and (tmp_path / "hc.partial.h5").exists()
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    code, out, err = cli("po", "eq.h5:H1", "--stop", "200", "-o", "po.h5", "--resume", "--json")
    assert code == 0, err
    lpc = [sp for sp in json.loads(out)["special_points"] if sp["type"] == "LPC"]
    direct = contin.cycles(contin.load(tmp_path / "eq.h5").special("H", 1), 200.0)
    assert lpc[0]["params"]["v"] == pytest.approx(direct.special("LPC", 1).params["v"],
                                                  rel=1e-7)
    code, out, err = cli("hopf-curve", "eq.h5:H1", "--param", "kx", "--stop", "1e9",
                         "-o", "hc.h5", "--resume", "--json")
    assert code == 0, err
    obj = json.loads(out)
    assert obj["status"] == "completed" and "grows without bound" in obj["message"]
    limit = obj["special_points"][-1]["data"]["limit"]
    assert limit == pytest.approx(1.129e7, rel=2e-3)   # the documented asymptote (README)
    assert not (tmp_path / "hc.partial.h5").exists()


def test_a_second_writer_of_the_same_output_fails_at_once(cli, tmp_path):
    """Two processes writing one output: the second is exit 2 naming the holder's PID."""
    from contin.io import OutputLock

    with OutputLock(str(tmp_path / "eq.h5")):
        code, out, err = cli("eq", "lorenz", "-p", "r", "--stop", "30", "-o", "eq.h5")
    assert code == 2 and f"PID {os.getpid()}" in one_line(err)
    assert not (tmp_path / "eq.lock").exists()  # released and removed


def test_atomic_writer_leaves_the_old_file_when_writing_fails(tmp_path):
    """contin.io.atomic_h5: an exception while writing leaves the previous file intact and no
    temporary file behind."""
    from contin.io import atomic_h5

    path = tmp_path / "f.h5"
    atomic_h5(str(path), lambda f: f.create_dataset("a", data=[1.0]))

    def broken(f):
        f.create_dataset("a", data=[2.0])
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_h5(str(path), broken)
    with h5py.File(path) as f:
        assert f["a"][0] == 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.h5"]


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_real_signal_stops_at_the_next_step(tmp_path, sig, code):
    """SIGINT / SIGTERM to a running `contin eq`: exit 130 / 143, the points in the partial
    file, what was kept and how to resume on stderr."""
    env = dict(os.environ, PYTHONPATH=ROOT)
    # tiny steps: a long run that writes its partial file every 2 s
    cmd = [sys.executable, "-m", "contin.cli", "eq", "lorenz", "-p", "r", "--stop", "30",
           "--ds-max", "1e-4", "--ds", "1e-4", "--max-steps", "10000000", "-o", "eq.h5", "-q"]
    p = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    part = tmp_path / "eq.partial.h5"
    t0 = time.monotonic()
    while not part.exists() and time.monotonic() - t0 < 120 and p.poll() is None:
        time.sleep(0.2)
    assert part.exists(), p.communicate()
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == code, err
    assert "--resume" in err and "Traceback" not in err
    b = contin.load(part)
    assert b.status == "interrupted" and len(b) > 2
    assert not (tmp_path / "eq.h5").exists()


# -- 3. damaged, hand-edited and foreign files ---------------------------------------------------

def _damage(kind, src, dst):
    if kind == "truncated":
        data = src.read_bytes()
        dst.write_bytes(data[: len(data) // 2])
    elif kind == "text":
        dst.write_text("label,v\nH1,340\n")
    elif kind == "empty":
        dst.write_bytes(b"")
    else:
        _copy(src, dst)
        with h5py.File(dst, "r+") as h:
            if kind == "newer":
                h.attrs["format_version"] = 99
            elif kind == "no_kind":
                del h.attrs["kind"]
            elif kind == "scan_kind":
                h.attrs["kind"] = "scan"
            elif kind == "missing_x":
                del h["points/x"]
            elif kind == "bad_shape":
                del h["points/values"]
                h["points/values"] = np.zeros(3)
            elif kind == "bad_json":
                h.attrs["params"] = "{not json"
            elif kind == "bad_index":
                g = h["special_points"][sorted(h["special_points"])[1]]
                g.attrs["index"] = 10_000
    return dst


@pytest.mark.parametrize("kind,what", [
    ("truncated", "damaged or truncated"), ("text", "not an HDF5 file"),
    ("empty", "HDF5"), ("newer", "newer contin"), ("no_kind", "not one contin wrote"),
    ("scan_kind", "a scan file"), ("missing_x", "points/x"), ("bad_shape", "expected"),
    ("bad_json", "not valid JSON"), ("bad_index", "index"),
])
@pytest.mark.parametrize("command", ["po", "info", "plot"])
def test_damaged_and_foreign_files_are_one_line_errors(cli, tmp_path, lorenz_file, kind, what,
                                                       command):
    """Truncated, non-HDF5, newer-format, foreign-kind, hand-edited files: exit 2, one line
    naming the file and what is wrong."""
    bad = _damage(kind, lorenz_file, tmp_path / "bad.h5")
    args = {"po": ["po", f"{bad}:BP1", "--stop", "2"], "info": ["info", bad],
            "plot": ["plot", bad, "-o", "f.png"]}[command]
    code, out, err = cli(*args)
    if command in ("info", "plot") and kind == "scan_kind":
        assert code == 2  # the scan loader finds no scan datasets
        one_line(err)
        return
    assert code == 2, err
    line = one_line(err)
    assert what in line and "bad.h5" in line


def test_a_label_that_is_not_there_lists_the_labels(cli, tmp_path, lorenz_file):
    """FILE:LABEL with a missing label: exit 2 listing the file's labels (case-insensitive)."""
    code, out, err = cli("po", f"{lorenz_file}:H9", "--stop", "2")
    assert code == 2 and "EP1, BP1, EP2" in one_line(err)
    code, out, err = cli("eq", "lorenz", "-p", "r", "--stop", "30", "--start-from",
                         f"{lorenz_file}:bp1", "-q")
    assert code == 0, err


# -- 4. domains, statuses, exit codes, JSON failures --------------------------------------------

@pytest.mark.parametrize("args,name", [
    (["eq", "aki_wheelset", "--param", "v", "--set", "v=10", "--stop", "-10"], "'v'"),
    (["eq", "aki_wheelset", "--param", "v", "--set", "v=0", "--stop", "10"], "'v'"),
    (["eq", "aki_wheelset", "--param", "kx", "--set", "m=-1", "--stop", "1e7"], "'m'"),
    (["analyze", "aki_wheelset", "--stop", "-5"], "'v'"),
    (["eq", "wang_bogie", "--param", "v", "--set", "mu=0.12", "--stop", "170",
      "--x0", "y_w1=0.05"], "y_w1"),
    (["simulate", "wang_bogie", "--set", "v=100", "--x0", "y_w1=0.05", "--t-end", "1"], "y_w1"),
])
def test_values_outside_a_models_domain_are_refused(cli, args, name):
    """--set v=0 where the model divides by v, --stop beyond the domain, x0 outside the contact
    table: exit 2 naming the parameter (or state) and its range, before the run."""
    code, out, err = cli(*args)
    line = one_line(err)
    assert code == 2 and name in line and ("must be" in line or "outside" in line)


def test_the_stiffness_stays_free(cli):
    """Bounds are the model's domain, not plausibility: kx = 1e9 is legal."""
    code, out, err = cli("eq", "aki_wheelset", "--param", "v", "--stop", "400", "--set",
                         "kx=1e9", "--json")
    assert code == 0, err


TURNING = """
import jax.numpy as jnp
from contin import Problem
# mu = 2 - x^2: from x = -1 (mu = 1) up to the fold at mu = 2, then down towards mu = 0
problem = Problem(lambda x, p: jnp.array([p["mu"] - 2.0 + x[0] ** 2]), x0=[-1.0],
                  params={"mu": 1.0}, name="turning", param_bounds={"mu": (0.0, 1e9, "rate")})
"""

BLOWUP = """
import jax.numpy as jnp
from contin import Problem
# x = 1/mu: unbounded as mu -> 0
problem = Problem(lambda x, p: jnp.array([p["mu"] * x[0] - 1.0]), x0=[1.0], params={"mu": 1.0},
                  name="blowup")
"""


@pytest.mark.parametrize("src,args,status,code", [
    (TURNING, ["-p", "mu", "--stop", "3"], "bound", 0),
    (TURNING, ["-p", "mu", "--stop", "3", "--max-steps", "4"], "max_steps", 0),
    (BLOWUP, ["-p", "mu", "--stop", "-1", "--max-steps", "40"], "max_steps", 0),
    (BLOWUP, ["-p", "mu", "--stop", "1.5"], "completed", 0),
])
def test_a_branch_ends_with_the_status_that_says_why(cli, tmp_path, src, args, status, code):
    """Statuses by cause, in the JSON and the summary, with their exit codes."""
    f = tmp_path / "p.py"
    f.write_text(src)
    c, out, err = cli("eq", f, *args, "--json")
    obj = json.loads(out)
    assert c == code and obj["status"] == status and obj["exit_code"] == code, err
    if status == "bound":
        assert "domain" in obj["message"] and "mu" in obj["message"]
    c2, out2, err2 = cli("eq", f, *args)
    assert c2 == code and f"status {status}" in out2.replace("\n", " ")


def test_diverged_and_newton_failed_exit_1_and_keep_the_points(cli, tmp_path):
    """A branch growing without bound (x = 1/mu with a small x_bound) ends "diverged"; the
    CLI maps diverged and newton_failed to exit 1, the others to 0 (docs/cli.md, exit
    statuses)."""
    from contin.cli import exit_code_for

    f = tmp_path / "p.py"
    f.write_text(BLOWUP)
    b = contin.equilibria(str(f), "mu", stop=-1.0, settings=contin.Settings(x_bound=50.0))
    assert b.status == "diverged" and "grows without bound" in b.message
    assert np.allclose(b.x[:, 0] * b.values, 1.0, atol=1e-9)     # every kept point is exact
    assert [exit_code_for(s) for s in ("completed", "bound", "left_window", "max_steps",
                                       "newton_failed", "diverged")] == [0, 0, 0, 0, 1, 1]


def test_the_bound_status_ends_exactly_at_the_edge(tmp_path):
    """The turning branch: every point on mu = 2 - x^2, the last one at mu -> 0 (the bound)."""
    f = tmp_path / "p.py"
    f.write_text(TURNING)
    b = contin.equilibria(str(f), "mu", stop=3.0)
    assert b.status == "bound"
    assert np.allclose(b.values, 2.0 - b.x[:, 0] ** 2, atol=1e-10)
    assert 0.0 < b.values[-1] < 1e-6 and b.x[-1, 0] == pytest.approx(np.sqrt(2.0), abs=1e-6)


@pytest.mark.parametrize("args,code,status", [
    (["eq", "nonexistent_problem", "-p", "r", "--stop", "1"], 2, "input_error"),
    (["eq", "lorenz", "-p", "nope", "--stop", "1"], 2, "input_error"),
    (["eq", "lorenz", "-p", "r"], 2, "input_error"),                      # a usage error
    (["eq", "lorenz", "-p", "r", "--stop", "nan"], 2, "input_error"),
    (["eq", "fold", "-p", "mu", "--stop", "1", "--set", "mu=-1", "--x0", "0,0"], 1,
     "newton_failed"),
])
def test_with_json_every_failure_is_one_json_object(cli, args, code, status):
    """--json: a failure prints exactly one {"status", "message", "exit_code"} on stdout."""
    c, out, err = cli(*args, "--json")
    obj = json.loads(out)
    assert c == code and obj["exit_code"] == code and obj["status"] == status
    assert obj["message"] and obj["message"] in err


def test_usage_errors_are_one_line(cli):
    """Unknown options, missing options, bad integers: one line and exit 2, not a usage box."""
    for args in (["eq", "lorenz", "--bogus"], ["po", "x.h5:H1", "--stop", "1",
                                               "--store-orbits", "-1"],
                 ["po", "x.h5:H1", "--stop", "1", "--segments", "0"]):
        code, out, err = cli(*args)
        assert code == 2
        one_line(err)


SINGULAR = """
import jax.numpy as jnp
from contin import Problem
problem = Problem(lambda x, p: jnp.array([x[0] ** 2 + p["mu"] ** 2]), x0=[0.0],
                  params={"mu": 0.0}, name="isolated")
"""


def test_a_singular_jacobian_says_what_is_singular_and_what_to_try(cli, tmp_path):
    """An isolated equilibrium (f = x² + mu²): not 'not an equilibrium' but which Jacobian is
    singular, and what to try."""
    f = tmp_path / "s.py"
    f.write_text(SINGULAR)
    code, out, err = cli("eq", f, "-p", "mu", "--stop", "1")
    line = one_line(err)
    assert code == 1 and "is an equilibrium" in line and "singular" in line
    assert "[f_x | df/dmu]" in line and "--start-from" in line and "--set mu=" in line


# -- 5. the import path --------------------------------------------------------------------------

def test_contin_problems_imports_first_from_the_checkout_root():
    """`import contin.problems.wheel_rail` works as the first import, in a fresh interpreter
    started in the checkout's root."""
    r = subprocess.run([sys.executable, "-c", "import contin.problems.wheel_rail as w; "
                        "print(w.__name__)"], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "contin.problems.wheel_rail"


# -- the simulation commands: simulate, sweep, scan and their files ---------------------------
# Every bad number, option or output is one line and exit 2 before any work (with --json one
# JSON object); a damaged, foreign or newer file is one line naming it; a second writer is
# refused with the holder's PID; an interrupted scan keeps NAME.partial.h5 and resumes, an
# interrupted sweep keeps the values done, an interrupted simulate exits at once.

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def _one_line_error(r, code=2, as_json=True):
    """Exit ``code``; stderr: one ``contin:`` line; with --json: one JSON object on stdout."""
    assert r.exit_code == code, (r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("contin: "), r.stderr
    if as_json:
        obj = json.loads(r.stdout)        # exactly one object: json.loads refuses more
        assert obj["exit_code"] == code and obj["message"] == lines[0][len("contin: "):]
        return obj
    return None


@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if a cell or a trajectory is computed."""
    def boom(*a, **k):
        raise AssertionError("work was done before the input was checked")

    monkeypatch.setattr(contin.scan, "_run_cells", boom)
    monkeypatch.setattr(contin.simulate, "simulate", boom)
    monkeypatch.setattr(contin.sweep, "simulate", boom)     # the sweep's own import of it


# -- bad numbers and options: exit 2 before any work ---------------------------------------

SCAN = ["scan", "bautin", "--x", "beta1=-0.5:0.5:2", "--y", "beta2=0.5:1:2", "--t-end", "10",
        "--dt", "0.05", "--mode", "cells"]

SCAN_BAD = [
    # (what is wrong, replaced/added options, a word of the message)
    ("--method rk4 without --dt", ["--dt", None], "fixed step"),
    ("--dt 0", ["--dt", "0"], "dt"),
    ("--dt -0.1", ["--dt", "-0.1"], "dt"),
    ("--dt nan", ["--dt", "nan"], "dt"),
    ("--dt inf", ["--dt", "inf"], "dt"),
    ("--chunk 0", ["--chunk", "0"], "chunk"),
    ("--workers 0", ["--workers", "0"], "n_workers"),
    ("--timeout 0", ["--timeout", "0"], "timeout"),
    ("--timeout -1", ["--timeout", "-1"], "timeout"),
    ("--timeout nan", ["--timeout", "nan"], "timeout"),
    ("--t-end 0", ["--t-end", "0"], "t_end"),
    ("--t-end -5", ["--t-end", "-5"], "t_end"),
    ("--t-end nan", ["--t-end", "nan"], "t_end"),
    ("--t-end inf", ["--t-end", "inf"], "t_end"),
    ("--transient -1", ["--transient", "-1"], "transient"),
    ("--transient = t-end", ["--transient", "10"], "transient"),
    ("--transient nan", ["--transient", "nan"], "transient"),
    ("--rtol 0", ["--rtol", "0"], "rtol"),
    ("--rtol nan", ["--rtol", "nan"], "rtol"),
    ("--rtol -1 with dopri5", ["--method", "dopri5", "--rtol", "-1"], "rtol"),
    ("--kick -1e-3", ["--kick", "-1e-3"], "kick"),
    ("--kick nan", ["--kick", "nan"], "kick"),
    ("--x0 one number for two states", ["--x0", "0.1"], "components"),
    ("--x0 nan", ["--x0", "nan,0"], "finite"),
    ("--x0 unknown state", ["--x0", "q=1"], "unknown state"),
    ("--x0 NAME=nan", ["--x0", "x=nan"], "finite"),
    ("--x0 numbers and pairs mixed", ["--x0", "1,x=2"], "NAME=VALUE"),
    ("--x0 NAME=text", ["--x0", "x=abc"], "not a number"),
    ("--mode unknown", ["--mode", "grid"], "mode"),
    ("--direction unknown", ["--mode", "rows", "--direction", "sideways"], "direction"),
    ("--method unknown", ["--method", "euler"], "method"),
    ("--x and --y the same parameter", ["--y", "beta1=0:1:2"], "same parameter"),
    ("--x unknown parameter", ["--x", "nope=0:1:2"], "nope"),
    ("--x without COUNT", ["--x", "beta1=0:1"], "NAME=LO:HI:COUNT"),
    ("--x with four fields", ["--x", "beta1=0:1:2:3"], "NAME=LO:HI:COUNT"),
    ("--x without NAME", ["--x", "0:1:2"], "NAME=LO:HI:COUNT"),
    ("--x COUNT not whole", ["--x", "beta1=0:1:2.5"], "whole number"),
    ("--x LO nan", ["--x", "beta1=nan:1:2"], "finite"),
    ("--x HI inf", ["--x", "beta1=0:inf:2"], "finite"),
    ("--y COUNT 0", ["--y", "beta2=0:1:0"], "COUNT"),
    ("--x reversed", ["--x", "beta1=1:0:3"], "reversed"),
    ("--set nan", ["--set", "beta2=nan"], "finite"),
    ("--scheduler not an address", ["--scheduler", "nowhere"], "scheduler"),
]


def _with(base, change):
    """``base`` with the options in ``change`` replaced (value None: the option dropped)."""
    args = list(base)
    for k, v in zip(change[::2], change[1::2]):
        if k in args:
            i = args.index(k)
            del args[i:i + 2]
        if v is not None:
            args += [k, v]
    return args


@pytest.mark.parametrize("what,change,word", SCAN_BAD, ids=[c[0] for c in SCAN_BAD])
def test_scan_bad_input(tmp_path, no_work, what, change, word):
    """scan: each bad number or option (see the id) is exit 2, one line, before any work."""
    out = tmp_path / "s.h5"
    r = invoke(*_with(SCAN, change), "-o", out, "--json")
    obj = _one_line_error(r)
    assert obj["status"] == "input_error" and word in obj["message"], obj
    assert sorted(os.listdir(tmp_path)) == []      # no file, no partial file, no lock left


SIM = ["simulate", "bautin", "--t-end", "10", "--x0", "0.1,0"]

SIM_BAD = [
    ("--t-end 0", ["--t-end", "0"], "t_end"),
    ("--t-end nan", ["--t-end", "nan"], "t_end"),
    ("--t-end inf", ["--t-end", "inf"], "t_end"),
    ("--transient -1", ["--transient", "-1"], "transient"),
    ("--transient >= t-end", ["--transient", "20"], "transient"),
    ("--method unknown", ["--method", "euler"], "method"),
    ("--method rk4 without --dt", ["--method", "rk4"], "fixed step"),
    ("--dt 0", ["--method", "rk4", "--dt", "0"], "dt"),
    ("--dt nan", ["--dt", "nan"], "dt"),
    ("--rtol 0", ["--rtol", "0"], "rtol"),
    ("--rtol inf", ["--rtol", "inf"], "rtol"),
    ("--x0 wrong count", ["--x0", "1,2,3"], "components"),
    ("--x0 nan", ["--x0", "0.1,nan"], "finite"),
    ("--x0 unknown state", ["--x0", "z=1"], "unknown state"),
    ("--set unknown parameter", ["--set", "nu=1"], "nu"),
]


@pytest.mark.parametrize("what,change,word", SIM_BAD, ids=[c[0] for c in SIM_BAD])
def test_simulate_bad_input(tmp_path, no_work, what, change, word):
    """simulate: each bad number or option (see the id) is exit 2, one line, before any work."""
    r = invoke(*_with(SIM, change), "-o", tmp_path / "t.h5", "--json")
    obj = _one_line_error(r)
    assert word in obj["message"], obj
    assert os.listdir(tmp_path) == []


SWEEP = ["sweep", "bautin", "--over", "beta1=-0.5:0.2:3", "--t-end", "10", "--x0", "0.1,0"]

SWEEP_BAD = [
    ("--t-end -1", ["--t-end", "-1"], "t_end"),
    ("--t-end nan", ["--t-end", "nan"], "t_end"),
    ("--transient >= t-end", ["--transient", "10"], "transient"),
    ("--kick -1", ["--kick", "-1"], "kick"),
    ("--kick inf", ["--kick", "inf"], "kick"),
    ("--method rk4 without --dt", ["--method", "rk4"], "fixed step"),
    ("--dt nan", ["--dt", "nan"], "dt"),
    ("--dt -1", ["--method", "rk4", "--dt", "-1"], "dt"),
    ("--method unknown", ["--method", "euler"], "method"),
    ("--x0 wrong count", ["--x0", "1"], "components"),
    ("--x0 unknown state", ["--x0", "w=1"], "unknown state"),
    ("--over unknown parameter", ["--over", "nope=0:1:3"], "nope"),
    ("--over reversed", ["--over", "beta1=0.2:-0.5:3"], "reversed"),
    ("--over COUNT 0", ["--over", "beta1=0:1:0"], "COUNT"),
    ("--over nan", ["--over", "beta1=nan:1:3"], "finite"),
    ("--over malformed", ["--over", "beta1=0..1"], "NAME=LO:HI:COUNT"),
    ("--set the swept parameter", ["--set", "beta1=0.1"], "varies"),
]


@pytest.mark.parametrize("what,change,word", SWEEP_BAD, ids=[c[0] for c in SWEEP_BAD])
def test_sweep_bad_input(tmp_path, no_work, what, change, word):
    """sweep: each bad number or option (see the id) is exit 2, one line, before any work."""
    r = invoke(*_with(SWEEP, change), "-o", tmp_path / "w.h5", "--json")
    obj = _one_line_error(r)
    assert word in obj["message"], obj
    assert os.listdir(tmp_path) == []


# -- outputs checked first -------------------------------------------------------------------

def _outputs(tmp_path):
    (tmp_path / "ro").mkdir()
    os.chmod(tmp_path / "ro", 0o500)
    (tmp_path / "adir.h5").mkdir()
    return [("wrong extension", tmp_path / "out.txt", "must end in .h5"),
            ("no extension", tmp_path / "out", "must end in .h5"),
            ("missing folder", tmp_path / "nope" / "out.h5", "does not exist"),
            ("a folder", tmp_path / "adir.h5", "folder"),
            ("a .partial name", tmp_path / "out.partial.h5", "partial"),
            ("unwritable folder", tmp_path / "ro" / "out.h5", "not writable")]


@pytest.mark.parametrize("cmd", ["scan", "simulate", "sweep"])
def test_bad_output_before_work(tmp_path, no_work, cmd):
    """-o with a wrong extension, no extension, a missing or unwritable folder, a folder, or a
    .partial name: exit 2 at once, one line, nothing computed."""
    base = {"scan": SCAN, "simulate": SIM, "sweep": SWEEP}[cmd]
    for what, out, word in _outputs(tmp_path):
        if what == "unwritable folder" and os.geteuid() == 0:
            continue     # root writes anywhere
        obj = _one_line_error(invoke(*base, "-o", out, "--json"))
        assert word in obj["message"], (what, obj)
    os.chmod(tmp_path / "ro", 0o700)


@pytest.mark.parametrize("cmd", ["scan", "sweep"])
def test_output_locked_by_another_process(tmp_path, no_work, cmd):
    """A second contin writing the same output fails at once, exit 2, naming the holder's PID
    (here the test process holds the lock)."""
    out = tmp_path / "x.h5"
    base = {"scan": SCAN, "sweep": SWEEP}[cmd]
    with OutputLock(str(out)):
        obj = _one_line_error(invoke(*base, "-o", out, "--json"))
    assert f"PID {os.getpid()}" in obj["message"] and "another contin" in obj["message"]
    assert not out.exists()


# -- files: damaged, truncated, foreign, newer ----------------------------------------------

@pytest.fixture(scope="module")
def good_files(tmp_path_factory):
    """A small scan file, a sweep file and a branch file (from `contin eq`)."""
    d = tmp_path_factory.mktemp("files")
    scan_f, sweep_f, branch_f = d / "scan.h5", d / "sweep.h5", d / "branch.h5"
    r = invoke(*SCAN, "-o", scan_f, "--quiet")
    assert r.exit_code == 0, r.output
    r = invoke(*SWEEP, "-o", sweep_f)
    assert r.exit_code == 0, r.output
    r = invoke("eq", "lorenz", "-p", "r", "--stop", "30", "-o", branch_f)
    assert r.exit_code == 0, r.output
    return {"scan": scan_f, "sweep": sweep_f, "branch": branch_f}


def _copy_damaged(src, dst, how=None):
    dst.write_bytes(src.read_bytes())
    if how == "truncated":
        with open(dst, "r+b") as f:
            f.truncate(os.path.getsize(dst) // 2)
    elif how == "newer":
        with h5py.File(dst, "r+") as h:
            h.attrs["format_version"] = 99
    elif how == "shape":
        with h5py.File(dst, "r+") as h:
            del h["done"]
            h.create_dataset("done", data=np.zeros(5, bool))
    return dst


@pytest.mark.parametrize("kind,how,word", [
    ("scan", "truncated", "truncated"), ("scan", "newer", "newer contin"),
    ("scan", "shape", "'done' has shape"), ("sweep", "truncated", "truncated"),
    ("sweep", "newer", "newer contin"), ("text", None, "HDF5")])
def test_plot_damaged_file(tmp_path, good_files, kind, how, word):
    """plot of a truncated, newer or misshapen scan or sweep file, or of a text file named
    .h5: exit 2, one line naming the file, no figure."""
    if kind == "text":
        bad = tmp_path / "notes.h5"
        bad.write_text("not an HDF5 file\n")
    else:
        bad = _copy_damaged(good_files[kind], tmp_path / f"bad_{kind}.h5", how)
    r = invoke("plot", bad, "-o", tmp_path / "fig.png")
    _one_line_error(r, as_json=False)
    assert str(bad) in r.stderr and word in r.stderr, r.stderr
    assert not (tmp_path / "fig.png").exists()


@pytest.mark.parametrize("where", ["final", "partial"])
@pytest.mark.parametrize("kind,word", [("branch", "a branch file, but a scan file"),
                                       ("sweep", "a sweep file, but a scan file"),
                                       ("truncated", "truncated"), ("newer", "newer contin"),
                                       ("text", "not an HDF5 file")])
def test_scan_over_foreign_or_damaged_file(tmp_path, good_files, no_work, where, kind, word):
    """scan -o NAME.h5 where NAME.h5 or NAME.partial.h5 is a branch file (`contin eq`), a sweep
    file, a truncated or newer scan file or text: exit 2 naming it, and the file is kept as it
    was (never replaced, never resumed)."""
    out = tmp_path / "s.h5"
    target = out if where == "final" else tmp_path / "s.partial.h5"
    if kind == "text":
        target.write_text("hello\n")
    elif kind in ("truncated", "newer"):
        _copy_damaged(good_files["scan"], target, kind)
    else:
        _copy_damaged(good_files[kind], target)
    before = target.read_bytes()
    r = invoke(*SCAN, "-o", out, "--json")
    obj = _one_line_error(r)
    assert word in obj["message"] and str(target) in obj["message"], obj
    assert target.read_bytes() == before


def test_scan_partial_of_other_scan(tmp_path, good_files, no_work):
    """NAME.partial.h5 holding a different scan: exit 2 saying which field differs and how to
    go on; the partial file is kept."""
    out = tmp_path / "s.h5"
    _copy_damaged(good_files["scan"], tmp_path / "s.partial.h5")
    obj = _one_line_error(invoke(*_with(SCAN, ["--t-end", "12"]), "-o", out, "--json"))
    assert "different scan" in obj["message"] and "t_end" in obj["message"]
    assert (tmp_path / "s.partial.h5").exists() and not out.exists()


# -- statuses --------------------------------------------------------------------------------

def _blowup_file(tmp_path):
    p = tmp_path / "blowup.py"
    p.write_text("import contin\n"
                 "problem = contin.Problem(lambda x, p: p['a'] * x**2, x0=[1.0],\n"
                 "                         params={'a': 1.0}, name='blowup')\n")
    return p


def test_simulate_diverged(tmp_path):
    """simulate of x' = x² from 1 (blows up at t = 1): the reason on stderr in one line, exit
    1; with --json one object with status "diverged" and the message."""
    prob = _blowup_file(tmp_path)
    r = invoke("simulate", prob, "--t-end", "2")
    assert r.exit_code == 1 and r.stdout.strip() == "", r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("contin: blowup: diverged") and \
        "diverged at t = " in lines[0]
    r = invoke("simulate", prob, "--t-end", "2", "--json")
    assert r.exit_code == 1
    obj = json.loads(r.stdout)
    assert obj["status"] == "diverged" and "diverged at t" in obj["message"]
    assert obj["exit_code"] == 1


def test_simulate_completed_status(tmp_path):
    """A finished trajectory: status "completed" in the JSON and the file, exit 0."""
    out = tmp_path / "t.h5"
    r = invoke(*SIM, "-o", out, "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["status"] == "completed"
    assert contin.trajectory_files.load_trajectory(str(out))["status"] == "completed"


# -- interrupts (in process: stop_requested patched) -----------------------------------------

def test_scan_interrupt_in_process(tmp_path, monkeypatch):
    """A stop request after the first chunk: exit 130, NAME.partial.h5 holds the first chunk,
    no NAME.h5, stderr says what was kept and to run the same command again (--json: one
    object, status "interrupted"); the same command then completes it."""
    out = tmp_path / "s.h5"
    part = partial_path(str(out))
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: os.path.exists(part))
    r = invoke(*SCAN, "--chunk", "1", "-o", out, "--json", "--quiet")
    assert r.exit_code == 130, r.output
    obj = json.loads(r.stdout)
    assert obj["status"] == "interrupted" and obj["exit_code"] == 130 and obj["done"] == 1
    assert obj["file"] == part and "run the same command again" in obj["message"]
    assert "1/4 cells are kept in" in r.stderr and not out.exists()
    assert contin.scan_files.load_scan(part).done.sum() == 1
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: False)
    r = invoke(*SCAN, "--chunk", "1", "-o", out, "--json", "--quiet")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["status"] == "completed"
    assert out.exists() and not os.path.exists(part)


def test_sweep_interrupt_in_process(tmp_path, monkeypatch):
    """A stop request after two values: exit 130, NAME.partial.h5 with status "interrupted"
    and the two values done, no NAME.h5; the message says sweeps do not resume."""
    out = tmp_path / "w.h5"
    n = []
    real = contin.sweep.simulate

    def counted(*a, **k):
        n.append(1)
        return real(*a, **k)

    monkeypatch.setattr(contin.sweep, "simulate", counted)
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: len(n) >= 2)
    r = invoke(*SWEEP, "--both", "-o", out, "--json")
    assert r.exit_code == 130, r.output
    obj = json.loads(r.stdout)
    assert obj["status"] == "interrupted" and "do not resume" in obj["message"]
    assert not out.exists()
    d = contin.sweep.load_sweeps(partial_path(str(out)))
    assert d["status"] == "interrupted" and list(d["runs"]) == ["up"]
    assert len(d["runs"]["up"]["values"]) == 2 and d["runs"]["up"]["interrupted"]


def test_simulate_aborts_at_once(tmp_path, monkeypatch):
    """A dopri5 simulate declares its compiled call unpollable (abort_at_once) before
    integrating; an rk4 one runs in chunks that poll, so it does not."""
    called = []
    monkeypatch.setattr(contin.interrupt, "abort_at_once", lambda: called.append(1))
    real = contin.simulate.simulate

    def check(*a, **k):
        assert called == ([1] if k.get("method") == "dopri5" else []), \
            "abort_at_once must be called before a dopri5 integration, and only then"
        return real(*a, **k)

    monkeypatch.setattr(contin.simulate, "simulate", check)
    assert invoke(*SIM).exit_code == 0 and called == [1]
    called.clear()
    assert invoke(*SIM, "--method", "rk4", "--dt", "0.01").exit_code == 0 and called == []


# -- interrupts (real signals, subprocesses) -------------------------------------------------

BIG_SCAN = ["scan", "bautin", "--x", "beta1=-0.8:0.7:20", "--y", "beta2=0.4:1.4:20",
            "--t-end", "100", "--transient", "50", "--dt", "0.05", "--x0", "0.01,0",
            "--mode", "cells", "--chunk", "2", "--quiet"]


def _contin(args, cwd):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "contin.cli", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _signal_when(proc, ready, sig, limit=60.0):
    t = time.monotonic()
    while not ready():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t < limit, "the run did not get going"
        time.sleep(0.02)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_scan_real_signal_keeps_partial_and_resumes(tmp_path, sig, code):
    """SIGINT (SIGTERM) during a scan of many chunks: exit 130 (143), NAME.partial.h5 loads
    with cells done, no NAME.h5; the same command again completes it (NAME.h5 there, the
    partial file gone)."""
    out = tmp_path / "s.h5"
    part = partial_path(str(out))
    rc, _, err = _signal_when(_contin([*BIG_SCAN, "-o", out], tmp_path),
                              lambda: os.path.exists(part), sig)
    assert rc == code, err
    assert "run the same command again" in err and not out.exists()
    res = contin.scan_files.load_scan(part)
    assert 0 < res.done.sum() < res.done.size
    proc = _contin([*BIG_SCAN, "-o", out], tmp_path)
    o, e = proc.communicate(timeout=120)
    assert proc.returncode == 0, e
    assert out.exists() and not os.path.exists(part)
    assert contin.scan_files.load_scan(str(out)).complete


def test_simulate_real_sigint_exits_at_once(tmp_path):
    """SIGINT during a long simulate (fixed-step RK4: compiled chunks of steps): exit 130
    within seconds, long before the run would end, and no trajectory file."""
    out = tmp_path / "t.h5"
    env_args = ["simulate", "lorenz", "--set", "r=28", "--t-end", "2000", "--method", "rk4",
                "--dt", "0.001", "--x0", "1,1,20", "-o", out]
    env = dict(os.environ, PYTHONUNBUFFERED="1", JAX_LOG_COMPILES="1")
    proc = subprocess.Popen([sys.executable, "-m", "contin.cli", *map(str, env_args)],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    seen = []
    t = time.monotonic()
    for line in proc.stderr:             # the integrator is compiled: the run is under way
        if "compilation of jit(run)" in line:
            seen.append(line)
            break
        assert time.monotonic() - t < 60
    assert seen, "the integration did not start"
    proc.send_signal(signal.SIGINT)
    t = time.monotonic()
    rest = proc.stderr.read()
    proc.wait(timeout=60)
    assert proc.returncode == 130, rest
    assert time.monotonic() - t < 5.0
    assert "interrupted" in rest and not out.exists()


def test_a_scan_resumes_only_with_the_problem_it_was_started_with(cli, tmp_path, monkeypatch):
    """An interrupted scan of a user's problem, whose file is edited before the resume: exit 2
    naming the SHA-256 (the cells would mix two models) unless --trust-changed-problem."""
    src = tmp_path / "lin.py"
    src.write_text("import jax.numpy as jnp\nfrom contin import Problem\n"
                   "problem = Problem(lambda x, p: jnp.array([p['a'] * x[0] - x[1], "
                   "x[0] + p['a'] * x[1]]), x0=[0.1, 0.0], params={'a': -1.0, 'b': 0.0})\n")
    args = ["scan", src, "--x", "a=-1:-0.5:4", "--y", "b=0:1:2", "--t-end", "5", "--dt", "0.05",
            "--mode", "cells", "--chunk", "2", "--no-lyapunov", "-o", "s.h5", "--quiet"]
    calls = [0]

    def after_one_chunk():
        calls[0] += 1
        return calls[0] > 1

    monkeypatch.setattr(contin.interrupt, "stop_requested", after_one_chunk)
    code, out, err = cli(*args)
    assert code == 130 and (tmp_path / "s.partial.h5").exists(), err
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    src.write_text(src.read_text() + "# edited\n")
    code, out, err = cli(*args)
    assert code == 2 and "SHA-256" in one_line(err)
    code, out, err = cli(*args, "--trust-changed-problem")
    assert code == 0, err
    assert (tmp_path / "s.h5").exists() and not (tmp_path / "s.partial.h5").exists()
