"""contin.simulate progress hooks: ``simulate(on_progress=...)`` and stopping on request between
its chunks.  The reference of every run with a hook is the same run without one."""

import math

import numpy as np
import pytest

import contin.interrupt
from contin.classify import classify
from contin.simulate import RK4_CHUNK, simulate
from contin.sweep import sweep

#: (problem, t_end, settings): a smooth problem and one with switching surfaces (walls |x| = eta)
CASES = [
    ("lorenz", 12.0, dict(params={"r": 28.0}, x0=[1.0, 1.0, 20.0], transient=4.0)),
    ("hopf_deadband", 40.0, dict(params={"mu": 0.4}, x0=[0.3, 0.0], transient=10.0)),
]
METHODS = [{"method": "dopri5"}, {"method": "rk4", "dt": 0.005}]


def _same(a, b):
    """Final state, section and impact times equal to 1e-12 relative (``a``: the reference)."""
    assert a.status == b.status == "completed"
    np.testing.assert_allclose(b.x_end, a.x_end, rtol=1e-12, atol=0)
    np.testing.assert_allclose(b.x, a.x, rtol=1e-12, atol=0)
    assert len(a.section_times) == len(b.section_times) > 0
    np.testing.assert_allclose(b.section_times, a.section_times, rtol=1e-12, atol=0)
    for k, imp in a.impacts.items():
        assert len(imp.t) == len(b.impacts[k].t)
        np.testing.assert_allclose(b.impacts[k].t, imp.t, rtol=1e-12, atol=0)


@pytest.mark.parametrize("meth", METHODS, ids=lambda m: m["method"])
@pytest.mark.parametrize("name,t_end,kw", CASES, ids=[c[0] for c in CASES])
def test_progress_hook_keeps_the_trajectory(name, t_end, kw, meth):
    """With on_progress the run is the one without it (final state, samples, section and
    impact times); the hook sees increasing times ending at t_end: after each RK4 chunk of
    RK4_CHUNK steps; for DOPRI5 every 256 accepted steps from inside the compiled loop, after
    the transient and at the end."""
    ref = simulate(name, t_end, **kw, **meth)
    calls = []
    got = simulate(name, t_end, **kw, **meth, on_progress=lambda t, T: calls.append((t, T)))
    _same(ref, got)
    if name == "hopf_deadband":
        assert len(ref.impacts["wall"].t) > 0
    ts = [t for t, _ in calls]
    assert all(T == t_end for _, T in calls) and ts[-1] == t_end
    assert np.all(np.diff(ts) > 0)
    if meth["method"] == "rk4":
        n_steps = math.ceil(t_end / meth["dt"] - 1e-9)
        assert len(calls) == math.ceil(n_steps / RK4_CHUNK)
        h = t_end / n_steps
        np.testing.assert_allclose(ts[:-1], h * RK4_CHUNK * np.arange(1, len(ts)), rtol=1e-14)
    else:
        assert kw["transient"] in ts and len(ts) >= 2


def _stop_after(monkeypatch, k, calls):
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: len(calls) >= k)


def test_rk4_stops_on_request_keeping_the_trajectory(monkeypatch):
    """A stop request after chunk 40: status "interrupted" at t = 40·RK4_CHUNK·h, the final
    state that of a run to that time, the samples and impacts up to there those of the full
    run, NaN past it; classified on what it kept (period 1, two wall impacts per period)."""
    kw = dict(params={"mu": 0.4}, x0=[0.3, 0.0], transient=40.0, method="rk4", dt=0.005)
    ref = simulate("hopf_deadband", 130.0, **kw)
    h = ref.stats["step"]
    t_stop = 40 * RK4_CHUNK * h
    upto = simulate("hopf_deadband", t_stop, **kw)
    calls = []
    _stop_after(monkeypatch, 40, calls)
    got = simulate("hopf_deadband", 130.0, **kw, on_progress=lambda t, T: calls.append(t))
    assert got.status == "interrupted" and not got.ok and "interrupted" in got.message
    assert got.t_reached == pytest.approx(t_stop, rel=1e-14) and len(calls) == 40
    np.testing.assert_allclose(got.x_end, upto.x_end, rtol=1e-12, atol=0)
    kept = got.t <= t_stop
    np.testing.assert_allclose(got.x[kept], ref.x[kept], rtol=1e-12, atol=1e-15)
    assert np.all(np.isnan(got.x[~kept])) and kept.sum() > 1000
    imp, imp_ref = got.impacts["wall"], ref.impacts["wall"]
    n = int(np.sum(imp_ref.t < t_stop))
    assert len(imp.t) == n > 0
    np.testing.assert_allclose(imp.t, imp_ref.t[:n], rtol=1e-12)
    m = classify(got)
    assert m.type == "periodic" and m.n == 1 and m.impacts == {"wall": 2}


def test_dopri5_stops_after_the_transient(monkeypatch):
    """DOPRI5 polls once, after the transient: stopped there, the run keeps the state at
    t = transient (that of a run to t_end = transient) and records nothing."""
    name, t_end, kw = CASES[1]
    upto = simulate(name, kw["transient"], params=kw["params"], x0=kw["x0"])
    calls = []
    _stop_after(monkeypatch, 1, calls)
    got = simulate(name, t_end, **kw, on_progress=lambda t, T: calls.append(t))
    assert got.status == "interrupted" and got.t_reached == kw["transient"]
    np.testing.assert_allclose(got.x_end, upto.x_end, rtol=1e-12, atol=0)
    assert np.all(np.isnan(got.x)) and len(got.section_times) == 0
    assert classify(got).hint == "failed"


def test_no_hook_no_polling(monkeypatch):
    """Without on_progress a run never polls (it stays one compiled call per phase): a pending
    stop request does not cut it."""
    monkeypatch.setattr(contin.interrupt, "stop_requested", lambda: True)
    for meth in METHODS:
        assert simulate(*CASES[1][:2], **CASES[1][2], **meth).status == "completed"


def test_sweep_value_interrupted_by_its_simulate(monkeypatch):
    """An on_progress passed through sweep reaches each simulate: a stop request inside the
    second value keeps that value (status "interrupted") and ends the sweep; on_value saw each
    value."""
    calls, seen = [], []
    per_value = math.ceil(40.0 / 0.005 / RK4_CHUNK)        # progress calls of a whole value
    _stop_after(monkeypatch, per_value + 3, calls)          # the third chunk of the second
    sw = sweep("hopf_deadband", "mu", [0.4, 0.5, 0.6], 40.0, transient=10.0, x0=[0.3, 0.0],
               method="rk4", dt=0.005, on_progress=lambda t, T: calls.append(t),
               on_value=lambda i, v, m: seen.append((i, v, m.type)))
    assert sw.interrupted and sw.status == ["completed", "interrupted"]
    assert [s[:2] for s in seen] == [(0, 0.4), (1, 0.5)]
    assert list(sw.values) == [0.4, 0.5] and len(sw.motions) == 2
