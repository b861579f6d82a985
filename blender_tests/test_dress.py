# Dressing and the composite, through the add-on's operators in a real Blender on the tiny sample
# with its true motion: the garment and hair stay on the body while the cloth moves, the composite
# is the footage everywhere but on the garment, the person's own body parts in front of the
# garment show the footage, Esc keeps the earlier dressing, the rig's actions are never touched,
# and each failure is one message. The command-line tool writes a video and compares dressings.
import json
import os
import subprocess
import sys
import tempfile

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

SAMPLE = os.path.join(harness.SOURCE_DIR, "samples", "tiny")
SHOT = os.path.join(SAMPLE, "shot.json")
TRUTH = os.path.join(SAMPLE, "truth.json")
OUT = os.path.join(harness.BUILD_DIR, "test_dress")
LAST_FRAME = 8  # the cloth is simulated over frames 1-8 of the sample


def _scene(motion=TRUTH):
    _, rig = harness.scene_from_shot(SHOT)
    scene = bpy.context.scene
    assert bpy.ops.kagami.import_motion(filepath=motion) == {"FINISHED"}
    scene.frame_start, scene.frame_end = 1, LAST_FRAME
    return scene, rig


def _actions():
    from kagami.blender import fcurves

    return {a.name: fcurves.snapshot(a) for a in bpy.data.actions}


def _world_vertices(obj):
    deps = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(deps)
    mesh = ev.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    m = np.array(obj.matrix_world)
    co = co.reshape(-1, 3)
    return co @ m[:3, :3].T + m[:3, 3]


def test_1_garment_and_hair_stay_on_the_body():
    from kagami.blender import compat
    from kagami.blender import dress
    from kagami.core import dress as dress_core

    scene, rig = _scene()
    before = _actions()
    scene.kagami.dress_garment, scene.kagami.dress_hair = "suit", "short02"
    scene.frame_set(3)
    assert bpy.ops.kagami.dress() == {"FINISHED"}
    assert scene.frame_current == 3, "dressing must give the current frame back"
    assert _actions() == before, "dressing changed the rig's actions"
    objs = dress.dressing_objects(rig)
    assert set(objs) == {"skin", "collision", "garment", "hair"}, objs
    assert objs["collision"].hide_render and len(objs["collision"].data.vertices) < len(objs["skin"].data.vertices) / 2
    cloth = dress.cloth_modifiers(rig)
    assert cloth, "no cloth simulation on the garment or hair"
    assert all(m.point_cache.is_baked for _, m in cloth)
    # Loose parts are free cloth, the parts on the skin pinned.
    assert 0.05 < objs["garment"]["kagami_pinned_share"] < 0.98, objs["garment"]["kagami_pinned_share"]
    rest = _world_vertices(objs["garment"])
    moved = []
    for f in (1, LAST_FRAME):
        scene.frame_set(f)
        skin = _world_vertices(objs["skin"])
        for role in ("garment", "hair"):
            v = _world_vertices(objs[role])
            assert np.all(np.isfinite(v)), f"{role} vertices blew up at frame {f}"
            d = dress_core.nearest_distance(v, skin)
            # Clothes stay on the person: nearly every vertex within a few cm of the moving skin.
            assert np.percentile(d, 95) < 0.06, f"{role} left the body at frame {f}: p95 {np.percentile(d, 95):.3f} m"
        moved.append(_world_vertices(objs["garment"]))
    assert np.linalg.norm(moved[1] - moved[0], axis=1).mean() > 0.02, "the garment did not follow the motion"
    assert rest.shape == moved[0].shape
    # The panel warns when the motion under the dressing changes.
    assert dress.stale(rig, scene) == ""
    fc = compat.fcurves(rig.animation_data.action)[0]
    fc.keyframe_points[1].co.y += 0.1
    assert "changed since dressing" in dress.stale(rig, scene)
    fc.keyframe_points[1].co.y -= 0.1
    assert dress.stale(rig, scene) == ""
    scene.frame_end += 1
    assert "frames 1-8" in dress.stale(rig, scene)
    scene.frame_end -= 1


def _render(scene, path):
    from kagami.blender import compat

    scene.render.filepath = path
    compat.set_file_format(scene.render.image_settings, "PNG")
    scene.render.image_settings.color_mode = "RGB"
    bpy.ops.render.render(write_still=True)
    from kagami.blender.images import load_pixels

    return load_pixels(path)[:, :, :3]


