# Ground-truth footage and the shared rig/camera glue, inside a real headless Blender: pose maths,
# rig pose round trips, camera conversion, BVH retargeting, and a small render checked against truth.
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

# The modules under test come from the build's staged package and from tools/ (the ground-truth
# tool is not in the zip), without the add-on's register machinery, in any Blender the suite runs.
sys.path[:0] = [os.path.join(harness.BUILD_DIR, "addon"), os.path.join(harness.SOURCE_DIR, "tools")]
import bpy  # noqa: E402
import numpy as np  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Euler, Matrix, Vector  # noqa: E402

import make_shot  # noqa: E402
from kagami import native  # noqa: E402
from kagami.blender import camera as camera_glue  # noqa: E402
from kagami.blender import rig as rig_glue  # noqa: E402
from kagami.core import bvh as bvh_io  # noqa: E402
from kagami.core import makehuman  # noqa: E402
from kagami.core import pose_math, retarget  # noqa: E402

BVH = os.path.join(harness.SHARED_DIR, "data", "bvh", "cmu_131_01.bvh")
ASSETS = os.path.join(harness.SHARED_DIR, "assets", "makehuman")
SAMPLES = os.path.join(harness.SOURCE_DIR, "samples")
_cache = {}


def mh_body():
    if "mh" not in _cache:
        _cache["bvh"] = bvh_io.read_bvh(BVH)
        _cache["mh"] = makehuman.load_makehuman(ASSETS, leg_length=retarget.bvh_leg_length(_cache["bvh"]))
    return _cache["mh"].body


def random_pose(body, rng):
    def rq():
        return pose_math.quat_normalize(rng.normal(size=4)).tolist()

    return {
        "root_position": rng.normal(size=3).tolist(),
        "root_rotation": rq(),
        "rotations": {l["name"]: rq() for l in body["links"][1:]},
    }


def max_fk_difference(a, b):
    return max(float(np.max(np.abs(np.subtract(a[k][n], b[k][n])))) for k in ("joints", "tips") for n in a["joints"])


# ----------------------------------------------------------------------------- pure maths
def test_quaternion_matrix_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = pose_math.quat_normalize(rng.normal(size=4))
        r = pose_math.quat_to_matrix(q)
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert pose_math.quat_angle_between(pose_math.matrix_to_quat(r), q) < 1e-7
        q2 = pose_math.quat_normalize(rng.normal(size=4))
        prod = pose_math.quat_to_matrix(pose_math.quat_mul(q, q2))
        assert np.allclose(prod, r @ pose_math.quat_to_matrix(q2), atol=1e-12)


def test_forward_kinematics_follows_the_contract_by_hand():
    body = {
        "links": [
            {"name": "a", "parent": None, "offset": [0, 0, 0], "tip": [0, 0, 1], "radius": 0.1},
            {"name": "b", "parent": "a", "offset": [0, 0, 1], "tip": [1, 0, 0], "radius": 0.1},
        ]
    }
    quarter_z = pose_math.quat_from_axis_angle([0, 0, 1], math.pi / 2)
    quarter_x = pose_math.quat_from_axis_angle([1, 0, 0], math.pi / 2)
    pose = {"root_position": [1, 2, 3], "root_rotation": quarter_x.tolist(), "rotations": {"b": quarter_z.tolist()}}
    fk = pose_math.forward_kinematics(body, pose)
    # root: x-quarter turn sends +Z to -Y
    assert np.allclose(fk["tips"]["a"], [1, 1, 3])
    assert np.allclose(fk["joints"]["b"], [1, 1, 3])
    # b: R = Rx·Rz; Rz sends +X to +Y, Rx sends +Y to +Z
    assert np.allclose(fk["tips"]["b"], [1, 1, 4])


def test_native_forward_kinematics_agrees():
    native_fk = native.require("forward_kinematics").forward_kinematics
    body = make_shot.contract_body(mh_body(), None)
    rng = np.random.default_rng(5)
    pose = random_pose(body, rng)
    a = pose_math.forward_kinematics(body, pose)
    b = native_fk(body, pose)
    assert max_fk_difference(a, b) < 1e-9


