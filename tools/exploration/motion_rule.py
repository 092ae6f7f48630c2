#!/usr/bin/env python3
"""Best single-threshold rule, control contact vs collision, on the planned-motion features.

`cep separability` searches SPEC §4's window features only; the planned-motion features
(core/include/cep/core/motion_features.hpp) need each recording's reference run. This script
recomputes them from the CSVs of a paper dataset (same definitions, window N = 85 at 500 Hz,
reference held at its last frame), summarises each true control/collision event by the median
over the windows whose newest sample lies in [onset, onset + 0.3 s) (onset: first sample with
contact_force > 1 N), as `cep separability` does, and prints per feature the best balanced
accuracy in-sample (all recordings) and of the cut found on the train split scored on the test
split (manifest.json).

    tools/exploration/motion_rule.py DATASET_DIR [DATASET_DIR ...]

Needs python3 with numpy (Debian: python3-numpy).
"""
import csv
import json
import os
import sys

import numpy as np

N = 85
NAMES = ["plan_speed", "plan_work", "plan_cos", "deviation_work"]


def load(path):
    lines = [l for l in open(path).read().split("\n") if l and not l.startswith("#")]
    rows = list(csv.DictReader(lines))
    col = lambda k: np.array([float(r[k]) for r in rows])
    out = {
        "q": np.stack([col("q%d" % j) for j in range(1, 8)], 1),
        "tau": np.stack([col("tau%d" % j) for j in range(1, 8)], 1),
    }
    if "label" in rows[0]:
        out["label"] = [r["label"] for r in rows]
        out["event"] = np.array([int(r["event"]) for r in rows])
        out["force"] = col("contact_force")
    return out


def event_summaries(data_dir, rate=500.0):
    manifest = json.load(open(os.path.join(data_dir, "manifest.json")))
    out = []  # (class, split, [4 medians])
    for rec in manifest["recordings"]:
        if rec["kind"] not in ("control_contact", "collision", "mixed") or not rec.get("reference"):
            continue
        x = load(os.path.join(data_dir, rec["file"]))
        y = load(os.path.join(data_dir, rec["reference"] + ".csv"))
        n, m = len(x["q"]), len(y["q"])
        idx = np.minimum(np.arange(n), m - 1)
        q_ref, dtau = y["q"][idx], x["tau"] - y["tau"][idx]
        v = np.zeros_like(q_ref)
        v[1:] = (q_ref[1:] - q_ref[:-1]) * rate
        ve = np.zeros_like(q_ref)
        ve[1:] = (x["q"][1:] - x["q"][:-1]) * rate
        power, speed2, torque2 = (v * dtau).sum(1), (v * v).sum(1), (dtau * dtau).sum(1)
        off_plan = ((ve - v) * dtau).sum(1)
        cum = lambda a: np.r_[0.0, np.cumsum(a)]
        c_p, c_v, c_t, c_d = cum(power), cum(speed2), cum(torque2), cum(off_plan)
        for e in sorted(set(x["event"]) - {0}):
            samples = np.where(x["event"] == e)[0]
            cls = next((x["label"][i] for i in samples if x["label"][i] not in ("", "none")), "")
            if cls not in ("control_contact", "collision"):
                continue
            onset = next((i for i in samples if x["force"][i] > 1.0), samples[0])
            windows = []
            for t in range(onset, min(onset + int(0.3 * rate), samples[-1] + 1)):
                if t < N - 1:
                    continue
                a, b = t - N + 2, t + 1  # velocity samples i = 2..n of the window ending at t
                pw, vv, tt = c_p[b] - c_p[a], c_v[b] - c_v[a], c_t[b] - c_t[a]
                cos = pw / np.sqrt(vv * tt) if vv > 0 and tt > 0 else 0.0
                windows.append((np.sqrt(speed2[t]), pw / rate, cos, (c_d[b] - c_d[a]) / rate))
            if windows:
                out.append((cls, rec["split"], np.median(np.array(windows), 0)))
    return out


def balanced(a, b, cut, greater_is_a):
    pa = a > cut if greater_is_a else a <= cut
    pb = b > cut if greater_is_a else b <= cut
    return 0.5 * (pa.mean() + (~pb).mean())


def best_rule(a, b):
    values = np.unique(np.concatenate([a, b]))
    best = (0.5, 0.0, True)
    for cut in (values[1:] + values[:-1]) / 2:
        for g in (True, False):
            acc = balanced(a, b, cut, g)
            if acc > best[0]:
                best = (acc, cut, g)
    return best


def main(dirs):
    print("| dataset | feature | in-sample | train -> test |")
    print("|---|---|---|---|")
    for d in dirs:
        ev = event_summaries(d)
        for k, name in enumerate(NAMES):
            ctl = np.array([s[2][k] for s in ev if s[0] == "control_contact"])
            col = np.array([s[2][k] for s in ev if s[0] == "collision"])
            split = lambda cls, sp: np.array([s[2][k] for s in ev if s[0] == cls and s[1] == sp])
            acc, _, _ = best_rule(ctl, col)
            _, cut, g = best_rule(split("control_contact", "train"), split("collision", "train"))
            held = balanced(split("control_contact", "test"), split("collision", "test"), cut, g)
            print("| %s | `%s` | %.1f %% | %.1f %% |" % (os.path.basename(d.rstrip("/")), name, 100 * acc, 100 * held))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
