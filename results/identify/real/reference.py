"""Reference modes of the two measured records, computed without the benchmark's code.

Writes ``reference_hammer.csv`` and ``reference_slab.csv`` beside this file: one row per mode
with its frequency (Hz) and damping ratio, each from a classical single-mode method that shares
nothing with the subspace identification under test, and the spread of that method.

* ``hammer.lvm`` (an impact test with two hits): each mode's band of the free response is cut
  out by a zero-phase Butterworth band-pass filter; the logarithm of its Hilbert envelope decays
  linearly at the rate zeta * omega_n (logarithmic decrement) and its unwrapped phase grows at
  omega_d. Both lines are fitted by least squares over the span where the envelope is well
  above the noise. Done on each hit and each sensor; the row reports the mean of the four fits
  and their range (hit-to-hit and sensor-to-sensor scatter).
* ``slab.csv`` (an output-only record): the enhanced frequency domain decomposition of a single
  sensor (Brincker et al. 2001): the Welch spectral density around the peak, zero elsewhere, is
  taken back to the time domain, which gives the mode's correlation function; its envelope and
  phase are fitted as above between 90 % and 20 % of the first peak. The spread is the range
  over three bell widths.

Run from the repository root: ``python results/identify/real/reference.py``.

References
----------
R. Brincker, C. Ventura, P. Andersen, "Damping estimation by frequency domain decomposition",
Proc. 19th IMAC, 2001, pp. 698-703.
S. Gade, H. Herlufsen, "Use of weighting functions in DFT/FFT analysis", Bruel & Kjaer
Technical Review 3-4, 1987 (band-pass and Hilbert-envelope damping estimates).
"""

from pathlib import Path

import numpy as np
from scipy import signal

HERE = Path(__file__).parent

# Hammer test: modes (Hz, approximate, from the records' spectra) and the half-width of each
# band (Hz), kept below half the distance to the neighbouring mode and wide enough that the
# filter rings down faster than the mode. Not referenced: the pairs near 160.6/163 Hz and
# 233.5/235.7 Hz, which no band separates from its neighbour (their band-pass fits disagree
# between sensors and hits), and the mode near 461 Hz, 50 Hz below Nyquist, whose fits differ
# by 0.36 Hz between the sensors (0.01 Hz or less for the modes kept): its band holds more
# than one clean decay.
HAMMER_MODES = ((19.76, 0.6), (21.14, 0.6), (339.7, 10.0))
# First and second hit: samples kept (the impact is at sample 85 and 8276; 15 samples later
# the force is back in its noise), at 1024 Hz.
HAMMER_HITS = ((100, 8192), (8291, 16384))
SLAB_MODES = (17.85,)
SLAB_BELLS = (1.5, 2.0, 2.5)  # half-widths of the spectral bell kept (Hz)


def read_lvm(path):
    """Data rows of a single-header LabVIEW measurement file (channels F, m_1, m_2)."""
    rows = []
    with open(path, encoding="latin-1") as f:
        for line in f:
            fields = line.rstrip("\n").split("\t")
            if len(fields) >= 4 and fields[0] == "":
                try:
                    rows.append([float(v) for v in fields[1:4]])
                except ValueError:
                    pass
    return np.asarray(rows)


def decay_fit(x, dt, lo, hi):
    """Frequency (Hz) and damping ratio of a single-mode decay from its analytic signal.

    Fits ln|x_a| and unwrap(arg x_a) by straight lines over samples lo..hi.
    """
    a = signal.hilbert(x)
    t = np.arange(len(x))[lo:hi] * dt
    slope_env = np.polyfit(t, np.log(np.abs(a[lo:hi])), 1)[0]
    slope_phase = np.polyfit(t, np.unwrap(np.angle(a[lo:hi])), 1)[0]
    sigma, omega_d = -slope_env, abs(slope_phase)
    omega_n = np.hypot(sigma, omega_d)
    return omega_n / (2 * np.pi), sigma / omega_n


