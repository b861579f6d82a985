# What makes the composite look filmed rather than pasted on: the person's own clothes erased
# where they stick out of the new garment (a clean plate of the background painted there), the
# garment's and hair's shadows on the real floor (a Cycles shadow catcher), the footage's motion
# blur (a shutter) and its grain. Each is a few named "Kagami ..." compositor nodes the artist can
# tune in the node editor; composite.setup() calls realism.setup().
import json
import os
import time

import bpy
import numpy as np

from .. import native
from . import compat
from . import floor as floor_module

NODE_PREFIX = "Kagami "
PLATE_NAME = "Kagami Clean Plate"
PLATE_FILE = "kagami_clean_plate.png"
MASK_LAYER = "Kagami Masks"
CATCHER_TAG = "kagami_shadow_catcher"
CATCHER_NAME = "Kagami Shadow Catcher"
GRAIN_TEXTURE = "Kagami Grain"
PASS_INDEX = {"skin": 1, "garment": 2, "hair": 3}
PLATE_FRAMES = 31  # frames the median looks at (spread over the range), as the solver's median
FOREGROUND_LEVEL = 12.0 / 255.0  # footage - plate above this (any channel) is foreground
MOVING_SHARE = 0.35  # a median frame with this share of foreground: the camera moves
FOREGROUND_THRESHOLD = 0.03  # the compositor's foreground level (linear luminance difference)
CATCHER_MARGIN = 2.5  # m beyond the body's path: a 1.8 m person's shadow under a sun 36° high
SRGB_TO_LINEAR_MID = 0.93  # d(linear)/d(sRGB) about mid-grey: the grain's amplitude in linear


class RealismError(ValueError):
    """What is missing for a realism step, in one line."""


# --- the clean plate --------------------------------------------------------------------------


def footage_range(scene):
    """The frames of the whole footage (the more the person moves over them, the cleaner the
    median), from the imported clip."""
    clip = scene.kagami.footage_clip
    first = scene.kagami.footage_first_frame
    count = scene.kagami.footage_frames or (clip.frame_duration if clip is not None else 0)
    if count <= 0:
        return scene.frame_start, scene.frame_end
    return first, first + count - 1


