#!/usr/bin/env python3
"""How good the paper mode's parameters could be at best (docs/solver.md, "Modes").

For each SHOT/TRUTH pair: the MPJPE over the non-keyframe frames between the first and last key
of two keyframe splines through the shot's keys (knots at the keys only, the key values fixed):
  catmull_rom  Catmull-Rom tangents, as `kagami-solve --interpolate-only` gives (the baseline);
  best         each segment's two tangents fitted to the truth by least squares, per track
               component (quaternion components, normalised when evaluated) - the best the paper
               mode's free parameters, the handles, could reach, up to that per-component fit.
Needs numpy and the staged add-on package (its native module and its bpy-free core):
  PYTHONPATH=build/addon /usr/bin/python3 tools/spline_ceiling.py SHOT TRUTH [SHOT TRUTH ...]
"""
import json
import sys

import numpy as np

from kagami import kagami_native
from kagami.core.shot_io import aligned_quaternions, catmull_rom_track


def hermite_basis(s):
    return (2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2)


def continuous(values):
    """Quaternion rows flipped onto one hemisphere, row to row (rows of other sizes as they are)."""
    return np.array(aligned_quaternions(values)) if values.shape[1] == 4 else values


def tracks_of(frames):
    """{track: rows per frame}: the root position and rotation and every link's rotation."""
    out = {
        "root_position": np.array([f["root_position"] for f in frames], float),
        "root_rotation": np.array([f["root_rotation"] for f in frames], float),
    }
    for link in frames[0]["rotations"]:
        out[link] = np.array([f["rotations"][link] for f in frames], float)
    return out


def spline(knots, values, tangents, t):
    """Cubic Hermite through (knots, values) with per-knot tangents, at frame t."""
    i = min(int(np.searchsorted(knots, t, side="right")) - 1, len(knots) - 2)
    d = knots[i + 1] - knots[i]
    h00, h10, h01, h11 = hermite_basis((t - knots[i]) / d)
    return h00 * values[i] + h10 * d * tangents[i][1] + h01 * values[i + 1] + h11 * d * tangents[i + 1][0]


def catmull_rom(knots, values):
    """Per knot (in, out) tangents of the Catmull-Rom spline, the add-on's (and the solver's)."""
    track = catmull_rom_track(knots, values)
    return [[np.array(m_in), np.array(m_out)] for m_in, m_out in zip(track["tangent_in"], track["tangent_out"])]


def best_fit(knots, values, frames, truth_rows):
    """Per segment and component, the out-tangent of its first knot and the in-tangent of its
    last by least squares against the truth on the frames inside it."""
    out = [[np.zeros(values.shape[1]), np.zeros(values.shape[1])] for _ in knots]
    for i in range(len(knots) - 1):
        a, b = knots[i], knots[i + 1]
        inside = [j for j, f in enumerate(frames) if a < f < b]
        if not inside:
            continue
        d = b - a
        h00, h10, h01, h11 = hermite_basis((np.array([frames[j] for j in inside], float) - a) / d)
        basis = np.stack([h10 * d, h11 * d], axis=1)
        target = truth_rows[inside] - np.outer(h00, values[i]) - np.outer(h01, values[i + 1])
        m, *_ = np.linalg.lstsq(basis, target, rcond=None)
        out[i][1], out[i + 1][0] = m[0], m[1]
    return out


def mpjpe(shot, truth, kind):
    frames = sorted(f["frame"] for f in truth["frames"])
    by_frame = {f["frame"]: f for f in truth["frames"]}
    keys = sorted({k["frame"] for k in shot["keyframes"]})
    key_frames = {k["frame"]: k for k in shot["keyframes"]}
    knots = np.array(keys, float)
    key_tracks = {name: continuous(v) for name, v in tracks_of([key_frames[k] for k in keys]).items()}
    truth_tracks = tracks_of([by_frame[f] for f in frames])
    fitted = {}
    for name, values in key_tracks.items():
        # The truth on the keys' hemisphere, frame by frame.
        rows = truth_tracks[name]
        if rows.shape[1] == 4:
            for j, f in enumerate(frames):
                k = min(int(np.searchsorted(knots, f, side="right")) - 1, len(keys) - 1)
                if rows[j] @ values[k] < 0:
                    rows[j] = -rows[j]
        tangents = catmull_rom(knots, values) if kind == "catmull_rom" else best_fit(knots, values, frames, rows)
        fitted[name] = (values, tangents)
    links = list(by_frame[frames[0]]["rotations"])
    total, count = 0.0, 0
    for f in frames:
        if f in key_frames or f < keys[0] or f > keys[-1]:
            continue

        def at(name, unit=True):
            v = spline(knots, fitted[name][0], fitted[name][1], f)
            return list(v / np.linalg.norm(v)) if unit else list(v)

        pose = {
            "root_position": at("root_position", unit=False),
            "root_rotation": at("root_rotation"),
            "rotations": {link: at(link) for link in links},
        }
        joints = kagami_native.forward_kinematics(shot["body"], pose)["joints"]
        for link, p in joints.items():
            total += np.linalg.norm(np.array(p) - np.array(by_frame[f]["joints"][link]))
            count += 1
    return 1000.0 * total / count


def main(argv):
    if len(argv) < 2 or len(argv) % 2:
        sys.exit(__doc__)
    print("| shot | keys | Catmull-Rom mm | best tangents mm | × Catmull-Rom |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for shot_path, truth_path in zip(argv[0::2], argv[1::2]):
        with open(shot_path) as f:
            shot = json.load(f)
        with open(truth_path) as f:
            truth = json.load(f)
        base, best = mpjpe(shot, truth, "catmull_rom"), mpjpe(shot, truth, "best")
        print(f"| {shot_path} | {len(shot['keyframes'])} | {base:.1f} | {best:.1f} | {best / base:.2f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