def bandpass_decay(x, dt, f0, half_width):
    """Band-pass ``x`` around f0 and fit the decay where the envelope is above the noise.

    The fit starts two filter time constants after the start (the filter's own transient) and
    stops where the envelope falls below three times its level over the last tenth of the record
    (the noise in the band), at most at 80 % of the record (the Hilbert transform's end effect).
    """
    sos = signal.butter(4, [f0 - half_width, f0 + half_width], btype="bandpass", fs=1 / dt,
                        output="sos")
    y = signal.sosfiltfilt(sos, x - x.mean())
    env = np.abs(signal.hilbert(y))
    n = len(y)
    lo = int(2 / (np.pi * half_width) / dt)
    floor = 3 * np.median(env[-n // 10:])
    above = np.nonzero(env[lo:int(0.8 * n)] > floor)[0]
    hi = lo + above[-1] if above.size else int(0.8 * n)
    return (*decay_fit(y, dt, lo, hi), lo, hi, float(np.sum(y[lo:hi] ** 2)))


def hammer_reference():
    """Rows (f0, frequency, damping, frequency range, damping range, sensors, fit span)."""
    data = read_lvm(HERE / "hammer.lvm")
    dt = 0.000977
    rows = []
    for f0, hw in HAMMER_MODES:
        fits = np.array([bandpass_decay(data[start:stop, ch], dt, f0, hw)
                         for start, stop in HAMMER_HITS for ch in (1, 2)])
        f, z = fits[:, 0], fits[:, 1]
        span = float(np.median(fits[:, 3] - fits[:, 2])) * dt
        rows.append((f0, float(f.mean()), float(z.mean()), float(np.ptp(f)), float(np.ptp(z)),
                     "m_1+m_2", span))
    return rows


def efdd(x, dt, f0, bell, nperseg=4096):
    """Frequency and damping of the mode near f0 from one sensor's spectral bell."""
    fr, p = signal.welch(x - x.mean(), fs=1 / dt, nperseg=nperseg, window="hann")
    keep = np.abs(fr - f0) <= bell
    r = np.fft.irfft(np.where(keep, p, 0.0))[: nperseg // 2]
    env = np.abs(signal.hilbert(np.concatenate([r, np.zeros_like(r)])))[: len(r)]
    first = int(np.argmax(env))
    lo = first + int(np.argmax(env[first:] < 0.9 * env[first]))
    hi = first + int(np.argmax(env[first:] < 0.2 * env[first]))
    return decay_fit(np.concatenate([r, np.zeros_like(r)]), dt, lo, hi)


def slab_reference():
    """Rows (f0, frequency, damping, frequency spread, damping spread, channel, bells)."""
    d = np.loadtxt(HERE / "slab.csv", delimiter=",", skiprows=1)
    dt = float(np.mean(np.diff(d[:, 0])))
    rows = []
    for f0 in SLAB_MODES:
        fits = np.array([efdd(d[:, 3], dt, f0, b) for b in SLAB_BELLS])
        f, z = fits[:, 0], fits[:, 1]
        rows.append((f0, float(np.median(f)), float(np.median(z)), float(np.ptp(f)),
                     float(np.ptp(z)), "z", "+-" + "/".join(f"{b:g}" for b in SLAB_BELLS)))
    return rows


def write(path, rows, method, last):
    """One CSV of reference modes."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"mode,frequency_hz,damping,frequency_spread,damping_spread,channel,{last},"
                "method\n")
        for k, (_, fr, z, dfr, dz, ch, extra) in enumerate(rows, 1):
            extra = f"{extra:.3f}" if isinstance(extra, float) else extra
            f.write(f"{k},{fr:.6f},{z:.6f},{dfr:.2g},{dz:.2g},{ch},{extra},{method}\n")
    print(f"written: {path}")


if __name__ == "__main__":
    write(HERE / "reference_hammer.csv", hammer_reference(),
          "band-pass Hilbert envelope and phase; mean of 2 hits x 2 sensors (spread: their range)",
          "fit_span_s")
    write(HERE / "reference_slab.csv", slab_reference(),
          "EFDD on one sensor; median of three bell widths (spread: their range)", "bell_hz")
