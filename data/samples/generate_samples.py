#!/usr/bin/env python3
"""Generates the bundled synthetic sample recordings of data/samples/ (SPEC section 3 CSV).

Deterministic: the same script and numpy give byte-identical files (numpy's legacy
RandomState stream is frozen across numpy versions). Run from anywhere:

    python3 data/samples/generate_samples.py [--out DIR] [--duration 20]

This is a stand-in until the MuJoCo twin exists: a kinematic 7-joint arm (the KUKA LWR
Denavit-Hartenberg chain), external forces mapped to joint torques through the contact
point's Jacobian (tau = J^T F) and to the wrist wrench, plus model-error and sensor noise.
It is not a dynamics simulation.
"""

import argparse
import math
import pathlib

import numpy as np

RATE_HZ = 500.0
G = 9.81

# Standard DH of a KUKA LWR-like arm: T_i = Rz(q_i) Tz(d_i) Rx(alpha_i), a_i = 0.
DH_D = np.array([0.31, 0.0, 0.40, 0.0, 0.39, 0.0, 0.078])
DH_ALPHA = np.array([math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, 0.0])
TOOL_TIP = np.array([0.0, 0.0, 0.10])  # tool centre point in the flange (= F/T sensor) frame [m]

# Robot properties shared by every recording (same robot, same model errors).
TAU_BIAS = np.array([0.10, -0.15, 0.05, 0.20, -0.05, 0.02, 0.01])       # [Nm] calibration offsets
TAU_FRICTION = np.array([0.15, 0.15, 0.10, 0.10, 0.05, 0.03, 0.03])     # [Nm] unmodelled Coulomb friction
TAU_INERTIA = np.array([0.05, 0.05, 0.02, 0.02, 0.01, 0.005, 0.005])    # [Nm per rad/s^2] inertia error
TAU_NOISE = np.array([0.20, 0.20, 0.15, 0.12, 0.08, 0.06, 0.05])        # [Nm] white noise std
JOINT_STIFFNESS = np.array([3000.0, 3000.0, 2000.0, 2000.0, 1000.0, 800.0, 800.0])  # [Nm/rad] tracking
Q_NOISE = 3e-6                                                           # [rad] encoder noise std
WRENCH_BIAS = np.array([0.3, -0.2, 0.5, 0.01, -0.02, 0.005])             # [N, Nm]
WRENCH_NOISE = np.array([0.2, 0.2, 0.2, 0.02, 0.02, 0.02])               # [N, Nm] white noise std
TOOL_MASS_ERROR = 0.04                                                   # [kg] gravity compensation error
TOOL_COM = np.array([0.0, 0.0, 0.05])                                    # [m] in the sensor frame

COLLISION_LABEL_S = 0.2  # SPEC section 7: only the first 200 ms after onset are labelled collision


# ---------------------------------------------------------------- kinematics

def forward_kinematics(q):
    """Frames 0..7 for joint angles q (n, 7): origins (8, n, 3) and rotations (8, n, 3, 3)."""
    n = q.shape[0]
    rot = np.tile(np.eye(3), (n, 1, 1))
    pos = np.zeros((n, 3))
    origins, rotations = [pos.copy()], [rot.copy()]
    for i in range(7):
        c, s = np.cos(q[:, i]), np.sin(q[:, i])
        ca, sa = math.cos(DH_ALPHA[i]), math.sin(DH_ALPHA[i])
        local = np.zeros((n, 3, 3))  # Rz(q) Rx(alpha)
        local[:, 0, 0], local[:, 0, 1], local[:, 0, 2] = c, -s * ca, s * sa
        local[:, 1, 0], local[:, 1, 1], local[:, 1, 2] = s, c * ca, -c * sa
        local[:, 2, 1], local[:, 2, 2] = sa, ca
        pos = pos + rot[:, :, 2] * DH_D[i]  # Tz(d) along the z axis of frame i-1
        rot = rot @ local
        origins.append(pos.copy())
        rotations.append(rot.copy())
    return np.array(origins), np.array(rotations)


