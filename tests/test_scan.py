"""contin.scan: two-parameter scans by simulation, against known answers (the Bautin normal
form's equilibrium / cycle regions and its hysteresis, the dead-band Hopf problem's impacts),
resume after an interruption, refusal of a different scan's file, bad input, failing cells, and
the dask path."""

import importlib.util
import json
import math
import os
import time

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

import contin
import contin.scan as scan_mod
from contin.errors import InputError
from contin.io import partial_path
from contin.scan import scan
from contin.scan_files import SCAN_FORMAT, load_scan, save_scan
from contin.scan_result import TYPE_CODES, empty_result
from contin.simulate import simulate

EQ, PO, FAILED = TYPE_CODES["equilibrium"], TYPE_CODES["periodic"], TYPE_CODES["failed"]

# Bautin: r' = beta1 r + beta2 r³ − r⁵.  The origin attracts for beta1 < 0; the outer cycle
# exists and attracts for beta1 > −beta2²/4 (beta2 > 0): bistable in between.
BX = ("beta1", -0.8, 0.7, 4)        # -0.8, -0.3, 0.2, 0.7
BY = ("beta2", 0.4, 1.4, 3)         # 0.4, 0.9, 1.4 -> folds of cycles at -0.04, -0.2025, -0.49
BKW = dict(t_end=160.0, transient=100.0, x0=[0.01, 0.0], progress=False)


def _expected_bautin(b1, b2):
    if b1 > 0:
        return "periodic"
    if b1 < -b2 ** 2 / 4:
        return "equilibrium"
    return "bistable"


@pytest.fixture(scope="module")
def bautin_cells():
    return scan("bautin", BX, BY, mode="cells", **BKW)


def test_cells_bautin_known_answer(bautin_cells):
    """From a small initial state every cell settles on the origin for beta1 < 0 and on the
    outer cycle (n = 1, period 2π) for beta1 > 0."""
    r = bautin_cells
    assert r.shape == (3, 4) and r.complete and not r.failed.any()
    assert np.allclose(r.x_values, [-0.8, -0.3, 0.2, 0.7]) and np.allclose(r.y_values, [0.4, 0.9, 1.4])
    for iy, b2 in enumerate(r.y_values):
        for ix, b1 in enumerate(r.x_values):
            if b1 > 0:
                assert r.type_code[iy, ix] == PO and r.n[iy, ix] == 1
                assert r.period[iy, ix] == pytest.approx(2 * math.pi, rel=1e-6)
            else:
                assert r.type_code[iy, ix] == EQ and r.n[iy, ix] == 0
                assert math.isnan(r.period[iy, ix])
            assert r.status[iy, ix] == "completed" and r.reason[iy, ix] == ""
    assert r.impacts.shape == (3, 4, 0) and r.surfaces == []
    assert r.cell(0, 3)["type"] == "periodic" and r.cell(0, 3)["n"] == 1


def test_rows_bautin_hysteresis(bautin_cells):
    """Rows swept in beta1 with the state carried over: sweeping up stays on the origin through
    the bistable band (like the cells from a small state); sweeping down stays on the cycle there
    and drops to the origin only below the fold of cycles beta1 = −beta2²/4."""
    up = scan("bautin", BX, BY, mode="rows", direction="up", **BKW)
    down = scan("bautin", BX, BY, mode="rows", direction="down", **BKW)
    assert np.array_equal(up.type_code, bautin_cells.type_code)
    n_bistable = 0
    for iy, b2 in enumerate(up.y_values):
        for ix, b1 in enumerate(up.x_values):
            want = _expected_bautin(b1, b2)
            if want == "bistable":
                n_bistable += 1
                assert up.type_code[iy, ix] == EQ and down.type_code[iy, ix] == PO
            else:
                code = PO if want == "periodic" else EQ
                assert up.type_code[iy, ix] == code and down.type_code[iy, ix] == code
    assert n_bistable == 1        # (beta1, beta2) = (-0.3, 1.4)


