#!/usr/bin/python3
"""Kills Kagami's writers with SIGKILL at random moments and checks what is left under the
target name: the previous file byte for byte, or a complete new one, never part of one.

    /usr/bin/python3 tools/kill_test.py BUILD [--kills 20] [--tools solve,overlay,shot_io,landmarks,camera]
                                        [--seed 1] [--keep DIR]

Tools: solve (kagami-solve -> motion JSON), overlay (kagami-overlay -> MP4), shot_io (the
add-on's shot and motion export, core.shot_io.write_json), landmarks (kagami-landmarks ->
landmarks JSON), camera (kagami-camera -> camera JSON), composite (kagami-composite ->
MP4 + report JSON, headless Blender: slow, not in the default list). Each is first run to the
end once (its duration sets the kill times; half of the kills fall in its last fifth, where it
writes); every other kill starts with a previous file in place. Prints one line per tool and
exits 1 when any target was found half-written.
"""
import argparse
import glob
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.dirname(HERE)
TINY = os.path.join(SOURCE, "samples", "tiny")


def motion_complete(path, frames=24):
    with open(path, encoding="utf-8") as f:
        motion = json.load(f)
    return motion.get("format") == "kagami-motion/1" and len(motion["frames"]) == frames


def video_complete(path, frames=24):
    out = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-count_frames",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=nb_read_frames",
            "-of",
            "csv=p=0",
            path,
        ],
        capture_output=True,
        text=True,
    )
    return out.returncode == 0 and out.stdout.strip() == str(frames)


def shot_complete(path, keys):
    with open(path, encoding="utf-8") as f:
        shot = json.load(f)
    return shot.get("format") == "kagami-shot/1" and len(shot["keyframes"]) == keys


def landmarks_complete(path, frames=24):
    with open(path, encoding="utf-8") as f:
        landmarks = json.load(f)
    return landmarks.get("format") == "kagami-landmarks/1" and len(landmarks["frames"]) == frames


def camera_complete(path):
    with open(path, encoding="utf-8") as f:
        camera = json.load(f)
    return camera.get("format") == "kagami-camera/1" and len(camera["camera"]["world_to_camera"]) == 4


class Tool:
    """One writer: the command that writes `targets` in `work`, and how a complete one looks."""

    def __init__(self, name, command, targets, complete):
        self.name, self.command, self.targets, self.complete = name, command, targets, complete


def tools(build, work):
    solve = [os.path.join(build, "kagami-solve"), os.path.join(TINY, "shot.json")]
    reference = os.path.join(work, "reference-motion.json")
    big_keys = 4000
    # The add-on's package imports bpy on import; its bpy-free core is loaded on its own.
    shot_writer = (
        "import json, sys, types; pkg = types.ModuleType('kagami'); pkg.__path__ = [%r]; "
        "sys.modules['kagami'] = pkg; from kagami.core import shot_io; "
        "shot = json.load(open(%r)); shot['keyframes'] = shot['keyframes'][:1] * %d; "
        "shot_io.write_json(sys.argv[1], shot)"
        % (os.path.join(SOURCE, "addon", "kagami"), os.path.join(TINY, "shot.json"), big_keys)
    )
    return {
        "solve": Tool(
            "solve", lambda t: solve + ["-o", t[0], "--quiet"], ["motion.json"], lambda t: motion_complete(t[0])
        ),
        "overlay": Tool(
            "overlay",
            lambda t: [os.path.join(build, "kagami-overlay"), os.path.join(TINY, "shot.json"), reference, "-o", t[0]],
            ["overlay.mp4"],
            lambda t: video_complete(t[0]),
        ),
        "shot_io": Tool(
            "shot_io",
            lambda t: [sys.executable, "-c", shot_writer, t[0]],
            ["shot.json"],
            lambda t: shot_complete(t[0], big_keys),
        ),
        "landmarks": Tool(
            "landmarks",
            lambda t: [os.path.join(build, "kagami-landmarks"), os.path.join(TINY, "shot.json"), "-o", t[0], "--quiet"],
            ["landmarks.json"],
            lambda t: landmarks_complete(t[0]),
        ),
        # The camera from the person with the focal length known (the tiny sample is too short a
        # walk to fix it), from landmarks made once before (kill-tested as "landmarks").
        "camera": Tool(
            "camera",
            lambda t: [
                os.path.join(build, "kagami-camera"),
                os.path.join(TINY, "footage.mp4"),
                "--height",
                "1.64",
                "--focal",
                "368",
                "--landmarks",
                os.path.join(work, "reference-landmarks.json"),
                "-o",
                t[0],
                "--quiet",
            ],
            ["camera.json"],
            lambda t: camera_complete(t[0]),
        ),
        "composite": Tool(
            "composite",
            lambda t: [
                os.path.join(build, "kagami-composite"),
                os.path.join(TINY, "shot.json"),
                reference,
                "-o",
                t[0],
                "--samples",
                "1",
                "--frames",
                "1",
                "4",
                "--report",
                t[1],
            ],
            ["composite.mp4", "report.json"],
            lambda t: video_complete(t[0], 4) and json.load(open(t[1])),
        ),
    }


