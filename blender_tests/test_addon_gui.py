# The real modal Solve in Blender with a window (Xvfb): started like a click, applied as a new
# action, Esc cancels leaving the scene as it was, and Undo takes the solve back; the same for the
# modal Dress Person (cloth simulated frame by frame).
import json
import os
import shutil
import subprocess
import sys
import tempfile

import bpy

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

CHECKS = (
    "solve_modal_started",
    "modal_solve_applied",
    "keys_unchanged_after_modal_solve",
    "esc_stopped_the_solve",
    "scene_unchanged_after_esc",
    "undo_restores_the_keys",
    "undo_state_equals_before_solve",
    "dress_modal_started",
    "esc_stopped_the_dressing",
    "nothing_left_after_dress_esc",
    "modal_dress_applied",
    "undo_takes_the_dressing_back",
)


def test_modal_solve_esc_and_undo_with_a_window():
    xvfb = shutil.which("xvfb-run")
    assert xvfb, "xvfb-run is missing: apt-get install xvfb (Blender needs a display for this test)"
    out = tempfile.mkdtemp(prefix="kagami-gui-")
    command = [
        xvfb,
        "-a",
        "-s",
        "-screen 0 1600x1000x24",
        bpy.app.binary_path,
        "--factory-startup",
        "-noaudio",
        "--enable-event-simulate",
        "--python",
        os.path.join(os.path.dirname(__file__), "gui_walkthrough.py"),
        "--",
        "--out",
        out,
        "--timeout",
        "600",
    ]
    run = subprocess.run(command, capture_output=True, text=True, timeout=700, env=dict(os.environ))
    result_path = os.path.join(out, "gui_result.json")
    assert os.path.isfile(
        result_path
    ), f"the GUI walkthrough wrote no result (exit {run.returncode}):\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    with open(result_path) as f:
        result = json.load(f)
    print(
        f"GUI walkthrough: steps {len(result.get('steps_done', []))}, modal solve {result.get('solve_seconds', float('nan')):.1f} s",
        flush=True,
    )
    assert result["error"] is None, result["error"]
    failed = [c for c in CHECKS if result["checks"].get(c) is not True]
    assert not failed, f"failed checks: {failed}; all: {result['checks']}"


harness.run(globals())
