# One frame numbering for Blender and the solver, in a real Blender: variable-rate video (the tiny
# sample's images re-timed with uneven steps by ffmpeg) is imported as a constant-rate copy, and
# Blender's image at frame N (its compositor's movie clip, rendered) is the solver's image at N
# and the sample image nearest N's time; keys land on those images and the shot solves. Constant-
# rate video is imported as it is and agrees too; a scene made for another count is refused with
# both counts named; a cancelled copy leaves nothing.
import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
import time

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

TINY = os.path.join(harness.SOURCE_DIR, "samples", "tiny")
SHOT = os.path.join(TINY, "shot.json")
OUT = os.path.join(harness.BUILD_DIR, "test_footage_timing")
VFR = os.path.join(OUT, "vfr.mp4")
# The re-timed clip's images, on a 60 fps grid: tiny's image i at tick TICKS[i] (steps of 1-4
# ticks, 16.7-66.7 ms, 10 images every 20 ticks: about 30 fps on average, like a phone's clip).
OFFSETS = [0, 2, 4, 5, 8, 10, 14, 15, 16, 18]
TICKS = [20 * (i // 10) + OFFSETS[i % 10] for i in range(24)]
SETPTS = "setpts='(20*floor(N/10)+2*mod(N\\,10)-eq(mod(N\\,10)\\,3)+2*eq(mod(N\\,10)\\,6)+eq(mod(N\\,10)\\,7))/(60*TB)'"


def _native():
    from kagami import native

    return native.require("footage_images", "footage_timing")


def _make_vfr(path, source, extra=()):
    """The tiny sample's images (or `source`'s) re-timed by TICKS' pattern, losslessly (x264 -crf 0
    keeps the decoded images exactly), variable-rate (-fps_mode vfr, 1/600 s time base)."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    command = ["ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "error", "-y", *extra, "-i", source]
    command += ["-vf", SETPTS, "-fps_mode", "vfr", "-enc_time_base", "1/600"]
    command += ["-c:v", "libx264", "-crf", "0", "-pix_fmt", "yuv420p", path]
    run = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr


def _expected_images():
    """For frame n of the 30 fps copy (tick 2n), tiny's image nearest in time (ties: the earlier)."""
    frames = (TICKS[-1] + 1) // 2 + 1  # up to the last image's time, rounded half up
    return [min(range(len(TICKS)), key=lambda i: (abs(TICKS[i] - 2 * n), i)) for n in range(frames)]


def _blender_image(scene, clip, frame):
    """Blender's image of the clip at a scene frame: its compositor's Movie Clip node rendered to a
    PNG (no 3-D render: nothing but the clip is composited), read back as RGB 0-255."""
    from kagami.blender import compat

    render = scene.render
    render.resolution_x, render.resolution_y = clip.size
    render.resolution_percentage = 100
    render.use_compositing = True
    render.dither_intensity = 0.0
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    compat.set_file_format(render.image_settings, "PNG")
    render.image_settings.color_mode = "RGB"
    tree = compat.compositor_tree(scene)
    for layers in [n for n in tree.nodes if n.type == "R_LAYERS"]:
        tree.nodes.remove(layers)  # the clip alone: no 3-D render
    node = next((n for n in tree.nodes if n.name == "test clip"), None)
    if node is None:
        node = tree.nodes.new("CompositorNodeMovieClip")
        node.name = "test clip"
        tree.links.new(node.outputs["Image"], compat.compositor_output(tree))
    node.clip = clip
    scene.frame_set(frame)
    render.filepath = os.path.join(OUT, f"blender_{frame:03d}.png")
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(render.filepath)
    try:
        width, height = image.size
        pixels = np.array(image.pixels[:], dtype=np.float32).reshape(height, width, image.channels)
        return pixels[::-1, :, :3] * 255.0
    finally:
        bpy.data.images.remove(image)


def _differences(image, candidates):
    return [float(np.abs(image - c.astype(np.float32)).mean()) for c in candidates]


def _standardised(image):
    """Each channel to zero mean and unit spread."""
    x = image.astype(np.float32).reshape(-1, image.shape[-1])
    return (x - x.mean(axis=0)) / (x.std(axis=0) + 1e-6)


def _import(path, **options):
    """Import Footage as the artist runs it; returns (result, the reports it printed)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        result = bpy.ops.kagami.import_footage(filepath=path, **options)
    return result, out.getvalue()


def test_1_variable_rate_footage_is_conformed_and_agrees():
    shutil.rmtree(OUT, ignore_errors=True)
    _make_vfr(VFR, os.path.join(TINY, "footage.mp4"))
    kn = _native()
    harness.empty_scene()
    scene = bpy.context.scene
    started = time.time()
    result, reports = _import(VFR, conform_format="png")
    assert result == {"FINISHED"}, reports
    seconds = time.time() - started
    settings = scene.kagami
    copy_folder = os.path.join(OUT, "vfr_kagami_30fps")
    assert settings.footage_path == os.path.join(copy_folder, "frame_%05d.png"), settings.footage_path
    assert settings.footage_source == VFR and settings.footage_conform_rate == 30.0
    expected = _expected_images()
    assert settings.footage_frames == len(expected) == 24
    assert (scene.frame_start, scene.frame_end) == (1, 24)
    assert scene.render.fps / scene.render.fps_base == 30.0
    clip = settings.footage_clip
    assert clip.source == "SEQUENCE" and clip.frame_duration == 24
    assert sorted(os.listdir(OUT)) == ["vfr.mp4", "vfr_kagami_30fps"], os.listdir(OUT)  # no partial folder
    assert "is variable-rate" in reports and "constant-rate copy at 30 fps" in reports, reports
    assert copy_folder in reports and "24 frames 1-24" in reports, reports
    print(f"variable-rate import: {seconds:.2f} s; {reports.strip()}", flush=True)

    # Blender's image at frame N == the solver's image at N == tiny's image nearest N's time.
    tiny = kn.footage_images(os.path.join(TINY, "footage.mp4"), 1, 1, 24)
    solver = kn.footage_images(settings.footage_path, 1, 1, 24)
    assert len(expected) == 24 and expected != list(range(24)), "the copy repeats and skips images"
    for frame in (1, 6, 7, 8, 9, 17, 24):
        want = expected[frame - 1]
        blender = _blender_image(scene, clip, frame)
        to_solver = _differences(blender, [solver[frame - 1]])[0]
        to_tiny = _differences(blender, tiny)
        assert to_solver < 0.5, f"frame {frame}: Blender's and the solver's images differ by {to_solver:.2f}"
        assert (
            int(np.argmin(to_tiny)) == want
        ), f"frame {frame}: shows tiny image {np.argmin(to_tiny) + 1}, not {want + 1}"
        assert to_tiny[want] < 0.5, (frame, to_tiny[want])

    # Imported again: the copy is current and found, not written again.
    stamp = os.stat(os.path.join(copy_folder, "frame_00001.png")).st_mtime_ns
    result, reports = _import(VFR, conform_format="png")
    assert result == {"FINISHED"} and "found from an earlier import" in reports, reports
    assert os.stat(os.path.join(copy_folder, "frame_00001.png")).st_mtime_ns == stamp


def test_2_keys_land_on_the_right_images_and_the_shot_solves():
    from kagami.blender import rig as rig_module

    kn = _native()
    harness.empty_scene()
    scene = bpy.context.scene
    assert _import(VFR, conform_format="png")[0] == {"FINISHED"}
    assert bpy.ops.kagami.camera_from_shot(filepath=SHOT) == {"FINISHED"}
    assert bpy.ops.kagami.body_from_shot(filepath=SHOT) == {"FINISHED"}
    rig = bpy.context.active_object
    with open(os.path.join(TINY, "truth.json"), encoding="utf-8") as f:
        truth = {t["frame"]: t for t in json.load(f)["frames"]}
    expected = _expected_images()
    keys = (1, 12, 24)
    root = rig_module.body_of(rig)["links"][0]["name"]
    bpy.context.view_layer.objects.active = rig
    for frame in keys:  # the pose the image at that frame shows: tiny's frame expected + 1
        scene.frame_set(frame)
        rig_module.set_pose(rig, truth[expected[frame - 1] + 1])
        for pb in rig.pose.bones:
            assert pb.keyframe_insert("rotation_quaternion", frame=frame)
            if pb.name == root:
                assert pb.keyframe_insert("location", frame=frame)
    tiny = kn.footage_images(os.path.join(TINY, "footage.mp4"), 1, 1, 24)
    for frame in keys:  # the solver reads, at each key, the image the key was posed on
        image = kn.footage_images(scene.kagami.footage_path, 1, frame, frame)[0]
        got = _differences(image.astype(np.float32), tiny)
        assert int(np.argmin(got)) == expected[frame - 1] and min(got) < 0.5, (frame, np.argmin(got), min(got))
    shot_path = os.path.join(OUT, "exported_shot.json")
    assert bpy.ops.kagami.export_shot(filepath=shot_path) == {"FINISHED"}
    with open(shot_path, encoding="utf-8") as f:
        exported = json.load(f)
    assert exported["footage"] == os.path.join("vfr_kagami_30fps", "frame_%05d.png"), exported["footage"]
    assert exported["footage_source"] == "vfr.mp4" and exported["footage_frames"] == 24
    assert exported["conformed"] == {"rate": 30.0, "frames": 24, "method": "nearest_timestamp"}
    assert kn.load_shot(shot_path)["footage_frames"] == 24
    started = time.time()
    assert bpy.ops.kagami.solve() == {"FINISHED"}
    solved = rig.animation_data.action
    assert solved.get("kagami_solved_from") is not None and list(solved["kagami_frames"]) == [1, 24]
    print(f"solved the conformed clip in {time.time() - started:.1f} s", flush=True)


def test_3_constant_rate_footage_agrees_as_it_is():
    kn = _native()
    harness.empty_scene()
    scene = bpy.context.scene
    footage = os.path.join(TINY, "footage.mp4")
    result, reports = _import(footage)
    assert result == {"FINISHED"} and "Warning" not in reports, reports
    settings = scene.kagami
    assert settings.footage_path == footage and settings.footage_conform_rate == 0.0
    assert settings.footage_source == "" and settings.footage_frames == 24
    assert settings.footage_clip.frame_duration == 24 and (scene.frame_start, scene.frame_end) == (1, 24)
    solver = kn.footage_images(footage, 1, 1, 24)
    for frame in (1, 2, 13, 24):
        shown = _standardised(_blender_image(scene, settings.footage_clip, frame))
        # The same picture, decoded by Blender's FFmpeg and the solver's: what may differ is the
        # decoders' YUV to RGB conversion (Blender 5.x's: about 1.3 of 255 here), an affine change
        # of each channel, which comparing the images standardised per channel takes off.
        got = [float(np.abs(shown - _standardised(c)).mean()) for c in solver]
        order = np.argsort(got)
        print(
            f"constant-rate frame {frame}: standardised differences, nearest {got[order[0]]:.3f}, next {got[order[1]]:.3f}",
            flush=True,
        )
        assert int(order[0]) == frame - 1 and got[order[0]] < 0.5 * got[order[1]], (frame, order[0] + 1, got)


def test_4_a_scene_made_for_another_count_is_refused():
    """A scene that took the variable-rate movie as Blender reads it (as imports did before they
    decoded the footage): the solve names the file and both counts instead of solving other images."""
    harness.empty_scene()
    scene = bpy.context.scene
    assert bpy.ops.kagami.camera_from_shot(filepath=SHOT) == {"FINISHED"}
    assert bpy.ops.kagami.body_from_shot(filepath=SHOT) == {"FINISHED"}
    rig = bpy.context.active_object
    clip = bpy.data.movieclips.load(VFR)
    clip["kagami_footage"] = True
    blender_count = clip.frame_duration
    assert blender_count > 30, blender_count  # Blender's numbering: about 46 frames at 60 fps
    scene.kagami.footage_path, scene.kagami.footage_clip = VFR, clip
    scene.frame_start, scene.frame_end = 1, blender_count
    scene.kagami.use_sub_range = True  # keys and range inside the images the solver decodes too
    scene.kagami.solve_start, scene.kagami.solve_end = 1, 20
    for frame in (1, 20):
        for pb in rig.pose.bones:
            assert pb.keyframe_insert("rotation_quaternion", frame=frame)
    message = harness.error_message(lambda: bpy.ops.kagami.solve())
    assert VFR in message and "decodes to 24 images" in message, message
    assert f"made for {blender_count}" in message and "variable-rate" in message, message


def test_5_a_cancelled_copy_leaves_nothing():
    from kagami.blender import footage as footage_module

    longer = os.path.join(OUT, "longer", "vfr_long.mp4")
    # tiny's images looped ten times: 240 images, long enough to cancel halfway through the copy
    _make_vfr(longer, os.path.join(TINY, "footage.mp4"), extra=["-stream_loop", "9"])
    harness.empty_scene()
    before = bpy.context.scene.kagami.footage_path
    prep = footage_module.FootagePrep(bpy.context, longer, image_format="png")
    while prep.state["state"] == "running" and prep.state["fraction"] < 0.5:
        time.sleep(0.002)
    prep.cancel()
    prep.wait()
    assert prep.state["state"] == "cancelled", prep.state
    assert os.listdir(os.path.dirname(longer)) == ["vfr_long.mp4"], os.listdir(os.path.dirname(longer))
    assert bpy.context.scene.kagami.footage_path == before and bpy.context.scene.camera is None


harness.install_addon()
harness.enable_addon()
harness.run(globals())
