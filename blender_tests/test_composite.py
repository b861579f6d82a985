# The composite's realism steps in a real Blender on the tiny sample with its true motion: the
# compositor tree erases with the clean plate and darkens the floor with the shadow catcher pass,
# the clean plate is the per-pixel median of the footage, the person's own clothes outside the new
# garment become background, the garment's shadow darkens the floor, and a moving camera skips
# the erase with a warning.
import os
import sys

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

SAMPLE = os.path.join(harness.SOURCE_DIR, "samples", "tiny")
SHOT = os.path.join(SAMPLE, "shot.json")
TRUTH = os.path.join(SAMPLE, "truth.json")
OUT = os.path.join(harness.BUILD_DIR, "test_composite")
LAST_FRAME = 6
FRAME = 4


def _dressed_scene(shift=0.0):
    """The tiny sample dressed on its true motion moved `shift` m to the camera's right (a solve
    that misses the person: their own body and clothes then stick out on the left)."""
    _, rig = harness.scene_from_shot(SHOT)
    scene = bpy.context.scene
    assert bpy.ops.kagami.import_motion(filepath=TRUTH) == {"FINISHED"}
    rig.location = rig.location + shift * scene.camera.matrix_world.col[0].xyz
    scene.frame_start, scene.frame_end = 1, LAST_FRAME
    scene.kagami.dress_garment, scene.kagami.dress_hair = "casual", "NONE"
    assert bpy.ops.kagami.dress() == {"FINISHED"}
    scene.kagami.composite_samples = 2
    return scene, rig


def _pixels(img):
    w, h = img.size
    px = np.empty(w * h * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    return px.reshape(h, w, 4)[::-1, :, :3]


def _render(scene, name):
    from kagami.blender import compat

    path = os.path.join(OUT, name)
    scene.render.filepath = path
    compat.set_file_format(scene.render.image_settings, "PNG")
    scene.render.image_settings.color_mode = "RGB"
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path, check_existing=False)
    px = _pixels(img)
    bpy.data.images.remove(img)
    return px


def _linked_from(socket):
    return {link.from_node.name for link in socket.links}


