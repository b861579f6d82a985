#!/usr/bin/env python3
# Fit Body to Landmarks measured on rendered clips, where the true body is the shot's: the body an
# artist starts from (kagami_native.default_body at the person's true height and the shot's mass),
# that body fitted to the clip's landmarks, each against the truth (mm per dimension).
"""Usage: /usr/bin/python3 tools/body_fit_bench.py BUILD CLIP [CLIP ...] [--work DIR] [--json OUT]

CLIP is a folder with shot.json (its body the truth). The landmarks are made with BUILD's
kagami-landmarks into --work (kept, reused on the next run)."""
import argparse
import json
import os
import platform
import subprocess
import sys

import numpy as np


def stature(body):
    """Rest height from the lowest to the highest joint or tip, with the root at rest."""
    from kagami.core import pose_math

    _, joints, tips = pose_math.world_frames(body, pose_math.identity_pose(body))
    points = np.vstack([joints, tips])
    return float(points[:, 2].max() - points[:, 2].min())


def landmarks_for(build, clip, work):
    name = os.path.basename(os.path.normpath(clip))
    path = os.path.join(work, f"{name}.landmarks.json")
    if not os.path.isfile(path):
        subprocess.run(
            [os.path.join(build, "kagami-landmarks"), os.path.join(clip, "shot.json"), "-o", path, "--quiet"],
            check=True,
        )
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("build")
    p.add_argument("clips", nargs="+")
    p.add_argument("--work", default="/tmp/kagami-body-fit")
    p.add_argument("--json")
    a = p.parse_args(argv)
    sys.path.insert(0, os.path.join(a.build, "addon"))
    from kagami import native
    from kagami.core import body_fit as bf

    kn = native.require("default_body")
    os.makedirs(a.work, exist_ok=True)
    rows = []
    for clip in a.clips:
        with open(os.path.join(clip, "shot.json"), encoding="utf-8") as f:
            truth = json.load(f)["body"]
        mass = sum(float(link["mass"]) for link in truth["links"])
        start = kn.default_body(height=stature(truth), mass=mass)
        landmarks = landmarks_for(a.build, clip, a.work)
        measured = bf.measure(landmarks["frames"])
        fitted, _ = bf.fit(start, measured)
        t, s, g = bf.dimensions(truth), bf.dimensions(start), bf.dimensions(fitted)
        row = {"clip": os.path.basename(os.path.normpath(clip)), "height_m": round(stature(truth), 3), "dims": {}}
        for k in t:
            row["dims"][k] = {
                "truth_mm": round(1000 * t[k], 1),
                "start_err_mm": round(1000 * (s[k] - t[k]), 1),
                "fitted_err_mm": round(1000 * (g[k] - t[k]), 1),
                "frames": measured.get(k, (0, 0))[1],
            }
        rows.append(row)
    names = list(rows[0]["dims"])
    print(
        f"Fit Body to Landmarks on {platform.node()} ({platform.processor() or platform.machine()}): error against the true body, mm"
    )
    print(f"{'clip':<10} {'height':>6}  " + " ".join(f"{n:>17}" for n in names) + "   mean |err|")
    means = {"start": [], "fitted": []}
    for row in rows:
        cells, errs_s, errs_f = [], [], []
        for n in names:
            d = row["dims"][n]
            cells.append(f"{d['start_err_mm']:+7.0f} -> {d['fitted_err_mm']:+5.0f}")
            errs_s.append(abs(d["start_err_mm"]))
            errs_f.append(abs(d["fitted_err_mm"]))
        row["mean_abs_start_mm"] = round(float(np.mean(errs_s)), 1)
        row["mean_abs_fitted_mm"] = round(float(np.mean(errs_f)), 1)
        means["start"].append(row["mean_abs_start_mm"])
        means["fitted"].append(row["mean_abs_fitted_mm"])
        print(
            f"{row['clip']:<10} {row['height_m']:>6.2f}  "
            + " ".join(f"{c:>17}" for c in cells)
            + f"   {row['mean_abs_start_mm']:.0f} -> {row['mean_abs_fitted_mm']:.0f}"
        )
    print(
        f"mean over {len(rows)} clips: default body {np.mean(means['start']):.0f} mm, "
        f"fitted {np.mean(means['fitted']):.0f} mm (start -> fitted per cell)"
    )
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump({"rows": rows, "machine": platform.node()}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
