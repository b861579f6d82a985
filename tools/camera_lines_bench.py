#!/usr/bin/env python3
# Camera from Floor Lines measured on rendered clips, whose true camera is the shot's: floor lines
# along the world's X and Y (the tiles' edges of the clips' floor) projected by the true camera,
# their visible parts' ends moved as a click would (normal, --noise px), the camera solved from
# them and compared with the truth (focal length, pitch, roll).
"""Usage: /usr/bin/python3 tools/camera_lines_bench.py CLIP [CLIP ...] [--noise PX] [--trials N]
       [--lines N]

CLIP is a folder with shot.json. Runs without Blender (the add-on's core/camera_lines.py)."""
import argparse
import json
import os
import platform
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def _core():
    import types

    # The add-on's package imports bpy on import; its bpy-free core is loaded on its own.
    pkg = types.ModuleType("kagami")
    pkg.__path__ = [os.path.join(os.path.dirname(HERE), "addon", "kagami")]
    sys.modules.setdefault("kagami", pkg)  # run as a script: no add-on imported before
    from kagami.core import camera_lines, pose_math

    return camera_lines, pose_math


def visible_segment(pose_math, cam, a, b, samples=400):
    """The part of the world segment a-b the camera sees, as image ends, or None."""
    t = np.linspace(0, 1, samples)[:, None]
    pts = a + t * (b - a)
    uv, z = pose_math.project(cam, pts)
    ok = (
        (z > 0.1) & (uv[:, 0] >= 0) & (uv[:, 0] <= cam["width"] - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= cam["height"] - 1)
    )
    if ok.sum() < 2:
        return None
    idx = np.flatnonzero(ok)
    seg = np.array([uv[idx[0]], uv[idx[-1]]])
    return seg if np.linalg.norm(seg[1] - seg[0]) > 0.15 * cam["width"] else None


def floor_lines(pose_math, cam, count):
    """Up to `count` visible lines along X and along Y on the floor's 0.5 m grid near the view."""
    m = np.asarray(cam["world_to_camera"], dtype=float)
    eye = -m[:3, :3].T @ m[:3, 3]
    axis = m[:3, :3].T @ [0, 0, 1]
    ahead = eye[:2] + axis[:2] / max(np.linalg.norm(axis[:2]), 1e-9) * 5.0
    groups = []
    for along in (0, 1):
        found = []
        for k in np.arange(-10, 10.5, 0.5):
            offset = np.round(ahead[1 - along] * 2) / 2 + k
            a, b = np.zeros(3), np.zeros(3)
            a[along], b[along] = ahead[along] - 15, ahead[along] + 15
            a[1 - along] = b[1 - along] = offset
            seg = visible_segment(pose_math, cam, a, b)
            if seg is not None:
                found.append(seg)
        # Spread over the view: every few of the visible ones.
        if len(found) > count:
            found = [found[int(i)] for i in np.linspace(0, len(found) - 1, count)]
        groups.append(found)
    return groups


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("clips", nargs="+")
    p.add_argument("--noise", type=float, default=1.0, help="px of click error on each end (normal, per axis)")
    p.add_argument("--trials", type=int, default=50)
    p.add_argument("--lines", type=int, default=3, help="lines marked per group")
    a = p.parse_args(argv)
    camera_lines, pose_math = _core()
    rng = np.random.default_rng(7)
    print(
        f"Camera from Floor Lines on {platform.node()}: {a.lines} lines per group, ends {a.noise:g} px off, "
        f"{a.trials} trials per clip (mean |error|, worst)"
    )
    print(f"{'clip':<10} {'size':>9} {'true f':>7} {'pitch':>6} {'focal %':>15} {'pitch deg':>13} {'roll deg':>13}")
    rows = []
    for clip in a.clips:
        with open(os.path.join(clip, "shot.json"), encoding="utf-8") as f:
            cam = json.load(f)["camera"]
        ga, gb = floor_lines(pose_math, cam, a.lines)
        pitch, roll = camera_lines.pitch_roll(np.asarray(cam["world_to_camera"], dtype=float)[:3, :3])
        ef, ep, er, refused = [], [], [], 0
        for _ in range(a.trials):
            na = [s + rng.normal(0, a.noise, (2, 2)) for s in ga]
            nb = [s + rng.normal(0, a.noise, (2, 2)) for s in gb]
            try:
                got = camera_lines.solve(na, nb, cam["width"], cam["height"], cx=cam["cx"], cy=cam["cy"])
            except camera_lines.CameraLinesError:
                refused += 1
                continue
            ef.append(100 * abs(got["fx"] - cam["fx"]) / cam["fx"])
            ep.append(abs(got["pitch_deg"] - pitch))
            er.append(abs(got["roll_deg"] - roll))
        name = os.path.basename(os.path.normpath(clip))
        row = {
            "clip": name,
            "lines": [len(ga), len(gb)],
            "focal_err_pct": [float(np.mean(ef)), float(np.max(ef))] if ef else None,
            "pitch_err_deg": [float(np.mean(ep)), float(np.max(ep))] if ep else None,
            "roll_err_deg": [float(np.mean(er)), float(np.max(er))] if er else None,
            "refused": refused,
        }
        rows.append(row)
        if not ef:
            print(f"{name:<10} refused in every trial ({len(ga)} + {len(gb)} lines)")
            continue
        print(
            f"{name:<10} {cam['width']:>4}x{cam['height']:<4} {cam['fx']:>7.0f} {pitch:>6.1f} "
            f"{np.mean(ef):>7.2f} ({np.max(ef):>5.2f}) {np.mean(ep):>6.2f} ({np.max(ep):>4.2f}) "
            f"{np.mean(er):>6.2f} ({np.max(er):>4.2f})" + (f"  refused {refused}" if refused else "")
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
