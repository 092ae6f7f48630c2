#!/usr/bin/env python3
"""Independent numpy reference for the window features of SPEC §4 (184 with all channels).

Writes, next to this script, the golden data read by tests/core/feature_extractor_test.cpp:

  features_golden_input.csv   the input recording: plain numeric CSV, '#' comment lines, one header
                              row, then one row per sample with the 28 columns in this fixed order:
                              t, px, py, pz, qw, qx, qy, qz, tau1..tau7, fx, fy, fz, mx, my, mz, q1..q7
  features_golden_<tag>.csv   expected features for one FeatureConfig (see CONFIGS): '#' lines naming
                              the config, a header row `sample,<feature names>`, then one row per window
                              (`sample` = index of the window's newest sample).

Numbers are written with repr(), which round-trips doubles exactly. Run it once after a change to the
feature definition (Debian's python3-numpy: `/usr/bin/python3 tests/reference/features_reference.py`)
and commit the CSV files; the C++ test does not need Python.

The code follows SPEC §4 literally, with numpy.fft.fft for the DFT, plus the numerical conventions
documented in core/include/cep/core/feature_extractor.hpp:
  - a std (of x, dx or ddx) counts as 0 when it is <= TOL * max|x| of the window;
  - FFT bins within TOL * n * max|x| of the largest (k >= 1) are tied (smallest k wins), and if the
    largest is itself within that bound the phase and amplitude are 0;
  - X_0 and X_{n/2} of a real window are real (imaginary part +0);
  - the SND is evaluated bin by bin from the DFT of the sample-wise window difference (see snd()).
"""

import math
import os

import numpy as np

TOL = 1e-10
SENSORS = ["tau1", "tau2", "tau3", "tau4", "tau5", "tau6", "tau7", "fx", "fy", "fz", "mx", "my", "mz"]
BLOCKS = ["mean", "std", "max", "range", "median", "hjorth", "entropy", "energy", "skew", "autocorr",
          "fft_phase", "fft_amp"]
COLUMNS = (["t", "px", "py", "pz", "qw", "qx", "qy", "qz"] + SENSORS +
           ["q%d" % (j + 1) for j in range(7)])
# tag -> (window N, lag kappa, omega_max [Hz], sample rate [Hz])
CONFIGS = {
    "n85": (85, 10, 110.0, 500.0),
    "n64": (64, 7, 45.0, 250.0),
}
SAMPLES = 150
RATE_HZ = 500.0


def feature_names():
    names = ["%s_%s" % (b, c) for b in BLOCKS for c in SENSORS]
    names += ["speed", "accel"]
    names += ["snd_%s" % c for c in SENSORS]
    names += ["work_j%d" % (j + 1) for j in range(7)]
    names += ["work_f" + a for a in "xyz"] + ["work_m" + a for a in "xyz"]
    return names


