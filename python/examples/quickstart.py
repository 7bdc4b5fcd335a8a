"""The paper's transmission function from Python: sweeps up and down in frequency at three
ground amplitudes, the jumps between them, plotted with matplotlib.

    pip install ./python matplotlib
    python python/examples/quickstart.py [OUT.png]
"""

import sys

import matplotlib

matplotlib.use("Agg")  # a file, whether or not there is a display
import matplotlib.pyplot as plt
import numpy as np

import qcar

out = sys.argv[1] if len(sys.argv) > 1 else "quickstart.png"
vehicle = qcar.Vehicle()  # the paper's case study; Vehicle(m_body=350, ...) for your own
r = qcar.sweep(vehicle, f=(0.3, 30, 200), phi0=[0.05, 0.5, 1.0], progress=True)
print(r)
print(r.jumps)

fig, ax = plt.subplots(figsize=(7, 4.5))
for k, phi0 in enumerate(np.unique(r["phi0_m"])):
    for direction, style in (("up", "-"), ("down", "--")):
        rows = (r["phi0_m"] == phi0) & (r["direction"] == direction)
        ax.loglog(
            r["f_hz"][rows],
            r["transmissibility_x1"][rows],
            style,
            color=f"C{k}",
            label=f"φ₀ = {phi0 * 100:g} cm, {direction}",
        )
for j in range(r.jumps.rows):
    ax.axvline(r.jumps["f_from_hz"][j], color="0.7", lw=0.8, zorder=0)
ax.set_xlabel(f"f ({r.units['f_hz']})")
ax.set_ylabel("body transmissibility |x₁| / φ₀")
ax.set_title("Transmission function of the paper's quarter car (grey: jumps)")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(out, dpi=120)
print(f"wrote {out}")
