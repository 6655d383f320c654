"""Two-parameter scans by brute-force simulation (``contin scan``, docs/simulation.md).

A grid over two parameters ``x`` (columns) and ``y`` (rows); every cell is simulated with
:func:`contin.simulate.simulate` and classified with :func:`contin.classify.classify`, and its
motion type, period count, impacts per ``n`` periods and largest impact velocity per switching
surface are recorded.

* ``mode="rows"`` (the seed's way): each row (one value of ``y``) is a speed sweep in ``x`` with
  the final state carried over to the next value (:func:`contin.sweep.sweep`'s rule: a tiny
  kick, a restart from ``x0`` after a failed cell).  A row is sequential by nature, so a chunk is
  a set of whole rows.
* ``mode="cells"``: every cell starts from the same ``x0``; a chunk is a set of cells.

Chunks run one after the other on this machine, or as ``dask.distributed`` tasks when a
scheduler is given (``"local"`` starts a ``LocalCluster``; ``"tcp://host:port"`` connects to one).
The cells of a chunk are computed by the same code either way, so the results are identical.

With ``path = NAME.h5`` the scan is written while it runs to ``NAME.partial.h5`` after every
chunk (atomically, :func:`contin.io.atomic_h5`: never half a file), and becomes ``NAME.h5`` when
every cell is done.  The file holds the scan's definition and a done-mask; running the same scan
with the same ``path`` again resumes from ``NAME.partial.h5``: finished cells are read back,
never recomputed.  A partial file of a different scan is refused, naming the first field that
differs; a finished ``NAME.h5`` of the same scan is returned as it is, one of a different scan
is replaced when (and only when) the new scan completes.  Between chunks (and between columns
of a rows-mode chunk) the scan polls :func:`contin.interrupt.stop_requested` (SIGINT/SIGTERM
under the CLI): on a request it stops, keeps the partial file and returns with
``interrupted = True``.

Batching: with fixed-step RK4 (``method="rk4"``, the seed's method) the cells of a chunk — or,
in rows mode, its rows, advancing together column by column — are integrated as one batch by
:func:`contin.simulate.simulate_batch` (:func:`contin.integrate.trajectory_batched`: all lanes
step together; lanes whose step crosses a surface are re-stepped exactly as they would be alone,
so a batched cell equals the cell run alone to rounding).  ``chunk`` is the batch width; a short
last chunk is padded, not recompiled.  Adaptive DOPRI5 cells run one by one through the one
compiled integrator (a ``while_loop`` under ``vmap`` runs every lane as long as the slowest and
selects whole output buffers each step: measured 12x slower); dask workers are their parallel
path.  ``benchmarks/bench_scan.py`` measures both.

The scan's result is :class:`contin.scan_result.ScanResult`; its file (the schema, reading it
back checked, the checks before a resume) is :mod:`contin.scan_files`.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import sys
from typing import Callable, Mapping

import numpy as np

from . import interrupt
from .classify import classify
from .errors import InputError
from .io import RunOutput, check_output
from .problem import Problem, load_problem
from .scan_files import check_source, definition_mismatch, load_scan, save_scan
from .scan_result import TYPE_CODES, ScanResult, empty_result
from .simulate import simulate, simulate_batch
from .simulation_inputs import check_kick, check_settings, check_times, initial_state, positive
from .trajectory_files import problem_identity

#: a cell whose run ended with one of these statuses is marked failed
FAILED_STATUSES = ("diverged", "max_steps", "error")


# -- input checks ------------------------------------------------------------------------------

def _axis(problem: Problem, spec, which: str):
    if not (isinstance(spec, (tuple, list)) and len(spec) == 4):
        raise InputError(f"scan: {which} must be (parameter, lo, hi, count), got {spec!r}")
    name, lo, hi, count = spec
    problem.check_param(str(name))
    try:
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        raise InputError(f"scan: {which} = {spec!r}: lo and hi must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"scan: {which} = {spec!r}: lo and hi must be finite")
    if isinstance(count, bool) or not float(count).is_integer():
        raise InputError(f"scan: {which} = {spec!r}: count must be a whole number")
    count = int(count)
    if count < 1:
        raise InputError(f"scan: {which} = {spec!r}: count must be >= 1, got {count}")
    if hi < lo:
        raise InputError(f"scan: {which} = {spec!r}: reversed range (lo {lo:g} > hi {hi:g}); "
                         "give lo < hi (rows mode sweeps down with direction='down')")
    if count > 1 and hi == lo:
        raise InputError(f"scan: {which} = {spec!r}: empty range lo = hi for {count} values")
    problem.check_value(str(name), lo)
    problem.check_value(str(name), hi)
    return [str(name), lo, hi, count], np.linspace(lo, hi, count)


def _resolve(problem, x, y, t_end, transient, mode, direction, x0, params, simulate_kw,
             classify_kw, kick):
    xa, xv = _axis(problem, x, "x")
    ya, yv = _axis(problem, y, "y")
    if xa[0] == ya[0]:
        raise InputError(f"scan: x and y are the same parameter {xa[0]!r}")
    if mode not in ("rows", "cells"):
        raise InputError(f"scan: mode must be 'rows' or 'cells', got {mode!r}")
    if direction not in ("up", "down"):
        raise InputError(f"scan: direction must be 'up' or 'down', got {direction!r}")
    params = dict(params or {})
    for k in (xa[0], ya[0]):
        if k in params:
            raise InputError(f"scan: params sets {k!r}, which the scan varies")
    base = problem.with_params(**params) if params else problem
    t_end, transient = check_times(t_end, transient, "scan: ")
    allowed = set(inspect.signature(simulate).parameters) - {"problem", "t_end", "params", "x0",
                                                             "transient"}
    bad = sorted(set(simulate_kw or {}) - allowed)
    if bad:
        raise InputError(f"scan: unknown simulate option(s) {', '.join(bad)}; the options are: "
                         f"{', '.join(sorted(allowed))}")
    settings = {k: v for k, v in (simulate_kw or {}).items() if k != "section"}
    check_settings(**settings, who="scan: ")
    kick = check_kick(kick, "scan: ")
    x0v = initial_state(base, x0)
    definition = {
        "problem": problem.name, "params": {k: float(v) for k, v in base.params.items()
                                            if k not in (xa[0], ya[0])},
        "x": xa, "y": ya, "mode": mode, "direction": direction if mode == "rows" else "up",
        "t_end": t_end, "transient": transient, "x0": [float(v) for v in x0v],
        "simulate": _jsonable(simulate_kw, "simulate options"),
        "classify": _jsonable(classify_kw, "classify options"), "kick": float(kick)}
    return definition, xv, yv


def _jsonable(d, what):
    d = dict(d or {})
    try:
        return json.loads(json.dumps(d))
    except (TypeError, ValueError):
        raise InputError(f"scan: {what} must be plain numbers and strings, got {d!r}") from None


# -- the work ----------------------------------------------------------------------------------

def _record(traj, definition):
    """The scan record of one simulated cell; returns (record, final state or None)."""
    surfaces = traj.problem.surface_names
    try:
        if traj.status in FAILED_STATUSES:
            return _failed(traj.status, traj.message, surfaces), None
        m = classify(traj, **definition["classify"])
    except KeyboardInterrupt:
        raise
    except Exception as e:  # noqa: BLE001  (a failing cell is recorded, the scan goes on)
        return _failed("error", f"{type(e).__name__}: {e}", surfaces), None
    vel = [float(np.max(traj.impacts[s].velocity)) if len(traj.impacts[s].velocity) else 0.0
           for s in surfaces]
    if m.type == "unidentified" and m.hint == "failed":
        return _failed("error", m.data.get("message", "classification failed"), surfaces), None
    imp = [float(m.impacts[s]) if (m.type != "unidentified" and s in m.impacts) else math.nan
           for s in surfaces]
    rec = {"type_code": TYPE_CODES[m.type], "n": int(m.n or 0),
           "period": math.nan if m.period is None else float(m.period), "impacts": imp,
           "max_impact_velocity": vel,
           "label": "" if m.label is None else json.dumps(m.label, sort_keys=True),
           "hint": m.hint or "", "status": traj.status,
           "reason": "" if traj.status == "completed" else traj.message}
    return rec, np.asarray(traj.x_end, float)


def _run_cells(problem, definition, items, batch):
    """Simulate and classify cells ``[(params, x0), ...]``: with fixed-step RK4 as one batch
    (:func:`contin.simulate.simulate_batch`, ``batch`` lanes), else one by one.  Returns
    ``[(record, final state or None), ...]``; a cell that raises is recorded as failed."""
    surfaces = problem.surface_names
    opts = definition["simulate"]
    if opts.get("method") == "rk4":
        try:
            trajs = simulate_batch(problem, definition["t_end"], items,
                                   transient=definition["transient"], batch=batch, **opts)
        except KeyboardInterrupt:
            raise
        except Exception as e:  # noqa: BLE001
            if len(items) == 1:
                return [(_failed("error", f"{type(e).__name__}: {e}", surfaces), None)]
            # find the cell that fails: one by one (the others still get their result)
            return [r for it in items for r in _run_cells(problem, definition, [it], batch)]
        return [_record(t, definition) for t in trajs]
    out = []
    for p, x0 in items:
        try:
            traj = simulate(problem, definition["t_end"], params=p, x0=x0,
                            transient=definition["transient"], **opts)
        except KeyboardInterrupt:
            raise
        except Exception as e:  # noqa: BLE001
            out.append((_failed("error", f"{type(e).__name__}: {e}", surfaces), None))
            continue
        out.append(_record(traj, definition))
    return out


def _failed(status, reason, surfaces):
    k = len(surfaces)
    return {"type_code": TYPE_CODES["failed"], "n": 0, "period": math.nan,
            "impacts": [math.nan] * k, "max_impact_velocity": [math.nan] * k, "label": "",
            "hint": "", "status": status, "reason": reason}


def run_chunk(problem, definition: dict, cells: list, batch: int | None = None,
              on_column: Callable | None = None, stop: Callable | None = None) -> list:
    """Compute the cells ``[(iy, ix), ...]`` of one chunk; returns ``[(iy, ix, record), ...]``.

    In rows mode ``cells`` are whole rows, in sweep order (the state is carried along a row);
    the rows advance together, one column at a time, as one batch.  With fixed-step RK4 the
    cells (cells mode) or rows (rows mode) of the chunk are integrated as one batch of
    ``batch`` lanes (default: the chunk's size; give the full chunk size so a short last chunk
    is padded rather than recompiled).  This is the dask task; it is also what the local run
    calls.  ``on_column(cells_done)``: called in rows mode after each column (progress).
    ``stop()``: polled between cells (cells mode, one by one) or columns (rows mode); when it
    returns True the chunk ends early with the cells finished so far — none in rows mode,
    whose rows are recomputed whole on resume (the state carried along a row is not kept)."""
    problem = load_problem(problem)
    xa, ya = definition["x"], definition["y"]
    xv, yv = np.linspace(*xa[1:3], xa[3]), np.linspace(*ya[1:3], ya[3])
    x0 = np.asarray(definition["x0"], float)

    def params(iy, ix):
        p = dict(definition["params"])
        p[xa[0]], p[ya[0]] = float(xv[ix]), float(yv[iy])
        return p

    if definition["mode"] != "rows":
        items = [(params(iy, ix), x0) for iy, ix in cells]
        if stop is None or definition["simulate"].get("method") == "rk4":
            res = _run_cells(problem, definition, items, batch)   # one batch: no place to poll
        else:
            res = []
            for it in items:
                if stop():
                    break
                res += _run_cells(problem, definition, [it], batch)
        return [(int(iy), int(ix), r) for (iy, ix), (r, _) in zip(cells, res)]
    rows = list(dict.fromkeys(iy for iy, _ in cells))
    order = [ix for iy, ix in cells if iy == rows[0]]
    if any([ix for jy, ix in cells if jy == iy] != order for iy in rows):
        raise ValueError("run_chunk: rows mode needs whole rows in one column order")
    state = {iy: None for iy in rows}
    out = []
    for ix in order:
        res = _run_cells(problem, definition, [(params(iy, ix), x0 if state[iy] is None
                                                else state[iy]) for iy in rows], batch)
        for iy, (rec, xe) in zip(rows, res):
            if xe is None:
                state[iy] = None   # restart from x0 after a failed cell
            else:
                xe = xe.copy()
                xe[0] += definition["kick"] * max(1.0, float(np.max(np.abs(xe))))
                state[iy] = xe
            out.append((int(iy), int(ix), rec))
        if on_column is not None:
            on_column(len(out))
        if stop is not None and len(out) < len(cells) and stop():
            return []
    return out


def _store(res: ScanResult, records):
    for iy, ix, r in records:
        res.type_code[iy, ix] = r["type_code"]
        res.n[iy, ix] = r["n"]
        res.period[iy, ix] = r["period"]
        res.impacts[iy, ix] = r["impacts"]
        res.max_impact_velocity[iy, ix] = r["max_impact_velocity"]
        for k in ("label", "hint", "status", "reason"):
            getattr(res, k)[iy, ix] = r[k]
        res.done[iy, ix] = True


def _chunks(definition, done, chunk):
    ny, nx = done.shape
    if definition["mode"] == "rows":
        order = range(nx) if definition["direction"] == "up" else range(nx - 1, -1, -1)
        rows = [iy for iy in range(ny) if not done[iy].all()]
        return [[(iy, ix) for iy in rows[i:i + chunk] for ix in order]
                for i in range(0, len(rows), chunk)]
    todo = [(iy, ix) for iy in range(ny) for ix in range(nx) if not done[iy, ix]]
    return [todo[i:i + chunk] for i in range(0, len(todo), chunk)]


# -- dask --------------------------------------------------------------------------------------

def _client(scheduler, timeout: float, n_workers):
    if not (scheduler == "local" or (isinstance(scheduler, str) and "://" in scheduler)):
        raise InputError(f"scan: scheduler must be None, 'local' or an address like "
                         f"'tcp://host:8786', got {scheduler!r}")
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError('scan: scheduler= needs dask.distributed; install it with '
                         'pip install "dask[distributed]"') from None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=n_workers or min(4, os.cpu_count() or 1),
                               threads_per_worker=1, processes=True, dashboard_address=None)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout=timeout), None
    except Exception as e:  # noqa: BLE001  (OSError, TimeoutError, ...)
        raise InputError(f"scan: the dask scheduler at {scheduler} did not answer within "
                         f"{timeout:g} s ({type(e).__name__}: {e}); check the address and that "
                         "the scheduler is running, or use scheduler='local' or None") from None


def _portable(problem: Problem):
    """What to send to a worker: the problem's spec when it was loaded by name or file, else a
    copy without its compiled functions (they are rebuilt there)."""
    if problem.source:
        return problem.source
    new = object.__new__(Problem)
    new.__dict__.update(problem.__dict__)
    new._cache = {}
    return new


# -- scan --------------------------------------------------------------------------------------

def scan(problem, x=("v", 0.0, 1.0, 2), y=("mu", 0.0, 1.0, 2), *, t_end: float,
         transient: float = 0.0, mode: str = "rows", direction: str = "up", x0=None,
         params: Mapping[str, float] | None = None, path: str | None = None,
         chunk: int | None = None, scheduler: str | None = None, progress: bool = True,
         kick: float = 1e-6, classify_kw: Mapping | None = None, timeout: float = 5.0,
         n_workers: int | None = None, callback: Callable | None = None,
         trust_changed_problem: bool = False, **simulate_kw) -> ScanResult:
    """Scan the grid ``x × y`` (each ``(parameter, lo, hi, count)``, ``lo < hi``, values
    ``linspace(lo, hi, count)``) by simulation; see the module docstring.

    ``t_end``, ``transient``: per cell (time units); ``mode``: ``"rows"`` (each row a sweep in
    ``x``, ``direction`` ``"up"`` or ``"down"``, the state carried over) or ``"cells"`` (each
    cell from ``x0``); ``x0``: initial state (default the problem's); ``params``: overrides of
    the other parameters; ``path``: the HDF5 file ``NAME.h5`` (``NAME.partial.h5`` while
    unfinished: written after every chunk, resumed if it exists);
    ``chunk``: cells (cells mode, default 32) or rows (rows mode, default 8 with RK4, else 1)
    per chunk — with ``method="rk4"`` also the batch width;
    ``scheduler``: ``None`` (this process), ``"local"`` (a dask ``LocalCluster`` of
    ``n_workers``) or a dask scheduler address (``timeout`` seconds to answer); ``progress``:
    a line per chunk with an ETA on stderr; ``classify_kw``: options of ``classify``;
    ``callback(result, chunk_index)``: called after each chunk is stored (and saved);
    ``simulate_kw``: options of ``simulate`` (``method``, ``dt``, ``rtol``, ...);
    ``trust_changed_problem``: resume a partial scan although the problem's source has changed
    since (its SHA-256 differs from the recorded one; refused otherwise).
    Raises :class:`InputError` on bad input (every setting is checked before any cell runs);
    failing cells are marked failed, not raised.

    Files and interruptions: with ``path = NAME.h5`` the work goes to ``NAME.partial.h5`` after
    every chunk and to ``NAME.h5`` once every cell is done (the partial file is then removed);
    see the module docstring for resuming.  A stop request
    (:func:`contin.interrupt.stop_requested`, polled between chunks, between columns of a
    rows-mode chunk and between the cells of an adaptive cells-mode chunk) ends the scan with
    ``interrupted = True`` and ``path`` the partial file; an exception (``KeyboardInterrupt``
    in the Python API) inside a chunk loses that chunk's cells, never a saved one — pick
    ``chunk`` to bound that loss.

    Notes: ``scheduler="local"``
    starts worker processes by ``spawn``: a script that calls it must guard its entry point
    with ``if __name__ == "__main__":``.  Tasks send the problem by name (or file) when it was
    loaded that way, else the ``Problem`` object itself (its functions must be picklable by
    cloudpickle)."""
    problem = load_problem(problem)
    if path is not None:
        path = check_output(path, (".h5",), option="scan: path", what="scan")
    definition, xv, yv = _resolve(problem, x, y, t_end, transient, mode, direction, x0, params,
                                  simulate_kw, classify_kw, kick)
    batched = definition["simulate"].get("method") == "rk4"
    if chunk is None:
        chunk = (8 if batched else 1) if mode == "rows" else 32
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise InputError(f"scan: chunk must be a whole number >= 1, got {chunk!r}")
    timeout = positive(timeout, "timeout (seconds a scheduler has to answer)", "scan: ")
    if n_workers is not None and (isinstance(n_workers, bool) or not isinstance(
            n_workers, (int, np.integer)) or n_workers < 1):
        raise InputError(f"scan: n_workers must be a whole number >= 1, got {n_workers!r}")
    batch = int(chunk)
    surfaces = list(problem.surface_names)
    # the caller (the CLI) holds the output's lock; a partial file here is always resumed
    out = None if path is None else RunOutput(path, lock=False, resuming=True)
    partial = None if out is None else out.partial
    res, replaces = None, None
    if partial is not None and os.path.exists(partial):
        old = load_scan(partial)
        why = definition_mismatch(old.definition, definition)
        if why:
            raise InputError(f"scan: {partial} holds an interrupted run of a different scan "
                             f"({why}); resume that one with its own command, or remove the "
                             "file to start this one")
        check_source(old, problem, partial, trust_changed_problem)
        res = old
    elif path is not None and os.path.exists(path):
        old = load_scan(path)
        why = definition_mismatch(old.definition, definition)
        if why:
            replaces = why
        else:
            check_source(old, problem, path, trust_changed_problem)
            res = old           # finished: nothing to do (an unfinished one of format 1: resumed)
    if res is None:
        res = empty_result(definition, xv, yv, surfaces)
    res.impact_surfaces = list(problem.impact_surface_names)
    res.units = dict(problem.units)
    res.problem_identity = problem_identity(problem)
    res.path, res.interrupted = path, False
    if replaces and progress:
        print(f"scan: {path} holds a different scan ({replaces}); it is replaced when this "
              f"scan completes (until then the work is kept in {partial})", file=sys.stderr,
              flush=True)
    chunks = _chunks(definition, res.done, int(chunk))
    total = int(res.done.size)
    n_done0 = int(res.done.sum())

    from .progress import Progress

    prog = Progress(f"scan {definition['problem']}", total=total, initial=n_done0,
                    quiet=not progress)

    def report(done, where):
        """Cells done, elapsed time, ETA from this run's rate (contin.progress: a bar on a
        terminal, a line every ~10 s otherwise)."""
        prog.update(done=done, detail=where)

    def save():
        """The partial file after a chunk; the final file (the partial one removed) at the
        end."""
        if out is not None:
            out.finish(lambda p: save_scan(res, p), interrupted=not res.complete)

    def finish(i, records):
        _store(res, records)
        if records:
            save()
        if progress:
            report(int(res.done.sum()), f"chunk {i + 1}/{len(chunks)}")
        if callback is not None:
            callback(res, i)

    def stopped():
        res.interrupted = True
        if partial is not None:
            res.path = partial if os.path.exists(partial) else None
        return res

    stop = lambda: interrupt.stop_requested()
    if not chunks:
        if path is not None and os.path.exists(partial):
            save()      # every cell was done but not yet renamed (a stop at the very end)
        return res
    with prog:  # a bar on a terminal, lines every ~10 s in a log
        if scheduler is None:
            def column(i, n_in_chunk):
                # within a long rows-mode chunk (contin.progress decides when a line is due)
                if progress:
                    report(int(res.done.sum()) + n_in_chunk, f"in chunk {i + 1}/{len(chunks)}")

            for i, cells in enumerate(chunks):
                if stop():
                    return stopped()
                finish(i, run_chunk(problem, definition, cells, batch,
                                    on_column=lambda n, i=i: column(i, n), stop=stop))
            return stopped() if not res.complete and stop() else res

        client, cluster = _client(scheduler, timeout, n_workers)
        try:
            from dask.distributed import as_completed

            spec = _portable(problem)
            if isinstance(spec, Problem):
                # sent once per worker, so its compiled integrator is built once there, not per task
                spec = client.scatter(spec, broadcast=True)
            futs = {client.submit(run_chunk, spec, definition, cells, batch, pure=False): i
                    for i, cells in enumerate(chunks)}
            for fut in as_completed(list(futs)):
                finish(futs[fut], fut.result())
                if stop() and not res.complete:
                    client.cancel(list(futs))
                    return stopped()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return res