def quaternions(rotations):
    """Unit quaternions (w, x, y, z) of rotation matrices (n, 3, 3), sign-continuous, w >= 0 first."""
    out = np.zeros((rotations.shape[0], 4))
    for k, m in enumerate(rotations):
        tr = m[0, 0] + m[1, 1] + m[2, 2]
        if tr > 0:
            s = 2.0 * math.sqrt(1.0 + tr)
            qv = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
        elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
            s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            qv = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
        elif m[1, 1] > m[2, 2]:
            s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            qv = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
        else:
            s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            qv = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
        qv = np.array(qv) / np.linalg.norm(qv)
        if (k == 0 and qv[0] < 0) or (k > 0 and np.dot(qv, out[k - 1]) < 0):
            qv = -qv
        out[k] = qv
    return out


def contact_point(origins, rotations, link, fraction, offset):
    """A point fixed on link `link` (moved by joints 1..link): `fraction` of the way from frame
    link-1 to frame link, pushed `offset` metres along that frame's x axis (the link surface)."""
    o0, o1 = origins[link - 1], origins[link]
    return o0 + fraction * (o1 - o0) + offset * rotations[link][:, :, 0]


def joint_torques(origins, rotations, point, force, link):
    """tau = J(point)^T F for a force F (n, 3) on a point of `link`: joint i (1-based, i <= link)
    turns about z_{i-1} through o_{i-1}, so tau_i = ((x - o_{i-1}) x F) . z_{i-1}."""
    tau = np.zeros((point.shape[0], 7))
    for i in range(link):
        tau[:, i] = np.einsum("nk,nk->n", np.cross(point - origins[i], force), rotations[i][:, :, 2])
    return tau


# ---------------------------------------------------------------- motions

def smooth_window(t, duration, ramp=1.0):
    """0 at the ends, 1 inside, C1-smooth ramps of `ramp` seconds: the arm starts and stops at rest."""
    up = np.clip(t / ramp, 0.0, 1.0)
    down = np.clip((duration - t) / ramp, 0.0, 1.0)
    return (0.5 - 0.5 * np.cos(math.pi * up)) * (0.5 - 0.5 * np.cos(math.pi * down))


MOTIONS = {
    # name: (rest posture [rad], amplitudes [rad], frequencies [Hz], phases [rad])
    "pick_place": (np.array([0.0, -0.55, 0.0, 1.55, 0.0, -1.05, 0.0]),
                   np.array([0.60, 0.25, 0.30, 0.30, 0.40, 0.30, 0.80]),
                   np.array([0.10, 0.15, 0.12, 0.15, 0.20, 0.18, 0.25]),
                   np.array([0.0, 1.1, 2.3, 0.4, 3.0, 1.9, 0.7])),
    "sweep": (np.array([0.3, -0.45, -0.2, 1.7, 0.2, -0.95, 0.4]),
              np.array([0.90, 0.15, 0.20, 0.20, 0.25, 0.20, 0.50]),
              np.array([0.07, 0.21, 0.09, 0.21, 0.13, 0.27, 0.11]),
              np.array([1.5, 0.2, 2.8, 0.9, 0.3, 2.2, 1.2])),
}


def commanded_motion(name, t, duration):
    rest, amp, freq, phase = MOTIONS[name]
    w = smooth_window(t, duration)[:, None]
    return rest[None, :] + w * amp[None, :] * np.sin(2 * math.pi * freq[None, :] * t[:, None] + phase[None, :])


# ---------------------------------------------------------------- contacts