def test_deadband_impacts():
    """hopf_deadband: the cycle of radius √mu touches the walls |x| = eta = 0.5 for mu > 0.25:
    no impacts at mu = 0.2, two per period (one per wall) at mu = 0.6; the recorded maximum
    impact velocity is the largest entering rate of a direct simulation."""
    kw = dict(t_end=160.0, transient=100.0, x0=[0.3, 0.0], progress=False)
    r = scan("hopf_deadband", ("mu", -0.2, 0.6, 3), ("k", 1.0, 2.0, 2), mode="cells", **kw)
    assert r.surfaces == ["wall"] and r.impacts.shape == (2, 3, 1)
    for iy in range(2):
        assert r.type_code[iy, 0] == EQ and r.impacts[iy, 0, 0] == 0
        assert r.max_impact_velocity[iy, 0, 0] == 0
        assert r.type_code[iy, 1] == PO and r.impacts[iy, 1, 0] == 0
        assert r.type_code[iy, 2] == PO and r.impacts[iy, 2, 0] == 2
        assert r.max_impact_velocity[iy, 2, 0] > 0
    traj = simulate("hopf_deadband", 160.0, params={"mu": 0.6, "k": 2.0}, x0=[0.3, 0.0],
                    transient=100.0)
    assert r.max_impact_velocity[1, 2, 0] == np.max(traj.impacts["wall"].velocity)


def _counting(monkeypatch):
    calls = []
    real = scan_mod._run_cells

    def counted(problem, definition, items, batch):
        calls.extend((p["beta1"], p["beta2"]) for p, _ in items)
        return real(problem, definition, items, batch)

    monkeypatch.setattr(scan_mod, "_run_cells", counted)
    return calls


class _Stop(KeyboardInterrupt):
    pass


def _interrupt_after_first(res, i):
    raise _Stop


@pytest.mark.parametrize("mode,chunk,first", [("cells", 5, 5), ("rows", 1, 4)])
def test_resume_after_interrupt(tmp_path, monkeypatch, bautin_cells, mode, chunk, first):
    """An interruption after the first chunk leaves NAME.partial.h5 with exactly that chunk
    done and no NAME.h5; the resumed scan computes only the other cells, ends equal to an
    uninterrupted run in NAME.h5 and removes the partial file; a third call on the finished
    file computes nothing."""
    path = str(tmp_path / "scan.h5")
    ref = bautin_cells if mode == "cells" else scan("bautin", BX, BY, mode=mode, **BKW)
    calls = _counting(monkeypatch)
    with pytest.raises(_Stop):
        scan("bautin", BX, BY, mode=mode, path=path, chunk=chunk,
             callback=_interrupt_after_first, **BKW)
    assert not os.path.exists(path)
    part = load_scan(partial_path(path))
    assert part.done.sum() == first and len(calls) == first
    done_cells = {(float(part.x_values[ix]), float(part.y_values[iy]))
                  for iy, ix in zip(*np.nonzero(part.done))}
    calls.clear()
    res = scan("bautin", BX, BY, mode=mode, path=path, chunk=chunk, **BKW)
    assert len(calls) == 12 - first
    assert not done_cells & {(float(a), float(b)) for a, b in calls}
    assert res.complete and res.equal(ref) and load_scan(path).equal(ref)
    assert not os.path.exists(partial_path(path)) and res.path == path
    calls.clear()
    again = scan("bautin", BX, BY, mode=mode, path=path, chunk=chunk, **BKW)
    assert calls == [] and again.equal(ref)


@pytest.mark.parametrize("mode,chunk,after,want", [("cells", 5, 1, 1), ("rows", 1, 4, 4),
                                                   ("rows", 3, 1, 0)])
