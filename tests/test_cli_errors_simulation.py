"""The simulation commands (simulate, sweep, scan) and their files under bad input and
interruptions (issue 11, "Trust"): every bad number, option or output is one ``contin: ...``
line on stderr and exit 2 before any work (with ``--json`` exactly one JSON object on stdout);
a damaged, truncated, foreign or newer file is one line naming it; a second process writing
the same output is refused with the holder's PID; an interrupted scan keeps NAME.partial.h5 and
resumes, an interrupted sweep keeps the values done, an interrupted simulate exits at once.

Self-contained (to be merged into tests/test_cli_errors.py)."""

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

import contin.interrupt
import contin.scan
import contin.simulate
from contin.cli import app
from contin.io import OutputLock, partial_path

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


def _copy(src, dst, how=None):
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
        bad = _copy(good_files[kind], tmp_path / f"bad_{kind}.h5", how)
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
        _copy(good_files["scan"], target, kind)
    else:
        _copy(good_files[kind], target)
    before = target.read_bytes()
    r = invoke(*SCAN, "-o", out, "--json")
    obj = _one_line_error(r)
    assert word in obj["message"] and str(target) in obj["message"], obj
    assert target.read_bytes() == before


def test_scan_partial_of_other_scan(tmp_path, good_files, no_work):
    """NAME.partial.h5 holding a different scan: exit 2 saying which field differs and how to
    go on; the partial file is kept."""
    out = tmp_path / "s.h5"
    _copy(good_files["scan"], tmp_path / "s.partial.h5")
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
    assert contin.simulate.load_trajectory(str(out))["status"] == "completed"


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
    assert contin.scan.load_scan(part).done.sum() == 1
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
    real = contin.simulate.simulate

    def counted(*a, **k):
        n.append(1)
        return real(*a, **k)

    monkeypatch.setattr(contin.simulate, "simulate", counted)
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: len(n) >= 2)
    r = invoke(*SWEEP, "--both", "-o", out, "--json")
    assert r.exit_code == 130, r.output
    obj = json.loads(r.stdout)
    assert obj["status"] == "interrupted" and "do not resume" in obj["message"]
    assert not out.exists()
    d = contin.simulate.load_sweeps(partial_path(str(out)))
    assert d["status"] == "interrupted" and list(d["runs"]) == ["up"]
    assert len(d["runs"]["up"]["values"]) == 2 and d["runs"]["up"]["interrupted"]


def test_simulate_aborts_at_once(tmp_path, monkeypatch):
    """simulate declares its compiled call unpollable (abort_at_once) before integrating."""
    called = []
    monkeypatch.setattr(contin.interrupt, "abort_at_once", lambda: called.append(1))
    real = contin.simulate.simulate

    def check(*a, **k):
        assert called, "abort_at_once was not called before the integration"
        return real(*a, **k)

    monkeypatch.setattr(contin.simulate, "simulate", check)
    assert invoke(*SIM).exit_code == 0 and called == [1]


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
    res = contin.scan.load_scan(part)
    assert 0 < res.done.sum() < res.done.size
    proc = _contin([*BIG_SCAN, "-o", out], tmp_path)
    o, e = proc.communicate(timeout=120)
    assert proc.returncode == 0, e
    assert out.exists() and not os.path.exists(part)
    assert contin.scan.load_scan(str(out)).complete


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
