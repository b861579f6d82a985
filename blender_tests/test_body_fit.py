# Body fitting in a real Blender: the shoulders' and hips' widths and a link's length set from the
# panel's operators move the right bones (the root and the keys stay), and Fit Body to Landmarks
# on the tiny sample, through the real landmark network, brings a default body of the person's
# height much nearer the true one without touching the artist's keys.
import json
import os
import sys

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

SAMPLE = os.path.join(harness.SOURCE_DIR, "samples", "tiny")
SHOT = os.path.join(SAMPLE, "shot.json")
TRUTH = os.path.join(SAMPLE, "truth.json")


def _default_rig_over_the_sample():
    """The sample's footage and camera, and a rig from height and mass only (what an artist starts
    from), keyed with the true pose at the range's ends."""
    from kagami.blender import landmarks as landmarks_module

    shot, shot_rig = harness.scene_from_shot(SHOT)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = shot["frames"]
    bpy.data.objects.remove(shot_rig)
    mass = sum(link["mass"] for link in shot["body"]["links"])
    assert bpy.ops.kagami.create_body(height=1.64, mass=mass) == {"FINISHED"}
    rig = bpy.context.active_object
    with open(TRUTH, encoding="utf-8") as f:
        truth = {p["frame"]: p for p in json.load(f)["frames"]}
    for frame in shot["frames"]:
        scene.frame_set(frame)
        landmarks_module.insert_key(rig, truth[frame], frame)
    return shot, rig


def _keys(rig):
    from kagami.blender import compat

    return {
        (fc.data_path, fc.array_index): [
            (tuple(k.co), tuple(k.handle_left), tuple(k.handle_right), k.interpolation) for k in fc.keyframe_points
        ]
        for fc in compat.fcurves(rig.animation_data.action)
    }


def test_widths_and_lengths_move_the_right_bones():
    from kagami.blender import body as body_module
    from kagami.blender import overlay
    from kagami.core import body_fit

    _, rig = _default_rig_over_the_sample()
    keys = _keys(rig)
    bones = rig.data.bones
    root_head = np.array(bones["pelvis"].head_local)
    before = {n: (np.array(bones[n].head_local), np.array(bones[n].tail_local)) for n in bones.keys()}
    old = body_fit.width(body_module.body_from_rig(rig), "shoulders")
    assert bpy.ops.kagami.set_body_width(which="shoulders", width=0.34) == {"FINISHED"}
    body = body_module.body_from_rig(rig)
    assert abs(body_fit.width(body, "shoulders") - 0.34) < 1e-4
    half = (0.34 - old) / 2
    for name, sign in (("upperarm_l", 1), ("forearm_l", 1), ("hand_r", -1)):
        moved = np.array(bones[name].head_local) - before[name][0]
        assert np.allclose(moved, [sign * half, 0, 0], atol=1e-5), (name, moved)
    for name in ("pelvis", "chest", "head", "thigh_l"):
        assert np.allclose(np.array(bones[name].head_local), before[name][0], atol=1e-6), name
    assert (
        abs(
            body_fit.link_length(body, "upperarm_l") - np.linalg.norm(before["upperarm_l"][1] - before["upperarm_l"][0])
        )
        < 1e-5
    )
    assert bpy.ops.kagami.set_body_width(which="hips", width=0.22) == {"FINISHED"}
    assert abs(body_fit.width(body_module.body_from_rig(rig), "hips") - 0.22) < 1e-4
    assert bpy.ops.kagami.set_link_length(bone="shin_r", length=0.40) == {"FINISHED"}
    body = body_module.body_from_rig(rig)
    assert abs(body_fit.link_length(body, "shin_r") - 0.40) < 1e-4
    assert np.allclose(np.array(bones["foot_r"].head_local), np.array(bones["shin_r"].tail_local), atol=1e-5)
    assert np.allclose(np.array(bones["pelvis"].head_local), root_head, atol=1e-7), "the root stays"
    assert _keys(rig) == keys, "the keys are not touched"
    cylinder = next(o for o in overlay.overlay_objects(rig) if o["kagami_link"] == "shin_r")
    assert abs(max(v.co.y for v in cylinder.data.vertices) - 0.40) < 1e-4, "the cylinders follow"


def test_fit_body_to_landmarks_nears_the_true_body():
    from kagami.blender import body as body_module
    from kagami.core import body_fit

    shot, rig = _default_rig_over_the_sample()
    truth = body_fit.dimensions(shot["body"])

    def error_mm():
        got = body_fit.dimensions(body_module.body_from_rig(rig))
        return 1000 * float(np.mean([abs(got[k] - truth[k]) for k in truth]))

    keys = _keys(rig)
    root_head = np.array(rig.data.bones["pelvis"].head_local)
    start = error_mm()
    bpy.context.scene.frame_set(12)
    assert bpy.ops.kagami.fit_body_to_landmarks(frames_around=30) == {"FINISHED"}
    fitted = error_mm()
    print(f"body dimensions against the truth: default body {start:.1f} mm, fitted {fitted:.1f} mm", flush=True)
    # On this clip the default proportions are 41 mm off per dimension (shoulders 89 mm too wide).
    assert fitted < 0.6 * start, (start, fitted)
    assert _keys(rig) == keys, "the keys are not touched"
    assert np.allclose(np.array(rig.data.bones["pelvis"].head_local), root_head, atol=1e-7)
    # Only what is asked for changes.
    shoulders = body_fit.width(body_module.body_from_rig(rig), "shoulders")
    assert bpy.ops.kagami.set_body_width(which="shoulders", width=0.5) == {"FINISHED"}
    assert bpy.ops.kagami.fit_body_to_landmarks(frames_around=30, dimensions={"LEGS"}) == {"FINISHED"}
    assert abs(body_fit.width(body_module.body_from_rig(rig), "shoulders") - 0.5) < 1e-4
    assert bpy.ops.kagami.fit_body_to_landmarks(frames_around=30, dimensions={"SHOULDERS"}) == {"FINISHED"}
    assert abs(body_fit.width(body_module.body_from_rig(rig), "shoulders") - shoulders) < 1e-4


def test_fit_body_bad_input_is_one_message():
    _default_rig_over_the_sample()
    message = harness.error_message(lambda: bpy.ops.kagami.fit_body_to_landmarks(dimensions=set()))
    assert "Choose at least one dimension" in message and "Traceback" not in message, message
    harness.empty_scene()
    arm = bpy.data.objects.new("Armature", bpy.data.armatures.new("Armature"))
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    message = harness.error_message(lambda: bpy.ops.kagami.set_body_width(which="hips", width=0.2))
    assert "is not a rig from Kagami" in message and "Traceback" not in message, message


harness.install_addon()
harness.enable_addon()
harness.run(globals())