def quat_mul(a, b):
    """Hamilton product of quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def make_recording():
    """A deterministic recording that exercises ordinary and degenerate windows."""
    rng = np.random.default_rng(20240611)
    s = SAMPLES
    i = np.arange(s)
    t = i / RATE_HZ
    tau = np.zeros((s, 7))
    tau[:, 0] = 0.3 * np.sin(2 * np.pi * 1.3 * t) + 0.05 * rng.standard_normal(s)
    tau[:, 1] = 12.0 + 0.05 * rng.standard_normal(s)                       # large offset
    bump = np.clip((t - 0.12) / 0.05, 0.0, 1.0)
    tau[:, 2] = 4.0 * bump + 0.02 * rng.standard_normal(s)                 # contact step
    tau[:, 3] = np.where(i < 100, 0.37, 0.37 + 0.5 * np.sin(0.3 * (i - 99)))  # constant, then moving
    tau[:, 4] = np.where(i == 120, 0.2, 0.0)                               # all zero, then one spike
    tau[:, 5] = 0.8 * (-1.0) ** i + 0.1 * np.where(i >= 110, rng.standard_normal(s), 0.0)  # alternating
    tau[:, 6] = 0.01 * i - 0.3                                             # exact ramp
    w = np.zeros((s, 6))
    w[:, 0] = 0.2 * rng.standard_normal(s)
    w[:, 1] = 0.2 * rng.standard_normal(s) + 1.5 * np.sin(2 * np.pi * 40.0 * t)
    w[:, 2] = 8.0 * bump + 0.3 * rng.standard_normal(s)
    w[:, 3] = 0.05 * (-1.0) ** i + 0.01 * rng.standard_normal(s)
    w[:, 4] = 0.0                                                          # all-zero channel
    w[:, 5] = 0.02 * rng.standard_normal(s) + 0.1 * np.cos(2 * np.pi * 6.0 * t)
    q = np.zeros((s, 7))
    for j in range(7):
        q[:, j] = 0.5 * np.sin(0.3 * (j + 1) * t + j) + 0.002 * np.cumsum(rng.standard_normal(s))
    p = np.stack([0.5 + 0.1 * np.cos(2.0 * t), 0.1 * np.sin(3.0 * t) + 0.0005 * rng.standard_normal(s),
                  0.6 + 0.05 * t * t], axis=1)
    o = np.zeros((s, 4))
    cur = np.array([1.0, 0.0, 0.0, 0.0])
    for k in range(s):
        axis = np.array([math.sin(0.7 * k / s), math.cos(1.3 * k / s), 0.5])
        axis /= np.linalg.norm(axis)
        angle = 0.01 + 0.005 * rng.standard_normal()
        step = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
        cur = quat_mul(step, cur)
        cur /= np.linalg.norm(cur)
        o[k] = -cur if (k % 7 == 3 or k % 11 == 5) else cur                # sign flips to align
    return np.concatenate([t[:, None], p, o, tau, w, q], axis=1)


def pop_std(y):
    return math.sqrt(float(np.mean((y - np.mean(y)) ** 2)))


def channel_features(x, lag, dt):
    n = len(x)
    scale = float(np.max(np.abs(x)))
    zero = TOL * scale
    mean = float(np.mean(x))
    d = x - mean
    std = math.sqrt(float(np.mean(d ** 2)))
    flat = std <= zero
    dx = np.diff(x)
    ddx = np.diff(dx)
    sdx, sddx = pop_std(dx), pop_std(ddx)
    if flat or sdx <= zero or sddx <= zero:
        hjorth = 0.0
    else:
        hjorth = (sddx / sdx) / (sdx / std)
    e = float(np.sum(x ** 2))
    if e > 0.0:
        pr = x ** 2 / e
        nz = pr[pr > 0.0]
        entropy = float(-np.sum(nz * np.log(nz)))
    else:
        entropy = 0.0
    skew = 0.0 if flat else float(np.mean(d ** 3)) / std ** 3
    den = float(np.sum(d ** 2))
    autocorr = 0.0 if flat else float(np.sum(d[:n - lag] * d[lag:])) / den
    spec = np.fft.fft(x)
    spec[0] = complex(spec[0].real, 0.0)
    if n % 2 == 0:
        spec[n // 2] = complex(spec[n // 2].real, 0.0)
    half = n // 2
    mags = np.abs(spec[:half + 1])
    peak = float(np.max(mags[1:]))
    tie = TOL * n * scale
    if peak > tie:
        k = 1 + int(np.argmax(mags[1:] >= peak - tie))
        phase = math.atan2(spec[k].imag, spec[k].real)
        amp = float(mags[k]) / n
    else:
        phase, amp = 0.0, 0.0
    return [mean, 0.0 if flat else std, float(np.max(x)), float(np.max(x) - np.min(x)), float(np.median(x)),
            hjorth, entropy, e * dt, skew, autocorr, phase, amp]


def snd(now, before, omega_max, rate):
    """(S(t) - S(t-1)) / dt, S = sum of |X_k| over k = 0..n/2 with k*fs/n <= omega_max, evaluated per bin
    as Re(D_k conj(X_k + Y_k)) / (|X_k| + |Y_k|) with D = DFT(now - before): no cancellation of two sums."""
    n = len(now)
    spectra = []
    for seq in (now, before, now - before):
        spec = np.fft.fft(seq)[:n // 2 + 1]
        spec[0] = complex(spec[0].real, 0.0)
        if n % 2 == 0:
            spec[n // 2] = complex(spec[n // 2].real, 0.0)
        spectra.append(spec)
    x, y, d = spectra
    freqs = np.arange(n // 2 + 1) * rate / n
    total = 0.0
    for k in np.nonzero(freqs <= omega_max)[0]:
        den = abs(x[k]) + abs(y[k])
        if den > 0.0:
            total += (d[k] * np.conj(x[k] + y[k])).real / den
    return total * rate


def window_features(data, end, n, lag, omega_max, rate):
    dt = 1.0 / rate
    win = data[end - n + 1:end + 1]
    p, o, tau, w, q = win[:, 1:4], win[:, 4:8], win[:, 8:15], win[:, 15:21], win[:, 21:28]
    sensors = np.concatenate([tau, w], axis=1)
    per = [channel_features(sensors[:, c], lag, dt) for c in range(13)]
    out = [per[c][b] for b in range(12) for c in range(13)]
    v = (p[-1] - p[-2]) / dt
    a = (p[-1] - 2 * p[-2] + p[-3]) / dt ** 2
    out += [float(np.linalg.norm(v)), float(np.linalg.norm(a))]
    for c in range(13):
        if end - 1 >= n - 1:
            prev = data[end - n:end, 8:21][:, c]
            out.append(snd(sensors[:, c], prev, omega_max, rate))
        else:
            out.append(0.0)
    qdot = np.diff(q, axis=0) / dt
    out += [float(np.sum(qdot[:, j] * tau[1:, j] * dt)) for j in range(7)]
    pdot = np.diff(p, axis=0) / dt
    omega = np.zeros((n - 1, 3))
    for i in range(1, n):
        cur, prev = o[i].copy(), o[i - 1]
        if float(np.dot(cur, prev)) < 0.0:
            cur = -cur
        conj = np.array([prev[0], -prev[1], -prev[2], -prev[3]])
        omega[i - 1] = 2.0 * quat_mul(cur, conj)[1:] / dt
    out += [float(np.sum(pdot[:, d] * w[1:, d] * dt)) for d in range(3)]
    out += [float(np.sum(omega[:, d] * w[1:, 3 + d] * dt)) for d in range(3)]
    return out


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    data = make_recording()
    with open(os.path.join(here, "features_golden_input.csv"), "w") as f:
        f.write("# Input of the feature golden test, written by features_reference.py (do not edit).\n")
        f.write("# sample_rate_hz: %r\n" % RATE_HZ)
        f.write(",".join(COLUMNS) + "\n")
        for row in data:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    names = feature_names()
    assert len(names) == 184
    for tag, (n, lag, omega_max, rate) in CONFIGS.items():
        with open(os.path.join(here, "features_golden_%s.csv" % tag), "w") as f:
            f.write("# Expected features, written by features_reference.py (numpy %s; do not edit).\n" % np.__version__)
            f.write("# window: %d\n# lag: %d\n# omega_max_hz: %r\n# sample_rate_hz: %r\n" % (n, lag, omega_max, rate))
            f.write(",".join(["sample"] + names) + "\n")
            for end in range(n - 1, len(data)):
                vals = window_features(data, end, n, lag, omega_max, rate)
                assert len(vals) == 184 and all(math.isfinite(v) for v in vals)
                f.write(",".join([str(end)] + [repr(float(v)) for v in vals]) + "\n")


if __name__ == "__main__":
    main()
