# The add-on's animation plumbing in a real Blender: the artist's keys in any rotation mode read
# back as the poses that were keyed, and a solver spline becomes Bezier F-curves that play back
# exactly the spline (keys and handles are its control points); the keyed action stays untouched.
import math
import os
import sys

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

MODES = ("QUATERNION", "XYZ", "ZXY", "YZX", "AXIS_ANGLE")


def _setup():
    harness.empty_scene()
    if not harness.enabled():
        harness.install_addon()
        harness.enable_addon()
    bpy.ops.kagami.create_body(height=1.8, mass=75.0)
    return bpy.context.active_object


def _random_quat(rng, scale):
    axis = rng.normal(size=3)
    angle = rng.uniform(-scale, scale)
    axis /= np.linalg.norm(axis)
    return [math.cos(angle / 2)] + list(axis * math.sin(angle / 2))


def _random_pose(rig, rng):
    from kagami.blender import rig as rig_module

    body = rig_module.body_of(rig)
    root = body["links"][0]["name"]
    return {
        "root_position": list(rng.normal(size=3) * 0.3 + [0, 0, 1.0]),
        "root_rotation": _random_quat(rng, 1.0),
        "rotations": {l["name"]: _random_quat(rng, 0.8) for l in body["links"] if l["name"] != root},
    }


def _quat_close(a, b, tol=1e-5):
    return abs(abs(float(np.dot(a, b))) - 1.0) < tol


def _assert_pose_close(got, want, tol=1e-5):
    assert np.allclose(got["root_position"], want["root_position"], atol=tol), (
        got["root_position"],
        want["root_position"],
    )
    assert _quat_close(got["root_rotation"], want["root_rotation"], tol)
    for name, q in want["rotations"].items():
        assert _quat_close(got["rotations"][name], q, tol), (name, got["rotations"][name], q)


def _key_artist_poses(rig, rng, frames):
    from kagami.blender import rig as rig_module

    for i, pb in enumerate(rig.pose.bones):
        pb.rotation_mode = MODES[i % len(MODES)]
    poses = {}
    for frame in frames:
        bpy.context.scene.frame_set(frame)
        pose = _random_pose(rig, rng)
        rig_module.set_pose(rig, pose)
        for pb in rig.pose.bones:
            channel = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(
                pb.rotation_mode, "rotation_euler"
            )
            pb.keyframe_insert(channel, frame=frame)
            pb.keyframe_insert("location", frame=frame)
        poses[frame] = pose
    return poses


def test_keys_in_any_rotation_mode_read_back():
    rig = _setup()
    from kagami.blender import fcurves
    from kagami.blender import rig as rig_module

    rng = np.random.default_rng(1)
    poses = _key_artist_poses(rig, rng, (1, 9, 20))
    action = rig.animation_data.action
    assert fcurves.key_frames(rig, action) == [1, 9, 20]
    assert fcurves.key_frames(rig, action, (5, 30)) == [9, 20]
    for frame, pose in poses.items():
        _assert_pose_close(fcurves.pose_at(rig, action, frame), pose)
    # between keys too, the curves read directly agree with Blender's own evaluation
    for frame in (4, 13):
        bpy.context.scene.frame_set(frame)
        _assert_pose_close(fcurves.pose_at(rig, action, frame), rig_module.get_pose(rig), 1e-4)
    # and on a rig the artist moved and turned
    rig.location = (-0.5, 1.5, 0.2)
    rig.rotation_euler = (0.0, 0.0, -1.1)
    for frame in (1, 7):
        bpy.context.scene.frame_set(frame)
        _assert_pose_close(fcurves.pose_at(rig, action, frame), rig_module.get_pose(rig), 1e-4)


def _hermite(track, t):
    knots = track["knots"]
    k = max(0, min(len(knots) - 2, int(np.searchsorted(knots, t, side="right")) - 1))
    t0, t1 = knots[k], knots[k + 1]
    h = t1 - t0
    s = (t - t0) / h
    p0, p1 = np.array(track["value"][k]), np.array(track["value"][k + 1])
    m0, m1 = np.array(track["tangent_out"][k]) * h, np.array(track["tangent_in"][k + 1]) * h
    return (
        (2 * s**3 - 3 * s**2 + 1) * p0
        + (s**3 - 2 * s**2 + s) * m0
        + (-2 * s**3 + 3 * s**2) * p1
        + (s**3 - s**2) * m1
    )


def _random_track(rng, knots, dim, base):
    value = [list(np.asarray(base(rng))) for _ in knots]
    if dim == 4:
        for i in range(1, len(value)):
            if np.dot(value[i], value[i - 1]) < 0:
                value[i] = list(-np.asarray(value[i]))
    tin = [list(rng.normal(size=dim) * 0.02) for _ in knots]
    tout = [list(np.asarray(t) + rng.normal(size=dim) * 0.01) for t in tin]  # a corner: in != out
    return {"knots": knots, "value": value, "tangent_in": tin, "tangent_out": tout}