def test_stop_request_keeps_the_partial_file(tmp_path, monkeypatch, bautin_cells, mode, chunk,
                                             after, want):
    """contin.interrupt.stop_requested() turning True once ``after`` cells ran: the scan
    returns with interrupted = True and path = NAME.partial.h5 holding the cells done — cells
    mode (DOPRI5, one by one): the cells before the request; rows mode: the rows of the chunks
    finished, none of a chunk stopped between its columns (its rows are recomputed whole) —;
    resuming completes it equal to an uninterrupted run."""
    import contin.interrupt

    path = str(tmp_path / "scan.h5")
    ref = bautin_cells if mode == "cells" else scan("bautin", BX, BY, mode=mode, **BKW)
    calls = _counting(monkeypatch)
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: len(calls) >= after)
    res = scan("bautin", BX, BY, mode=mode, path=path, chunk=chunk, **BKW)
    assert res.interrupted and not os.path.exists(path)
    assert res.done.sum() == want and len(calls) == max(after, chunk if mode == "rows" else 1)
    if want:
        assert res.path == partial_path(path) and load_scan(res.path).done.sum() == want
    else:
        assert res.path is None and not os.path.exists(partial_path(path))
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: False)
    done = scan("bautin", BX, BY, mode=mode, path=path, chunk=chunk, **BKW)
    assert not done.interrupted and done.equal(ref) and load_scan(path).equal(ref)
    assert not os.path.exists(partial_path(path))


def test_batched_stop_between_chunks(tmp_path, monkeypatch):
    """Batched RK4 cells (one batch per chunk, nothing to poll inside it): the stop comes after
    the first whole chunk."""
    import contin.interrupt

    path = str(tmp_path / "scan.h5")
    calls = _counting(monkeypatch)
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: len(calls) > 0)
    res = scan("bautin", BX, BY, mode="cells", path=path, chunk=4, method="rk4", dt=0.05, **BKW)
    assert res.interrupted and res.done.sum() == 4 and len(calls) == 4
    assert load_scan(partial_path(path)).done.sum() == 4


def test_resume_refuses_other_scan(tmp_path):
    """The partial file of a different scan is refused, naming the first field that differs
    (the definition fields are each compared); a file of another kind at NAME.h5 is refused."""
    path = str(tmp_path / "scan.h5")
    grid = (("beta1", -0.5, 0.5, 2), ("beta2", 0.5, 1.0, 2))
    kw = dict(t_end=40.0, transient=20.0, x0=[0.01, 0.0], progress=False, path=path)
    scan("bautin", *grid, mode="cells", **kw)
    os.replace(path, partial_path(path))       # as if interrupted
    with pytest.raises(InputError, match="partial.h5 holds an interrupted run of a different "
                                         "scan.*t_end"):
        scan("bautin", *grid, mode="cells", **dict(kw, t_end=50.0))
    with pytest.raises(InputError, match="mode"):
        scan("bautin", *grid, mode="rows", **kw)
    with pytest.raises(InputError, match=r"\bx: file has"):
        scan("bautin", ("beta1", -0.5, 0.5, 3), grid[1], mode="cells", **kw)
    with pytest.raises(InputError, match="x0"):
        scan("bautin", *grid, mode="cells", **dict(kw, x0=[0.02, 0.0]))
    with pytest.raises(InputError, match="problem"):
        scan("hopf_normal_form", ("mu", -0.5, 0.5, 2), ("a", -1.0, -0.5, 2), mode="cells", **kw)
    # the same scan: the finished partial file becomes NAME.h5
    res = scan("bautin", *grid, mode="cells", **kw)
    assert res.complete and os.path.exists(path) and not os.path.exists(partial_path(path))
    other = str(tmp_path / "other.h5")
    with h5py.File(other, "w") as h:
        h.attrs["kind"] = "trajectory"
    with pytest.raises(InputError, match="a trajectory file, but a scan file is needed"):
        scan("bautin", *grid, mode="cells", **dict(kw, path=other))