def test_1_tree_plate_erase_and_shadow():
    from kagami import native
    from kagami.blender import compat, composite, realism

    scene, rig = _dressed_scene(shift=0.1)
    assert bpy.ops.kagami.setup_composite() == {"FINISHED"}
    report = realism.last_report(scene)
    assert report["erase"] and report["shadows"] and not report["warnings"], report
    assert 0.0 < report["foreground_share"] < 0.2 and 0.0 < report["footage_noise"] < 0.05, report
    assert 0.0 <= report["grain"] < 0.05 and report["plate_seconds"] < 10, report
    # OpenImageDenoise where this Blender has it (not Debian's 3.4), never on the index masks.
    assert report["denoised"] == compat.has_denoiser() == scene.cycles.use_denoising, report
    assert not scene.view_layers[realism.MASK_LAYER].cycles.use_denoising
    # The grain brings the render's noise up to the footage's: all of it on a denoised render,
    # what an undenoised one lacks of it otherwise; the render's noise falls with its samples.
    wanted = report["footage_noise"] * realism.SRGB_TO_LINEAR_MID
    if report["denoised"]:
        assert abs(report["grain"] - wanted) < 1e-9 and "render_noise" not in report, report
    else:
        own = report["render_noise"] * realism.SRGB_TO_LINEAR_MID
        assert abs(report["grain"] ** 2 - max(0.0, wanted**2 - own**2)) < 1e-9, report
        scene.cycles.samples = 32
        cleaner = realism.render_noise(scene)
        scene.cycles.samples = 2
        print(f"render noise: {report['render_noise']:.4f} at 2 samples, {cleaner:.4f} at 32", flush=True)
        assert 0 < cleaner < 0.6 * report["render_noise"], (cleaner, report["render_noise"])
    nodes = compat.compositor_tree(scene, create=False).nodes
    erase, over = realism.mix_sockets(nodes["Kagami Erase"]), nodes["Kagami Dressing over Footage"]
    assert _linked_from(erase[1]) == {"Kagami Footage"} and _linked_from(erase[2]) == {"Kagami Clean Plate"}
    assert _linked_from(erase[0]) == {"Kagami Erase where Plate"}
    assert _linked_from(realism.mix_sockets(nodes["Kagami Shadow on Footage"])[1]) == {"Kagami Erase"}
    assert _linked_from(nodes["Kagami Shadow Clamp"].inputs[0]) == {"Kagami Shadow Smooth"}
    assert _linked_from(nodes["Kagami Shadow Smooth"].inputs[0]) == {"Render Layers"}
    assert nodes["Kagami Shadow Smooth"].inputs[0].links[0].from_socket.name == "Shadow Catcher"
    background = over.inputs["Background"] if "Background" in over.inputs else over.inputs[1]  # 5.0+ names it
    assert _linked_from(background) == {"Kagami Shadow on Footage"}
    assert nodes["Kagami Body Masks"].layer == realism.MASK_LAYER
    assert _linked_from(compat.compositor_output(nodes.id_data)) == {"Kagami Grain"}
    # The grain on the render and on the plate painted in (smooth as a render), not the footage.
    assert _linked_from(nodes["Kagami Grain on Render"].inputs[1]) == {"Kagami Render or Plate"}
    assert _linked_from(nodes["Kagami Render or Plate"].inputs[1]) == {"Kagami Erase where Plate"}
    catcher = next(o for o in scene.objects if o.get(realism.CATCHER_TAG))
    assert catcher.is_shadow_catcher and scene.render.use_motion_blur and scene.render.motion_blur_shutter == 0.5
    # The same tree again, not a second one.
    count = len([n for n in nodes if n.name.startswith("Kagami")])
    assert bpy.ops.kagami.setup_composite() == {"FINISHED"}
    assert len([n for n in nodes if n.name.startswith("Kagami")]) == count
    assert len([o for o in scene.objects if o.get(realism.CATCHER_TAG)]) == 1 and len(scene.view_layers) == 2

    # The clean plate is the per-pixel median of the footage's frames, as the solver decodes them,
    # without the frames where the dressed body is at that pixel (the range's frames 1-6).
    frames = native.require("footage_images").footage_images(bpy.path.abspath(scene.kagami.footage_path), 1, 1, 24)
    stack = np.stack([np.asarray(f)[..., :3] for f in frames])
    median = np.median(stack, axis=0)
    plate = _pixels(nodes["Kagami Clean Plate"].image) * 255.0
    nodes["Kagami Clean Plate"].image.save_render(os.path.join(OUT, "plate.png"))
    masks = realism.body_masks(scene, list(range(1, 25)), stack.shape[1:3])
    assert masks[:LAST_FRAME].any(axis=(1, 2)).all() and not masks[LAST_FRAME:].any()
    never = ~masks.any(axis=0)
    assert 0.01 < 1 - never.mean() < 0.5, never.mean()
    assert np.abs(plate - median)[never].max() <= 0.51, np.abs(plate - median)[never].max()
    ys, xs = np.nonzero(masks.any(axis=0))
    for y, x in list(zip(ys, xs))[:: max(1, len(ys) // 200)]:
        shown = stack[~masks[:, y, x], y, x]
        expected = np.median(shown if len(shown) else stack[:, y, x], axis=0)
        assert np.abs(plate[y, x] - expected).max() <= 0.51, (y, x)

    # Before (today's composite) and after, on one frame.
    scene.frame_set(FRAME)
    after = _render(scene, "after.png")
    garment = composite.render_mask(scene, os.path.join(OUT, "garment.png"))
    skin = next(o for o in scene.objects if o.get("kagami_dress_role") == "skin")
    holdout = skin.data.materials[0]
    skin.data.materials[0] = skin.data.materials[1]  # the whole dressed body, bare skin included
    dressed = composite.render_mask(scene, os.path.join(OUT, "dressed.png"))
    skin.data.materials[0] = holdout
    composite.setup(bpy.context, samples=2, erase=False, shadows=False, shutter=0.0, grain=0.0)
    assert len(scene.view_layers) == 1 and not any(o.get(realism.CATCHER_TAG) for o in scene.objects)
    before = _render(scene, "before.png")
    plate = (plate / 255.0) ** 2.2  # roughly linear, as the PNGs are not: compare in display values
    before_d, after_d = np.abs(before**2.2 - plate).max(axis=2), np.abs(after**2.2 - plate).max(axis=2)
    grown, dressed_grown = garment.copy(), dressed.copy()
    for axis in (0, 1):
        for shift in (-2, -1, 1, 2):
            grown |= np.roll(garment, shift, axis=axis)
            dressed_grown |= np.roll(dressed, shift, axis=axis)
    person = (before_d > 0.08) & ~dressed_grown  # the person's own body and clothes outside the dressed body
    person[np.nonzero(dressed.any(axis=1))[0].max() - 4 :] = False  # not their shadow on the floor
    erased = person & (after_d < 0.03)
    print(f"person outside the garment: {person.sum()} px, erased {erased.sum()} px", flush=True)
    assert person.sum() > 150, person.sum()
    assert erased.sum() > 0.6 * person.sum(), (erased.sum(), person.sum())
    before_share = (person & (before_d < 0.03)).sum() / person.sum()
    assert before_share < 0.05, before_share
    # The garment's shadow darkens the floor under it, outside the garment (and never brightens).
    rows = np.nonzero(garment.any(axis=1))[0]
    floor = ~grown & ~person
    floor[: rows.max() - 10] = False
    darker = floor & ((after.mean(axis=2) < 0.9 * before.mean(axis=2) - 0.01))
    print(f"floor pixels below the person darkened: {darker.sum()} of {floor.sum()}", flush=True)
    assert darker.sum() > 20, darker.sum()
    brighter = (after.mean(axis=2)[floor] > before.mean(axis=2)[floor] + 0.03).mean()
    print(f"floor pixels below the person brightened: {brighter:.1%}", flush=True)
    assert brighter < 0.01, brighter


def test_2_moving_camera_skips_the_erase():
    from kagami.blender import realism

    rng = np.random.default_rng(1)
    still = rng.integers(0, 255, (40, 60, 3), dtype=np.uint8)
    frames = [np.roll(still, 3 * i, axis=1) for i in range(9)]  # a pan
    stats = realism.plate_statistics(frames)
    assert stats["moving_camera"] and stats["foreground_share"] > 0.5, stats["foreground_share"]
    person = [still.copy() for _ in range(9)]
    for i, f in enumerate(person):
        f[10:30, 5 * i : 5 * i + 6] = 255 - f[10:30, 5 * i : 5 * i + 6]
    stats = realism.plate_statistics(person)
    assert not stats["moving_camera"] and np.array_equal(stats["plate"], still), stats["foreground_share"]


def test_3_plate_fills_what_no_frame_shows_with_the_background_pattern():
    from kagami.blender import realism

    # A brick wall (noisy, as footage is); a person who never leaves the middle of it.
    h, w = 240, 320
    y, x = np.mgrid[0:h, 0:w]
    mortar = ((y % 12) < 2) | (((x + ((y // 12) % 2) * 14) % 28) < 2)
    rng = np.random.default_rng(2)
    wall = np.where(mortar[..., None], 205.0, [150.0, 80.0, 60.0]) + rng.normal(0, 3, (h, w, 3))
    wall = wall.clip(0, 255).astype(np.uint8)
    body = (np.abs(x - 160) < 14) & (np.abs(y - 120) < 70)
    frames, masks = [], []
    for i in range(9):
        f = wall.copy()
        f[body] = (40 + 10 * i, 90, 200)  # the person's own blue shirt, in every frame
        frames.append(f)
        masks.append(body)
    stats = realism.plate_statistics(frames, np.stack(masks))
    assert stats["trusted"].all() and abs(stats["filled_share"] - body.mean()) < 1e-9
    err = np.abs(stats["plate"].astype(float) - wall.astype(float))[body].mean()
    blur = realism.fill_from_around(frames[0].astype(float), ~body)
    blur_err = np.abs(blur - wall.astype(float))[body].mean()
    print(f"filled plate's error under the person: {err:.1f} (a smooth fill's {blur_err:.1f})", flush=True)
    assert err < 8 and err < 0.4 * blur_err, (err, blur_err)
    # No frame shows any background: nothing to fill from, the plate is not trusted anywhere.
    stats = realism.plate_statistics(frames, np.ones((9, h, w), bool))
    assert not stats["trusted"].any()


harness.install_addon()
harness.enable_addon()
os.makedirs(OUT, exist_ok=True)
harness.run(globals())
