# The solve with the camera found from the person against the solve with the true camera (a
# benchmark tool, not in the add-on zip): docs/benchmarks.md, "Camera from the person".
"""Solve rendered clips with the camera kagami-camera found and with their true camera.

    python3 tools/camera_solve_bench.py --cameras WORK CLIP_DIR... [--build build]

WORK holds CLIP.camera.json for each clip (kagami-camera-bench --out-cameras --work WORK). The
found camera has its own world (origin under the person, optical axis along +Y); it is put in
the clip's world where the true camera stands on the floor plan and facing the same way, with
the focal length, principal point, pitch, roll and height found. The shot's keys (the truth's)
stay as they are, so the difference between the two solves is the camera's error alone. Each
solve is scored by kagami-eval (MPJPE mm over the frames between keys).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np


def parse_args(argv):
    p = argparse.ArgumentParser(prog="camera_solve_bench.py", description=__doc__.splitlines()[0])
    p.add_argument("clips", nargs="+", help="folders with shot.json, truth.json and the footage")
    p.add_argument("--cameras", required=True, help="folder with CLIP.camera.json (kagami-camera/1)")
    p.add_argument(
        "--build", default=os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "build")
    )
    return p.parse_args(argv)


def placed_camera(true_camera, found_camera):
    """The found camera (a shot camera dict in its own world) moved into the true camera's world:
    the true camera's floor position and heading, the found camera's rotation about its heading,
    height and intrinsics."""
    wt = np.array(true_camera["world_to_camera"], dtype=float)
    wf = np.array(found_camera["world_to_camera"], dtype=float)
    rt, rf = wt[:3, :3], wf[:3, :3]
    centre_true = -rt.T @ wt[:3, 3]
    centre_found = -rf.T @ wf[:3, 3]

    def heading(r):  # the optical axis's direction on the floor plan, radians from +X
        return math.atan2(r[2, 1], r[2, 0])

    turn = heading(rt) - heading(rf)  # about Z, found world -> true world
    c, s = math.cos(turn), math.sin(turn)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    rotation = rf @ rz.T
    centre = np.array([centre_true[0], centre_true[1], centre_found[2]])
    w = np.eye(4)
    w[:3, :3] = rotation
    w[:3, 3] = -rotation @ centre
    return dict(found_camera, world_to_camera=w.tolist())


def solve_and_score(build, shot_path, truth_path, motion_path):
    for cmd in (
        [os.path.join(build, "kagami-solve"), shot_path, "-o", motion_path, "--quiet"],
        [os.path.join(build, "kagami-eval"), "--shot", shot_path, "--truth", truth_path, motion_path, "--json"],
    ):
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            last = (run.stderr.strip().splitlines() or ["(no message)"])[-1]
            sys.exit(f"camera_solve_bench: {os.path.basename(cmd[0])} failed: {last}")
    return json.loads(run.stdout)[motion_path]


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    print(
        "| clip | focal % off | height cm off | pitch ° off | roll ° off | MPJPE mm, true camera | found camera | × |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    with tempfile.TemporaryDirectory(prefix="kagami-camera-solve-") as work:
        for clip in args.clips:
            name = os.path.basename(os.path.abspath(clip))
            camera_path = os.path.join(args.cameras, name + ".camera.json")
            if not os.path.exists(camera_path):
                sys.exit(f"camera_solve_bench: {camera_path} is missing (kagami-camera-bench --out-cameras)")
            with open(os.path.join(clip, "shot.json"), encoding="utf-8") as f:
                shot = json.load(f)
            with open(camera_path, encoding="utf-8") as f:
                found = json.load(f)
            shot["footage"] = os.path.abspath(os.path.join(clip, shot["footage"]))
            truth_path = os.path.join(clip, "truth.json")
            scores = {}
            for label, camera in (("true", shot["camera"]), ("found", placed_camera(shot["camera"], found["camera"]))):
                path = os.path.join(work, f"{name}.{label}.shot.json")
                with open(path, "w", encoding="utf-8") as f:
                    json.dump(dict(shot, camera=camera), f)
                scores[label] = solve_and_score(
                    args.build, path, truth_path, os.path.join(work, f"{name}.{label}.motion.json")
                )["mpjpe_mm"]
            wt = np.array(shot["camera"]["world_to_camera"], dtype=float)
            r = wt[:3, :3]
            true_pitch = math.degrees(math.asin(max(-1.0, min(1.0, r[2, 2]))))
            true_roll = math.degrees(math.atan2(r[0, 2], -r[1, 2]))
            true_height = float((-r.T @ wt[:3, 3])[2])
            e = found["estimate"]
            print(
                f"| `{name}` | {100 * (e['focal_px'] / shot['camera']['fx'] - 1):+.1f} "
                f"| {100 * (e['height_m'] - true_height):+.1f} | {e['pitch_deg'] - true_pitch:+.2f} "
                f"| {e['roll_deg'] - true_roll:+.2f} | {scores['true']:.1f} | {scores['found']:.1f} "
                f"| {scores['found'] / scores['true']:.2f} |"
            )


if __name__ == "__main__":
    main()