def test_2_composite_is_the_footage_but_the_garment_and_shows_body_parts_in_front():
    from kagami.blender import compat
    from kagami.blender import composite, dress

    scene, rig = _scene()
    assert bpy.ops.kagami.dress() == {"FINISHED"}
    scene.kagami.composite_samples = 4
    # The plain composite (the realism steps are test_composite's): the footage outside the garment.
    settings = scene.kagami
    settings.composite_erase = settings.composite_shadows = False
    settings.composite_shutter = settings.composite_grain = 0.0
    assert bpy.ops.kagami.setup_composite() == {"FINISHED"}
    nodes = compat.compositor_tree(scene, create=False).nodes
    assert nodes["Kagami Footage"].clip == scene.kagami.footage_clip
    assert scene.render.filepath == "//kagami_composite_" and scene.render.image_settings.file_format == "FFMPEG"
    assert bpy.ops.kagami.setup_composite() == {"FINISHED"}  # again: the same tree, not a second one
    assert len([n for n in nodes if n.name.startswith("Kagami")]) == 2
    objs = dress.dressing_objects(rig)
    best = None
    for f in range(1, LAST_FRAME + 1):  # the frame where the arm covers most of the garment
        scene.frame_set(f)
        visible = composite.render_mask(scene, os.path.join(OUT, f"v{f}.png"))
        objs["skin"].hide_render = True
        whole = composite.render_mask(scene, os.path.join(OUT, f"s{f}.png"))
        objs["skin"].hide_render = False
        front = whole & ~visible
        if best is None or front.sum() > best[1].sum():
            best = (f, front, visible)
    f, front, visible = best
    assert front.sum() > 30, f"the body is never in front of the garment here ({front.sum()} px)"
    scene.frame_set(f)
    dressed = _render(scene, os.path.join(OUT, "dressed.png"))
    shown = [obj for obj in objs.values() if not obj.hide_render]
    for obj in shown:
        obj.hide_render = True
    footage = _render(scene, os.path.join(OUT, "footage.png"))  # the compositor with nothing over it
    for obj in shown:
        obj.hide_render = False
    # ... and it is the footage's own frame f, not a neighbour (the Movie Clip node's frame offset).
    errors = {}
    for k in (k for k in (f - 1, f, f + 1) if k >= 1):
        png = os.path.join(OUT, f"footage_{k}.png")
        subprocess.run(
            [
                "ffmpeg",
                "-y",
                "-loglevel",
                "error",
                "-i",
                os.path.join(SAMPLE, "footage.mp4"),
                "-vf",
                f"select=eq(n\\,{k - 1})",
                "-vsync",
                "0",
                png,
            ],
            check=True,
            timeout=60,
        )
        img = bpy.data.images.load(png, check_existing=False)
        w, h = img.size
        px = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(px)
        bpy.data.images.remove(img)
        errors[k] = float(np.abs(px.reshape(h, w, 4)[::-1, :, :3] - footage).mean())
    print(f"composite vs footage frames around {f}: {errors}", flush=True)
    # Blender 5.0's movie decoding differs from ffmpeg's PNGs a little more than 3.4's and 4.x's
    # (measured 0.0051 there, under 0.005 in the others; the neighbouring frames 0.012).
    assert errors[f] < 0.008 and all(errors[f] < 0.6 * e for k, e in errors.items() if k != f), errors
    diff = np.abs(dressed - footage).max(axis=2)
    grown = visible.copy()  # the garment's anti-aliased edge
    for axis in (0, 1):
        for shift in (-1, 1):
            grown |= np.roll(visible, shift, axis=axis)
    assert np.percentile(diff[~grown], 99) < 0.02, "the composite is not the footage outside the garment"
    assert diff[visible].mean() > 0.08, "the garment does not show in the composite"
    inner = front & ~np.roll(grown, 1, axis=0) & ~np.roll(grown, -1, axis=0)
    assert np.median(diff[inner if inner.any() else front]) < 0.05, "body parts in front of the garment are covered"


def test_3_esc_keeps_the_earlier_dressing():
    from kagami.blender import dress

    scene, rig = _scene()
    scene.kagami.dress_garment, scene.kagami.dress_hair = "NONE", "short02"
    assert bpy.ops.kagami.dress() == {"FINISHED"}
    earlier = {role: obj.name for role, obj in dress.dressing_objects(rig).items()}
    objects, meshes, materials = len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.materials)
    before = _actions()
    scene.kagami.dress_garment = "blouse-skirt"
    scene.frame_set(5)
    assert bpy.ops.kagami.dress(cancel_at_fraction=0.4) == {"CANCELLED"}
    assert {role: obj.name for role, obj in dress.dressing_objects(rig).items()} == earlier
    assert not dress.dressing_objects(rig, pending=True)
    assert (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.materials)) == (
        objects,
        meshes,
        materials,
    ), "the cancelled dressing left data"
    assert scene.frame_current == 5
    assert _actions() == before
    assert all(m.point_cache.is_baked for _, m in dress.cloth_modifiers(rig))
    assert bpy.ops.kagami.undress() == {"FINISHED"}
    assert not dress.dressing_objects(rig)
    assert not [
        o
        for o in bpy.data.objects
        if o.name.startswith("Kagami") and o.name != rig.name and o.type == "MESH" and o.get(dress.ROLE)
    ]
    assert _actions() == before