# ----------------------------------------------------------------------------- rig
def test_rig_pose_round_trip_in_every_rotation_mode():
    harness.empty_scene()
    body = mh_body()
    rig = rig_glue.create_rig(body)
    assert [b.name for b in rig.data.bones] == retarget.LINKS_17
    rest = np.array(rig.data.bones["pelvis"].head_local)
    assert np.allclose(rest, body["rest_root_position"], atol=1e-6)
    rng = np.random.default_rng(1)
    for mode in ("QUATERNION", "XYZ", "ZXY", "YZX", "AXIS_ANGLE"):
        for pb in rig.pose.bones:
            pb.rotation_mode = mode
        pose = random_pose(body, rng)
        rig_glue.set_pose(rig, pose)
        bpy.context.view_layer.update()
        back = rig_glue.get_pose(rig)
        assert np.allclose(back["root_position"], pose["root_position"], atol=1e-6), mode
        worst = max(pose_math.quat_angle_between(pose["rotations"][n], back["rotations"][n]) for n in pose["rotations"])
        worst = max(worst, pose_math.quat_angle_between(pose["root_rotation"], back["root_rotation"]))
        assert worst < 1e-5, f"{mode}: rotation error {worst} rad"
        # Blender's posed bones sit where the contract's forward kinematics puts the joints.
        err = max_fk_difference(pose_math.forward_kinematics(body, pose), rig_glue.posed_joints(rig))
        assert err < 1e-5, f"{mode}: joints differ by {err} m"


def test_rig_of_a_shot_body_with_a_zero_tip():
    harness.empty_scene()
    body = make_shot.contract_body(mh_body(), None)  # as in a shot file: no rest_root_position
    body["links"][7]["tip"] = [0.0, 0.0, 0.0]  # hand_l: a point link still gets a bone
    rig = rig_glue.create_rig(body)
    rest = pose_math.rest_root_position(body)
    assert abs(min(np.min(pose_math.world_frames(body, pose_math.identity_pose(body))[k][:, 2]) for k in (1, 2))) < 1e-9
    assert np.allclose(rig.data.bones["pelvis"].head_local, rest, atol=1e-6)
    assert rig.data.bones["hand_l"].length > 0.0
    pose = random_pose(body, np.random.default_rng(4))
    rig_glue.set_pose(rig, pose)
    bpy.context.view_layer.update()
    assert max_fk_difference(pose_math.forward_kinematics(body, pose), rig_glue.posed_joints(rig)) < 1e-5
    assert json.loads(rig["kagami_body"]) == body


def test_rig_moved_by_the_artist_is_composed_in():
    harness.empty_scene()
    body = mh_body()
    rig = rig_glue.create_rig(body)
    rig.matrix_world = Matrix.Translation((0.5, -1.0, 0.2)) @ Euler((0.1, -0.2, 0.7)).to_matrix().to_4x4()
    pose = random_pose(body, np.random.default_rng(2))
    rig_glue.set_pose(rig, pose)
    bpy.context.view_layer.update()
    back = rig_glue.get_pose(rig)
    assert np.allclose(back["root_position"], pose["root_position"], atol=1e-5)
    assert pose_math.quat_angle_between(back["root_rotation"], pose["root_rotation"]) < 1e-5
    assert max_fk_difference(pose_math.forward_kinematics(body, pose), rig_glue.posed_joints(rig)) < 1e-5


