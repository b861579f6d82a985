# BVH parsing (core.bvh) on the CMU captures beside the project, and retargeting them onto the
# MakeHuman body (core.retarget, core.makehuman): the bones' directions, the floor, the errors.
import os

import numpy as np
import pytest

from kagami.core import bvh, makehuman, retarget
from kagami.core import pose_math as pm

from conftest import BVH_DIR


def test_cmu_capture_header_and_motion(walk_bvh):
    assert walk_bvh.fps == pytest.approx(120.0, rel=1e-4)
    channels = sum(len(j.channels) for j in walk_bvh.joints)
    assert walk_bvh.motion.shape[1] == channels and walk_bvh.frame_count == 995
    assert walk_bvh.joints[0].parent == -1 and len(walk_bvh.joints[0].channels) == 6
    assert all(j.parent < i for i, j in enumerate(walk_bvh.joints))  # parents before children
    retarget.check_roles(walk_bvh)


def test_rest_pose_stands_upright_and_pose_keeps_bone_lengths(walk_bvh):
    rest = walk_bvh.rest_positions()
    head, foot = walk_bvh.index["Head"], walk_bvh.index["LeftAnkle"]
    assert rest[head][2] > rest[foot][2] + 1.0  # Z up, in metres: the head well above the foot
    _, pos = walk_bvh.pose(500)
    for i, j in enumerate(walk_bvh.joints):
        if j.parent >= 0:
            assert np.linalg.norm(pos[i] - pos[j.parent]) == pytest.approx(
                np.linalg.norm(rest[i] - rest[j.parent]), abs=1e-9
            )
    with pytest.raises(bvh.BvhError, match="outside 0"):
        walk_bvh.pose(walk_bvh.frame_count)


def test_bvh_errors_name_the_file(tmp_path):
    with open(os.path.join(BVH_DIR, "cmu_131_01.bvh"), encoding="utf-8") as f:
        text = f.read()
    cut = tmp_path / "cut.bvh"
    cut.write_text(text[: text.index("MOTION")])
    with pytest.raises(bvh.BvhError, match="cut.bvh"):
        bvh.read_bvh(str(cut))
    short = tmp_path / "short_row.bvh"
    lines = text.splitlines()
    first_row = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 1
    lines[first_row] = " ".join(lines[first_row].split()[:-1])  # one channel value missing
    short.write_text("\n".join(lines))
    with pytest.raises(bvh.BvhError, match="short_row.bvh"):
        bvh.read_bvh(str(short))


def test_makehuman_body_is_the_17_link_body_at_the_performers_leg_length(walk_bvh, makehuman_body):
    body = makehuman_body.body
    assert pm.link_names(body) == list(retarget.LINKS_17)
    assert retarget.body_leg_length(body) == pytest.approx(retarget.bvh_leg_length(walk_bvh), rel=1e-6)
    w = makehuman_body.weights
    assert w.shape == (len(makehuman_body.vertices), 17) and np.allclose(w.sum(axis=1), 1.0)
    assert makehuman_body.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # feet on the floor
    assert all(max(f) < len(makehuman_body.vertices) for f in makehuman_body.faces)


def test_makehuman_missing_asset_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="base.obj"):
        makehuman.load_makehuman(str(tmp_path))


def test_retargeted_links_follow_their_bvh_bones(walk_bvh, makehuman_body):
    body = makehuman_body.body
    frames = [300, 301, 600]
    poses, info = retarget.retarget(walk_bvh, body, frames)
    assert len(poses) == 3 and np.isfinite(info["ground_offset"])
    rest_dirs = retarget.bvh_rest_directions(walk_bvh)
    for f, pose in zip(frames, poses):
        rot, _ = walk_bvh.pose(f)
        world, _, _ = pm.world_frames(body, pose)
        for k, link in enumerate(body["links"]):
            src = walk_bvh.index[retarget.CMU_ROLES[link["name"]][0]]
            # The link's tip direction is where the BVH bone's rotation takes its rest direction.
            tip = world[k] @ np.asarray(link["tip"], float)
            want = rot[src] @ rest_dirs[link["name"]]
            cos = np.dot(tip, want) / np.linalg.norm(tip) / np.linalg.norm(want)
            assert cos > 1 - 1e-9, (f, link["name"], cos)


def test_retargeting_puts_planted_feet_on_the_floor(walk_bvh, makehuman_body):
    body = makehuman_body.body
    poses, _ = retarget.retarget(walk_bvh, body, list(range(0, walk_bvh.frame_count, 40)), ground_percentile=10.0)
    lows = np.array([retarget.lowest_foot_height(body, p) for p in poses])
    rest_low = retarget.lowest_foot_height(body, pm.identity_pose(body))
    assert np.percentile(lows, 10.0) == pytest.approx(rest_low, abs=1e-9)


def test_min_rotation_takes_a_to_b_also_when_opposite():
    for a, b in (([1, 0, 0], [0, 1, 1]), ([0, 0, 1], [0, 0, -1]), ([1, 0, 0], [1, 0, 0])):
        r = retarget.min_rotation(a, b)
        assert np.allclose(r @ (np.array(a, float) / np.linalg.norm(a)), np.array(b, float) / np.linalg.norm(b))
        assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
