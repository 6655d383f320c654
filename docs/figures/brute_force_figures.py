"""The figures of docs/brute-force-bogie.md: the seed's Figures 4, 5, 7, 8 and 14 redone with
contin on a coarse grid.

Inputs (made by the commands in the page; paths as arguments):

* a (v, mu) scan file of ``contin scan wang_bogie ...`` (Figures 4 and 7);
* optionally the equilibrium and cycle branch files at mu = 0.12 (``contin analyze``), overlaid
  on the Figure 8 sweep.

The speed sweeps (Figures 5, 8, 14) are run here: v from 170 down to 70 m/s at each mu, RK4 with
the scan's step and times, from the seed's initial state.

Run: ``python docs/figures/brute_force_figures.py SCAN.h5 [EQ.h5 PO.h5] [--out docs/figures]``.
"""

import argparse
import os
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scan")
    ap.add_argument("branches", nargs="*")
    ap.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)))
    ap.add_argument("--sweep-dir", default=None, help="where the sweep files go (default: "
                    "next to the scan file); existing ones are reused")
    ap.add_argument("--count", type=int, default=51)
    a = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from contin.branch import load
    from contin.plot_scan import draw_impacts, plot_scan, plot_sweep
    from contin.problem import load_problem
    from contin.scan_files import load_scan
    from contin.sweep import load_sweeps, save_sweeps, sweep

    res = load_scan(a.scan)
    plot_scan(res, os.path.join(a.out, "bogie_scan_patterns.png"), maps="patterns",
              title="wang_bogie: motion patterns in the (v, mu) plane (cf. seed Fig. 4)")
    plot_scan(res, os.path.join(a.out, "bogie_scan_impacts.png"), maps="impacts",
              title="wang_bogie: largest flange impact velocity, m/s (cf. seed Fig. 7)")

    d = res.definition
    prob = load_problem("wang_bogie")
    sdir = a.sweep_dir or os.path.dirname(os.path.abspath(a.scan))
    values = np.linspace(170.0, 70.0, a.count)
    sweeps = {}
    for mu in (0.10, 0.12, 0.14, 0.18):
        path = os.path.join(sdir, f"bogie_sweep_mu{mu:.2f}.h5")
        if not os.path.exists(path):
            t = time.perf_counter()
            down = sweep(prob, "v", values, d["t_end"], transient=d["transient"],
                         x0={"y_w1": 0.009, "dy_w1": 0.04}, params={"mu": mu},
                         method="rk4", dt=d["simulate"]["dt"])
            save_sweeps(path, prob.with_params(mu=mu), {"down": down})
            print(f"sweep mu = {mu}: {time.perf_counter() - t:.0f} s")
        sweeps[mu] = load_sweeps(path)

    # Figure 5: impact velocities of wheelset 1 against v, one panel per mu
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    for ax, (mu, data) in zip(axes.ravel(), sweeps.items()):
        draw_impacts(ax, data["runs"]["down"], "flange_1", grow=0.5)
        ax.set_title(f"mu = {mu:.2f}")
        ax.set_ylabel("impact velocity, m/s")
    for ax in axes[-1]:
        ax.set_xlabel("v, m/s")
    fig.suptitle("wang_bogie wheelset 1: flange impact velocities, v decreasing\n(blue: the "
                 "y_w1 > 0 flange, red: y_w1 < 0; cf. seed Fig. 5)")
    fig.savefig(os.path.join(a.out, "bogie_sweep_impacts_w1.png"), dpi=130)
    plt.close(fig)

    # Figures 8 and 14: section points and impact velocities at mu = 0.12 and 0.18
    branches = [load(p) for p in a.branches]
    plot_sweep(sweeps[0.12], branches, os.path.join(a.out, "bogie_sweep_mu012.png"),
               state="y_w1", title="wang_bogie, mu = 0.12, v decreasing (cf. seed Fig. 8)\n"
               "continuation overlaid: stable solid, unstable dashed")
    plot_sweep(sweeps[0.18], [], os.path.join(a.out, "bogie_sweep_mu018.png"), state="y_w1",
               title="wang_bogie, mu = 0.18, v decreasing\n(cf. seed Fig. 14)")


if __name__ == "__main__":
    main()