# ----------------------------------------------------------------------------- camera
def test_contract_projection_equals_blender_camera_view():
    harness.empty_scene()
    scene = bpy.context.scene
    rng = np.random.default_rng(3)
    for cam in (
        pose_math.make_camera(640, 480, 800, eye=[0.5, -5.0, 1.2], target=[0, 0, 1]),
        pose_math.make_camera(320, 240, 300, eye=[3.0, 2.0, 2.5], target=[0, 0, 0.8], cx=150.2, cy=131.7),
        pose_math.make_camera(400, 300, 500, eye=[-2.0, -4.0, 0.5], target=[0, 0, 1.2], fy=470.0),
    ):
        obj = camera_glue.create_camera(cam)
        bpy.context.view_layer.update()
        pts = rng.normal(size=(40, 3)) * 0.6 + [0, 0, 1]
        uv, depth = pose_math.project(cam, pts)
        assert np.all(depth > 0)
        for p, (u, v) in zip(pts, uv):
            ndc = world_to_camera_view(scene, obj, Vector(p.tolist()))
            bu = ndc.x * cam["width"] - 0.5
            bv = (1.0 - ndc.y) * cam["height"] - 0.5
            assert abs(bu - u) < 1e-3 and abs(bv - v) < 1e-3, (u, v, bu, bv)
        back = camera_glue.read_camera(obj)
        for k in ("width", "height", "fx", "fy", "cx", "cy"):
            assert abs(back[k] - cam[k]) < 1e-4, (k, back[k], cam[k])
        assert np.allclose(back["world_to_camera"], cam["world_to_camera"], atol=1e-6)


# ----------------------------------------------------------------------------- BVH
def test_retargeted_links_point_along_their_bvh_bones():
    body = mh_body()
    bvh = _cache["bvh"]
    frames = [0, 300, 650]
    poses, _ = retarget.retarget(bvh, body, frames)
    names = pose_math.link_names(body)
    rest_dirs = retarget.bvh_rest_directions(bvh)
    for f, pose in zip(frames, poses):
        rot, pos = bvh.pose(f)
        _, joints, tips = pose_math.world_frames(body, pose)
        for i, name in enumerate(names):
            src, a, b = retarget.CMU_ROLES[name]
            # the link points along its BVH bone as swung by the source joint
            want = rot[bvh.index[src]] @ rest_dirs[name]
            got = (tips[i] - joints[i]) / np.linalg.norm(tips[i] - joints[i])
            assert np.dot(want, got) > 0.99999, (f, name, want, got)
            if not b.endswith("/end") and bvh.joints[bvh.index[b]].parent == bvh.index[src]:
                # where the source is the bone's own joint, that is the BVH bone itself
                bone = pos[bvh.index[b]] - pos[bvh.index[a]]
                assert np.dot(bone / np.linalg.norm(bone), got) > 0.9999, (f, name)


def test_bvh_errors_name_the_file_and_line():
    path = os.path.join(tempfile.mkdtemp(), "bad.bvh")
    with open(path, "w") as f:
        f.write("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Qrotation\n}\nMOTION\n")
    try:
        bvh_io.read_bvh(path)
    except bvh_io.BvhError as e:
        assert "bad.bvh" in str(e) and "line 5" in str(e) and "Qrotation" in str(e), str(e)
    else:
        raise AssertionError("a bad channel name was accepted")


def test_arm_raises_change_the_shoulders_and_lower_back_only():
    bvh = bvh_io.read_bvh(BVH)
    before = bvh.motion.copy()
    make_shot.add_arm_raises(bvh)
    changed = {
        (j.name, ch)
        for j in bvh.joints
        for k, ch in enumerate(j.channels)
        if not np.allclose(bvh.motion[:, j.channel_index + k], before[:, j.channel_index + k])
    }
    assert changed == {
        ("LeftShoulder", "Zrotation"),
        ("LeftShoulder", "Xrotation"),
        ("RightShoulder", "Xrotation"),
        ("lowerback", "Xrotation"),
    }, changed
    # Half a period in (0.85 s), the left arm is raised by the whole 100 degrees.
    j = bvh.joint("LeftShoulder")
    k = int(round(0.85 / bvh.frame_time))
    col = j.channel_index + j.channels.index("Zrotation")
    assert abs(bvh.motion[k, col] - before[k, col] - 100) < 0.1, bvh.motion[k, col] - before[k, col]
    # The raised arm is higher in the world than the capture's at that frame.
    hand = bvh.index["LeftWrist"]
    raised = bvh.pose(k)[1][hand][2]
    bvh.motion[:] = before
    assert raised > bvh.pose(k)[1][hand][2] + 0.2


def test_make_shot_rejects_bad_options():
    for argv, words in (
        (["--bvh", "/no/such.bvh", "--out", "/tmp/x"], "no such file"),
        (["--bvh", BVH, "--out", "/tmp/x", "--step", "0"], "--step"),
        (["--bvh", BVH, "--out", "/tmp/x", "--frames", "990", "2000"], "--frames"),
    ):
        try:
            make_shot.make_shot(make_shot.parse_args(argv))
        except make_shot.ShotOptionError as e:
            assert words in str(e), str(e)
        else:
            raise AssertionError(f"accepted {argv}")