def _spline_motion(rig, rng):
    from kagami.blender import rig as rig_module
    from kagami.core import pose_math

    body = rig_module.body_of(rig)
    knots = [1.0, 4.0, 10.0, 11.0, 20.0]
    spline = {
        "root_position": _random_track(rng, knots, 3, lambda r: r.normal(size=3) * 0.3 + [0, 0, 1]),
        "rotations": {l["name"]: _random_track(rng, knots, 4, lambda r: _random_quat(r, 0.7)) for l in body["links"]},
    }
    frames = []
    for f in range(1, 21):
        pose = {
            "root_position": list(_hermite(spline["root_position"], f)),
            "root_rotation": list(pose_math.quat_normalize(_hermite(spline["rotations"][body["links"][0]["name"]], f))),
            "rotations": {
                l["name"]: list(pose_math.quat_normalize(_hermite(spline["rotations"][l["name"]], f)))
                for l in body["links"][1:]
            },
        }
        frames.append({"frame": f, **pose, "error": 0.01 * f})
    return {"format": "kagami-motion/1", "fps": 30, "frames": frames, "spline": spline, "report": {}}


def test_spline_becomes_exact_bezier_curves_and_keys_stay_untouched():
    from kagami.blender import compat

    rig = _setup()
    from kagami.blender import fcurves
    from kagami.blender import rig as rig_module
    from kagami.blender import solve as solve_module
    from kagami.core import pose_math

    rng = np.random.default_rng(2)
    _key_artist_poses(rig, rng, (1, 20))
    artist = rig.animation_data.action
    modes_before = {pb.name: pb.rotation_mode for pb in rig.pose.bones}
    before = fcurves.snapshot(artist)
    motion = _spline_motion(rig, rng)
    solved = solve_module.apply_motion(bpy.context, rig, motion, artist.name, (1, 20))
    assert rig.animation_data.action == solved and solved.name == f"{rig.name}.solved"
    assert fcurves.snapshot(artist) == before and artist.use_fake_user
    assert all(pb.rotation_mode == "QUATERNION" for pb in rig.pose.bones)
    # keys sit on the spline's knots; handles a third of the spacing out along the tangents
    root = rig_module.body_of(rig)["links"][0]["name"]
    fc = compat.find_fcurve(solved, f'pose.bones["{root}"].rotation_quaternion', 0)
    assert [kp.co[0] for kp in fc.keyframe_points] == motion["spline"]["root_position"]["knots"]
    assert all(kp.interpolation == "BEZIER" and kp.handle_left_type == "FREE" for kp in fc.keyframe_points)
    kp = fc.keyframe_points[1]
    assert abs(kp.handle_left[0] - (4.0 - 1.0)) < 1e-5 and abs(kp.handle_right[0] - (4.0 + 2.0)) < 1e-5
    # playing the action reproduces the spline, between knots too (Blender's own evaluation)
    body = rig_module.body_of(rig)
    for frame in (1, 2, 5, 7, 10, 11, 15, 20):
        bpy.context.scene.frame_set(frame)
        want = motion["frames"][frame - 1]
        _assert_pose_close(rig_module.get_pose(rig), want, 1e-4)
        assert abs(rig["kagami_solve_error"] - want["error"]) < 1e-6
    bpy.context.scene.frame_set(7, subframe=0.5)
    rot = pose_math.quat_normalize(_hermite(motion["spline"]["rotations"][body["links"][3]["name"]], 7.5))
    assert _quat_close(rig_module.get_pose(rig)["rotations"][body["links"][3]["name"]], rot, 1e-4)
    # one click back to the keys, with the artist's rotation modes
    assert bpy.ops.kagami.show_action(which="KEYS") == {"FINISHED"}
    assert rig.animation_data.action == artist
    assert {pb.name: pb.rotation_mode for pb in rig.pose.bones} == modes_before
    assert bpy.ops.kagami.show_action(which="SOLVED") == {"FINISHED"}
    assert rig.animation_data.action == solved
    assert fcurves.snapshot(artist) == before
    # a motion file round trip through the operators
    path = os.path.join(harness.BUILD_DIR, "test_addon_animation_motion.json")
    assert bpy.ops.kagami.export_motion(filepath=path, which="SOLVED") == {"FINISHED"}
    assert bpy.ops.kagami.import_motion(filepath=path) == {"FINISHED"}
    reimported = rig.animation_data.action
    assert reimported.name == f"{rig.name}.solved" and reimported != artist
    for frame in (3, 12):
        _assert_pose_close(fcurves.pose_at(rig, reimported, frame), motion["frames"][frame - 1], 1e-4)
    assert fcurves.snapshot(artist) == before
    # a rig the artist moved and turned still plays the motion in world space
    rig.location = (1.0, -2.0, 0.3)
    rig.rotation_euler = (0.0, 0.0, 0.7)
    bpy.context.view_layer.update()
    assert bpy.ops.kagami.import_motion(filepath=path) == {"FINISHED"}
    for frame in (2, 9, 17):
        bpy.context.scene.frame_set(frame)
        _assert_pose_close(rig_module.get_pose(rig), motion["frames"][frame - 1], 1e-4)


harness.run(globals())
