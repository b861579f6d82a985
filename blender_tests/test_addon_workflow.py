# The artist's workflow on the sample shot, through the add-on's operators in a real Blender:
# footage, camera, body, keys in Pose Mode, Solve; the solved action beats the keys alone against
# the truth (scored by kagami-eval), the keyed action stays bit-for-bit unchanged (also after a
# cancelled solve), a sub-range solves, and every failure is one clear message.
import json
import os
import subprocess
import sys

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

SAMPLE = os.environ.get("KAGAMI_SAMPLE") or next(
    d
    for d in (os.path.join(harness.SOURCE_DIR, "samples", n) for n in ("walk", "tiny"))
    if os.path.isfile(os.path.join(d, "shot.json"))
)
SHOT = os.path.join(SAMPLE, "shot.json")
TRUTH = os.path.join(SAMPLE, "truth.json")
OUT = os.path.join(harness.BUILD_DIR, "test_addon_workflow")
EVAL = os.path.join(harness.BUILD_DIR, "kagami-eval")
# The artist picks rotation modes per bone; the solve must read them all.
ARTIST_MODES = {"thigh_l": "XYZ", "shin_r": "ZXY", "upperarm_l": "AXIS_ANGLE", "head": "YZX"}
STATE = {}


def _shot():
    with open(SHOT, encoding="utf-8") as f:
        return json.load(f)


def _key_poses(rig, keyframes):
    """Pose the rig in Pose Mode and insert keys as an artist does (one channel per bone)."""
    from kagami.blender import rig as rig_module

    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="POSE")
    for name, mode in ARTIST_MODES.items():
        rig.pose.bones[name].rotation_mode = mode
    root = rig_module.body_of(rig)["links"][0]["name"]
    for key in keyframes:
        bpy.context.scene.frame_set(key["frame"])
        rig_module.set_pose(rig, key)
        for pb in rig.pose.bones:
            channel = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(
                pb.rotation_mode, "rotation_euler"
            )
            assert pb.keyframe_insert(channel, frame=key["frame"])
            if pb.name == root:
                assert pb.keyframe_insert("location", frame=key["frame"])
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.scene.frame_set(keyframes[0]["frame"])


def _scene_state(rig):
    """Everything a solve may touch, exactly: the actions' keys, what the rig plays, its modes."""
    from kagami.blender import fcurves

    return (
        {a.name: fcurves.snapshot(a) for a in bpy.data.actions},
        rig.animation_data.action.name,
        {pb.name: pb.rotation_mode for pb in rig.pose.bones},
        sorted(rig.keys()),
        bpy.context.scene.frame_current,
    )


