"""Write results/identify/record.csv: a synthetic free decay of a three-sensor test rig.

Four modes (2.4, 6.1, 6.6 and 15.3 Hz; damping 1.5, 2.0, 1.2 and 1.0 %; shapes below) sampled at
500 Hz for 8 s, white Gaussian noise of standard deviation 0.02 per sensor (about 15 dB below
the record's mean square in every channel), a constant offset of 0.05 on the middle sensor (an
accelerometer's bias), time in milliseconds; written as a lab export would be: comment lines,
a header, six significant digits. The noise is drawn from numpy.random.default_rng(20261216).

Run from the repository root: python results/identify/make_record.py
"""

from pathlib import Path

import numpy as np

from bench.signals import Mode, SignalModel

SHAPES = [(1.0, 0.7, 0.3), (0.9, -0.2, -0.8), (0.4, -1.0, 0.6), (0.5, -0.4, 0.25)]
MODES = [(1.0, 2.4, 0.015), (0.6, 6.1, 0.020), (0.5, 6.6, 0.012), (0.3, 15.3, 0.010)]
DT, SAMPLES, SIGMA, OFFSET = 0.002, 4000, 0.02, (0.0, 0.05, 0.0)

model = SignalModel(tuple(Mode(a, f, z, s, (1.0,)) for (a, f, z), s in zip(MODES, SHAPES,
                                                                            strict=True)),
                    DT, SAMPLES, "Hz", 3, 1)
y = model.clean()[:, :, 0] + np.asarray(OFFSET)
y += SIGMA * np.random.default_rng(20261216).standard_normal(y.shape)
t_ms = np.arange(SAMPLES) * DT * 1e3
out = Path(__file__).with_name("record.csv")
with out.open("w", encoding="utf-8") as f:
    f.write("# synthetic free decay of a three-sensor rig (results/identify/make_record.py)\n")
    f.write("# true modes: 2.4 Hz 1.5 %, 6.1 Hz 2.0 %, 6.6 Hz 1.2 %, 15.3 Hz 1.0 %\n")
    f.write("time (ms),top,middle,base\n")
    for t, row in zip(t_ms, y, strict=True):
        f.write(f"{t:.1f}," + ",".join(f"{v:.6g}" for v in row) + "\n")
print(f"written: {out}")
