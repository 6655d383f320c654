"""Regenerate the contact-geometry figures of docs/wheel-rail-contact.md (like the seed's Fig. 2):
``python docs/figures/wheel_rail_figures.py``."""

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import contin  # noqa: E402,F401
from contin.problems.wheel_rail.geometry import WIDE_GAUGE  # noqa: E402
from contin.problems.wheel_rail.table import WIDE_CSV, ContactTable, default_table  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def figure(raw: ContactTable, smooth: ContactTable, title: str, path: str):
    y = raw.raw["y"]
    yy = np.linspace(y[0], y[-1], 2001)
    s = smooth.evaluate_numpy(yy)
    r = raw.raw
    fig, ax = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    ax[0, 0].plot(1e3 * y, 1e3 * (r["r_L"] - r["r_R"]), "k.", ms=4, label="computed (raw)")
    ax[0, 0].plot(1e3 * yy, 1e3 * (s["r_L"] - s["r_R"]), label="quintic spline, smooth=0.5 mm")
    ax[0, 0].set_ylabel("$r_L - r_R$ (mm)")
    ax[0, 0].legend(fontsize=8)
    for side, c in (("L", "tab:blue"), ("R", "tab:red")):
        ax[0, 1].plot(1e3 * y, r[f"delta_{side}"], ".", color=c, ms=4, label=f"$\\delta_{side}$")
        ax[0, 1].plot(1e3 * yy, s[f"delta_{side}"], color=c, lw=1)
        ax[1, 1].plot(1e3 * y, 1e3 * r[f"a_{side}"], ".", color=c, ms=4, label=f"a_{side}")
        ax[1, 1].plot(1e3 * y, 1e3 * r[f"b_{side}"], "x", color=c, ms=3, label=f"b_{side}")
    ax[0, 1].set_ylabel("contact angle (rad)")
    ax[0, 1].legend(fontsize=8)
    ax[1, 0].plot(1e3 * y, 1e3 * r["phi_w"], "k.", ms=4)
    ax[1, 0].plot(1e3 * yy, 1e3 * s["phi_w"])
    ax[1, 0].set_ylabel("$\\varphi_w$ (mrad)")
    ax[1, 1].set_ylabel("Hertz semi-axes (mm)")
    ax[1, 1].legend(fontsize=8, ncol=2)
    for a in ax.ravel():
        a.grid(alpha=0.3)
    for a in ax[1]:
        a.set_xlabel("wheelset lateral displacement y (mm)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    figure(ContactTable.from_csv(WIDE_CSV), ContactTable.from_csv(WIDE_CSV, smooth=5e-4),
           f"S1002 / UIC60 1:40, gauge {1e3 * WIDE_GAUGE:.1f} mm (the bogie's table: flange "
           "contact at 9.1 mm)", os.path.join(HERE, "wheel_rail_geometry_wide.png"))
    print("written", os.path.join(HERE, "wheel_rail_geometry_wide.png"))
    _ = default_table  # the 1435 mm figure, wheel_rail_geometry.png, has the same panels