def test_finished_file_of_another_scan_replaced_only_on_completion(tmp_path, monkeypatch):
    """A finished NAME.h5 of a different scan stays as it is while the new scan runs (its work
    in NAME.partial.h5, also across an interruption) and is replaced when the new one
    completes."""
    path = str(tmp_path / "scan.h5")
    grid = (("beta1", -0.5, 0.5, 2), ("beta2", 0.5, 1.0, 2))
    kw = dict(transient=20.0, x0=[0.01, 0.0], progress=False, path=path, mode="cells")
    old = scan("bautin", *grid, t_end=40.0, **kw)
    with pytest.raises(_Stop):
        scan("bautin", *grid, t_end=50.0, chunk=2, callback=_interrupt_after_first, **kw)
    assert load_scan(path).equal(old) and load_scan(path).definition["t_end"] == 40.0
    assert load_scan(partial_path(path)).done.sum() == 2
    new = scan("bautin", *grid, t_end=50.0, chunk=2, **kw)
    assert load_scan(path).definition["t_end"] == 50.0 and load_scan(path).equal(new)
    assert not os.path.exists(partial_path(path))


def test_scan_file_format_and_identity(tmp_path):
    """A scan file records format_version = SCAN_FORMAT and the problem's identity (JSON data,
    never code); a format-1 file's status "ok" reads as "completed"."""
    path = str(tmp_path / "scan.h5")
    grid = (("beta1", -0.5, 0.5, 2), ("beta2", 0.5, 1.0, 2))
    scan("bautin", *grid, t_end=40.0, transient=20.0, progress=False, path=path, mode="cells")
    with h5py.File(path) as h:
        assert h.attrs["format_version"] == SCAN_FORMAT == 2
        ident = json.loads(h.attrs["problem_identity"])
        assert ident["name"] == "bautin" and "problem_source" not in h.attrs
    with h5py.File(path, "r+") as h:
        h.attrs["format_version"] = 1
        del h["status"]
        h.create_dataset("status", data=np.full((2, 2), "ok", dtype=object),
                         dtype=h5py.string_dtype())
    assert (load_scan(path).status == "completed").all()


