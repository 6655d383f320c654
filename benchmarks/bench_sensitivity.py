"""Benchmark: exact sensitivities (``contin.sensitivity``, the implicit function theorem) against
central finite differences of re-located points, the only way AUTO, MatCont or BifurcationKit
users can get them.

Task: the derivatives of the wheelset's linear critical speed v_H (its first Hopf point, H1 of
the equilibrium branch in v from 20 to 400 m/s), its frequency and its l1 with respect to the 10
physical parameters (m, I, f11, f22, a, r0, gamma, ky, kx, L).

* ``ift``: one call of ``contin.sensitivity(H1, wrt=the 10)`` after a first call that compiled
  its functions (the ratio excludes compilation; ``ift_compile_s`` reports it): Newton on the Hopf
  system from the located point, ``G_z``, ``G_p`` in one batched JVP, one solve, l1's gradient.
* ``fd``: for each parameter, ``contin.equilibria`` at ``p (1 ± 1e-3)`` re-locates H1 (the same
  branch and settings as the original: locate_tol 1e-13) and the derivative is the central
  difference — 20 continuations. ``fd_richardson`` adds ``p (1 ± 5e-4)`` and extrapolates (40).
* ``accuracy``: the largest relative difference between the two (v, ω, l1) over the 10
  parameters (ω where it does not vanish), i.e. both agree to this.

Every timing is the best of ``--repeat`` runs in this one process; the ratio is fd / ift.

    python benchmarks/bench_sensitivity.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import contin

PHYSICAL = ("m", "I", "f11", "f22", "a", "r0", "gamma", "ky", "kx", "L")


def located(prob, name, value):
    h = contin.equilibria(prob.with_params(**{name: value}), "v", stop=400.0).special("H", 1)
    return np.array([h.params["v"], h.data["omega"], h.data["l1"]])


def finite_differences(prob, richardson: bool):
    out = {}
    for name in PHYSICAL:
        p0 = prob.params[name]
        hs = [1e-3 * abs(p0)] + ([5e-4 * abs(p0)] if richardson else [])
        D = [(located(prob, name, p0 + h) - located(prob, name, p0 - h)) / (2 * h) for h in hs]
        out[name] = (4 * D[1] - D[0]) / 3 if richardson else D[0]
    return out


def best(fn, repeat):
    times, result = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return min(times), result


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    prob = contin.load_problem("aki_wheelset")
    h = contin.equilibria(prob, "v", stop=400.0).special("H", 1)
    t = time.perf_counter()
    contin.sensitivity(h, wrt=PHYSICAL)
    compile_s = time.perf_counter() - t
    ift_s, d = best(lambda: contin.sensitivity(h, wrt=PHYSICAL), args.repeat)
    fd_s, fd = best(lambda: finite_differences(prob, False), args.repeat)
    fdr_s, fdr = best(lambda: finite_differences(prob, True), max(1, args.repeat - 1))

    def worst(ref):
        errs = []
        for name in PHYSICAL:
            ift = np.array([d["v"][name], d["omega"][name], d["l1"][name]])
            keep = np.abs(ref[name]) > 1e-6 * np.abs(ref[name]).max()
            errs.append(np.max(np.abs(ift - ref[name])[keep] / np.abs(ref[name])[keep]))
        return float(max(errs))

    rows = [("ift (exact)", ift_s, 0, 0.0), ("fd central, 20 re-locations", fd_s, 20, worst(fd)),
            ("fd Richardson, 40 re-locations", fdr_s, 40, worst(fdr))]
    print(f"{'method':34s} {'time_s':>9s} {'re-locations':>13s} {'ratio_vs_ift':>12s} "
          f"{'max_rel_diff_vs_ift':>19s}")
    for name, s, n, err in rows:
        print(f"{name:34s} {s:9.4f} {n:13d} {s / ift_s:12.1f} {err:19.2e}")
    print(f"(ift compile, excluded from the ratio: {compile_s:.2f} s)")
    print(json.dumps({"benchmark": "sensitivity", "problem": "aki_wheelset", "params": 10,
                      "ift_s": ift_s, "ift_compile_s": compile_s, "fd_s": fd_s,
                      "fd_richardson_s": fdr_s, "ratio_fd": fd_s / ift_s,
                      "ratio_fd_richardson": fdr_s / ift_s, "max_rel_diff_fd": worst(fd),
                      "max_rel_diff_fd_richardson": worst(fdr)}))


if __name__ == "__main__":
    main()
