"""A closed loop through a one-sample delay, simulated with freqsep and checked against its
closed form; saves closed_loop.png.

    python3 examples/closed_loop.py [OUT.png]

The loop: s = w - k y_d,  y = H s,  y_d = z^-1 y, with H a lightly damped resonance. Its
closed form is y = B / (A + k z^-1 B) w, which scipy.signal.lfilter evaluates directly.
"""

import sys

import numpy as np
from matplotlib.figure import Figure
from scipy import signal

from freqsep import blocks, graphs

fs = 41_760.0
n = 20_000
w = np.random.default_rng(0).standard_normal(n)
b, a = signal.iirpeak(3000.0, 10.0, fs=fs)
k = 0.8

g = graphs.Graph(fs=fs)
g.add("w", blocks.ArraySource(w))
g.add("s", blocks.Sum("+-"))
g.add("H", blocks.IIR.from_tf(b, a))
g.add("z", blocks.Delay(1))
g.add("k", blocks.Gain(k))
g.add("y", blocks.Probe())
g.connect("w", "s.in0")
g.chain("s", "H", "z", "k", "s.in1")
g.connect("H", "y")
y = g.compile().run(n)["y"]

den = np.concatenate([a, [0.0]]) + k * np.concatenate([[0.0], b])
ref = signal.lfilter(b, den, w)
err = np.max(np.abs(y - ref)) / np.max(np.abs(ref))
print(f"max relative difference to the closed form: {err:.1e}")

fig = Figure(figsize=(8, 4.5), layout="constrained")
ax = fig.subplots(2, 1)
t = np.arange(400) / fs * 1e3
ax[0].plot(t, y[:400], label="freqsep graph")
ax[0].plot(t, ref[:400], "--", label="closed form (lfilter)")
ax[0].set_xlabel("ms")
ax[0].legend()
for x, lab in ((w, "input w"), (y, "output y")):
    f, p = signal.welch(x, fs=fs, nperseg=2048)
    ax[1].semilogy(f, p, label=lab)
ax[1].set_xlabel("Hz")
ax[1].legend()
fig.suptitle(f"Closed loop through z^-1: max relative error {err:.1e}")
out = sys.argv[1] if len(sys.argv) > 1 else "closed_loop.png"
fig.savefig(out, dpi=110)
print(f"wrote {out}")