# ----------------------------------------------------------------------------- render
def test_render_truth_round_trip_and_silhouette():
    out = tempfile.mkdtemp(prefix="kagami-gt-")
    args = make_shot.parse_args(
        [
            "--bvh",
            BVH,
            "--out",
            out,
            "--frames",
            "620",
            "628",
            "--step",
            "4",
            "--width",
            "160",
            "--height",
            "120",
            "--samples",
            "4",
            "--background",
            "none",
            "--png-only",
            "--key-every",
            "2",
            "--key-noise-deg",
            "4",
            "--assets",
            ASSETS,
        ]
    )
    shot, truth = make_shot.make_shot(args)
    names = [o.name for o in bpy.context.scene.objects]
    assert "kagami_hair_short02" in names and "kagami_male_casualsuit02" in names, names
    with open(os.path.join(out, "shot.json")) as f:
        shot = json.load(f)
    with open(os.path.join(out, "truth.json")) as f:
        truth = json.load(f)
    assert shot["format"] == "kagami-shot/1" and truth["format"] == "kagami-motion/1"
    assert shot["frames"] == [1, 3] and [k["frame"] for k in shot["keyframes"]] == [1, 3]
    assert [t["frame"] for t in truth["frames"]] == [1, 2, 3]
    body = shot["body"]
    by_frame = {t["frame"]: t for t in truth["frames"]}
    for t in truth["frames"]:
        # contract check: the truth's joints are the forward kinematics of its own rotations
        assert max_fk_difference(pose_math.forward_kinematics(body, t), t) < 1e-5
    for key in shot["keyframes"]:
        t = by_frame[key["frame"]]
        for name, q in key["rotations"].items():
            angle = math.degrees(pose_math.quat_angle_between(q, t["rotations"][name]))
            assert abs(angle - 4.0) < 1e-3, (name, angle)
    cam = shot["camera"]
    inside_total, count = 0, 0
    for t in truth["frames"]:
        img = bpy.data.images.load(os.path.join(out, "frames", f"{t['frame']:04d}.png"))
        w, h = img.size
        alpha = np.array(img.pixels[:]).reshape(h, w, 4)[::-1, :, 3]  # Blender rows run bottom-up
        bpy.data.images.remove(img)
        assert (w, h) == (160, 120)
        uv, depth = pose_math.project(cam, np.array(list(t["joints"].values())))
        assert np.all(depth > 0)
        px = np.round(uv).astype(int)
        assert np.all((px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)), "joint outside the image"
        inside = alpha[px[:, 1], px[:, 0]] > 0.5
        inside_total += int(inside.sum())
        count += len(inside)
        # every joint is at least next to the silhouette
        for x, y in px:
            assert alpha[max(0, y - 1) : y + 2, max(0, x - 1) : x + 2].max() > 0.5, (t["frame"], x, y)
        # negative control: the same joints shifted 0.6 m sideways in the camera frame miss the body
        m = np.asarray(cam["world_to_camera"])
        shifted = np.array(list(t["joints"].values())) + m[0, :3] * 0.6
        suv, _ = pose_math.project(cam, shifted)
        spx = np.clip(np.round(suv).astype(int), [0, 0], [w - 1, h - 1])
        assert (alpha[spx[:, 1], spx[:, 0]] > 0.5).mean() < 0.5
    assert inside_total / count > 0.9, f"only {inside_total}/{count} projected joints inside the silhouette"