def test_6_every_garment_and_hairstyle_fits_the_shot_body_and_a_created_one():
    from kagami.blender import dress
    from kagami.blender import rig as rig_module
    from kagami.core import dress as dress_core
    from kagami.core import pose_math

    for source in ("shot", "created"):
        if source == "shot":
            scene, rig = _scene()
        else:
            harness.empty_scene()
            assert bpy.ops.kagami.create_body(height=1.62, mass=58.0) == {"FINISHED"}
            rig = bpy.context.active_object
        body = rig_module.body_of(rig)
        _, joints, tips = pose_math.world_frames(body, pose_math.identity_pose(body))
        top = max(joints[:, 2].max(), tips[:, 2].max())
        for garment in dress_core.GARMENTS:
            for hair in dress_core.HAIRS if garment == "suit" else ("short02",):
                objs = dress.dress(bpy.context, rig, garment=garment, hair=hair, simulate=False)
                skin = _world_vertices(objs["skin"])
                assert (
                    abs(skin[:, 2].max() - top) < 0.08
                ), f"{source}: the skin's top {skin[:, 2].max():.2f} != {top:.2f}"
                for role in ("garment", "hair"):
                    v = _world_vertices(objs[role])
                    d = dress_core.nearest_distance(v, skin)
                    where = f"{source} body, {garment} + {hair}, {role}"
                    assert np.all(np.isfinite(v)), where
                    assert np.percentile(d, 95) < (
                        0.12 if role == "hair" else 0.06
                    ), f"{where}: p95 {np.percentile(d, 95):.3f} m"
                    assert v[:, 2].max() < top + 0.06, f"{where}: reaches {v[:, 2].max():.2f} m, the head {top:.2f}"
                dress.discard(rig)
    assert not [c for c in bpy.data.collections if c.name.startswith("Kagami Dressing")]


