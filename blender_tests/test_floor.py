# The shot's floor in a real Blender on the tiny sample: Show Floor makes a horizontal grid the
# artist moves up or down over the footage; the shot the add-on writes carries its height and the
# solve runs with it; a tilted floor is one message, with nothing written and the keys untouched.
import json
import os
import subprocess
import sys

import bpy

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

SHOT = os.path.join(harness.SOURCE_DIR, "samples", "tiny", "shot.json")
OUT = os.path.join(harness.BUILD_DIR, "test_floor")


def _keyed_scene():
    """The tiny sample's footage, camera and rig, with its keyframes keyed on the rig."""
    from kagami.blender import landmarks as landmarks_module

    shot, rig = harness.scene_from_shot(SHOT)
    for key in shot["keyframes"]:
        landmarks_module.insert_key(rig, key, key["frame"])
    return rig


def _exported(name):
    path = os.path.join(OUT, name)
    result = bpy.ops.kagami.export_shot(filepath=path)
    if result != {"FINISHED"}:
        return None
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def test_show_floor_is_exported_and_solved_with():
    from kagami.blender import floor as floor_module

    os.makedirs(OUT, exist_ok=True)
    _keyed_scene()
    scene = bpy.context.scene
    assert floor_module.find_floor(scene) is None
    assert "floor" not in _exported("no_floor.json")
    assert bpy.ops.kagami.show_floor() == {"FINISHED"}
    floor = floor_module.find_floor(scene)
    assert floor is not None and floor.hide_render and tuple(floor.lock_rotation) == (True, True, True)
    assert abs(floor.location.z) < 1e-9
    # A second click selects the same floor.
    assert bpy.ops.kagami.show_floor() == {"FINISHED"}
    assert [o for o in scene.objects if o.get(floor_module.FLOOR_TAG)] == [floor]
    floor.location.z = -0.03
    bpy.context.view_layer.update()
    shot = _exported("floor.json")
    assert abs(shot["floor"]["z"] + 0.03) < 1e-6, shot.get("floor")
    # The solver reads it (kagami-solve on the exported shot).
    run = subprocess.run(
        [
            os.path.join(harness.BUILD_DIR, "kagami-solve"),
            os.path.join(OUT, "floor.json"),
            "-o",
            os.path.join(OUT, "floor_motion.json"),
            "--interpolate-only",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr


def test_a_tilted_floor_is_one_message_and_nothing_is_written():
    from kagami.blender import floor as floor_module

    rig = _keyed_scene()
    scene = bpy.context.scene
    bpy.ops.kagami.show_floor()
    floor = floor_module.find_floor(scene)
    floor.rotation_euler.x = 0.2  # the lock holds the gizmo, not a script or a typed value
    bpy.context.view_layer.update()
    from kagami.blender import fcurves

    action = rig.animation_data.action
    keys_before = fcurves.key_frames(rig, action)
    path = os.path.join(OUT, "tilted.json")
    if os.path.exists(path):
        os.remove(path)
    message = harness.error_message(lambda: bpy.ops.kagami.export_shot(filepath=path))
    assert "tilted by 11.5°" in message and "floor" in message, message
    assert not os.path.exists(path)
    assert fcurves.key_frames(rig, action) == keys_before


harness.install_addon()
harness.enable_addon()
harness.run(globals())