def _score(motion_path):
    out = subprocess.run(
        [EVAL, "--shot", SHOT, "--truth", TRUTH, motion_path, "--json"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)[motion_path]


def _prepare_scene():
    """Footage, camera and body from the sample, the sample's keyframes keyed in Pose Mode."""
    shot, rig = harness.scene_from_shot(SHOT)
    _key_poses(rig, shot["keyframes"])
    return shot, rig


def test_1_footage_camera_body():
    from kagami.blender import body as body_module
    from kagami.blender import camera as camera_module
    from kagami.blender import overlay

    shot = _shot()
    harness.empty_scene()
    scene = bpy.context.scene
    assert bpy.ops.kagami.import_footage(filepath=os.path.join(SAMPLE, shot["footage"])) == {"FINISHED"}
    cam = shot["camera"]
    # the scene follows the footage: range, fps, resolution; a camera shows it as background
    assert (scene.frame_start, scene.frame_end) == (
        shot["first_frame"],
        shot["first_frame"] + len(json.load(open(TRUTH))["frames"]) - 1,
    )
    assert abs(scene.render.fps / scene.render.fps_base - shot["fps"]) < 1e-6
    assert (scene.render.resolution_x, scene.render.resolution_y) == (cam["width"], cam["height"])
    bg = scene.camera.data.background_images[0]
    assert scene.camera.data.show_background_images and bg.source == "MOVIE_CLIP" and bg.clip is not None
    # known intrinsics by value, then the whole camera from the shot file
    assert bpy.ops.kagami.set_camera_intrinsics(focal_px=cam["fx"], cx=cam["cx"], cy=cam["cy"]) == {"FINISHED"}
    got = camera_module.read_camera(scene.camera, scene)
    assert abs(got["fx"] - cam["fx"]) < 1e-3 and abs(got["cx"] - cam["cx"]) < 1e-3 and abs(got["cy"] - cam["cy"]) < 1e-3
    assert bpy.ops.kagami.camera_from_shot(filepath=SHOT) == {"FINISHED"}
    got = camera_module.read_camera(scene.camera, scene)
    assert np.allclose(got["world_to_camera"], cam["world_to_camera"], atol=1e-5)
    # a body from height and mass, fitted link by link to the shot's body, is the shot's body
    assert bpy.ops.kagami.create_body(height=1.75, mass=70.0) == {"FINISHED"}
    rig = bpy.context.active_object
    assert len(overlay.overlay_objects(rig)) == len(shot["body"]["links"])
    target = {l["name"]: l for l in shot["body"]["links"]}
    assert bpy.ops.kagami.body_from_shot(filepath=SHOT) == {"FINISHED"}
    rig = bpy.context.active_object
    assert body_module.body_from_rig(rig) == shot["body"], "an untouched rig gives back its body exactly"
    forearm = "forearm_l"
    old_hand = np.array(rig.data.bones["hand_l"].head_local)
    old_tip = np.array(rig.data.bones[forearm].tail_local)
    new_length = float(np.linalg.norm(target[forearm]["tip"])) * 1.1
    assert bpy.ops.kagami.set_link_length(bone=forearm, length=new_length) == {"FINISHED"}
    rig.data.bones[forearm].kagami_radius = 0.05
    assert bpy.ops.kagami.store_body() == {"FINISHED"}
    fitted = {l["name"]: l for l in body_module.body_from_rig(rig)["links"]}
    assert abs(np.linalg.norm(fitted[forearm]["tip"]) - new_length) < 1e-4
    assert abs(fitted[forearm]["radii"][0] - 0.05) < 1e-6
    moved = np.array(rig.data.bones["hand_l"].head_local) - old_hand
    assert np.allclose(
        moved, np.array(rig.data.bones[forearm].tail_local) - old_tip, atol=1e-5
    ), "the hand follows the forearm's tip"
    cylinder = next(o for o in overlay.overlay_objects(rig) if o["kagami_link"] == forearm)
    ys = [v.co.y for v in cylinder.data.vertices]
    assert abs(max(ys) - new_length) < 1e-4, "the overlay cylinder follows the fitted length"


def test_1b_image_sequence_footage():
    folder = os.path.join(OUT, "sequence")
    os.makedirs(folder, exist_ok=True)
    harness.empty_scene()
    for i in range(3, 9):  # a numbered sequence starting at image 3
        image = bpy.data.images.new(f"seq{i}", 64, 48)
        image.pixels = [i / 10.0] * (64 * 48 * 4)
        image.filepath_raw = os.path.join(folder, f"shot_{i:04d}.png")
        image.file_format = "PNG"
        image.save()
    scene = bpy.context.scene
    assert bpy.ops.kagami.import_footage(filepath=os.path.join(folder, "shot_0005.png")) == {"FINISHED"}
    assert scene.kagami.footage_path == os.path.join(folder, "shot_%04d.png")
    assert (scene.frame_start, scene.frame_end) == (1, 6), (scene.frame_start, scene.frame_end)
    assert (scene.render.resolution_x, scene.render.resolution_y) == (64, 48)
    assert scene.camera is not None and scene.camera.data.background_images[0].clip.frame_duration == 6
    message = harness.error_message(lambda: bpy.ops.kagami.import_footage(filepath=os.path.join(folder, "missing.mp4")))
    assert "No such file" in message, message


def test_2_keys_solve_beats_keys_alone():
    from kagami.blender import compat
    from kagami.blender import fcurves

    shot, rig = _prepare_scene()
    scene = bpy.context.scene
    artist = rig.animation_data.action
    assert fcurves.key_frames(rig, artist) == [k["frame"] for k in shot["keyframes"]]
    before = fcurves.snapshot(artist)
    keys_path = os.path.join(OUT, "keys.json")
    assert bpy.ops.kagami.export_motion(filepath=keys_path, which="KEYS") == {"FINISHED"}
    # the solver's own keyframe spline (kagami-solve --interpolate-only), for the report
    assert bpy.ops.kagami.solve(interpolate_only=True) == {"FINISHED"}
    interp_path = os.path.join(OUT, "interpolated.json")
    assert bpy.ops.kagami.export_motion(filepath=interp_path, which="SOLVED") == {"FINISHED"}
    assert bpy.ops.kagami.show_action(which="KEYS") == {"FINISHED"}
    assert bpy.ops.kagami.solve() == {"FINISHED"}
    solved = rig.animation_data.action
    assert solved != artist and solved.name == f"{rig.name}.solved"
    assert fcurves.snapshot(artist) == before, "the artist's action changed"
    assert artist.name in bpy.data.actions and rig["kagami_artist_action"] == artist.name
    # the solve's tips: links in view between two keys but hidden at both (the solver's messages)
    from kagami.blender import solve as solve_module

    note = {"keys": [41, 60], "links": ["foot_r"], "frame": 50, "message": "foot_r is in view ..."}
    assert solve_module.unseen_notes({"report": {"unseen_at_keys": [note, {"keys": [1, 2]}]}}) == [note["message"]]
    assert solve_module.unseen_notes({"report": {}}) == [] and solve_module.unseen_notes({}) == []
    errors = compat.find_fcurve(solved, '["kagami_solve_error"]')
    assert errors is not None and len(errors.keyframe_points) == scene.frame_end - scene.frame_start + 1
    solved_path = os.path.join(OUT, "solved.json")
    assert bpy.ops.kagami.export_motion(filepath=solved_path, which="SOLVED") == {"FINISHED"}
    keys_score, solved_score, interp_score = _score(keys_path), _score(solved_path), _score(interp_path)
    print(
        f"SCORE on {os.path.basename(SAMPLE)}: keys alone (Blender's interpolation) MPJPE {keys_score['mpjpe_mm']:.1f} mm, "
        f"2-D {keys_score['error_2d_px']:.2f} px; solver's keyframe spline {interp_score['mpjpe_mm']:.1f} mm, "
        f"{interp_score['error_2d_px']:.2f} px; solved {solved_score['mpjpe_mm']:.1f} mm, {solved_score['error_2d_px']:.2f} px",
        flush=True,
    )
    # clearly better: at least 30% lower 3-D error (21.0 against 41.8 mm when last measured) and
    # 10% lower 2-D error than the keys alone
    assert solved_score["mpjpe_mm"] < 0.7 * keys_score["mpjpe_mm"], (keys_score["mpjpe_mm"], solved_score["mpjpe_mm"])
    assert solved_score["error_2d_px"] < 0.9 * keys_score["error_2d_px"], (
        keys_score["error_2d_px"],
        solved_score["error_2d_px"],
    )
    # a cancelled solve leaves everything exactly as it was
    state = _scene_state(rig)
    assert bpy.ops.kagami.solve(cancel_at_fraction=0.0) == {"CANCELLED"}
    assert _scene_state(rig) == state, "a cancelled solve changed the scene"
    # back to the keys with one click, and the keys are still the artist's
    assert bpy.ops.kagami.show_action(which="KEYS") == {"FINISHED"}
    assert rig.animation_data.action == artist and fcurves.snapshot(artist) == before
    assert all(rig.pose.bones[n].rotation_mode == m for n, m in ARTIST_MODES.items())
    # a sub-range solve re-solves only its frames; the earlier solve's keys outside it stay exactly
    frames = [k["frame"] for k in shot["keyframes"]]
    begin, end = frames[1], frames[-1]
    root_location = f'pose.bones["{rig.pose.bones[0].name}"].location'

    def outside_keys(action):
        curve = compat.find_fcurve(action, root_location)
        return [
            (tuple(k.co), tuple(k.handle_left), tuple(k.handle_right))
            for k in curve.keyframe_points
            if k.co[0] < begin or k.co[0] > end
        ]

    kept = outside_keys(solved)
    assert kept, "the full solve has keys before the sub-range"
    scene.kagami.use_sub_range = True
    scene.kagami.solve_start, scene.kagami.solve_end = begin, end
    assert bpy.ops.kagami.solve() == {"FINISHED"}
    sub = rig.animation_data.action
    assert outside_keys(sub) == kept
    inside = [k.co[0] for k in compat.find_fcurve(sub, root_location).keyframe_points if begin <= k.co[0] <= end]
    assert inside and min(inside) == begin and max(inside) == end, inside
    assert list(sub["kagami_frames"]) == [scene.frame_start, scene.frame_end]
    assert fcurves.snapshot(artist) == before
    assert [a.name for a in bpy.data.actions if a.get("kagami_solved_from") is not None] == [sub.name]
    # without an earlier solve, a sub-range solve covers its frames alone
    bpy.data.actions.remove(sub)
    assert bpy.ops.kagami.show_action(which="KEYS") == {"FINISHED"}
    assert bpy.ops.kagami.solve(interpolate_only=True) == {"FINISHED"}
    keyed = [k.co[0] for k in compat.find_fcurve(rig.animation_data.action, root_location).keyframe_points]
    assert min(keyed) >= begin and max(keyed) <= end, keyed
    scene.kagami.use_sub_range = False
    # Body Landmarks: the landmark pass runs once into the scene's landmarks file, the solve stays
    # as good (level on the benchmark), and a second solve reads the file instead of running it
    from kagami.blender import landmarks as landmarks_module

    cache = landmarks_module.cache_path(bpy.context)
    if os.path.exists(cache):
        os.remove(cache)
    scene.kagami.solve_landmarks = True
    try:
        assert bpy.ops.kagami.show_action(which="KEYS") == {"FINISHED"}
        assert bpy.ops.kagami.solve() == {"FINISHED"}
        with open(cache, encoding="utf-8") as f:
            made = json.load(f)
        assert made["format"] == "kagami-landmarks/1" and len(made["frames"]) == scene.frame_end - scene.frame_start + 1
        landmarks_path = os.path.join(OUT, "solved_landmarks.json")
        assert bpy.ops.kagami.export_motion(filepath=landmarks_path, which="SOLVED") == {"FINISHED"}
        with_landmarks = _score(landmarks_path)
        print(f"SCORE with Body Landmarks: MPJPE {with_landmarks['mpjpe_mm']:.1f} mm", flush=True)
        assert with_landmarks["mpjpe_mm"] < 1.25 * solved_score["mpjpe_mm"], (
            solved_score["mpjpe_mm"],
            with_landmarks["mpjpe_mm"],
        )
        stamp = os.stat(cache).st_mtime_ns
        assert bpy.ops.kagami.show_action(which="KEYS") == {"FINISHED"}
        assert bpy.ops.kagami.solve() == {"FINISHED"}
        assert os.stat(cache).st_mtime_ns == stamp, "the second solve ran the landmark pass again"
        assert fcurves.snapshot(artist) == before
    finally:
        scene.kagami.solve_landmarks = False


def test_3_export_shot_matches_the_sample():
    shot, rig = _prepare_scene()
    path = os.path.join(OUT, "exported_shot.json")
    assert bpy.ops.kagami.export_shot(filepath=path) == {"FINISHED"}
    with open(path, encoding="utf-8") as f:
        exported = json.load(f)
    assert exported["format"] == "kagami-shot/1" and exported["frames"] == shot["frames"]
    assert os.path.samefile(
        os.path.join(os.path.dirname(path), exported["footage"]), os.path.join(SAMPLE, shot["footage"])
    )
    assert exported["body"] == shot["body"]
    assert [k["frame"] for k in exported["keyframes"]] == [k["frame"] for k in shot["keyframes"]]
    for got, want in zip(exported["keyframes"], shot["keyframes"]):
        assert np.allclose(got["root_position"], want["root_position"], atol=1e-5)
        for name, q in want["rotations"].items():
            assert abs(abs(np.dot(got["rotations"][name], q)) - 1) < 1e-5, name
    from kagami import native

    kn = native.require("load_shot")
    loaded = kn.load_shot(path)
    assert loaded["frames"] == shot["frames"]
    assert exported["solver"] == {} and loaded["solver_settings"]["mode"] == "default"
    # the panel's Mode goes into the shot's solver block
    bpy.context.scene.kagami.solve_mode = "paper"
    try:
        assert bpy.ops.kagami.export_shot(filepath=path) == {"FINISHED"}
        with open(path, encoding="utf-8") as f:
            assert json.load(f)["solver"] == {"mode": "paper"}
        assert kn.load_shot(path)["solver_settings"]["tangents"] == "paper"
        # Clean Plate turns the silhouette term on (Kagami mode only)
        bpy.context.scene.kagami.solve_mode = "default"
        bpy.context.scene.kagami.solve_clean_plate = True
        assert bpy.ops.kagami.export_shot(filepath=path) == {"FINISHED"}
        with open(path, encoding="utf-8") as f:
            assert json.load(f)["solver"] == {"silhouette": 2e-6}
        assert kn.load_shot(path)["solver_settings"]["silhouette"] == 2e-6
        # Second Pass turns retrack on (Kagami mode only)
        bpy.context.scene.kagami.solve_clean_plate = False
        bpy.context.scene.kagami.solve_second_pass = True
        assert bpy.ops.kagami.export_shot(filepath=path) == {"FINISHED"}
        with open(path, encoding="utf-8") as f:
            assert json.load(f)["solver"] == {"retrack": True}
        assert kn.load_shot(path)["solver_settings"]["retrack"] is True
        # Body Landmarks turns the landmark term on, its other settings at their defaults
        bpy.context.scene.kagami.solve_second_pass = False
        bpy.context.scene.kagami.solve_landmarks = True
        assert bpy.ops.kagami.export_shot(filepath=path) == {"FINISHED"}
        with open(path, encoding="utf-8") as f:
            assert json.load(f)["solver"] == {"landmarks": 3e-4}
        resolved = kn.load_shot(path)["solver_settings"]
        assert resolved["landmarks"] == 3e-4 and resolved["landmark_limbs_only"] is True, resolved
        bpy.context.scene.kagami.solve_mode = "paper"
        assert bpy.ops.kagami.export_shot(filepath=path) == {"FINISHED"}
        with open(path, encoding="utf-8") as f:
            assert json.load(f)["solver"] == {"mode": "paper"}
    finally:
        bpy.context.scene.kagami.solve_mode = "default"
        bpy.context.scene.kagami.solve_clean_plate = False
        bpy.context.scene.kagami.solve_second_pass = False
        bpy.context.scene.kagami.solve_landmarks = False


def test_4_each_failure_is_one_clear_message():
    from kagami.blender import compat

    shot = _shot()
    # no footage
    harness.empty_scene()
    assert bpy.ops.kagami.body_from_shot(filepath=SHOT) == {"FINISHED"}
    rig = bpy.context.active_object
    _key_poses(rig, shot["keyframes"][:2])
    message = harness.error_message(lambda: bpy.ops.kagami.solve())
    assert "No footage" in message and "Traceback" not in message, message
    # no camera
    assert bpy.ops.kagami.import_footage(filepath=os.path.join(SAMPLE, shot["footage"])) == {"FINISHED"}
    camera = bpy.context.scene.camera
    bpy.data.objects.remove(camera)
    message = harness.error_message(lambda: bpy.ops.kagami.solve())
    assert "No camera" in message, message
    # fewer than two keyframes
    assert bpy.ops.kagami.camera_from_shot(filepath=SHOT) == {"FINISHED"}
    fc = compat.fcurves(rig.animation_data.action)
    for curve in fc:
        curve.keyframe_points.remove(curve.keyframe_points[-1])
    message = harness.error_message(lambda: bpy.ops.kagami.solve())
    assert "Fewer than two keyframes" in message, message
    # a rig not from Kagami
    arm = bpy.data.objects.new("SomeoneElsesRig", bpy.data.armatures.new("SomeoneElsesRig"))
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.scene.kagami.rig = None
    bpy.context.view_layer.objects.active = arm
    message = harness.error_message(lambda: bpy.ops.kagami.solve())
    assert "'SomeoneElsesRig' is not a rig from Kagami" in message, message
    # a shot file that is not one
    bad = os.path.join(OUT, "not_a_shot.json")
    with open(bad, "w") as f:
        f.write("{}")
    message = harness.error_message(lambda: bpy.ops.kagami.body_from_shot(filepath=bad))
    assert "not_a_shot.json: body" in message, message


harness.install_addon()
harness.enable_addon()
os.makedirs(OUT, exist_ok=True)
harness.run(globals())
