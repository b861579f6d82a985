# Camera from Person in a real Blender on the tiny sample: with its focal length kept it places the
# scene camera at the rendered camera's height, pitch and roll; where the footage does not fix the
# focal length, and where there is no footage, it reports one message and leaves the scene as it was.
import json
import math
import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

SHOT = os.path.join(harness.SOURCE_DIR, "samples", "tiny", "shot.json")
# The tiny sample's landmarks as the pass finds them without keys (native/tests/data), made the
# scene's landmarks file so that the test does not run the network.
LANDMARKS = os.path.join(harness.SOURCE_DIR, "native", "tests", "data", "tiny_landmarks.json")


def _tiny_scene():
    from kagami.blender import landmarks as landmarks_module

    shot, rig = harness.scene_from_shot(SHOT)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = shot["frames"]
    with open(LANDMARKS, encoding="utf-8") as f:
        doc = json.load(f)
    footage = os.path.realpath(os.path.join(os.path.dirname(SHOT), shot["footage"]))
    st = os.stat(footage)
    doc["footage"].update(path=footage, bytes=st.st_size, mtime_ns=st.st_mtime_ns)
    path = landmarks_module.cache_path(bpy.context)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f)
    return shot, rig


def _pitch_roll_height(camera):
    m = camera["world_to_camera"]
    r = [row[:3] for row in m[:3]]
    t = [row[3] for row in m[:3]]
    height = -sum(r[i][2] * t[i] for i in range(3))  # the camera centre's z: -(R^T t).z
    return math.degrees(math.asin(r[2][2])), math.degrees(math.atan2(r[0][2], -r[1][2])), height


def _camera_state():
    bpy.context.view_layer.update()
    cam = bpy.context.scene.camera
    return [list(r) for r in cam.matrix_world], cam.data.lens, cam.data.shift_x, cam.data.shift_y


def test_camera_from_person_places_the_camera():
    from kagami.blender import camera as camera_module
    from kagami.operators import footage as footage_operator

    assert "UNDO" in footage_operator.KAGAMI_OT_camera_from_person.bl_options
    shot, _ = _tiny_scene()
    scene = bpy.context.scene
    cam_obj = scene.camera
    true_pitch, true_roll, true_height = _pitch_roll_height(shot["camera"])
    # Somewhere else, the focal length as the shot's (known: kept).
    cam_obj.location = (0.0, -8.0, 3.0)
    cam_obj.rotation_euler = (math.radians(80), 0.0, 0.3)
    scene.kagami.camera_keep_focal = True
    assert bpy.ops.kagami.camera_from_person() == {"FINISHED"}
    assert scene.camera == cam_obj, "the scene camera was replaced instead of placed"
    assert len(cam_obj.data.background_images) == 1, "the footage behind the camera was lost"
    found = camera_module.read_camera(cam_obj, scene)
    pitch, roll, height = _pitch_roll_height(found)
    print(f"camera from person: height {height:.3f} pitch {pitch:.2f} roll {roll:.2f}", flush=True)
    assert abs(found["fx"] - shot["camera"]["fx"]) < 0.01, found["fx"]
    assert abs(height - true_height) < 0.05, (height, true_height)
    assert abs(pitch - true_pitch) < 1.5, (pitch, true_pitch)
    assert abs(roll - true_roll) < 1.0, (roll, true_roll)
    # The optical axis runs along +Y seen from above, the camera on the -Y side of the person.
    r = found["world_to_camera"]
    assert abs(r[2][0]) < 1e-6 and r[2][1] > 0.9, r[2]
    stored = json.loads(cam_obj["kagami_camera_from_person"])
    assert stored["focal_fixed"] is True and stored["frames"] == [1, 24], stored
    assert stored["report"]["landmarks_reused"] is True, "the scene's landmarks file was not reused"


def test_a_focal_length_the_footage_does_not_fix_is_one_message_and_no_change():
    _tiny_scene()
    scene = bpy.context.scene
    scene.kagami.camera_keep_focal = False
    before = _camera_state()
    message = harness.error_message(lambda: bpy.ops.kagami.camera_from_person())
    assert "focal length is not determined" in message and "Keep Focal Length" in message, message
    assert message.strip().count("\n") == 0, message
    assert _camera_state() == before, "the camera moved although Camera from Person refused"


def test_no_footage_is_one_message_and_no_change():
    harness.empty_scene()
    scene = bpy.context.scene
    data = bpy.data.cameras.new("Cam")
    cam_obj = bpy.data.objects.new("Cam", data)
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    cam_obj.location = (1.0, -5.0, 1.6)
    before = _camera_state()
    objects = len(bpy.data.objects)
    message = harness.error_message(lambda: bpy.ops.kagami.camera_from_person())
    assert message.strip() == "Error: No footage: import a movie or an image sequence first (Kagami > Footage)", message
    assert _camera_state() == before and len(bpy.data.objects) == objects


harness.install_addon()
harness.enable_addon()
harness.run(globals())
