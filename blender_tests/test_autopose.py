# Auto Pose in a real Blender, on the sample's footage through the real landmark network: Auto Keys
# on an unkeyed rig keys every N frames with poses near the truth, Pose from Landmarks keys the
# current frame between the artist's keys and leaves their keys alone, the landmarks file is made
# once and reused, and a frame the network cannot use is one clear message.
import json
import os
import sys
import time

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

SAMPLE = os.path.join(harness.SOURCE_DIR, "samples", "walk")
SHOT = os.path.join(SAMPLE, "shot.json")
TRUTH = os.path.join(SAMPLE, "truth.json")
OUT = os.path.join(harness.BUILD_DIR, "test_autopose")


def _truth():
    with open(TRUTH, encoding="utf-8") as f:
        return {p["frame"]: p for p in json.load(f)["frames"]}


def _joints(kn, body, pose):
    k = kn.forward_kinematics(body, pose)
    return np.array([k["joints"][n] for n in sorted(k["joints"])] + [k["tips"][n] for n in sorted(k["tips"])])


def _mpjpe_mm(rig, action, frame, truth):
    from kagami import native
    from kagami.blender import body as body_module
    from kagami.blender import fcurves

    kn = native.require("forward_kinematics")
    body = body_module.body_from_rig(rig)
    pose = fcurves.pose_at(rig, action, frame, fcurves.remembered_modes(rig))
    return 1000 * float(np.mean(np.linalg.norm(_joints(kn, body, pose) - _joints(kn, body, truth[frame]), axis=1)))


def _scene():
    shot, rig = harness.scene_from_shot(SHOT)
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = shot["frames"]
    return shot, rig


def test_auto_keys_on_an_unkeyed_rig():
    from kagami.blender import fcurves
    from kagami.blender import landmarks as landmarks_module

    _scene()
    rig = bpy.context.active_object
    assert rig.animation_data is None or rig.animation_data.action is None
    path = landmarks_module.cache_path(bpy.context)
    if os.path.exists(path):
        os.remove(path)
    assert bpy.ops.kagami.auto_keys(every=20) == {"FINISHED"}
    assert os.path.isfile(path), path
    action = rig.animation_data.action
    keyed = fcurves.key_frames(rig, action)
    assert keyed == [1, 21, 41, 61, 75], keyed
    truth = _truth()
    errors = [_mpjpe_mm(rig, action, f, truth) for f in keyed]
    print("auto keys MPJPE mm:", [round(e, 1) for e in errors], flush=True)
    # The rest pose at the true root is 189 mm off on this clip (mean of every 4th frame); a
    # proposed key is a start the artist corrects (docs/landmarks.md, Auto Pose).
    assert np.mean(errors) < 175 and max(errors) < 300, errors
    # Made once: a second run reuses the file while it is fresh.
    stamp = os.path.getmtime(path)
    time.sleep(0.05)
    assert bpy.ops.kagami.auto_keys(every=20, replace=True) == {"FINISHED"}
    assert os.path.getmtime(path) == stamp


def test_pose_from_landmarks_between_keys_keeps_the_artists_keys():
    from kagami.blender import compat, fcurves
    from kagami.blender import landmarks as landmarks_module

    shot, rig = _scene()
    truth = _truth()
    for frame in (1, 41):
        bpy.context.scene.frame_set(frame)
        landmarks_module.insert_key(rig, truth[frame], frame)
    action = rig.animation_data.action
    before = {
        (fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points] for fc in compat.fcurves(action)
    }
    bpy.context.scene.frame_set(21)
    interpolated = _mpjpe_mm(rig, action, 21, truth)
    assert bpy.ops.kagami.pose_from_landmarks() == {"FINISHED"}
    assert fcurves.key_frames(rig, action) == [1, 21, 41]
    for fc in compat.fcurves(action):
        kept = [tuple(k.co) for k in fc.keyframe_points if k.co[0] != 21]
        assert kept == before[(fc.data_path, fc.array_index)], fc.data_path
    error = _mpjpe_mm(rig, action, 21, truth)
    print(f"pose from landmarks at 21 between true keys: {error:.1f} mm (the keys' interpolation: {interpolated:.1f})")
    # What the keys alone give there is 291 mm off on this clip (a stride apart); the proposed key
    # must be well nearer the truth than the pose it replaces.
    assert error < 0.75 * interpolated, (error, interpolated)


def test_fit_options_from_python():
    from kagami import native
    from kagami.blender import landmarks as landmarks_module

    _scene()
    path = landmarks_module.cache_path(bpy.context)
    assert os.path.isfile(path), path  # made by the tests above
    kn = native.require("pose_from_landmarks")
    with open(SHOT, encoding="utf-8") as f:
        shot = json.load(f)
    body, prior = shot.get("body") or kn.default_body(), _truth()[21]
    try:
        kn.pose_from_landmarks(path, 21, body, shot["camera"], prior, {"pixel_sigm": 4.0})
    except ValueError as exc:
        assert "pixel_sigm" in str(exc), exc
    else:
        raise AssertionError("an unknown Auto Pose option was taken")
    # No iterations: the prior's rotations as they were (the root only moved onto the hips).
    held = kn.pose_from_landmarks(path, 21, body, shot["camera"], prior, {"max_iterations": 0})["pose"]
    for name, q in prior["rotations"].items():
        assert np.allclose(np.abs(np.dot(held["rotations"][name], q)), 1.0, atol=1e-6), name
    fitted = kn.pose_from_landmarks(path, 21, body, shot["camera"], prior)["pose"]
    assert any(not np.allclose(fitted["rotations"][n], q, atol=1e-3) for n, q in prior["rotations"].items())


def test_no_footage_is_one_message():
    harness.empty_scene()
    assert bpy.ops.kagami.body_from_shot(filepath=SHOT) == {"FINISHED"}
    message = harness.error_message(lambda: bpy.ops.kagami.auto_keys())
    assert "No footage" in message and "Traceback" not in message, message


harness.install_addon()
harness.enable_addon()
os.makedirs(OUT, exist_ok=True)
harness.run(globals())
