# Camera from Floor Lines in a real Blender: annotation strokes drawn over the walk sample's
# footage through a wrong camera (along the floor's true lines, as the artist sees them) give the
# true focal length, pitch and roll; the camera keeps its place and heading, the strokes stay on
# the footage's lines, and too few lines or no camera is one clear message.
import json
import os
import sys

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

sys.path.insert(0, os.path.join(harness.SOURCE_DIR, "tools"))
import camera_lines_bench  # noqa: E402

SHOT = os.path.join(harness.SOURCE_DIR, "samples", "walk", "shot.json")


def _angles(camera):
    m = np.asarray(camera["world_to_camera"], dtype=float)
    axis, x = m[:3, :3].T @ [0, 0, 1], m[:3, :3].T @ [1, 0, 0]
    eye = -m[:3, :3].T @ m[:3, 3]
    return np.degrees(np.arcsin(axis[2])), np.degrees(np.arcsin(x[2])), np.degrees(np.arctan2(axis[1], axis[0])), eye


def _can_draw():
    """Blender 4.3-4.5's Python cannot add annotation strokes (their frames' strokes have no new();
    the artist's strokes read the same as in the other versions)."""
    from kagami.blender import compat

    scene = bpy.data.scenes.new("probe")
    try:
        frame = compat.new_scene_annotation(scene, "probe").layers.new("probe").frames.new(1)
        return hasattr(frame.strokes, "new")
    finally:
        bpy.data.scenes.remove(scene)


def _draw(scene, camera, groups, depth=3.0):
    """Annotation strokes (one layer per group) on `camera`'s rays through the segments' pixels."""
    from kagami.blender import compat

    data = compat.new_scene_annotation(scene)
    m = np.asarray(camera["world_to_camera"], dtype=float)
    eye = -m[:3, :3].T @ m[:3, 3]
    for i, group in enumerate(groups):
        layer = data.layers.new(f"Direction {i + 1}")
        frame = layer.frames.new(scene.frame_current)
        for seg in group:
            stroke = frame.strokes.new()
            ends = np.linspace(seg[0], seg[1], 5)
            stroke.points.add(len(ends))
            for p, (u, v) in zip(stroke.points, ends):
                ray = np.array([(u - camera["cx"]) / camera["fx"], (v - camera["cy"]) / camera["fy"], 1.0])
                p.co = (eye + m[:3, :3].T @ (ray * depth)).tolist()
    return data


def _scene_with_wrong_camera():
    from kagami.blender import camera as camera_module
    from kagami.core import camera_lines, pose_math

    shot, _ = harness.scene_from_shot(SHOT)
    truth = shot["camera"]
    scene = bpy.context.scene
    wrong = dict(truth)
    wrong["fx"] = wrong["fy"] = truth["fx"] * 0.6  # a 50 mm guess where the lens is wider
    _, _, yaw, eye = _angles(truth)
    rotation = np.asarray(truth["world_to_camera"], dtype=float)[:3, :3]
    tilt = np.radians(6.0)
    rx = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    wrong["world_to_camera"] = camera_lines.world_to_camera(rx @ rotation, eye, yaw).tolist()
    camera_module.apply_camera(scene.camera, wrong, scene)
    groups = camera_lines_bench.floor_lines(pose_math, truth, 3)
    return truth, wrong, groups


def test_lines_give_the_true_focal_pitch_and_roll():
    from kagami.blender import camera as camera_module
    from kagami.blender import camera_lines as lines_module

    truth, wrong, groups = _scene_with_wrong_camera()
    scene = bpy.context.scene
    if not _can_draw():
        print(f"SKIP drawing strokes: Blender {bpy.app.version_string}'s Python cannot add annotation strokes")
        return
    _draw(scene, camera_module.read_camera(scene.camera, scene), groups)
    assert bpy.ops.kagami.camera_from_lines() == {"FINISHED"}
    got = camera_module.read_camera(scene.camera, scene)
    t_pitch, t_roll, _, _ = _angles(truth)
    pitch, roll, yaw, eye = _angles(got)
    w_pitch, _, w_yaw, w_eye = _angles(wrong)
    print(
        f"focal {got['fx']:.1f} px (true {truth['fx']:.1f}, start {wrong['fx']:.1f}); pitch {pitch:.3f} "
        f"(true {t_pitch:.3f}, start {w_pitch:.3f}); roll {roll:.3f} (true {t_roll:.3f})",
        flush=True,
    )
    assert abs(got["fx"] - truth["fx"]) < 1e-3 * truth["fx"]
    assert abs(pitch - t_pitch) < 0.01 and abs(roll - t_roll) < 0.01
    assert abs(yaw - w_yaw) < 0.01 and np.allclose(eye, w_eye, atol=1e-5), "place and heading kept"
    # The strokes follow the new camera: they still lie on the footage's lines, so a second run
    # reads the same lines and changes nothing.
    again = [[lines_module.segment(got, s) for s in strokes] for _, strokes in lines_module.line_layers(scene)]
    for drawn, seen in zip(groups, again):
        for a, b in zip(drawn, seen):
            assert np.abs(np.asarray(a) - b).max() < 0.05, (a, b)
    assert bpy.ops.kagami.camera_from_lines() == {"FINISHED"}
    assert abs(camera_module.read_camera(scene.camera, scene)["fx"] - got["fx"]) < 1e-3


def test_too_few_lines_or_no_camera_is_one_message():
    from kagami.blender import camera as camera_module

    truth, wrong, groups = _scene_with_wrong_camera()
    scene = bpy.context.scene
    before = camera_module.read_camera(scene.camera, scene)
    message = harness.error_message(lambda: bpy.ops.kagami.camera_from_lines())
    assert "two annotation layers with lines are needed" in message and "found 0" in message, message
    if _can_draw():
        _draw(scene, before, [groups[0], groups[1][:1]])
        message = harness.error_message(lambda: bpy.ops.kagami.camera_from_lines())
        assert "two lines at least in each group" in message, message
    after = camera_module.read_camera(scene.camera, scene)
    assert all(np.allclose(after[k], before[k], atol=1e-6) for k in before), (before, after)
    bpy.data.objects.remove(scene.camera)
    message = harness.error_message(lambda: bpy.ops.kagami.camera_from_lines())
    assert "No camera" in message and "Traceback" not in message, message


harness.install_addon()
harness.enable_addon()
harness.run(globals())
