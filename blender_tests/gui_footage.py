# Drives Blender with a window (under Xvfb) through the modal Import Footage of variable-rate
# video: started from a window, Esc during the constant-rate copy leaves nothing behind and the
# scene as it was, a second run finishes and applies, Undo takes it back.
# Run: xvfb-run -a -s "-screen 0 1280x800x24" blender --factory-startup -noaudio
#      --enable-event-simulate --python gui_footage.py -- --out DIR
import argparse
import json
import os
import subprocess
import sys
import time
import traceback

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import harness  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
parser = argparse.ArgumentParser()
parser.add_argument("--out", required=True)
parser.add_argument("--timeout", type=float, default=240.0)
ARGS = parser.parse_args(argv)
CLIP = os.path.join(ARGS.out, "phone.mp4")
RESULT = {"checks": {}, "error": None}
STARTED = time.time()
bpy.context.preferences.view.show_splash = False


def _finish():
    with open(os.path.join(ARGS.out, "gui_footage_result.json"), "w") as f:
        json.dump(RESULT, f, indent=1)
    bpy.ops.wm.quit_blender()


def _override():
    win = bpy.context.window_manager.windows[0]
    area = max(win.screen.areas, key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    return bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region)


def _operator():
    from kagami.operators import footage as footage_operator

    return footage_operator


def _leftovers():
    return sorted(n for n in os.listdir(ARGS.out) if n != "phone.mp4" and n != "gui_footage_result.json")


def step_setup():
    harness.install_addon()
    harness.enable_addon()
    bpy.ops.wm.read_homefile(use_empty=True)
    # 240 images of 320x240 at uneven steps (16.7-66.7 ms): long enough to press Esc mid-copy
    tiny = os.path.join(harness.SOURCE_DIR, "samples", "tiny", "footage.mp4")
    setpts = (
        "setpts='(20*floor(N/10)+2*mod(N\\,10)-eq(mod(N\\,10)\\,3)"
        "+2*eq(mod(N\\,10)\\,6)+eq(mod(N\\,10)\\,7))/(60*TB)'"
    )
    command = ["ffmpeg", "-nostdin", "-loglevel", "error", "-y", "-stream_loop", "9", "-i", tiny, "-vf", setpts]
    command += ["-fps_mode", "vfr", "-enc_time_base", "1/600", "-c:v", "libx264", "-pix_fmt", "yuv420p", CLIP]
    subprocess.run(command, check=True, timeout=120)
    return 0.5


def step_start_for_esc():
    with _override():  # PNG: the slower copy, well under way when Esc arrives
        result = bpy.ops.kagami.import_footage(filepath=CLIP, modal_run=True, conform_format="png")
    RESULT["checks"]["import_modal_started"] = result == {"RUNNING_MODAL"} and _operator().running == 1
    return 0.05


def step_press_esc():
    if not any(".part-" in n for n in _leftovers()):  # wait until the copy is being written
        if _operator().running == 0:
            raise RuntimeError("the import ended before Esc could be pressed")
        return ("again", 0.02)
    win = bpy.context.window_manager.windows[0]
    win.event_simulate(type="ESC", value="PRESS")
    win.event_simulate(type="ESC", value="RELEASE")
    return 0.5


def step_esc_check():
    op = _operator()
    RESULT["checks"]["esc_stopped_the_import"] = op.running == 0 and op.last_outcome == "cancelled"
    RESULT["checks"]["nothing_left_after_esc"] = _leftovers() == []
    scene = bpy.context.scene
    RESULT["checks"]["scene_unchanged_after_esc"] = scene.kagami.footage_path == "" and scene.camera is None
    RESULT["leftovers"] = _leftovers()
    return 0.1


def step_start():
    with _override():
        result = bpy.ops.kagami.import_footage(filepath=CLIP, modal_run=True)
    RESULT["checks"]["second_import_started"] = result == {"RUNNING_MODAL"}
    return 0.1


def step_wait():
    if _operator().running:
        return ("again", 0.1)
    scene = bpy.context.scene
    RESULT["checks"]["modal_import_applied"] = (
        _operator().last_outcome == "imported"
        and scene.kagami.footage_path.endswith(os.path.join("phone_kagami_30fps", "frame_%05d.jpg"))
        and scene.kagami.footage_frames == scene.frame_end - scene.frame_start + 1 > 200
    )
    RESULT["checks"]["copy_in_place"] = _leftovers() == ["phone_kagami_30fps"]
    return 0.3


def step_undo():
    with _override():
        bpy.ops.ed.undo()
    return 0.3


def step_undo_check():
    scene = bpy.context.scene
    RESULT["checks"]["undo_takes_the_import_back"] = scene.kagami.footage_path == "" and scene.camera is None
    return None


STEPS = [step_setup, step_start_for_esc, step_press_esc, step_esc_check, step_start, step_wait, step_undo]
STEPS += [step_undo_check]


def _tick():
    if time.time() - STARTED > ARGS.timeout:
        RESULT["error"] = f"timed out after {ARGS.timeout:.0f} s at {STEPS[0].__name__ if STEPS else 'end'}"
        _finish()
        return None
    if not STEPS:
        _finish()
        return None
    step = STEPS[0]
    try:
        delay = step()
    except Exception:
        RESULT["error"] = f"{step.__name__}: {traceback.format_exc()}"
        _finish()
        return None
    if isinstance(delay, tuple):  # ("again", seconds): the step is not done yet
        return delay[1]
    STEPS.pop(0)
    return 0.1 if delay is None else delay


bpy.app.timers.register(_tick, first_interval=1.0, persistent=True)  # survives read_homefile