def run(command, timeout=None):
    return subprocess.run(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout, start_new_session=True
    )


def kill_at(command, delay):
    """Starts the command in its own process group and kills the group after `delay` s.
    Returns the seconds it took when it finished first, else None."""
    t0 = time.time()
    p = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        p.wait(timeout=delay)
        return time.time() - t0
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        return None


def try_tool(tool, work, kills, rng):
    folder = os.path.join(work, tool.name)
    os.makedirs(folder, exist_ok=True)
    targets = [os.path.join(folder, t) for t in tool.targets]
    t0 = time.time()
    if (
        run(tool.command(targets), timeout=1800).returncode != 0
        or not all(os.path.exists(t) for t in targets)
        or not tool.complete(targets)
    ):
        raise SystemExit(f"kill-test {tool.name}: the tool did not complete when left alone")
    duration = time.time() - t0
    previous = {t: open(t, "rb").read() for t in targets}
    counts = {"previous intact": 0, "new complete": 0, "none (no previous)": 0, "PREVIOUS LOST": 0, "HALF-WRITTEN": 0}
    leftovers, finished, delays, killed, k = 0, 0, [], 0, 0
    while killed < kills and k < 3 * kills:  # runs that finish before their kill do not count
        k += 1
        with_previous = k % 2 == 1
        for t in targets:
            if with_previous:
                with open(t, "wb") as f:
                    f.write(previous[t])
            elif os.path.exists(t):
                os.remove(t)
        late = k % 4 >= 2  # half the kills in the last fifth of the run, where it writes
        delay = (rng.uniform(0.8, 1.0) if late else rng.uniform(0.0, 1.0)) * duration
        delays.append(delay)
        took = kill_at(tool.command(targets), delay)
        if took is None:
            killed += 1
        else:
            finished += 1
            duration = min(duration, took)  # kill the next runs inside this shorter time
        for t in targets:
            if with_previous and os.path.exists(t) and open(t, "rb").read() == previous[t]:
                state = "previous intact"
            elif not os.path.exists(t):
                state = "PREVIOUS LOST" if with_previous else "none (no previous)"
            else:
                try:
                    state = "new complete" if tool.complete([*targets]) else "HALF-WRITTEN"
                except (OSError, ValueError, KeyError):
                    state = "HALF-WRITTEN"
            counts[state] += 1
        for part in glob.glob(os.path.join(folder, "*.part-*")):
            leftovers += 1
            if os.path.isdir(part):
                shutil.rmtree(part)
            else:
                os.remove(part)
    print(
        f"kill-test {tool.name}: {killed} kills in {k} runs ({finished} finished first; "
        f"{(k + 1) // 2} with a previous file; {len(targets)} target file(s) each) at "
        f"{min(delays):.2f}-{max(delays):.2f} s into a run of {duration:.2f} s: "
        + ", ".join(f"{n} {c}" for c, n in counts.items())
        + f"; temporary files left beside by the kills: {leftovers}",
        flush=True,
    )
    return counts["HALF-WRITTEN"] == 0 and counts["PREVIOUS LOST"] == 0 and killed >= kills


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("build", help="the build folder (kagami-solve, kagami-overlay, ...)")
    p.add_argument("--kills", type=int, default=20)
    p.add_argument("--tools", default="solve,overlay,shot_io,landmarks,camera")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--keep", help="work in this folder and keep it")
    a = p.parse_args()
    work = a.keep or tempfile.mkdtemp(prefix="kagami-kill-")
    os.makedirs(work, exist_ok=True)
    try:
        reference = os.path.join(work, "reference-motion.json")
        if (
            run(
                [
                    os.path.join(a.build, "kagami-solve"),
                    os.path.join(TINY, "shot.json"),
                    "-o",
                    reference,
                    "--quiet",
                    "--interpolate-only",
                ]
            ).returncode
            != 0
        ):
            raise SystemExit("kill-test: kagami-solve --interpolate-only failed on samples/tiny")
        if "camera" in a.tools.split(","):
            made = run(
                [
                    os.path.join(a.build, "kagami-landmarks"),
                    os.path.join(TINY, "shot.json"),
                    "-o",
                    os.path.join(work, "reference-landmarks.json"),
                    "--quiet",
                ]
            )
            if made.returncode != 0:
                raise SystemExit("kill-test: kagami-landmarks failed on samples/tiny")
        rng = random.Random(a.seed)
        available = tools(os.path.abspath(a.build), work)
        ok = True
        for name in a.tools.split(","):
            if name not in available:
                raise SystemExit(f"kill-test: unknown tool {name!r} (known: {', '.join(available)})")
            ok = try_tool(available[name], work, a.kills, rng) and ok
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
