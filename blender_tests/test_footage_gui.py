# The real modal Import Footage in Blender with a window (Xvfb) on variable-rate video: started
# from the window, Esc during the constant-rate copy leaves nothing behind and the scene as it was,
# a second run applies, and Undo takes it back (the driver is gui_footage.py).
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
    "import_modal_started",
    "esc_stopped_the_import",
    "nothing_left_after_esc",
    "scene_unchanged_after_esc",
    "second_import_started",
    "modal_import_applied",
    "copy_in_place",
    "undo_takes_the_import_back",
)


def test_modal_import_esc_and_undo_with_a_window():
    xvfb = shutil.which("xvfb-run")
    assert xvfb, "xvfb-run is missing: apt-get install xvfb (Blender needs a display for this test)"
    out = tempfile.mkdtemp(prefix="kagami-gui-footage-")
    command = [xvfb, "-a", "-s", "-screen 0 1280x800x24", bpy.app.binary_path, "--factory-startup", "-noaudio"]
    command += ["--enable-event-simulate", "--python", os.path.join(os.path.dirname(__file__), "gui_footage.py")]
    command += ["--", "--out", out]
    run = subprocess.run(command, capture_output=True, text=True, timeout=300, env=dict(os.environ))
    result_path = os.path.join(out, "gui_footage_result.json")
    assert os.path.isfile(
        result_path
    ), f"the GUI run wrote no result (exit {run.returncode}):\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    with open(result_path) as f:
        result = json.load(f)
    shutil.rmtree(out, ignore_errors=True)
    assert result["error"] is None, result["error"]
    failed = [c for c in CHECKS if result["checks"].get(c) is not True]
    assert not failed, f"failed checks: {failed}; all: {result['checks']}; left: {result.get('leftovers')}"


harness.run(globals())