def _damage(path, how, tmp_path):
    """Make ``path`` (a good scan file) bad in one way; returns the path to read."""
    if how == "truncated":
        size = os.path.getsize(path)
        with open(path, "r+b") as f:
            f.truncate(size // 2)
    elif how == "text":
        path = str(tmp_path / "notes.h5")
        with open(path, "w") as f:
            f.write("this is not HDF5\n")
    elif how == "newer":
        with h5py.File(path, "r+") as h:
            h.attrs["format_version"] = SCAN_FORMAT + 1
    elif how == "no_kind":
        with h5py.File(path, "r+") as h:
            del h.attrs["kind"]
    elif how == "missing":
        with h5py.File(path, "r+") as h:
            del h["type_code"]
    elif how == "shape":
        with h5py.File(path, "r+") as h:
            del h["period"]
            h.create_dataset("period", data=np.zeros((3, 3)))
    elif how == "definition":
        with h5py.File(path, "r+") as h:
            h.attrs["definition"] = "{not json"
    elif how == "codes":
        with h5py.File(path, "r+") as h:
            h["type_code"][0, 0] = 9
    elif how == "empty":
        open(path, "w").close()
    return path


@pytest.mark.parametrize("how,match", [
    ("truncated", "damaged or truncated HDF5"), ("text", "not an HDF5 file"),
    ("newer", "newer contin"), ("no_kind", "not one contin wrote"),
    ("missing", "'type_code' is missing"), ("shape", r"'period' has shape \(3, 3\)"),
    ("definition", "not valid JSON"), ("codes", "type_code"), ("empty", "HDF5")])
def test_load_scan_damaged_file(tmp_path, how, match):
    """A damaged, truncated, foreign or newer scan file: one InputError line naming the file,
    from load_scan and from a scan resuming it."""
    path = str(tmp_path / "scan.h5")
    grid = (("beta1", -0.5, 0.5, 2), ("beta2", 0.5, 1.0, 2))
    kw = dict(t_end=40.0, transient=20.0, progress=False, mode="cells")
    scan("bautin", *grid, path=path, **kw)
    bad = _damage(path, how, tmp_path)
    with pytest.raises(InputError, match=match) as e:
        load_scan(bad)
    assert bad in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(InputError, match=match):
        scan("bautin", *grid, path=bad, **kw)


def test_save_scan_is_atomic(tmp_path, monkeypatch):
    """A failure while the file is written leaves the old file as it was and no temporary
    file behind."""
    path = str(tmp_path / "scan.h5")
    grid = (("beta1", -0.5, 0.5, 2), ("beta2", 0.5, 1.0, 2))
    res = scan("bautin", *grid, t_end=40.0, transient=20.0, progress=False, path=path,
               mode="cells")
    before = open(path, "rb").read()
    broken = empty_result(res.definition, res.x_values, res.y_values, res.surfaces)
    broken.impacts = object()          # h5py cannot write it
    with pytest.raises(TypeError):
        save_scan(broken, path)
    assert open(path, "rb").read() == before and sorted(os.listdir(tmp_path)) == ["scan.h5"]


@pytest.mark.parametrize("x,y,kw,match", [
    (("beta1", -1.0, 1.0, 0), ("beta2", 0.0, 1.0, 2), {}, "count must be >= 1"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, -2), {}, "count must be >= 1"),
    (("beta1", 1.0, -1.0, 3), ("beta2", 0.0, 1.0, 2), {}, "reversed range"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 0.0, 2), {}, "empty range"),
    (("beta1", -1.0, 1.0, 2.5), ("beta2", 0.0, 1.0, 2), {}, "whole number"),
    (("v", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {}, "unknown parameter 'v'"),
    (("beta1", -1.0, 1.0, 3), ("beta1", 0.0, 1.0, 2), {}, "same parameter"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, math.inf, 2), {}, "finite"),
    (("beta1", -1.0, 1.0), ("beta2", 0.0, 1.0, 2), {}, r"\(parameter, lo, hi, count\)"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"mode": "grid"}, "mode"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"params": {"beta1": 0.0}}, "varies"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"chunk": 0}, "chunk"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"transient": 50.0}, "transient"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"x0": [1.0]}, "components"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"method": "rk4"}, "needs a fixed step"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"method": "rk4", "dt": 0.0}, "dt"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"dt": math.nan}, "dt"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"method": "euler"}, "method"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"rtol": -1.0}, "rtol"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"rtol": math.inf}, "rtol"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"kick": -1e-3}, "kick"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"kick": math.nan}, "kick"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"timeout": 0.0}, "timeout"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"n_workers": 0}, "n_workers"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"direction": "sideways"}, "direction"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"t_end": math.inf}, "t_end"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"transient": -1.0}, "transient"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"x0": {"w": 1.0}}, "unknown state"),
    (("beta1", -1.0, 1.0, 3), ("beta2", 0.0, 1.0, 2), {"path": "out.txt"}, r"\.h5"),
])
def test_bad_input(x, y, kw, match, monkeypatch):
    """Every bad setting is an InputError before any cell runs (no cell marked failed)."""
    def no_work(*a, **k):
        raise AssertionError("a cell ran")

    monkeypatch.setattr(scan_mod, "_run_cells", no_work)
    with pytest.raises(InputError, match=match):
        scan("bautin", x, y, **dict(dict(t_end=10.0, progress=False), **kw))


def _blowup_problem():
    """A spiral with growth rate a that leaves its 'table' (NaN field) at r = 10."""
    def f(x, p):
        r2 = x[0] ** 2 + x[1] ** 2
        v = jnp.array([p["a"] * x[0] - x[1], x[0] + p["a"] * x[1]]) * (1.0 + 0.0 * p["b"])
        return jnp.where(r2 > 100.0, jnp.nan, v)
    return contin.Problem(f, x0=[0.0, 0.0], params={"a": -1.0, "b": 0.0}, name="blowup_spiral")


