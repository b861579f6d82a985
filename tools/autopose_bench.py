# The Auto Pose benchmark (a benchmark tool, not in the add-on zip): the rig fitted to one frame's
# landmarks (kagami_native.pose_from_landmarks, what Pose from Landmarks and Auto Keys run)
# against the clip's truth at that frame.
"""Score Auto Pose's proposed keys against the truth of clips with known motion. Plain Python with
the build's staged add-on on PYTHONPATH:

    PYTHONPATH=build/addon python3 tools/autopose_bench.py CLIP_DIR... [--every 4] [--auto-keys 20] [--options JSON]
        [--rekey N] [--build build]

Each CLIP_DIR holds shot.json and truth.json (a sample or a make_shot.py clip). Its landmarks
are made with build/kagami-landmarks when CLIP_DIR/shot.landmarks.json is missing. For every
--every-th frame of the range: the pose fitted with no prior, and with the prior Pose from
Landmarks uses between keys (the keyframe spline through the shot's keys, or with --rekey N
through the truth's poses every N frames, from kagami-solve --interpolate-only); per clip and
over all, the mean MPJPE (mm, every joint and tip), the same with the whole-body offset taken
off, and the mean absolute depth offset (mm, the offset along the camera's viewing axis).

With --auto-keys N it also keys each shot by Auto Pose alone every N frames (no prior, as Auto
Keys on an unkeyed rig), solves it with kagami-solve and scores it with kagami-eval beside the
same solve from the truth's poses at the same frames, and both keyframe splines.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from kagami import native


def parse_args(argv):
    p = argparse.ArgumentParser(prog="autopose_bench.py", description=__doc__.splitlines()[0])
    p.add_argument("clips", nargs="+", help="folders with shot.json and truth.json")
    p.add_argument("--every", type=int, default=4, help="score every N-th frame of the range")
    p.add_argument("--auto-keys", type=int, default=0, metavar="N", help="also solve shots keyed every N frames")
    p.add_argument("--options", default="{}", help="Auto Pose options as JSON, e.g. '{\"world_sigma\": 0.1}'")
    p.add_argument(
        "--rekey",
        type=int,
        default=0,
        metavar="N",
        help="key each shot from its truth every N frames (the first and last included) instead of its own keys",
    )
    p.add_argument(
        "--build", default=os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "build")
    )
    return p.parse_args(argv)


def _points(kn, body, pose):
    k = kn.forward_kinematics(body, pose)
    return np.array([k["joints"][n] for n in sorted(k["joints"])] + [k["tips"][n] for n in sorted(k["tips"])])


def _errors(kn, body, camera, pose, truth):
    """(MPJPE mm, MPJPE with the whole-body offset off mm, |depth offset| mm)."""
    a, b = _points(kn, body, pose), _points(kn, body, truth)
    offset = (a - b).mean(axis=0)
    r = np.array(camera["world_to_camera"], dtype=float).reshape(4, 4)[:3, :3]
    depth = float(abs((r @ offset)[2]))
    return (
        1000 * float(np.linalg.norm(a - b, axis=1).mean()),
        1000 * float(np.linalg.norm(a - offset - b, axis=1).mean()),
        1000 * depth,
    )


def _run(cmd):
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        last = (run.stderr.strip().splitlines() or ["(no message)"])[-1]
        sys.exit(f"autopose_bench: {os.path.basename(cmd[0])} failed: {last}")


def _key_frames(shot, every):
    """Every `every`-th frame of the shot's range, the last included."""
    first, last = shot["frames"]
    return sorted(set(range(first, last + 1, every)) | {last})


def _truth_key(truth, frame):
    """The truth's pose at `frame` as a keyframe."""
    return {"frame": frame, **{k: truth[frame][k] for k in ("root_position", "root_rotation", "rotations")}}


def load_clip(args, kn, clip, work):
    """One clip's files, read once: {"dir", "name", "shot_path", "truth_path", "shot", "truth"
    (by frame), "body", "landmarks" (the clip's shot.landmarks.json, else made in `work`)}."""
    c = {"dir": clip, "name": os.path.basename(os.path.abspath(clip))}
    c["shot_path"], c["truth_path"] = os.path.join(clip, "shot.json"), os.path.join(clip, "truth.json")
    with open(c["shot_path"], encoding="utf-8") as f:
        c["shot"] = json.load(f)
    with open(c["truth_path"], encoding="utf-8") as f:
        c["truth"] = {p["frame"]: p for p in json.load(f)["frames"]}
    c["body"] = c["shot"].get("body") or kn.default_body()
    if args.rekey:
        keys = [_truth_key(c["truth"], f) for f in _key_frames(c["shot"], args.rekey)]
        footage = os.path.abspath(os.path.join(clip, c["shot"]["footage"]))
        c["shot"] = dict(c["shot"], keyframes=keys, footage=footage)
        c["shot_path"] = os.path.join(work, c["name"] + f".keys{args.rekey}.shot.json")
        with open(c["shot_path"], "w", encoding="utf-8") as f:
            json.dump(c["shot"], f)
    c["landmarks"] = os.path.join(clip, "shot.landmarks.json")
    if not os.path.exists(c["landmarks"]):
        c["landmarks"] = os.path.join(work, c["name"] + ".landmarks.json")
        _run([os.path.join(args.build, "kagami-landmarks"), c["shot_path"], "-o", c["landmarks"], "--quiet"])
    return c


