#!/usr/bin/python3
# Peak memory of long and large shots: makes synthetic long footage from samples/walk (its
# 75 frames played forwards, backwards, forwards, ... to the length asked, so the person never
# jumps, keys every 10 frames as the sample's), optionally scaled up and padded to 1280x720 or
# 1920x1080 (the camera scaled with it), solves each with kagami-solve under /usr/bin/time -v and
# prints frames, size, peak resident memory and wall time (--score: and the MPJPE against the
# sample's truth played the same way).
"""Peak memory of kagami-solve on long and large synthetic shots.

    /usr/bin/python3 tools/memory_bench.py [--bin build] [--frames 100 1000 3000]
        [--sizes 640x480 1280x720 1920x1080] [--mode default] [--set KEY=JSON ...]
        [--interpolate-only] [--work DIR] [--score]

The clips and shots are made once in --work (default /tmp/kagami-memory-bench) and reused.
Not part of the test suite: a 3,000-frame solve takes a long time.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
WALK = os.path.join(REPO, "samples", "walk")
WALK_FRAMES = 75


def walk_frame(f):
    """The walk sample's frame (1-75) that frame f (from 1) of the ping-pong clip shows."""
    period = 2 * (WALK_FRAMES - 1)
    p = (f - 1) % period
    return 1 + (p if p < WALK_FRAMES else period - p)


def make_clip(work, frames, width, height):
    """footage.mp4 of `frames` images at width x height; returns the shot folder."""
    folder = os.path.join(work, "%dx%d-%d" % (width, height, frames))
    clip = os.path.join(folder, "footage.mp4")
    shot_path = os.path.join(folder, "shot.json")
    if os.path.exists(shot_path):
        return folder
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(WALK, "shot.json")) as f:
        shot = json.load(f)
    w0, h0 = shot["camera"]["width"], shot["camera"]["height"]
    scale = height / h0
    sw = int(round(w0 * scale))
    if sw > width:
        raise SystemExit("%dx%d: narrower than the sample's aspect" % (width, height))
    pad = (width - sw) // 2
    # Forwards then backwards, the turning frames not doubled: select the frames by index.
    order = [walk_frame(f) - 1 for f in range(1, frames + 1)]
    # ffmpeg: decode the sample once to PNGs, then write the clip from a list of them.
    png = os.path.join(work, "walk-png")
    if not os.path.exists(os.path.join(png, "%04d.png" % WALK_FRAMES)):
        os.makedirs(png, exist_ok=True)
        subprocess.run(
            ["ffmpeg", "-v", "error", "-y", "-i", os.path.join(WALK, "footage.mp4"), os.path.join(png, "%04d.png")],
            check=True,
        )
    listing = os.path.join(folder, "frames.txt")
    with open(listing, "w") as f:
        for i in order:
            f.write("file '%s'\nduration %.6f\n" % (os.path.join(png, "%04d.png" % (i + 1)), 1.0 / shot["fps"]))
    vf = "scale=%d:%d:flags=bicubic,pad=%d:%d:%d:0" % (sw, height, width, height, pad)
    subprocess.run(
        ["ffmpeg", "-v", "error", "-y", "-f", "concat", "-safe", "0", "-i", listing, "-vf", vf]
        + ["-r", str(shot["fps"]), "-frames:v", str(frames), "-c:v", "libx264", "-crf", "18", "-pix_fmt", "yuv420p"]
        + [clip],
        check=True,
    )
    os.remove(listing)
    cam = shot["camera"]
    cam["width"], cam["height"] = width, height
    cam["fx"] *= scale
    cam["fy"] *= scale
    # Pixel centres: x' = (x + 0.5) s - 0.5 + pad.
    cam["cx"] = (cam["cx"] + 0.5) * scale - 0.5 + pad
    cam["cy"] = (cam["cy"] + 0.5) * scale - 0.5
    keys = {k["frame"]: k for k in shot["keyframes"]}
    shot["keyframes"] = []
    for f in range(1, frames + 1):
        k = keys.get(walk_frame(f))
        if k is not None:
            shot["keyframes"].append(dict(k, frame=f))
    shot["frames"] = [1, frames]
    shot["first_frame"] = 1
    shot["footage"] = "footage.mp4"
    shot.pop("footage_frames", None)
    # The truth the same way: frame f is the sample's truth at walk_frame(f).
    with open(os.path.join(WALK, "truth.json")) as f:
        truth = json.load(f)
    by_frame = {t["frame"]: t for t in truth["frames"]}
    truth["frames"] = [dict(by_frame[walk_frame(f)], frame=f) for f in range(1, frames + 1)]
    with open(os.path.join(folder, "truth.json"), "w") as f:
        json.dump(truth, f)
    with open(shot_path, "w") as f:
        json.dump(shot, f)
    return folder


def score(binary, folder):
    """MPJPE (mm) of the folder's motion against its truth, over the frames between keys."""
    run = subprocess.run(
        [os.path.join(binary, "kagami-eval"), "--shot", os.path.join(folder, "shot.json")]
        + ["--truth", os.path.join(folder, "truth.json"), os.path.join(folder, "motion.json"), "--json"],
        stdout=subprocess.PIPE,
        text=True,
        check=True,
    )
    return next(iter(json.loads(run.stdout).values()))["mpjpe_mm"]


def measure(binary, folder, extra):
    """(peak RSS bytes, wall seconds) of one solve."""
    out = os.path.join(folder, "motion.json")
    cmd = ["/usr/bin/time", "-v", os.path.join(binary, "kagami-solve"), os.path.join(folder, "shot.json")]
    cmd += ["-o", out, "--quiet"] + extra
    t0 = time.monotonic()
    run = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - t0
    if run.returncode != 0:
        sys.stderr.write(run.stderr)
        raise SystemExit("kagami-solve failed on %s" % folder)
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", run.stderr).group(1)) * 1024
    return rss, wall


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default=os.path.join(REPO, "build"), help="folder holding kagami-solve")
    ap.add_argument("--frames", type=int, nargs="+", default=[100, 1000, 3000])
    ap.add_argument("--sizes", nargs="+", default=["640x480", "1280x720", "1920x1080"])
    ap.add_argument("--mode", default="default", choices=["default", "paper"])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=JSON", help="passed to kagami-solve")
    ap.add_argument("--interpolate-only", action="store_true")
    ap.add_argument("--work", default="/tmp/kagami-memory-bench")
    ap.add_argument("--score", action="store_true", help="also the motion's MPJPE against the clip's truth")
    a = ap.parse_args()
    extra = ["--mode", a.mode]
    for s in a.set:
        extra += ["--set", s]
    if a.interpolate_only:
        extra.append("--interpolate-only")
    os.makedirs(a.work, exist_ok=True)
    print("kagami-solve %s, %s" % (os.path.join(a.bin, "kagami-solve"), " ".join(extra)))
    print(
        "%8s %10s %12s %10s %14s%s"
        % ("frames", "size", "peak RSS", "wall", "RSS per frame", "      MPJPE" if a.score else "")
    )
    for size in a.sizes:
        width, height = (int(v) for v in size.split("x"))
        for frames in a.frames:
            folder = make_clip(a.work, frames, width, height)
            rss, wall = measure(a.bin, folder, extra)
            mm = " %8.2f mm" % score(a.bin, folder) if a.score else ""
            print(
                "%8d %10s %9.2f GiB %8.1f s %11.2f MB%s" % (frames, size, rss / 2**30, wall, rss / frames / 1e6, mm),
                flush=True,
            )


if __name__ == "__main__":
    main()