@pytest.mark.parametrize("mode,direction", [("cells", "up"), ("rows", "down")])
def test_failing_cells_are_marked_and_the_rest_kept(mode, direction):
    """a = 0.5: the spiral leaves the field's domain -> failed with the integrator's reason;
    a = −0.5 decays (equilibrium); a = 0 is a centre (periodic).  In rows mode the cell after a
    failure (sweeping down, the first) restarts from x0."""
    r = scan(_blowup_problem(), ("a", -0.5, 0.5, 3), ("b", 0.0, 1.0, 2), mode=mode,
             direction=direction,
             t_end=60.0, transient=20.0, x0=[0.1, 0.0], progress=False)
    assert r.complete
    for iy in range(2):
        assert r.type_code[iy, 0] == EQ and r.status[iy, 0] == "completed"
        assert r.type_code[iy, 1] == PO and r.n[iy, 1] == 1
        assert r.type_code[iy, 2] == FAILED and r.failed[iy, 2]
        assert r.status[iy, 2] == "diverged" and "diverged" in r.reason[iy, 2]
        assert np.isnan(r.period[iy, 2])


HAVE_DASK = importlib.util.find_spec("dask") is not None and \
    importlib.util.find_spec("distributed") is not None


@pytest.mark.skipif(HAVE_DASK, reason="dask.distributed is installed: the missing-dask message "
                                      "is not reachable")
def test_no_dask_message():
    with pytest.raises(InputError, match=r'pip install "dask\[distributed\]"'):
        scan("bautin", BX, BY, mode="cells", scheduler="local", **BKW)


needs_dask = pytest.mark.skipif(
    not HAVE_DASK, reason='dask.distributed is not installed in this environment '
                          '(pip install "dask[distributed]")')


@pytest.fixture(scope="module")
def dask_cluster():
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        yield cluster.scheduler_address


@needs_dask
def test_dask_local_identical(bautin_cells, tmp_path):
    """scheduler="local": chunks as dask tasks on a LocalCluster give exactly the local results
    and are written to the file like the local run."""
    path = str(tmp_path / "d.h5")
    c = scan("bautin", BX, BY, mode="cells", chunk=5, scheduler="local", n_workers=2,
             path=path, **BKW)
    assert c.equal(bautin_cells) and load_scan(path).equal(bautin_cells)


@pytest.mark.slow
@needs_dask
def test_dask_address_identical(dask_cluster):
    """A scheduler address: rows mode (a row per task, state carried within it) and an
    in-process Problem object (not loadable by name: sent to the workers) give exactly the
    local results, failed cells included."""
    ref = scan("bautin", BX, BY, mode="rows", direction="down", **BKW)
    d = scan("bautin", BX, BY, mode="rows", direction="down", scheduler=dask_cluster, **BKW)
    assert d.equal(ref)
    kw = dict(t_end=60.0, transient=20.0, x0=[0.1, 0.0], progress=False, mode="cells", chunk=2)
    grid = (("a", -0.5, 0.5, 3), ("b", 0.0, 1.0, 2))
    ref = scan(_blowup_problem(), *grid, **kw)
    d = scan(_blowup_problem(), *grid, scheduler=dask_cluster, **kw)
    assert d.failed.sum() == 2 and d.equal(ref)
    # the batched RK4 path: rows of a chunk advance together on the worker as here
    kwb = dict(BKW, method="rk4", dt=0.02)
    ref = scan("bautin", BX, BY, mode="rows", chunk=2, **kwb)
    d = scan("bautin", BX, BY, mode="rows", chunk=2, scheduler=dask_cluster, **kwb)
    assert d.equal(ref)


@needs_dask
def test_dask_unreachable_scheduler():
    """An address where nothing answers fails within the timeout, saying so."""
    t = time.perf_counter()
    with pytest.raises(InputError, match="did not answer"):
        scan("bautin", BX, BY, mode="cells", scheduler="tcp://127.0.0.1:9", timeout=2, **BKW)
    assert time.perf_counter() - t < 15


def test_bad_scheduler_address():
    with pytest.raises(InputError, match="scheduler must be"):
        scan("bautin", BX, BY, mode="cells", scheduler="nowhere", **BKW)


# -- the batched fixed-step path (method="rk4") --------------------------------------------------

RK4 = dict(method="rk4", dt=0.02)