def raised_cosine(x):
    x = np.clip(x, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(math.pi * x)


def force_profile(t, start, rise, hold, fall):
    """0 before `start`, raised-cosine rise, flat hold, raised-cosine fall; > 0 strictly inside."""
    s = t - start
    up = raised_cosine(s / rise)
    down = raised_cosine((rise + hold + fall - s) / fall)
    shape = np.minimum(up, down)
    shape[(s <= 0) | (s >= rise + hold + fall)] = 0.0
    return shape


def unit(v):
    return v / np.linalg.norm(v)


def task_events(rng, starts):
    """A tool pressing on a surface: slow rise ~0.3 s, steady 10-20 N along the tool axis."""
    events = []
    for start in starts:
        events.append(dict(kind="task", start=start, rise=rng.uniform(0.25, 0.35), hold=rng.uniform(1.2, 2.0),
                           fall=rng.uniform(0.2, 0.3), peak=rng.uniform(10.0, 20.0),
                           friction=rng.uniform(-0.12, 0.12, size=2), ripple=rng.uniform(0.02, 0.05)))
    return events


def control_events(rng, starts):
    """A person pushing the arm: 0.1-0.6 s rise to 5-40 N on a link, a small share through the tool."""
    places = [(5, 0.6, 0.06, 0.0), (3, 0.7, 0.07, 0.15), (5, 0.9, 0.05, 0.35)]  # link, fraction, offset, share
    peaks = [rng.uniform(5.0, 15.0), rng.uniform(15.0, 28.0), rng.uniform(28.0, 40.0)]
    events = []
    for (start, (link, frac, off, share), peak) in zip(starts, places, peaks):
        azimuth = rng.uniform(0, 2 * math.pi)
        direction = unit(np.array([math.cos(azimuth), math.sin(azimuth), rng.uniform(-0.3, 0.3)]))
        events.append(dict(kind="control", start=start, rise=rng.uniform(0.1, 0.6), hold=rng.uniform(0.4, 1.5),
                           fall=rng.uniform(0.15, 0.4), peak=peak, link=link, fraction=frac, offset=off,
                           share=share, direction=direction, sway=rng.uniform(0.08, 0.15)))
    return events


def collision_events(rng, starts):
    """Unintended impacts on the upper arm/elbow: 5-30 ms rise, then the arm retreats; joints 1-3/4 feel it."""
    places = [(3, 0.5, 0.07), (3, 0.85, 0.07), (4, 0.0, 0.08)]
    events = []
    for start, (link, frac, off) in zip(starts, places):
        events.append(dict(kind="collision", start=start, rise=rng.uniform(0.005, 0.03), hold=rng.uniform(0.0, 0.02),
                           fall=rng.uniform(0.25, 0.45), peak=rng.uniform(50.0, 110.0), link=link, fraction=frac,
                           offset=off, ring_hz=rng.uniform(15.0, 25.0)))
    return events


def apply_contacts(t, q_cmd, events):
    """External torques, tool-side force (sensor frame) and moment, total force magnitude and event ids."""
    n = t.shape[0]
    origins, rotations = forward_kinematics(q_cmd)
    r_flange = rotations[7]
    tip = origins[7] + np.einsum("nij,j->ni", r_flange, TOOL_TIP)
    tau = np.zeros((n, 7))
    f_tool = np.zeros((n, 3))  # force on the tool tip, base frame
    magnitude = np.zeros(n)
    event_id = np.zeros(n, dtype=int)
    for k, e in enumerate(events, start=1):
        shape = force_profile(t, e["start"], e["rise"], e["hold"], e["fall"])
        s = t - e["start"]
        if e["kind"] == "task":
            level = e["peak"] * shape * (1.0 + e["ripple"] * np.sin(2 * math.pi * 1.3 * s))
            # The surface pushes back along the tool axis (-z of the sensor) with a little friction.
            f_sensor = np.stack([e["friction"][0] * level, e["friction"][1] * level, -level], axis=1)
            f = np.einsum("nij,nj->ni", r_flange, f_sensor)
            f_tool += f
            tau += joint_torques(origins, rotations, tip, f, 7)
        else:
            if e["kind"] == "control":
                level = e["peak"] * shape * (1.0 + e["sway"] * np.sin(2 * math.pi * 0.8 * s))
                direction = np.tile(e["direction"], (n, 1))
                share = e["share"]
            else:
                ring = 1.0 + 0.2 * np.exp(-np.maximum(s, 0.0) / 0.04) * np.sin(2 * math.pi * e["ring_hz"] * s)
                level = e["peak"] * shape * ring
                share = 0.0
                # The impact opposes the link's motion at the moment of contact (horizontal part).
                i0 = int(round(e["start"] * RATE_HZ))
                point_path = contact_point(origins, rotations, e["link"], e["fraction"], e["offset"])
                v = point_path[min(i0 + 1, n - 1)] - point_path[max(i0 - 1, 0)]
                v[2] = 0.0
                direction = np.tile(-unit(v) if np.linalg.norm(v) > 1e-9 else np.array([1.0, 0.0, 0.0]), (n, 1))
            f = level[:, None] * direction
            point = contact_point(origins, rotations, e["link"], e["fraction"], e["offset"])
            tau += joint_torques(origins, rotations, point, (1.0 - share) * f, e["link"])
            if share > 0.0:
                f_tool += share * f
                tau += joint_torques(origins, rotations, tip, share * f, 7)
        magnitude += np.abs(level)
        event_id[shape > 0.0] = k
    return tau, f_tool, tip, magnitude, event_id


# ---------------------------------------------------------------- one recording

def make_recording(motion, duration, seed, kind, events_fn=None, event_starts=()):
    rng = np.random.RandomState(seed)
    n = int(round(duration * RATE_HZ))
    t = np.arange(n) / RATE_HZ
    q_cmd = commanded_motion(motion, t, duration)
    events = events_fn(rng, event_starts) if events_fn else []
    tau_c, f_tool, _, force, event_id = apply_contacts(t, q_cmd, events)

    # Measured joints: tracking deflection under the external torque, plus encoder noise.
    q = q_cmd + tau_c / JOINT_STIFFNESS + rng.normal(0.0, Q_NOISE, size=(n, 7))
    origins, rotations = forward_kinematics(q)
    r_flange = rotations[7]
    p = origins[7] + np.einsum("nij,j->ni", r_flange, TOOL_TIP)
    o = quaternions(r_flange)

    # tau_ext = contact torques + model error (friction, inertia, bias) + noise.
    qd = np.gradient(q_cmd, 1.0 / RATE_HZ, axis=0)
    qdd = np.gradient(qd, 1.0 / RATE_HZ, axis=0)
    tau = tau_c + TAU_BIAS + TAU_FRICTION * np.tanh(qd / 0.05) + TAU_INERTIA * qdd
    tau += rng.normal(0.0, 1.0, size=(n, 7)) * TAU_NOISE

    # Wrist wrench in the sensor frame: tool contact + gravity compensation error + bias + noise.
    r_t = np.transpose(r_flange, (0, 2, 1))
    f_contact = np.einsum("nij,nj->ni", r_t, f_tool)
    m_contact = np.cross(np.tile(TOOL_TIP, (n, 1)), f_contact)
    f_grav = np.einsum("nij,j->ni", r_t, np.array([0.0, 0.0, -TOOL_MASS_ERROR * G]))
    m_grav = np.cross(np.tile(TOOL_COM, (n, 1)), f_grav)
    w = np.hstack([f_contact + f_grav, m_contact + m_grav]) + WRENCH_BIAS
    w += rng.normal(0.0, 1.0, size=(n, 6)) * WRENCH_NOISE

    # The written force has 0.1 mN resolution; an event spans the samples whose written force is > 0.
    event_id[np.round(force, 4) <= 0.0] = 0
    labels = np.full(n, "none", dtype=object)
    if kind != "free_air":
        for k in range(1, len(events) + 1):
            idx = np.flatnonzero(event_id == k)
            if kind == "collision":
                onset = idx[np.argmax(force[idx] > 1.0)]  # SPEC section 7: true force first exceeds 1 N
                last_labelled = onset + int(round(COLLISION_LABEL_S * RATE_HZ))
                labels[idx[idx < last_labelled]] = "collision"
                labels[idx[idx >= last_labelled]] = ""
            else:
                labels[idx] = kind
    force[event_id == 0] = 0.0
    return dict(t=t, p=p, o=o, tau=tau, w=w, q=q, label=labels, event=event_id, force=force, events=len(events))


def fmt_sig(v):
    return "%.9g" % v


def fmt_fixed(v):
    """Sensor values to 0.1 mNm / 0.1 mN: far below their noise, and a third shorter than %.9g."""
    s = ("%.4f" % v).rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def write_csv(path, rec, metadata):
    header = (["t", "px", "py", "pz", "qw", "qx", "qy", "qz"] + ["tau%d" % (j + 1) for j in range(7)] +
              ["fx", "fy", "fz", "mx", "my", "mz"] + ["q%d" % (j + 1) for j in range(7)] +
              ["label", "event", "contact_force"])
    lines = ["# %s: %s" % kv for kv in metadata]
    lines.append(",".join(header))
    for i in range(rec["t"].shape[0]):
        cells = [fmt_sig(rec["t"][i])]
        cells += [fmt_sig(v) for v in rec["p"][i]]
        cells += [fmt_sig(v) for v in rec["o"][i]]
        cells += [fmt_fixed(v) for v in rec["tau"][i]]
        cells += [fmt_fixed(v) for v in rec["w"][i]]
        cells += [fmt_sig(v) for v in rec["q"][i]]
        cells += [rec["label"][i], str(rec["event"][i]), fmt_fixed(rec["force"][i])]
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parent)
    parser.add_argument("--duration", type=float, default=14.0, help="length of each recording [s] (>= 14)")
    args = parser.parse_args()
    if args.duration < 14.0:
        parser.error("--duration must be at least 14 s to hold three separate contacts")
    d = args.duration
    # Contact onsets [s], spread over the run; each file draws its own jitter from its seed.
    base_starts = np.array([0.17, 0.47, 0.77]) * d
    specs = [
        ("free_air_1.csv", "pick_place", 101, "free_air", None, "free_air_1.csv"),
        ("free_air_2.csv", "sweep", 102, "free_air", None, "free_air_2.csv"),
        ("task_contact.csv", "pick_place", 103, "task_contact", task_events, "free_air_1.csv"),
        ("control_contact.csv", "pick_place", 104, "control_contact", control_events, "free_air_1.csv"),
        ("collision.csv", "pick_place", 105, "collision", collision_events, "free_air_1.csv"),
        # Held out from training by `cep demo` (metadata split: test): same task, other seeds.
        ("test_task_contact.csv", "pick_place", 203, "task_contact", task_events, "free_air_1.csv"),
        ("test_control_contact.csv", "pick_place", 204, "control_contact", control_events, "free_air_1.csv"),
        ("test_collision.csv", "pick_place", 205, "collision", collision_events, "free_air_1.csv"),
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    for name, motion, seed, kind, events_fn, reference in specs:
        jitter = np.random.RandomState(seed + 1000).uniform(-0.4, 0.4, size=3)
        rec = make_recording(motion, d, seed, kind, events_fn, base_starts + jitter)
        metadata = [("robot", "synthetic-7dof"), ("task", "synthetic_" + motion), ("kind", kind),
                    ("sample_rate_hz", "500"), ("contacts", str(rec["events"])), ("reference", reference),
                    ("seed", str(seed)), ("generator", "data/samples/generate_samples.py")]
        if name.startswith("test_"):
            metadata.append(("split", "test"))
        write_csv(args.out / name, rec, metadata)
        print("%s: %d rows, %d contacts" % (args.out / name, rec["t"].shape[0], rec["events"]))


if __name__ == "__main__":
    main()