def footage_frames(scene, count=PLATE_FRAMES):
    """Up to `count` footage images spread evenly over the whole footage, as uint8 arrays
    H x W x 3 (row 0 at the top), decoded as the solver decodes them."""
    settings = scene.kagami
    path = bpy.path.abspath(settings.footage_path)
    if not settings.footage_path:
        raise RealismError("No footage in the scene: import the footage first (Kagami > Footage)")
    try:
        kn = native.require("footage_images")
    except native.NativeMissing as exc:
        raise RealismError(f"The clean plate needs the native module: {exc}")
    first = settings.footage_first_frame
    a, b = footage_range(scene)
    n = b - a + 1
    m = min(n, count)
    wanted = sorted({a + (i * (n - 1)) // max(1, m - 1) for i in range(m)})
    images, chunk = [], 32
    for lo in range(a, b + 1, chunk):
        keep = [f for f in wanted if lo <= f < lo + chunk]
        if not keep:
            continue
        try:
            got = kn.footage_images(path, first, keep[0], keep[-1])
        except ValueError as exc:
            raise RealismError(f"Cannot read the footage for the clean plate: {exc}")
        images += [np.asarray(got[f - keep[0]])[..., :3] for f in keep if f - keep[0] < len(got)]
    if len(images) < 3:
        raise RealismError(f"The clean plate needs at least 3 footage frames, the range has {len(images)}")
    return images


def plate_statistics(images):
    """The clean plate (the per-pixel median, uint8 H x W x 3) of still-camera footage and how
    well it explains the footage: {"plate", "foreground_share" (the median frame's share of
    pixels differing from it), "moving_camera", "noise" (the footage's noise, sRGB 0-1: the
    standard deviation of footage - plate over the background)}."""
    stack = np.stack(images)
    plate = np.median(stack, axis=0).round().astype(np.uint8)
    diff = stack.astype(np.float32) / 255.0 - plate.astype(np.float32) / 255.0
    foreground = np.abs(diff).max(axis=3) > FOREGROUND_LEVEL
    share = float(np.median(foreground.mean(axis=(1, 2))))
    background = diff[~foreground]
    # RMS over the background; at each pixel one of an odd number of frames is the median itself.
    n = len(images)
    noise = float(np.sqrt(np.mean(background**2) * n / max(1, n - 1))) if background.size else 0.0
    return {"plate": plate, "foreground_share": share, "moving_camera": share > MOVING_SHARE, "noise": noise}


def store_plate(plate, key):
    """The plate as the image PLATE_NAME: a PNG beside a saved .blend, else packed into it.
    `key` (the footage and range it was made from) lets a later setup reuse it."""
    h, w, _ = plate.shape
    img = bpy.data.images.get(PLATE_NAME)
    if img is not None and tuple(img.size) != (w, h):
        bpy.data.images.remove(img)
        img = None
    if img is None:
        img = bpy.data.images.new(PLATE_NAME, w, h, alpha=False)
    rgba = np.ones((h, w, 4), dtype=np.float32)
    rgba[..., :3] = plate[::-1].astype(np.float32) / 255.0
    img.pixels.foreach_set(rgba.ravel())
    if bpy.data.filepath:
        path = os.path.join(os.path.dirname(bpy.data.filepath), PLATE_FILE)
        part = path + f".part-{os.getpid()}.png"
        img.filepath_raw, img.file_format = part, "PNG"
        img.save()
        os.replace(part, path)
        img.filepath_raw = "//" + PLATE_FILE
        if img.packed_file is not None:
            img.unpack(method="REMOVE")
        img.source = "FILE"
        img.reload()
    else:
        img.pack()
    img["kagami_plate_key"] = key
    return img


def clean_plate(scene):
    """The scene's clean plate image and the footage's statistics (plate_statistics without the
    array), made from the footage or reused when made from the same footage and range."""
    key = f"{scene.kagami.footage_path}|{scene.kagami.footage_first_frame}|{footage_range(scene)}"
    img = bpy.data.images.get(PLATE_NAME)
    if img is not None and img.get("kagami_plate_key") == key and "kagami_plate_stats" in img:
        return img, img["kagami_plate_stats"].to_dict()
    stats = plate_statistics(footage_frames(scene))
    img = store_plate(stats.pop("plate"), key)
    img["kagami_plate_stats"] = stats
    return img, stats


# --- the passes -------------------------------------------------------------------------------


def dressing_objects(scene):
    """The scene's dressing objects by role (skin, garment, hair), as dress.py tags them."""
    from .dress import ROLE

    return {obj[ROLE]: obj for obj in scene.objects if obj.get(ROLE) in PASS_INDEX}


def mask_layer(scene):
    """A second view layer, one sample, every surface a plain material: its object index pass
    is the dressed body's silhouette (the holdout writes no passes in the main layer)."""
    layer = scene.view_layers.get(MASK_LAYER) or scene.view_layers.new(MASK_LAYER)
    mat = bpy.data.materials.get("Kagami Mask Surface") or bpy.data.materials.new("Kagami Mask Surface")
    layer.material_override = mat
    layer.samples = 1
    layer.use_pass_object_index = True
    layer.use = True
    layer.cycles.denoising_store_passes = False
    for role, obj in dressing_objects(scene).items():
        obj.pass_index = PASS_INDEX[role]
    return layer


def body_extent(scene):
    """(lowest z, [x0, y0, x1, y1]) of the dressed body over the range (ten frames of it)."""
    skin = dressing_objects(scene).get("skin")
    if skin is None:
        raise RealismError("No dressed body to put a shadow catcher under: Dress Person first")
    keep, points = scene.frame_current, []
    frames = range(scene.frame_start, scene.frame_end + 1)
    for f in frames[:: max(1, len(frames) // 10)]:
        scene.frame_set(f)
        ev = skin.evaluated_get(bpy.context.evaluated_depsgraph_get())
        m = np.array(ev.matrix_world)
        points.append(np.array([tuple(c) for c in ev.bound_box]) @ m[:3, :3].T + m[:3, 3])
    scene.frame_set(keep)
    points = np.concatenate(points)
    return float(points[:, 2].min()), [*points[:, :2].min(axis=0), *points[:, :2].max(axis=0)]


def shadow_catcher(scene, margin=CATCHER_MARGIN):
    """A plane on the floor (the shot's, floor.py, else under the body's lowest point) that only
    catches shadows (Cycles' shadow catcher), `margin` m beyond where the body goes: every pixel
    on it costs shading, so it is no larger than the shadows need. Drawn as a wire in the
    viewport; the main layer gets the Shadow Catcher pass."""
    lowest, (x0, y0, x1, y1) = body_extent(scene)
    z = floor_module.floor_height(scene)
    z = lowest if z is None else z
    catcher = next((o for o in scene.objects if o.get(CATCHER_TAG)), None)
    if catcher is None:
        catcher = bpy.data.objects.new(CATCHER_NAME, bpy.data.meshes.new(CATCHER_NAME))
        catcher[CATCHER_TAG] = True
        catcher.display_type = "WIRE"
        catcher.hide_select = True
        scene.collection.objects.link(catcher)
    mesh = catcher.data
    mesh.clear_geometry()
    x0, y0, x1, y1 = x0 - margin, y0 - margin, x1 + margin, y1 + margin
    mesh.from_pydata([(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)], [], [(0, 1, 2, 3)])
    mesh.update()
    catcher.location = (0.0, 0.0, z)
    compat.set_shadow_catcher(catcher, True)
    scene.view_layers[0].cycles.use_pass_shadow_catcher = True
    return catcher


def motion_blur(scene, shutter):
    """Cycles motion blur over `shutter` frames (0.5: a 180° shutter); 0 turns it off."""
    scene.render.use_motion_blur = shutter > 0
    if shutter > 0:
        scene.render.motion_blur_shutter = shutter


# --- the compositor ---------------------------------------------------------------------------


def _node(tree, kind, name, location, **settings):
    node = tree.nodes.new(kind)
    node.name = node.label = NODE_PREFIX + name
    node.location = location
    for k, v in settings.items():
        setattr(node, k, v)
    return node


def _math(tree, op, name, location, a=None, b=None):
    node = _node(tree, "CompositorNodeMath", name, location, operation=op)
    for socket, value in ((node.inputs[0], a), (node.inputs[1], b)):
        if isinstance(value, bpy.types.NodeSocket):
            tree.links.new(value, socket)
        elif value is not None:
            socket.default_value = value
    return node


def _mix(tree, blend, name, location, fac, a, b):
    node = _node(tree, "CompositorNodeMixRGB", name, location, blend_type=blend)
    for socket, value in zip(node.inputs, (fac, a, b)):
        if isinstance(value, bpy.types.NodeSocket):
            tree.links.new(value, socket)
        else:
            socket.default_value = value if socket.type == "VALUE" else tuple(value)
    return node


def erase_nodes(tree, footage, plate_image, masks, alpha, width):
    """Footage with the clean plate painted where the person's own body and clothes show outside
    the new garment and the kept (holdout) parts: foreground (footage differs from the plate),
    grown, near the dressed body's silhouette, minus the bare skin Kagami keeps, with a soft
    edge. Returns the erased footage's socket."""
    x = -900
    plate = _node(tree, "CompositorNodeImage", "Clean Plate", (x, -420), image=plate_image)
    diff = _mix(tree, "DIFFERENCE", "Footage Difference", (x + 200, -300), 1.0, footage, plate.outputs["Image"])
    level = _node(tree, "CompositorNodeRGBToBW", "Difference Level", (x + 380, -300))
    tree.links.new(diff.outputs["Image"], level.inputs[0])
    fg = _math(tree, "GREATER_THAN", "Foreground Threshold", (x + 540, -300), level.outputs[0], FOREGROUND_THRESHOLD)
    grow = max(2, round(width / 160))
    fg_grown = _node(tree, "CompositorNodeDilateErode", "Foreground Grow", (x + 700, -300), mode="STEP")
    fg_grown.distance = grow
    tree.links.new(fg.outputs[0], fg_grown.inputs[0])
    dressed = _math(tree, "GREATER_THAN", "Dressed Silhouette", (x + 200, -600), masks.outputs["IndexOB"], 0.5)
    near = _node(tree, "CompositorNodeDilateErode", "Near Body", (x + 380, -600), mode="STEP")
    near.distance = max(4, round(width / 12))  # a solve's miss, with room
    tree.links.new(dressed.outputs[0], near.inputs[0])
    skin = _node(tree, "CompositorNodeIDMask", "Skin Index", (x + 200, -780), index=PASS_INDEX["skin"])
    tree.links.new(masks.outputs["IndexOB"], skin.inputs[0])
    bare = _math(tree, "SUBTRACT", "Not Rendered", (x + 200, -940), 1.0, alpha)
    kept = _math(tree, "MULTIPLY", "Kept Parts", (x + 380, -860), skin.outputs[0], bare.outputs[0])
    kept_grown = _node(tree, "CompositorNodeDilateErode", "Kept Grow", (x + 540, -860), mode="STEP")
    kept_grown.distance = max(1, grow // 2)
    tree.links.new(kept.outputs[0], kept_grown.inputs[0])
    region = _math(tree, "MULTIPLY", "Foreground near Body", (x + 900, -450), fg_grown.outputs[0], near.outputs[0])
    erase = _math(tree, "SUBTRACT", "Erase Region", (x + 1060, -500), region.outputs[0], kept_grown.outputs[0])
    erase.use_clamp = True
    soft = _node(tree, "CompositorNodeBlur", "Erase Soften", (x + 1220, -500), filter_type="GAUSS")
    soft.size_x = soft.size_y = grow
    tree.links.new(erase.outputs[0], soft.inputs[0])
    out = _mix(tree, "MIX", "Erase", (x + 1400, -200), soft.outputs[0], footage, plate.outputs["Image"])
    return out.outputs["Image"]


def shadow_nodes(tree, image, shadow_pass, strength=1.0):
    """The footage darkened by the Shadow Catcher pass (never brightened: its lit values above 1
    are clamped). `strength` 0-1 on the node "Kagami Shadow on Footage"."""
    clamp = _math(tree, "MINIMUM", "Shadow Clamp", (-250, -200), shadow_pass, 1.0)
    mul = _mix(tree, "MULTIPLY", "Shadow on Footage", (-80, -150), strength, image, (1.0, 1.0, 1.0, 1.0))
    tree.links.new(clamp.outputs[0], mul.inputs[2])
    return mul.outputs["Image"]


def grain_nodes(tree, image, alpha, amount):
    """Noise added to the rendered pixels only (the footage has its own): per-pixel random values
    from a Noise texture, `amount` the linear standard deviation (node "Kagami Grain Amount")."""
    tex = bpy.data.textures.get(GRAIN_TEXTURE) or bpy.data.textures.new(GRAIN_TEXTURE, "NOISE")
    node = _node(tree, "CompositorNodeTexture", "Grain Texture", (250, -350), texture=tex)
    centred = _math(tree, "SUBTRACT", "Grain Centre", (420, -350), node.outputs["Value"], 0.5)
    # The texture is uniform in 0-1 (standard deviation 1/sqrt(12)).
    scaled = _math(tree, "MULTIPLY", "Grain Amount", (580, -350), centred.outputs[0], amount * 12**0.5)
    masked = _math(tree, "MULTIPLY", "Grain on Render", (740, -350), scaled.outputs[0], alpha)
    add = _mix(tree, "ADD", "Grain", (900, -100), 1.0, image, (0.0, 0.0, 0.0, 1.0))
    tree.links.new(masked.outputs[0], add.inputs[2])
    return add.outputs["Image"]


def setup(context, tree, footage_socket, layers, erase=True, shadows=True, shutter=0.5, grain=1.0):
    """The realism steps between the footage and the Alpha Over: returns (the background socket
    to lay the render over, a function taking the composited socket and returning the final
    one, a report {"erase", "shadows", "shutter", "grain", "warnings", ...})."""
    scene = context.scene
    report = {"erase": False, "shadows": False, "shutter": shutter, "grain": 0.0, "warnings": []}
    motion_blur(scene, shutter)
    if not compat.LEGACY_COMPOSITOR_NODES and (erase or shadows or grain > 0):
        report["warnings"].append(
            f"Blender {bpy.app.version_string}'s compositor lacks the nodes the erase, shadows and grain are "
            "built from (tested in 3.4-4.5): composited without them"
        )
        erase, shadows, grain = False, False, 0.0
    _remove_realism(scene, keep_catcher=shadows, keep_layer=erase)
    background = footage_socket
    stats = None
    if erase or grain > 0:
        t0 = time.time()
        try:
            plate, stats = clean_plate(scene)
            report["plate_seconds"] = time.time() - t0
        except RealismError as exc:
            report["warnings"].append(f"No clean plate, so no erase or grain: {exc}")
            plate = None
        if stats is not None:
            report.update(foreground_share=stats["foreground_share"], footage_noise=stats["noise"])
    alpha = layers.outputs["Alpha"]
    if erase and stats is not None:
        if stats["moving_camera"]:
            report["warnings"].append(
                f"The camera moves ({stats['foreground_share']:.0%} of a median frame differs from the median "
                "background): the person's own clothes are not erased"
            )
            _remove_realism(scene, keep_catcher=shadows, keep_layer=False)
        else:
            masks = tree.nodes.new("CompositorNodeRLayers")
            masks.name = masks.label = NODE_PREFIX + "Body Masks"
            masks.layer = mask_layer(scene).name
            masks.location = (-1150, -700)
            background = erase_nodes(tree, footage_socket, plate, masks, alpha, scene.render.resolution_x)
            report["erase"] = True
    if shadows:
        shadow_catcher(scene)
        background = shadow_nodes(tree, background, layers.outputs["Shadow Catcher"])
        report["shadows"] = True

    def finish(image):
        if grain > 0 and stats is not None and stats["noise"] > 0:
            amount = grain * stats["noise"] * SRGB_TO_LINEAR_MID
            report["grain"] = amount
            return grain_nodes(tree, image, alpha, amount)
        return image

    return background, finish, report


def _remove_realism(scene, keep_catcher, keep_layer):
    """Take away what an earlier setup made that this one does not use."""
    if not keep_catcher:
        for obj in [o for o in scene.objects if o.get(CATCHER_TAG)]:
            mesh = obj.data
            bpy.data.objects.remove(obj, do_unlink=True)
            if mesh.users == 0:
                bpy.data.meshes.remove(mesh)
        for layer in scene.view_layers:
            layer.cycles.use_pass_shadow_catcher = False
    if not keep_layer and MASK_LAYER in scene.view_layers and len(scene.view_layers) > 1:
        scene.view_layers.remove(scene.view_layers[MASK_LAYER])


def store_report(scene, report):
    scene["kagami_composite"] = json.dumps(report)


def last_report(scene):
    """What the last composite setup did: {"erase", "shadows", "shutter", "grain", "warnings",
    "foreground_share", "footage_noise"} ({} before any)."""
    return json.loads(scene.get("kagami_composite", "{}"))


class only_the_main_layer:
    """While rendering a mask: the mask layer off, the shadow catcher hidden and no motion blur,
    so the render is the main layer's sharp coverage alone."""

    def __init__(self, scene):
        self.scene = scene

    def __enter__(self):
        self.blur = self.scene.render.use_motion_blur
        self.scene.render.use_motion_blur = False
        layer = self.scene.view_layers.get(MASK_LAYER)
        self.layer = (layer, layer.use) if layer is not None else None
        if layer is not None:
            layer.use = False
        self.hidden = [(o, o.hide_render) for o in self.scene.objects if o.get(CATCHER_TAG)]
        for o, _ in self.hidden:
            o.hide_render = True
        return self

    def __exit__(self, *exc):
        self.scene.render.use_motion_blur = self.blur
        if self.layer is not None:
            self.layer[0].use = self.layer[1]
        for o, hide in self.hidden:
            o.hide_render = hide
        return False