def test_simulate_batch_equals_simulate():
    """simulate_batch (all lanes stepping together, crossing lanes re-stepped alone) gives what
    simulate(method="rk4") gives cell by cell: the same states to rounding and the same wall
    crossings, including a padded short last batch (5 cells in batches of 2) and a cell that
    diverges next to ones that do not."""
    from contin.simulate import simulate_batch

    cells = [({"mu": mu, "k": 1.5}, [0.3, 0.0]) for mu in (-0.2, 0.2, 0.6, 1.0)]
    cells.append(({"mu": 0.6, "k": 1.5}, [1e200, 1e200]))   # overflows: diverged
    batch = simulate_batch("hopf_deadband", 60.0, cells, transient=20.0, batch=2, **RK4)
    assert len(batch) == 5
    for (p, x0), tb in zip(cells, batch):
        t1 = simulate("hopf_deadband", 60.0, params=p, x0=x0, transient=20.0, **RK4)
        assert tb.status == t1.status and tb.params == t1.params
        if t1.status != "completed":
            assert t1.status == "diverged" and tb.message == t1.message
            continue
        np.testing.assert_allclose(tb.x, t1.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(tb.crossings["t"], t1.crossings["t"], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(tb.crossings["surface"], t1.crossings["surface"])
        np.testing.assert_allclose(tb.impacts["wall"].velocity, t1.impacts["wall"].velocity,
                                   rtol=1e-12, atol=1e-14)
    assert len(batch[2].impacts["wall"].t) > 0       # mu = 0.6: the cycle hits the walls
    with pytest.raises(InputError, match="RK4 only"):
        simulate_batch("hopf_deadband", 1.0, cells, method="dopri5", dt=0.1)


def test_batched_scan_matches_one_by_one():
    """A batched RK4 scan in cells mode records, per cell, the classification and impacts of a
    direct simulate + classify of that cell; in rows mode, each row is the sweep() of that row
    (state carried over with the same kick), here on the Bautin normal form where the sweep
    up keeps the origin in the bistable band, and the dead-band impacts per period."""
    from contin.classify import classify
    from contin.sweep import sweep

    kw = dict(t_end=160.0, transient=100.0, x0=[0.3, 0.0], progress=False, **RK4)
    r = scan("hopf_deadband", ("mu", -0.2, 0.6, 3), ("k", 1.0, 2.0, 2), mode="cells", chunk=4,
             **kw)
    for iy, k in enumerate(r.y_values):
        for ix, mu in enumerate(r.x_values):
            tr = simulate("hopf_deadband", 160.0, params={"mu": mu, "k": k}, x0=[0.3, 0.0],
                          transient=100.0, **RK4)
            m = classify(tr)
            assert r.type_code[iy, ix] == TYPE_CODES[m.type]
            want = m.impacts.get("wall", math.nan) if m.type != "unidentified" else math.nan
            assert r.impacts[iy, ix, 0] == want or (math.isnan(want)
                                                    and math.isnan(r.impacts[iy, ix, 0]))
            vmax = np.max(tr.impacts["wall"].velocity) if len(tr.impacts["wall"].t) else 0.0
            assert abs(r.max_impact_velocity[iy, ix, 0] - vmax) <= 1e-12
    assert r.impacts[1, 2, 0] == 2 and r.impacts[0, 0, 0] == 0
    kwb = dict(BKW, **RK4)
    rows = scan("bautin", BX, BY, mode="rows", chunk=3, **kwb)
    for iy, b2 in enumerate(rows.y_values):
        sw = sweep("bautin", "beta1", rows.x_values, kwb["t_end"], transient=kwb["transient"],
                   x0=kwb["x0"], params={"beta2": b2}, **RK4)
        assert [TYPE_CODES[m.type] for m in sw.motions] == list(rows.type_code[iy])
        for ix, b1 in enumerate(rows.x_values):
            want = _expected_bautin(b1, b2)
            got = TYPE_NAMES_[rows.type_code[iy, ix]]
            assert got == ("equilibrium" if want == "bistable" else want)


TYPE_NAMES_ = {v: k for k, v in TYPE_CODES.items()}