def test_7_hair_colour_from_the_panel_or_the_seed():
    from kagami.blender import dress, materials

    harness.empty_scene()
    assert bpy.ops.kagami.create_body(height=1.75, mass=70.0) == {"FINISHED"}
    rig = bpy.context.active_object
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 2
    scene.kagami.dress_garment, scene.kagami.dress_hair = "NONE", "bob02"
    scene.kagami.dress_seed = 5
    assert bpy.ops.kagami.dress() == {"FINISHED"}
    cards = dress.dressing_objects(rig)["hair"].data.materials[0]
    assert np.allclose(cards["kagami_colour"], materials.seeded_hair_colour(5))
    bsdf = next(n for n in cards.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    assert bsdf.inputs["Alpha"].is_linked  # see-through between the strands
    scene.kagami.dress_hair_own_colour = True
    scene.kagami.dress_hair_colour = (0.3, 0.17, 0.08)
    assert bpy.ops.kagami.dress() == {"FINISHED"}
    cards = dress.dressing_objects(rig)["hair"].data.materials[0]
    assert np.allclose(cards["kagami_colour"], (0.3, 0.17, 0.08)), tuple(cards["kagami_colour"])


def test_4_failures_are_one_message():
    scene, rig = _scene()
    scene.kagami.dress_garment, scene.kagami.dress_hair = "NONE", "NONE"
    assert "Choose a garment or a hairstyle" in harness.error_message(lambda: bpy.ops.kagami.dress())
    assert "not dressed" in harness.error_message(lambda: bpy.ops.kagami.setup_composite())
    # A body without the default links cannot take the MakeHuman body's shape.
    body = json.loads(rig["kagami_body"])
    body["links"][1]["name"] = "lumbar"
    for link in body["links"]:
        if link["parent"] == "spine":
            link["parent"] = "lumbar"
    rig["kagami_body"] = json.dumps(body)
    scene.kagami.dress_hair = "short02"
    assert "17-link Kagami body" in harness.error_message(lambda: bpy.ops.kagami.dress())
    harness.empty_scene()
    assert "rig" in harness.error_message(lambda: bpy.ops.kagami.dress()).lower()


def test_5_command_line_composite_and_comparison():
    # The truth scoring is the benchmark's (tools/, outside the zip), on the staged package; the
    # bad-input checks go through the user's command, build/kagami-composite.
    tool = os.path.join(harness.SOURCE_DIR, "tools", "score_composite.py")
    env = dict(os.environ, PYTHONPATH=os.path.join(harness.BUILD_DIR, "addon"))
    video = os.path.join(OUT, "composite.mp4")
    report = os.path.join(OUT, "report.json")
    masks = os.path.join(OUT, "masks.npz")
    interp = os.path.join(OUT, "interpolated.json")
    solve = subprocess.run(
        [os.path.join(harness.BUILD_DIR, "kagami-solve"), SHOT, "-o", interp, "--interpolate-only"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert solve.returncode == 0, solve.stderr
    cmd = harness.blender_command() + [
        "-b",
        "--factory-startup",
        "-noaudio",
        "--python-exit-code",
        "1",
        "--python",
        tool,
        "--",
    ]
    out = subprocess.run(
        cmd
        + [
            SHOT,
            interp,
            "-o",
            video,
            "--frames",
            "1",
            "6",
            "--samples",
            "2",
            "--masks",
            masks,
            "--truth",
            TRUTH,
            "--report",
            report,
            "--garment",
            "casual",
            "--hair",
            "none",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert os.path.getsize(video) > 1000
    with open(report, encoding="utf-8") as f:
        r = json.load(f)
    assert len(r["garment_iou_per_frame"]) == 6
    assert r["garment_iou_per_frame"][0] > 0.97, r  # frame 1 is a key: the same pose
    assert 0.3 < r["garment_iou_mean"] < 1.0, r
    # All of the body that truly shows (hands, face) holds its parts in front of the garment.
    assert r["visible_body_pixels"] > r["occluding_body_pixels"] > 0, r
    assert 0.0 < r["occluding_body_kept"] <= 1.0 and 0.5 < r["visible_body_kept"] <= 1.0, r
    # The light came from the footage: a sun above the horizon, read from the person's pixels.
    assert r["light"]["source"] == "estimated" and r["light"]["pixels"] > 500, r["light"]
    assert r["light"]["direction"][2] > 0.0 and r["light"]["key_strength"] > 0.0, r["light"]
    m = np.load(masks)
    assert m["visible"].shape == (6, 240, 320) and m["visible"].any()
    if not bpy.app.binary_path:
        # build/kagami-composite starts the build's own Blender (Debian's, where this suite runs
        # it too); from the bpy module only the scoring above runs.
        return
    cmd = [os.path.join(harness.BUILD_DIR, "kagami-composite")]
    bad = subprocess.run(
        cmd + [os.path.join(OUT, "missing.json"), interp, "-o", video], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 2
    lines = [x for x in bad.stderr.splitlines() if x.startswith("kagami-composite")]
    assert len(lines) == 1 and "missing.json" in lines[0] and "cannot read" in lines[0], bad.stderr
    bad = subprocess.run(
        cmd + [SHOT, os.path.join(OUT, "no_motion.json"), "-o", video], capture_output=True, text=True, timeout=120
    )
    lines = [x for x in bad.stderr.splitlines() if x.startswith("kagami-composite")]
    assert bad.returncode == 2 and len(lines) == 1 and "no_motion.json" in lines[0], bad.stderr
    short = os.path.join(OUT, "short_motion.json")  # a motion that ends before the range does
    with open(interp, encoding="utf-8") as f:
        motion = json.load(f)
    motion["frames"] = motion["frames"][:3]
    with open(short, "w", encoding="utf-8") as f:
        json.dump(motion, f)
    bad = subprocess.run(
        cmd + [SHOT, short, "-o", video, "--frames", "1", "6"], capture_output=True, text=True, timeout=120
    )
    lines = [x for x in bad.stderr.splitlines() if x.startswith("kagami-composite")]
    assert bad.returncode == 2 and len(lines) == 1 and "no pose for frame 4" in lines[0], bad.stderr
    bad = subprocess.run(
        cmd + [SHOT, interp, "-o", video, "--light-direction", "0,0,0"], capture_output=True, text=True, timeout=120
    )
    lines = [x for x in bad.stderr.splitlines() if x.startswith("kagami-composite")]
    assert bad.returncode == 2 and len(lines) == 1 and "--light-direction" in lines[0], bad.stderr


harness.install_addon()
harness.enable_addon()
os.makedirs(OUT, exist_ok=True)
tempfile.tempdir = OUT
harness.run(globals())
