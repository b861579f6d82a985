# The add-on with a body that is not the default rig: 22 links shaped like a motion-capture
# skeleton (other names, a five-link spine and neck, clavicles, hinge knees and elbows, fixed
# hands and toes, eight levels). Rig from the shot, keys in Pose Mode, Solve: the solved action
# keeps hinges on their axes and fixed links still, and the keyed action is left as it was.
# (How well it solves such a body is measured in native/tests/test_solver.cpp on footage
# rendered for it; here the footage is the tiny sample's, so only the workflow is checked.)
import json
import math
import os
import shutil
import sys
import tempfile

import bpy

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

TINY = os.path.join(harness.SOURCE_DIR, "samples", "tiny")


def _link(name, parent, offset, tip, r0, r1, dof="ball"):
    link = {"name": name, "parent": parent, "offset": offset, "tip": tip, "radii": [r0, r1]}
    if dof != "ball":
        link["dof"] = dof
    if dof == "hinge":
        link["axis"] = [1, 0, 0]
    return link


def mocap_style_body():
    links = [
        _link("hips", None, [0, 0, 0], [0, 0, 0.1], 0.15, 0.14),
        _link("lowerback", "hips", [0, 0, 0.1], [0, 0, 0.12], 0.14, 0.13),
        _link("upperback", "lowerback", [0, 0, 0.12], [0, 0, 0.12], 0.14, 0.15),
        _link("thorax", "upperback", [0, 0, 0.12], [0, 0, 0.1], 0.15, 0.13),
        _link("neck", "thorax", [0, 0, 0.1], [0, 0, 0.08], 0.05, 0.05),
        _link("head", "neck", [0, 0, 0.08], [0, 0, 0.21], 0.09, 0.08),
    ]
    for side, s in (("l", 1), ("r", -1)):
        links += [
            _link(side + "clavicle", "thorax", [s * 0.02, 0, 0.07], [s * 0.16, 0, 0.01], 0.05, 0.045),
            _link(side + "humerus", side + "clavicle", [s * 0.16, 0, 0.01], [0, 0, -0.28], 0.05, 0.04),
            _link(side + "radius", side + "humerus", [0, 0, -0.28], [0, 0, -0.25], 0.04, 0.032, "hinge"),
            _link(side + "hand", side + "radius", [0, 0, -0.25], [0, 0, -0.09], 0.035, 0.03, "fixed"),
            _link(side + "femur", "hips", [s * 0.09, 0, 0], [0, 0, -0.43], 0.075, 0.055),
            _link(side + "tibia", side + "femur", [0, 0, -0.43], [0, 0, -0.42], 0.05, 0.04, "hinge"),
            _link(side + "foot", side + "tibia", [0, 0, -0.42], [0, -0.13, -0.05], 0.04, 0.035),
            _link(side + "toes", side + "foot", [0, -0.13, -0.05], [0, -0.05, 0], 0.03, 0.025, "fixed"),
        ]
    return {"links": links}


def _about_x(angle):
    return [math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0]


def _shot(folder):
    with open(os.path.join(TINY, "shot.json"), encoding="utf-8") as f:
        shot = json.load(f)
    shot["footage"] = os.path.join(TINY, shot["footage"])
    shot["body"] = mocap_style_body()
    keys = []
    for i, key in enumerate(shot["keyframes"]):
        bend = 0.3 + 0.2 * i
        keys.append(
            {
                "frame": key["frame"],
                "root_position": [key["root_position"][0], key["root_position"][1], 0.96],
                "root_rotation": key["root_rotation"],
                "rotations": {
                    "ltibia": _about_x(-bend),
                    "rtibia": _about_x(-0.8 + bend),
                    "lradius": _about_x(bend),
                    "lfemur": _about_x(0.2 * (i % 2)),
                },
            }
        )
    shot["keyframes"] = keys
    path = os.path.join(folder, "shot.json")
    with open(path, "w", encoding="utf-8") as f:
        json.dump(shot, f)
    return shot, path


def _fcurve_snapshot(action):
    from kagami.blender import compat

    return {
        (fc.data_path, fc.array_index): [
            tuple(k.co) + tuple(k.handle_left) + tuple(k.handle_right) for k in fc.keyframe_points
        ]
        for fc in compat.fcurves(action)
    }


def test_a_mocap_style_body_is_rigged_keyed_and_solved():
    from kagami.blender import rig as rig_module

    folder = tempfile.mkdtemp(prefix="kagami-other-body-")
    try:
        _solve_in(folder, rig_module)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _solve_in(folder, rig_module):
    shot, path = _shot(folder)
    harness.empty_scene()
    assert bpy.ops.kagami.import_footage(filepath=shot["footage"]) == {"FINISHED"}
    assert bpy.ops.kagami.camera_from_shot(filepath=path) == {"FINISHED"}
    assert bpy.ops.kagami.body_from_shot(filepath=path) == {"FINISHED"}
    rig = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    assert sorted(b.name for b in rig.data.bones) == sorted(l["name"] for l in shot["body"]["links"])

    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="POSE")
    for key in shot["keyframes"]:
        bpy.context.scene.frame_set(key["frame"])
        rig_module.set_pose(rig, key)
        for pb in rig.pose.bones:
            assert pb.keyframe_insert("rotation_quaternion", frame=key["frame"])
            if pb.name == "hips":
                assert pb.keyframe_insert("location", frame=key["frame"])
    bpy.ops.object.mode_set(mode="OBJECT")
    keyed = rig.animation_data.action
    before = _fcurve_snapshot(keyed)

    assert bpy.ops.kagami.solve() == {"FINISHED"}
    solved = rig.animation_data.action
    assert solved is not keyed and solved.name.endswith(".solved")
    assert _fcurve_snapshot(keyed) == before  # the artist's keys, bit for bit

    # Every solved frame: hinges turn about their axis only, fixed links not at all, and the
    # keyframes are the artist's poses.
    out = os.path.join(folder, "solved.json")
    assert bpy.ops.kagami.export_motion(filepath=out) == {"FINISHED"}
    with open(out, encoding="utf-8") as f:
        motion = json.load(f)
    assert [f["frame"] for f in motion["frames"]] == list(range(shot["frames"][0], shot["frames"][1] + 1))
    links = {l["name"]: l for l in shot["body"]["links"]}
    moved = 0.0
    for frame in motion["frames"]:
        for name, q in frame["rotations"].items():
            dof = links[name].get("dof", "ball")
            if dof == "fixed":
                assert abs(abs(q[0]) - 1) < 1e-5, (name, frame["frame"], q)
            elif dof == "hinge":
                assert math.hypot(q[2], q[3]) < 1e-5, (name, frame["frame"], q)
        key = next((k for k in shot["keyframes"] if k["frame"] == frame["frame"]), None)
        if key is not None:
            for name, q in key["rotations"].items():
                got = frame["rotations"][name]
                assert abs(sum(a * b for a, b in zip(q, got))) > 1 - 1e-5, (name, key["frame"])
        else:
            moved = max(moved, abs(frame["rotations"]["ltibia"][1]))
    assert moved > 0  # the solve produced poses between the keys, not nothing


harness.install_addon()
harness.enable_addon()
harness.run(globals())
