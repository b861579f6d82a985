# The artist's keys read into contract poses (core.keys): F-curve paths, keyed frames, every
# rotation mode, and the rest-frame conjugation of a bone's basis rotation.
import numpy as np
import pytest

from kagami.core import keys
from kagami.core import pose_math as pm


def test_bone_paths_with_quotes_and_other_paths():
    assert keys.parse_bone_path('pose.bones["upper_arm_l"].rotation_quaternion') == (
        "upper_arm_l",
        "rotation_quaternion",
    )
    assert keys.parse_bone_path(r'pose.bones["say \"hi\""].location') == ('say "hi"', "location")
    assert keys.parse_bone_path("location") is None


def test_keyed_frames_keep_transform_keys_of_the_rig_in_range():
    fcurves = [
        ('pose.bones["pelvis"].location', [1.0, 10.2, 30.0]),
        ('pose.bones["pelvis"].scale', [5.0]),  # not a transform the solver reads
        ('pose.bones["other"].rotation_euler', [7.0]),  # not one of the rig's bones
        ('pose.bones["thigh_l"].rotation_quaternion', [20.0, 10.0]),
    ]
    assert keys.keyed_frames(fcurves, ["pelvis", "thigh_l"]) == [1, 10, 20, 30]
    assert keys.keyed_frames(fcurves, ["pelvis", "thigh_l"], frame_range=(2, 25)) == [10, 20]


def test_every_rotation_mode_gives_the_same_rotation():
    q = pm.quat_from_axis_angle([0.2, -0.6, 0.3], 0.9)
    axis, angle = pm.quat_to_axis_angle(q)
    assert pm.quat_angle_between(keys.basis_quaternion("QUATERNION", quaternion=2 * q), q) < 1e-12
    assert pm.quat_angle_between(keys.basis_quaternion("AXIS_ANGLE", axis_angle=(angle, *axis)), q) < 1e-12
    r = pm.quat_to_matrix(q)
    # Blender's "XYZ" Euler of R = Rz Ry Rx (the standard ZYX decomposition of R).
    euler = (np.arctan2(r[2, 1], r[2, 2]), -np.arcsin(r[2, 0]), np.arctan2(r[1, 0], r[0, 0]))
    assert pm.quat_angle_between(keys.basis_quaternion("XYZ", euler=euler), q) < 1e-9
    with pytest.raises(ValueError, match="rotation mode"):
        keys.basis_quaternion("QUATERNION_WXYZ")


def test_contract_pose_conjugates_basis_into_the_parent_frame():
    b = pm.quat_to_matrix(pm.quat_from_axis_angle([1, 0, 0], np.pi / 2))  # bone Y along world Z
    basis_q = pm.quat_from_axis_angle([0, 1, 0], 0.4)  # a twist about the bone's own axis
    rest = {"pelvis": (b, [0.0, 0.0, 1.0]), "spine": (b, [0.0, 0.0, 1.1])}
    basis = {"pelvis": (pm.IDENTITY_QUAT, [0.0, 0.5, 0.0]), "spine": (basis_q, [0.0, 0.0, 0.0])}
    pose = keys.contract_pose(rest, "pelvis", basis)
    # B (0, 0.5, 0) is half a metre up the world's Z.
    assert np.allclose(pose["root_position"], [0.0, 0.0, 1.5])
    # The bone's Y is the world's Z: the twist is a rotation about world Z.
    assert pm.quat_angle_between(pose["rotations"]["spine"], pm.quat_from_axis_angle([0, 0, 1], 0.4)) < 1e-9
    with pytest.raises(ValueError, match="root bone 'hips'"):
        keys.contract_pose(rest, "hips", basis)


def test_keys_with_parts_outside_the_image_are_named():
    import copy
    import json
    import os

    from kagami.core import keys

    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, "..", "..", "samples", "tiny", "shot.json"), encoding="utf-8") as f:
        shot = json.load(f)
    assert keys.out_of_frame(shot) == [], "the sample's keys are in view"
    moved = copy.deepcopy(shot)
    key = moved["keyframes"][1]
    cam = moved["camera"]
    # Shift the key to the right until the right edge cuts the body: some links out, not all.
    import numpy as np

    from kagami.core import pose_math

    r = np.asarray(cam["world_to_camera"], dtype=float)[:3, :3]
    right = r[0]  # the camera's x axis in world coordinates
    for step in np.arange(0.05, 3.0, 0.05):
        key["root_position"] = (np.asarray(shot["keyframes"][1]["root_position"]) + step * right).tolist()
        found = keys.out_of_frame(moved)
        if found and 0 < len(found[0][1]) < len(pose_math.link_names(shot["body"])):
            break
    frame, links = found[0]
    assert frame == key["frame"] and links, found
    notes = keys.out_of_frame_notes(moved)
    assert len(notes) == 1 and notes[0].startswith(f"at key {frame} ") and "outside the image" in notes[0], notes
    behind = copy.deepcopy(shot)
    eye = -r.T @ np.asarray(cam["world_to_camera"], dtype=float)[:3, 3]
    behind["keyframes"][0]["root_position"] = (eye - 1.0 * r[2]).tolist()  # a metre behind the camera
    assert keys.out_of_frame(behind)[0][0] == shot["keyframes"][0]["frame"]
