# Shared harness for tests that run inside a real headless Blender: installs the add-on from the
# build's zip into a private user-scripts folder, enables it as a user would, runs test_* functions.
import os
import sys
import tempfile
import traceback

import addon_utils
import bpy

SOURCE_DIR = os.environ.get("KAGAMI_SOURCE_DIR", os.path.dirname(os.path.dirname(__file__)))
BUILD_DIR = os.environ.get("KAGAMI_BUILD_DIR", os.path.join(SOURCE_DIR, "build"))
ADDON_ZIP = os.environ.get("KAGAMI_ADDON_ZIP") or os.path.join(BUILD_DIR, "kagami-addon.zip")
SHARED_DIR = os.environ.get("KAGAMI_SHARED_DIR", os.path.join(os.path.dirname(SOURCE_DIR), "shared"))


def install_addon():
    """Install the zip into a throw-away user scripts folder and return its path."""
    if not os.path.isfile(ADDON_ZIP):
        raise RuntimeError(f"add-on zip not found: {ADDON_ZIP} (build the 'addon_zip' target)")
    scripts = tempfile.mkdtemp(prefix="kagami-user-scripts-")
    addons = os.path.join(scripts, "addons")
    os.makedirs(addons)
    bpy.context.preferences.filepaths.script_directory = scripts
    if addons not in addon_utils.paths():
        sys.path.insert(0, addons)
    result = bpy.ops.preferences.addon_install(filepath=ADDON_ZIP, target="PREFS")
    if result != {"FINISHED"}:
        raise RuntimeError(f"addon_install returned {result}")
    return scripts


def enable_addon():
    bpy.ops.preferences.addon_enable(module="kagami")
    if "kagami" not in bpy.context.preferences.addons:
        raise RuntimeError("the kagami add-on did not enable")


def empty_scene():
    bpy.ops.wm.read_homefile(use_empty=True)


def error_message(call):
    """The error an operator reports (bpy.ops raises its ERROR report as RuntimeError)."""
    try:
        result = call()
    except RuntimeError as exc:
        return str(exc)
    raise AssertionError(f"expected an error report, got {result}")


def scene_from_shot(shot_path):
    """An empty scene with a shot's footage, camera and body brought in through the add-on's
    operators, as an artist does; returns (shot, rig)."""
    import json

    with open(shot_path, encoding="utf-8") as f:
        shot = json.load(f)
    empty_scene()
    bpy.context.scene.kagami.footage_first_frame = shot["first_frame"]
    footage = os.path.join(os.path.dirname(shot_path), shot["footage"])
    assert bpy.ops.kagami.import_footage(filepath=footage) == {"FINISHED"}
    assert bpy.ops.kagami.camera_from_shot(filepath=shot_path) == {"FINISHED"}
    assert bpy.ops.kagami.body_from_shot(filepath=shot_path) == {"FINISHED"}
    return shot, bpy.context.active_object


def run(namespace):
    """Run every test_* function of the calling module; exit non-zero if any failed."""
    tests = [(n, f) for n, f in sorted(namespace.items()) if n.startswith("test_") and callable(f)]
    failed = 0
    for name, fn in tests:
        try:
            fn()
            print(f"PASS {name}", flush=True)
        except Exception:  # a failing test is reported, the others still run
            failed += 1
            print(f"FAIL {name}", flush=True)
            traceback.print_exc()
    print(f"{len(tests) - failed} passed, {failed} failed", flush=True)
    if failed or not tests:
        sys.exit(1)