def test_harder_clip_options_build_what_they_say():
    out = tempfile.mkdtemp(prefix="kagami-gt-opts-")
    args = make_shot.parse_args(
        [
            "--bvh",
            BVH,
            "--out",
            out,
            "--frames",
            "640",
            "656",
            "--step",
            "4",
            "--width",
            "80",
            "--height",
            "60",
            "--samples",
            "1",
            "--png-only",
            "--occluder",
            "pole",
            "--background",
            "clutter",
            "--light-change",
            "--clothes",
            "paint",
            "--hair",
            "paint",
            "--camera-azimuth",
            "90",
            "--camera-height",
            "2.0",
            "--assets",
            ASSETS,
        ]
    )
    shot, truth = make_shot.make_shot(args)
    scene = bpy.context.scene
    cam = shot["camera"]
    m = np.asarray(cam["world_to_camera"])
    eye = -m[:3, :3].T @ m[:3, 3]
    assert abs(eye[2] - 2.0) < 1e-4
    # azimuth 90: the camera is on the +X side (the body's left) of the motion
    assert eye[0] > 1.0
    assert len([o for o in scene.objects if o.name.startswith("kagami_clutter_")]) > 10
    assert "kagami_person" in scene.objects and not any(o.name.startswith("kagami_male") for o in scene.objects)
    assert not any(o.name.startswith("kagami_hair_") for o in scene.objects)
    pole = scene.objects["kagami_occluder_pole"]
    key = bpy.data.lights["kagami_key"]
    scene.frame_set(1)
    bright = key.energy
    x_start = pose_math.project(cam, [pole.matrix_world.translation[0], pole.matrix_world.translation[1], 1.0])[0][0, 0]
    scene.frame_set(3)  # the middle of the clip: the pole is in front of the person, the light dimmed
    assert key.energy < 0.5 * bright
    pole_at = np.array(pole.matrix_world.translation)
    (u, v), depth = [a[0] for a in pose_math.project(cam, [pole_at[0], pole_at[1], 1.0])]
    person = np.asarray(truth["frames"][2]["joints"]["pelvis"])
    _, person_depth = pose_math.project(cam, person)
    assert 0.0 < depth < person_depth[0] - 0.5
    assert abs(u - (cam["width"] - 1) / 2) < 0.1 * cam["width"]
    assert abs(x_start - u) > 0.2 * cam["width"], "the pole does not cross the view"


def test_committed_samples_are_consistent():
    for name in ("tiny", "walk", "hard"):
        d = os.path.join(SAMPLES, name)
        assert os.path.isfile(os.path.join(d, "shot.json")), f"samples/{name} is not committed"
        assert os.path.isfile(os.path.join(d, "LICENSE.md")), f"samples/{name} has no licence notes"
        with open(os.path.join(d, "shot.json")) as f:
            shot = json.load(f)
        with open(os.path.join(d, "truth.json")) as f:
            truth = json.load(f)
        assert os.path.isfile(os.path.join(d, shot["footage"])), f"{name}: footage missing"
        frames = [t["frame"] for t in truth["frames"]]
        assert frames == list(range(shot["frames"][0], shot["frames"][1] + 1))
        ffprobe = shutil.which("ffprobe")
        if ffprobe and shot["footage"].endswith(".mp4"):
            probe = subprocess.run(
                [
                    ffprobe,
                    "-v",
                    "error",
                    "-count_frames",
                    "-select_streams",
                    "v:0",
                    "-show_entries",
                    "stream=nb_read_frames,width,height",
                    "-of",
                    "json",
                    os.path.join(d, shot["footage"]),
                ],
                check=True,
                capture_output=True,
                text=True,
            )
            stream = json.loads(probe.stdout)["streams"][0]
            assert int(stream["nb_read_frames"]) == len(frames), (name, stream)
            assert (stream["width"], stream["height"]) == (shot["camera"]["width"], shot["camera"]["height"])
        by_frame = {t["frame"]: t for t in truth["frames"]}
        for t in truth["frames"]:
            assert max_fk_difference(pose_math.forward_kinematics(shot["body"], t), t) < 1e-5, (name, t["frame"])
        keys = [k["frame"] for k in shot["keyframes"]]
        assert keys[0] == shot["frames"][0] and keys[-1] == shot["frames"][1]
        noise = truth["report"]["options"]["key_noise_deg"]
        for k in shot["keyframes"]:
            t = by_frame[k["frame"]]
            for n, q in k["rotations"].items():
                assert abs(math.degrees(pose_math.quat_angle_between(q, t["rotations"][n])) - noise) < 1e-3


harness.run(globals())
