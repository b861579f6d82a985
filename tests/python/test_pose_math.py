# Forward kinematics of a contract body, the contract pose from world rotations, the rest root
# position, and the pinhole camera and its Blender parameters (core.pose_math).
import numpy as np
import pytest

from kagami.core import pose_math as pm

# An L-shaped chain: the root's tip points up, "arm" hangs off its top and points along +X.
CHAIN = {
    "links": [
        {"name": "root", "parent": None, "offset": [0, 0, 0], "tip": [0, 0, 1.0], "radii": [0.1, 0.1]},
        {"name": "arm", "parent": "root", "offset": [0, 0, 1.0], "tip": [0.5, 0, 0], "radii": [0.05, 0.05]},
        {"name": "hand", "parent": "arm", "offset": [0.5, 0, 0], "tip": [0.1, 0, 0], "radii": [0.02, 0.02]},
    ]
}


def test_forward_kinematics_of_a_bent_chain():
    quarter_z = pm.quat_from_axis_angle([0, 0, 1], np.pi / 2)  # +X -> +Y
    pose = {"root_position": [1.0, 2.0, 0.0], "root_rotation": list(pm.IDENTITY_QUAT), "rotations": {"arm": quarter_z}}
    fk = pm.forward_kinematics(CHAIN, pose)
    assert np.allclose(fk["joints"]["arm"], [1, 2, 1])
    assert np.allclose(fk["tips"]["arm"], [1, 2.5, 1])
    # The hand inherits the arm's turn: its joint and tip go on along +Y.
    assert np.allclose(fk["joints"]["hand"], [1, 2.5, 1])
    assert np.allclose(fk["tips"]["hand"], [1, 2.6, 1])


def test_pose_from_world_rotations_inverts_world_frames():
    rng = np.random.default_rng(4)
    pose = {
        "root_position": [0.2, -0.1, 0.9],
        "root_rotation": pm.quat_normalize(rng.normal(size=4)).tolist(),
        "rotations": {n: pm.quat_normalize(rng.normal(size=4)).tolist() for n in ("arm", "hand")},
    }
    rot, joints, _ = pm.world_frames(CHAIN, pose)
    back = pm.pose_from_world_rotations(CHAIN, joints[0], list(rot))
    for name in ("arm", "hand"):
        assert pm.quat_angle_between(back["rotations"][name], pose["rotations"][name]) < 1e-9
    assert pm.quat_angle_between(back["root_rotation"], pose["root_rotation"]) < 1e-9


def test_rest_root_position_puts_the_lowest_point_on_the_ground():
    hanging = {"links": [dict(CHAIN["links"][0], tip=[0, 0, -0.8])] + CHAIN["links"][1:]}
    assert np.allclose(pm.rest_root_position(hanging), [0, 0, 0.8])
    assert np.allclose(pm.rest_root_position(dict(hanging, rest_root_position=[0, 0, 2])), [0, 0, 2])


def test_bad_bodies_and_poses_name_the_field():
    late_parent = {"links": [CHAIN["links"][0], dict(CHAIN["links"][1], parent="hand"), CHAIN["links"][2]]}
    with pytest.raises(ValueError, match=r"links\[1\] \(arm\)\.parent"):
        pm.parent_indices(late_parent)
    with pytest.raises(ValueError, match="'leg' is not a link"):
        pm.world_frames(CHAIN, {"root_position": [0, 0, 0], "rotations": {"leg": [1, 0, 0, 0]}})


def test_projection_puts_the_look_at_target_on_the_principal_point():
    cam = pm.make_camera(640, 480, 700.0, eye=[3.0, -4.0, 1.5], target=[0.0, 0.0, 1.0])
    uv, depth = pm.project(cam, [[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    assert np.allclose(uv[0], [319.5, 239.5])
    assert depth[0] == pytest.approx(np.linalg.norm([3.0, -4.0, 0.5]))
    assert uv[1][1] < uv[0][1]  # higher in the world is higher in the image (smaller v)


def test_blender_camera_parameters_round_trip():
    cam = pm.make_camera(1280, 720, 900.0, eye=[-2.0, -5.0, 0.8], target=[0.0, 0.0, 1.0], fy=880.0, cx=630.0, cy=371.0)
    p = pm.blender_camera_params(cam)
    back = pm.contract_camera_from_blender(
        p["matrix_world"],
        p["lens"],
        p["sensor_width"],
        24.0,
        p["sensor_fit"],
        p["shift_x"],
        p["shift_y"],
        p["resolution_x"],
        p["resolution_y"],
        p["pixel_aspect_x"],
        p["pixel_aspect_y"],
    )
    for k in ("fx", "fy", "cx", "cy"):
        assert back[k] == pytest.approx(cam[k])
    assert np.allclose(back["world_to_camera"], cam["world_to_camera"])