def score_clip(args, kn, c, work):
    shot_path, shot, truth, body, landmarks = c["shot_path"], c["shot"], c["truth"], c["body"], c["landmarks"]
    spline_path = os.path.join(work, c["name"] + ".spline.json")
    _run([os.path.join(args.build, "kagami-solve"), shot_path, "-o", spline_path, "--interpolate-only"])
    with open(spline_path, encoding="utf-8") as f:
        spline = {p["frame"]: p for p in json.load(f)["frames"]}
    keys = {k["frame"] for k in shot["keyframes"]}
    rows = {"no prior": [], "keys' prior": [], "the keys' spline alone": []}
    refused = 0
    for frame in range(shot["frames"][0], shot["frames"][1] + 1, args.every):
        if frame in keys or frame not in truth:
            continue
        if frame in spline:
            rows["the keys' spline alone"].append(_errors(kn, body, shot["camera"], spline[frame], truth[frame]))
        for name, prior in (("no prior", None), ("keys' prior", spline.get(frame))):
            try:
                fit = kn.pose_from_landmarks(landmarks, frame, body, shot["camera"], prior, args.fit_options)
            except ValueError:
                refused += 1
                continue
            rows[name].append(_errors(kn, body, shot["camera"], fit["pose"], truth[frame]))
    return rows, refused


def _solve_and_score(args, shot_path, truth_path, work, name):
    """{"solve": MPJPE mm, "spline": MPJPE mm} of kagami-solve and --interpolate-only."""
    out = {}
    for label, flags in (("solve", []), ("spline", ["--interpolate-only"])):
        motion = os.path.join(work, f"{name}.{label}.json")
        _run([os.path.join(args.build, "kagami-solve"), shot_path, "-o", motion] + flags)
        run = subprocess.run(
            [os.path.join(args.build, "kagami-eval"), "--shot", shot_path, "--truth", truth_path, motion, "--json"],
            capture_output=True,
            text=True,
        )
        if run.returncode != 0:
            sys.exit(f"autopose_bench: kagami-eval failed: {run.stderr.strip()}")
        out[label] = json.loads(run.stdout)[motion]["mpjpe_mm"]
    return out


def auto_keyed(args, kn, c, work):
    """The clip's shot keyed every --auto-keys frames by Auto Pose and by the truth, solved and
    scored: {"auto": {...}, "truth": {...}} (see _solve_and_score), or None when a frame is refused."""
    shot, truth, body, landmarks, name = c["shot"], c["truth"], c["body"], c["landmarks"], c["name"]
    frames = _key_frames(shot, args.auto_keys)
    scores = {}
    for source in ("auto", "truth"):
        keys = []
        for frame in frames:
            if source == "truth":
                keys.append(_truth_key(truth, frame))
                continue
            try:
                pose = kn.pose_from_landmarks(landmarks, frame, body, shot["camera"], None, args.fit_options)["pose"]
            except ValueError as exc:
                print(f"autopose_bench: {name} frame {frame}: {exc}", file=sys.stderr)
                return None
            keys.append({"frame": frame, **pose})
        keyed = dict(shot, keyframes=keys)
        keyed["footage"] = os.path.abspath(os.path.join(c["dir"], shot["footage"]))
        path = os.path.join(work, f"{name}.{source}-keys.shot.json")
        with open(path, "w", encoding="utf-8") as f:
            json.dump(keyed, f)
        scores[source] = _solve_and_score(args, path, c["truth_path"], work, f"{name}.{source}")
    return scores


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    for clip in args.clips:
        for name in ("shot.json", "truth.json"):
            if not os.path.isfile(os.path.join(clip, name)):
                sys.exit(f"autopose_bench: {clip}: no {name} (a folder of make_shot.py or a sample)")
    try:
        args.fit_options = json.loads(args.options) or None
    except json.JSONDecodeError as exc:
        sys.exit(f"autopose_bench: --options: not JSON ({exc.msg})")
    kn = native.require("pose_from_landmarks")
    total = {"no prior": [], "keys' prior": [], "the keys' spline alone": []}
    print("| clip | frames | prior | MPJPE mm | offset off mm | depth offset mm |")
    print("| --- | ---: | --- | ---: | ---: | ---: |")
    with tempfile.TemporaryDirectory(prefix="kagami-autopose-") as work:
        clips = [load_clip(args, kn, clip, work) for clip in args.clips]
        for c in clips:
            rows, refused = score_clip(args, kn, c, work)
            name = c["name"]
            for prior, errs in rows.items():
                total[prior] += errs
                m = np.mean(errs, axis=0) if errs else [float("nan")] * 3
                print(f"| {name} | {len(errs)} | {prior} | {m[0]:.1f} | {m[1]:.1f} | {m[2]:.1f} |")
            if refused:
                print(f"| {name} | {refused} refused | | | | |")
        for prior, errs in total.items():
            m = np.mean(errs, axis=0)
            print(f"| all | {len(errs)} | {prior} | {m[0]:.1f} | {m[1]:.1f} | {m[2]:.1f} |")
        if args.auto_keys:
            print(f"\nKeys every {args.auto_keys} frames, MPJPE mm over the frames between them (kagami-eval):\n")
            print("| clip | Auto Pose keys: solve | spline | the truth's keys: solve | spline |")
            print("| --- | ---: | ---: | ---: | ---: |")
            for c in clips:
                s = auto_keyed(args, kn, c, work)
                name = c["name"]
                if s is None:
                    print(f"| {name} | refused | | | |")
                    continue
                print(
                    f"| {name} | {s['auto']['solve']:.1f} | {s['auto']['spline']:.1f} | "
                    f"{s['truth']['solve']:.1f} | {s['truth']['spline']:.1f} |"
                )


if __name__ == "__main__":
    main()
