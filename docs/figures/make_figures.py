"""One figure of each kind `contin plot` draws, regenerated into docs/figures/ (about two
minutes on two cores):

* ``plot_equilibria.png`` — the seed wheelset's equilibria in v (the Hopf point H1);
* ``plot_cycles.png`` — its hunting cycles from H1 to the fold LPC1 over the equilibria;
* ``plot_curves.png`` — the Hopf curve and the LPC curve across kx, with H1 and LPC1;
* ``plot_phase.png`` — orbits of the cycle branch in (y, dy);
* ``plot_multipliers.png`` — the Floquet multipliers at LPC1 on the unit circle;
* ``plot_scan_overlay.png`` — a small (mu, eta) scan of ``hopf_deadband`` with its Hopf curve
  (mu = 0), a Hopf point H1 and the grazing points GR1 of three cycle branches (at mu = eta²,
  on the boundary of the impacting cycles) drawn on the maps;
* ``plot_sweep.png`` — a wheelset speed sweep both ways over the equilibria and cycles.

The branches are computed with the Python API; each figure is drawn by the ``contin plot``
command printed above it.  Run: ``python docs/figures/make_figures.py [--out DIR] [--work DIR]``
(``--work``: where the .h5 files go and are kept; default a temporary folder).
"""

import argparse
import os
import shlex
import tempfile
import time


def contin_cli(*args) -> None:
    """Run ``contin ARGS`` in this process (one JAX start for all figures); fail loudly."""
    from contin.cli import main

    print("$ contin " + " ".join(shlex.quote(str(a)) for a in args), flush=True)
    try:
        main([str(a) for a in args])
    except SystemExit as e:
        if e.code not in (0, None):
            raise RuntimeError(f"contin {' '.join(map(str, args))} exited {e.code}") from None


def branches(work: str) -> dict:
    """The branch, scan and sweep files the figures draw (computed once, reused if present)."""
    import contin
    from contin.scan import scan
    from contin.sweep import coexistence, save_sweeps, sweep

    f = {k: os.path.join(work, v) for k, v in dict(
        eq="eq.h5", po="po.h5", hc="hc.h5", lc="lc.h5", scan="deadband_scan.h5",
        sweep="sweep.h5").items()}
    t = time.perf_counter()

    def done(what):
        print(f"  {what}: {time.perf_counter() - t:.0f} s", flush=True)

    if not os.path.exists(f["po"]):
        eq = contin.equilibria("aki_wheelset", "v", stop=400.0)
        eq.save(f["eq"])
        po = contin.cycles(eq.special("H", 1), 200.0, store_orbits=8)
        po.save(f["po"])
        done("wheelset equilibria and cycles")
    eq, po = contin.load(f["eq"]), contin.load(f["po"])
    if not os.path.exists(f["lc"]):
        h = eq.point("H1")
        h.resolved_problem()
        contin.hopf_curve(h, "kx", stop=1e6).save(f["hc"])
        lpc = po.point("LPC1")
        lpc.resolved_problem()
        contin.lpc_curve(lpc, "kx", stop=5e6).save(f["lc"])
        done("Hopf and LPC curves across kx")
    # hopf_deadband: H at mu = 0 for every eta; the cycle of radius sqrt(mu) grazes the walls
    # |x| = eta at mu = eta² (GR)
    f["deadband"] = []
    for eta in (0.3, 0.5, 0.7):
        eqf, pof = (os.path.join(work, f"deadband_{k}_eta{eta:.1f}.h5") for k in ("eq", "po"))
        if not os.path.exists(pof):
            prob = contin.load_problem("hopf_deadband").with_params(eta=eta)
            deq = contin.equilibria(prob, "mu", stop=0.7)
            deq.save(eqf)
            contin.cycles(deq.special("H", 1), min(eta ** 2 + 0.05, 0.7),
                          settings=contin.Settings(ds_max=0.1)).save(pof)
        f["deadband"].append(pof)
    f["deadband_eq"] = os.path.join(work, "deadband_eq_eta0.5.h5")  # its H1 at (0, 0.5)
    f["deadband_hc"] = os.path.join(work, "deadband_hc.h5")
    if not os.path.exists(f["deadband_hc"]):  # across the whole scan: from eta = 0.2
        prob = contin.load_problem("hopf_deadband").with_params(eta=0.2)
        h = contin.equilibria(prob, "mu", stop=0.7).special("H", 1)
        contin.hopf_curve(h, "eta", stop=0.85).save(f["deadband_hc"])
        done("hopf_deadband branches")
    if not os.path.exists(f["scan"]):
        scan("hopf_deadband", x=("mu", -0.2, 0.7, 10), y=("eta", 0.25, 0.75, 6), t_end=160.0,
             transient=100.0, mode="cells", x0=[0.3, 0.0], method="rk4", dt=0.02,
             path=f["scan"], progress=False)
        done("hopf_deadband scan (60 cells)")
    if not os.path.exists(f["sweep"]):
        import numpy as np

        prob = contin.load_problem("aki_wheelset")
        values = np.linspace(200.0, 400.0, 21)
        kw = dict(t_end=4.0, transient=3.0, x0={"y": 1e-3})
        up = sweep(prob, "v", values, **kw)
        kw["x0"] = up.x_end  # back down from where the sweep up ended, as contin sweep --both
        down = sweep(prob, "v", values[::-1], **kw)
        save_sweeps(f["sweep"], prob, {"up": up, "down": down},
                    coexistence(up, down))
        done("wheelset sweep both ways")
    return f


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=here)
    ap.add_argument("--work", default=None)
    a = ap.parse_args()
    t0 = time.perf_counter()
    try:  # JAX's persistent compilation cache, as the contin command uses: a rerun is faster
        from contin.cli.common import _enable_cache

        _enable_cache()
    except ImportError:
        pass
    work = a.work or tempfile.mkdtemp(prefix="contin_figures_")
    os.makedirs(work, exist_ok=True)
    f = branches(work)
    out = lambda name: os.path.join(a.out, name)  # noqa: E731
    contin_cli("plot", f["eq"], "-o", out("plot_equilibria.png"))
    contin_cli("plot", f["eq"], f["po"], "-o", out("plot_cycles.png"))
    contin_cli("plot", f["hc"], f["lc"], f["eq"], f["po"], "-o", out("plot_curves.png"))
    contin_cli("plot", f["po"], "--phase", "y,dy", "--at", "230,300,330,400", "-o",
               out("plot_phase.png"))
    contin_cli("plot", f["po"], "--multipliers", "LPC1", "-o", out("plot_multipliers.png"))
    contin_cli("plot", f["scan"], f["deadband_hc"], f["deadband_eq"], *f["deadband"], "-o",
               out("plot_scan_overlay.png"))
    contin_cli("plot", f["sweep"], f["eq"], f["po"], "--state", "y", "-o",
               out("plot_sweep.png"))
    print(f"done in {time.perf_counter() - t0:.0f} s; branch files in {work}")


if __name__ == "__main__":
    main()
