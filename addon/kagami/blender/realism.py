# What makes the composite look filmed rather than pasted on: the person's own clothes erased
# where they stick out of the new garment (a clean plate of the background painted there), the
# garment's and hair's shadows on the real floor (a Cycles shadow catcher), the footage's motion
# blur (a shutter) and its grain. Each is a few named "Kagami ..." compositor nodes the artist can
# tune in the node editor; composite.setup() calls realism.setup().
import json
import math
import os
import shutil
import tempfile
import time

import bpy
import numpy as np

from .. import native
from ..core import pose_math
from . import camera as camera_module
from . import compat
from . import floor as floor_module
from .images import load_pixels

NODE_PREFIX = "Kagami "
PLATE_NAME = "Kagami Clean Plate"
PLATE_FILE = "kagami_clean_plate.png"
MASK_LAYER = "Kagami Masks"
CATCHER_TAG = "kagami_shadow_catcher"
CATCHER_NAME = "Kagami Shadow Catcher"
GRAIN_TEXTURE = "Kagami Grain"
PASS_INDEX = {"skin": 1, "garment": 2, "hair": 3}
FLOOR_INDEX = 4  # the shadow catcher in the masks layer: the floor near the body
PLATE_FRAMES = 31  # frames the median looks at (spread over the range), as the solver's median
PLATE_MIN_FRAMES = 1  # frames without the body a pixel's median needs, else it takes every frame
BODY_MASK_GROW = 1.0 / 40  # the body's silhouette grown by this share of the image width
COPY_SEARCH_WIDTH = 640  # the clean plate's texture search runs at most this wide, refined at full size
FOREGROUND_LEVEL = 12.0 / 255.0  # footage - plate above this (any channel) is foreground
MOVING_SHARE = 0.35  # a median frame with this share of foreground: the camera moves
FOREGROUND_THRESHOLD = 0.03  # the compositor's foreground level (linear luminance difference)
# A foreground pixel on the floor that is the plate darkened alike in every channel (footage /
# plate below SHADOW_DARKER and above SHADOW_DARKEST in luminance, each channel's ratio within
# SHADOW_CHROMA of it, relative) is the person's real shadow: kept, not erased.
SHADOW_DARKER, SHADOW_DARKEST, SHADOW_CHROMA = 0.92, 0.08, 0.1
CATCHER_MARGIN = 2.5  # m beyond the body's path: a 1.8 m person's shadow under a sun 36° high
RENDER_NOISE_WIDTH = 320  # px: the render's own noise is measured on frames at most this wide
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


def footage_frames(scene, count=PLATE_FRAMES, numbers=None):
    """Up to `count` footage images spread evenly over the whole footage, as uint8 arrays
    H x W x 3 (row 0 at the top), decoded as the solver decodes them; their frame numbers are
    appended to the list `numbers` when given."""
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
        if numbers is not None:
            numbers += [f for f in keep if f - keep[0] < len(got)]
    if len(images) < 3:
        raise RealismError(f"The clean plate needs at least 3 footage frames, the range has {len(images)}")
    return images


def _masked_median(stack, masks, rows=64):
    """Per pixel, the median of the frames whose mask is False there (at least PLATE_MIN_FRAMES of
    them, else of all frames), in bands of `rows` rows to bound the memory."""
    plate = np.empty(stack.shape[1:], np.uint8)
    for y in range(0, stack.shape[1], rows):
        band = stack[:, y : y + rows].astype(np.float32)
        hidden = masks[:, y : y + rows]
        enough = (~hidden).sum(axis=0) >= PLATE_MIN_FRAMES
        band[hidden & enough[None]] = np.nan
        plate[y : y + rows] = np.nanmedian(band, axis=0).round().astype(np.uint8)
    return plate


def _correlate(template, search, shape):
    """Valid cross-correlation (sum over the template) of 2-D `template` over `search` by FFT:
    an array of shape[0] - h + 1 x shape[1] - w + 1 offsets."""
    h, w = template.shape
    size = search.shape
    ft = np.fft.rfft2(template, size)
    fs = np.fft.rfft2(search, size)
    out = np.fft.irfft2(np.conj(ft) * fs, size)
    return out[: size[0] - h + 1, : size[1] - w + 1]


def _tile_offsets(image, known, tile):
    """Per tile of `image` with holes (`known` False), the displacement (dy, dx) of the source
    whose known pixels best match the tile's known surround (least mean square difference over
    the overlap, by FFT over a search window) and which shows every hole pixel of the tile:
    {(ty, tx): (dy, dx)}."""
    h, w = known.shape
    ring, reach = max(4, tile // 3), max(3 * tile, w // 5)
    found = {}
    for ty in range(0, h, tile):
        for tx in range(0, w, tile):
            hole = ~known[ty : ty + tile, tx : tx + tile]
            if not hole.any():
                continue
            y0, y1 = max(0, ty - ring), min(h, ty + tile + ring)
            x0, x1 = max(0, tx - ring), min(w, tx + tile + ring)
            sy0, sy1 = max(0, y0 - reach), min(h, y1 + reach)
            sx0, sx1 = max(0, x0 - reach), min(w, x1 + reach)
            t_known = known[y0:y1, x0:x1].astype(np.float64)
            t_hole = np.zeros_like(t_known)
            t_hole[ty - y0 : ty - y0 + hole.shape[0], tx - x0 : tx - x0 + hole.shape[1]] = hole
            s_known = known[sy0:sy1, sx0:sx1].astype(np.float64)
            shape = s_known.shape
            cover = _correlate(t_hole, s_known, shape)
            overlap = _correlate(t_known, s_known, shape)
            # sum over the overlap of (t - s)^2 = t^2 * ks - 2 t s + kt * s^2
            ssd = np.zeros_like(cover)
            for c in range(image.shape[2]):
                t = image[y0:y1, x0:x1, c] * t_known
                s = image[sy0:sy1, sx0:sx1, c] * s_known
                ssd += _correlate(t * image[y0:y1, x0:x1, c], s_known, shape)
                ssd -= 2 * _correlate(t, s, shape)
                ssd += _correlate(t_known, s * image[sy0:sy1, sx0:sx1, c], shape)
            ok = (cover > hole.sum() - 0.5) & (overlap > 0.5 * t_known.sum())
            if ok.any():
                score = np.where(ok, ssd / np.maximum(overlap, 1e-9), np.inf)
                oy, ox = np.unravel_index(np.argmin(score), score.shape)
                found[(ty, tx)] = (sy0 + oy - y0, sx0 + ox - x0)
    return found


def copy_texture(image, known, tile=None, search_width=COPY_SEARCH_WIDTH):
    """Where `known` is False, the background copied from elsewhere in `image`, tile by tile of
    the holes (see _tile_offsets), so a brick wall or a tiled floor gets its own pattern back
    rather than a smooth blur. Footage wider than `search_width` is searched at a reduced size
    and each tile's displacement refined to the pixel at full size. Returns (the image with the
    copied pixels, float; the mask of pixels now known)."""
    image = image.astype(np.float64)
    h, w = known.shape
    k = max(1, -(-w // search_width))
    tile = tile or max(24, w // 12)
    if k == 1:
        offsets = _tile_offsets(image, known, tile)
    else:
        hk, wk = h // k, w // k
        small = image[: hk * k, : wk * k].reshape(hk, k, wk, k, -1).mean(axis=(1, 3))
        small_known = known[: hk * k, : wk * k].reshape(hk, k, wk, k).all(axis=(1, 3))
        small_tile = max(8, tile // k)
        tile = small_tile * k
        offsets = {
            (ty * k, tx * k): (dy * k, dx * k)
            for (ty, tx), (dy, dx) in _tile_offsets(small, small_known, small_tile).items()
        }
    out, have = image.copy(), known.copy()
    ring = max(4, tile // 3)
    for (ty, tx), (dy, dx) in offsets.items():
        y0, y1 = max(0, ty - ring), min(h, ty + tile + ring)
        x0, x1 = max(0, tx - ring), min(w, tx + tile + ring)
        t_known = known[y0:y1, x0:x1]
        hole = np.zeros_like(t_known)
        hole[ty - y0 : min(ty + tile, h) - y0, tx - x0 : min(tx + tile, w) - x0] = True
        hole &= ~t_known
        best = None
        for ry in range(-(k - 1), k):
            for rx in range(-(k - 1), k):
                sy, sx = y0 + dy + ry, x0 + dx + rx
                if sy < 0 or sx < 0 or sy + (y1 - y0) > h or sx + (x1 - x0) > w:
                    continue
                s_known = known[sy : sy + y1 - y0, sx : sx + x1 - x0]
                if not s_known[hole].all():
                    continue
                both = t_known & s_known
                if not both.any():
                    continue
                d = image[y0:y1, x0:x1][both] - image[sy : sy + y1 - y0, sx : sx + x1 - x0][both]
                err = float((d * d).mean())
                if best is None or err < best[0]:
                    best = (err, sy, sx)
        if best is None:
            continue
        _, sy, sx = best
        src = image[sy : sy + y1 - y0, sx : sx + x1 - x0]
        out[y0:y1, x0:x1][hole] = src[hole]
        have[y0:y1, x0:x1] |= hole
    return out, have


def fill_from_around(image, known):
    """`image` (H x W x C float) with its pixels where `known` is False filled from the known
    ones around them: a pull-push pyramid (each coarser level the weighted mean of 2 x 2 of the
    finer one, each finer level's holes then taken from the coarser level's smooth surface), so a
    hole a few pixels wide takes its neighbours' colour and a large one their smooth blend.
    Returns the filled image (a copy); with no known pixel, the image unchanged."""
    if known.all() or not known.any():
        return image.copy()
    colour = [image.astype(np.float64) * known[..., None]]
    weight = [known.astype(np.float64)]
    while max(weight[-1].shape) > 1 and weight[-1].min() <= 0:
        c, w = colour[-1], weight[-1]
        h, wd = w.shape
        ph, pw = h % 2, wd % 2
        c = np.pad(c, ((0, ph), (0, pw), (0, 0)))
        w = np.pad(w, ((0, ph), (0, pw)))
        c = c[0::2, 0::2] + c[1::2, 0::2] + c[0::2, 1::2] + c[1::2, 1::2]
        w = w[0::2, 0::2] + w[1::2, 0::2] + w[0::2, 1::2] + w[1::2, 1::2]
        # Normalised, the weight capped at 1: a level's pixel is as sure as one known pixel.
        scale = np.where(w > 0, np.minimum(w, 1.0) / np.maximum(w, 1e-12), 0.0)
        colour.append(c * scale[..., None])
        weight.append(np.minimum(w, 1.0))
    filled = colour[-1] / np.maximum(weight[-1], 1e-12)[..., None]
    for level in range(len(colour) - 2, -1, -1):
        c, w = colour[level], weight[level]
        h, wd = w.shape
        up = filled.repeat(2, axis=0).repeat(2, axis=1)[:h, :wd]
        # Bilinear-ish: the coarse surface smoothed by a 3-tap blur along each axis (the edges
        # repeated, not wrapped round to the other side of the image).
        p = np.pad(up, ((1, 1), (1, 1), (0, 0)), mode="edge")
        up = (p[:-2, 1:-1] + 2 * p[1:-1, 1:-1] + p[2:, 1:-1]) / 4
        p = np.pad(up, ((0, 0), (1, 1), (0, 0)), mode="edge")
        up = (p[:, :-2] + 2 * p[:, 1:-1] + p[:, 2:]) / 4
        own = c / np.maximum(w, 1e-12)[..., None]
        filled = w[..., None] * own + (1 - w[..., None]) * up
    out = image.astype(np.float64).copy()
    out[~known] = filled[~known]
    return out.astype(image.dtype) if np.issubdtype(image.dtype, np.floating) else out


def plate_statistics(images, masks=None):
    """The clean plate (the per-pixel median, uint8 H x W x 3) of still-camera footage and how
    well it explains the footage: {"plate", "foreground_share" (the median frame's share of
    pixels differing from it), "moving_camera", "noise" (the footage's noise, sRGB 0-1: the
    standard deviation of footage - plate over the background), "reliable" (bool H x W: the
    pixels some frame shows without the body), "filled_share" (the share of pixels no frame
    shows, filled from around them: copy_texture, then fill_from_around for what it leaves), "trusted" (bool H x W: the plate's
    alpha; False everywhere only when no pixel is reliable)}. `masks` (bool F x H x W, True
    where the solved body is in that frame) leaves those pixels out of the median, so a person
    who stays long in one place is not kept in the plate."""
    stack = np.stack(images)
    if masks is not None and masks.any():
        plate = _masked_median(stack, masks)
        reliable = (~masks).sum(axis=0) >= PLATE_MIN_FRAMES
        if reliable.any() and not reliable.all():
            # What no frame shows: filled from the background around it, so the erase paints
            # background colours rather than leave the person's own clothes there.
            copied, seen = copy_texture(plate, reliable)
            plate = fill_from_around(copied, seen).round().clip(0, 255).astype(np.uint8)
        # With nothing seen there is nothing to fill from: the plate is the person, alpha 0.
        trusted = np.full(reliable.shape, bool(reliable.any()))
    else:
        plate = np.median(stack, axis=0).round().astype(np.uint8)
        reliable = trusted = np.ones(plate.shape[:2], bool)
    diff = stack.astype(np.float32) / 255.0 - plate.astype(np.float32) / 255.0
    foreground = np.abs(diff).max(axis=3) > FOREGROUND_LEVEL
    share = float(np.median(foreground.mean(axis=(1, 2))))
    background = diff[~foreground]
    # RMS over the background; at each pixel one of an odd number of frames is the median itself.
    n = len(images)
    noise = float(np.sqrt(np.mean(background**2) * n / max(1, n - 1))) if background.size else 0.0
    return {
        "plate": plate,
        "reliable": reliable,
        "trusted": trusted,
        "filled_share": float(1.0 - reliable.mean()),
        "foreground_share": share,
        "moving_camera": share > MOVING_SHARE,
        "noise": noise,
    }


def store_plate(plate, key, reliable=None):
    """The plate as the image PLATE_NAME: a PNG beside a saved .blend, else packed into it; its
    alpha 0 where it is not background (`reliable` False: the erase leaves the footage there).
    `key` (the footage and range it was made from) lets a later setup reuse it."""
    h, w, _ = plate.shape
    img = bpy.data.images.get(PLATE_NAME)
    if img is not None:
        bpy.data.images.remove(img)
    img = bpy.data.images.new(PLATE_NAME, w, h, alpha=True)
    rgba = np.ones((h, w, 4), dtype=np.float32)
    rgba[..., :3] = plate[::-1].astype(np.float32) / 255.0
    if reliable is not None:
        rgba[..., 3] = reliable[::-1]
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
    numbers = []
    images = footage_frames(scene, numbers=numbers)
    stats = plate_statistics(images, body_masks(scene, numbers, images[0].shape[:2]))
    stats.pop("reliable")
    img = store_plate(stats.pop("plate"), key, stats.pop("trusted"))
    img["kagami_plate_stats"] = stats
    return img, stats


def body_masks(scene, numbers, shape):
    """Bool F x H x W, True near the dressed body (its skin's vertices projected through the
    scene camera, grown by BODY_MASK_GROW of the width) at each of the footage frames `numbers`
    within the scene's range; all False for the others (the motion does not reach them), and
    None without a dressed body or a perspective camera."""
    skin = dressing_objects(scene).get("skin")
    cam = scene.camera
    if skin is None or cam is None or cam.type != "CAMERA" or cam.data.type != "PERSP":
        return None
    h, w = shape
    r = max(2, int(round(w * BODY_MASK_GROW)))
    masks = np.zeros((len(numbers), h, w), bool)
    keep = scene.frame_current
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for k, frame in enumerate(numbers):
        if not scene.frame_start <= frame <= scene.frame_end:
            continue
        scene.frame_set(frame)
        ev = skin.evaluated_get(depsgraph)
        mesh = ev.to_mesh()
        co = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
        ev.to_mesh_clear()
        co = co.reshape(-1, 3) @ np.array(ev.matrix_world)[:3, :3].T + np.array(ev.matrix_world)[:3, 3]
        camera = camera_module.read_camera(cam, scene)
        uv, depth = pose_math.project(camera, co)
        front = depth > 1e-6
        # Pixel-edge coordinates at the footage's size (uv: pixel centres at the render's).
        x = (uv[front, 0] + 0.5) * w / camera["width"]
        y = (uv[front, 1] + 0.5) * h / camera["height"]
        inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
        hit = np.zeros((h, w), bool)
        hit[y[inside].astype(int), x[inside].astype(int)] = True
        masks[k] = dilate(hit, r)
    scene.frame_set(keep)
    return masks


def dilate(mask, r):
    """A boolean image grown by `r` pixels (a square), by running maxima along each axis."""
    out = mask.copy()
    for axis in (0, 1):
        grown = out.copy()
        for d in range(1, r + 1):
            grown[(slice(d, None),) if axis == 0 else (slice(None), slice(d, None))] |= out[
                (slice(None, -d),) if axis == 0 else (slice(None), slice(None, -d))
            ]
            grown[(slice(None, -d),) if axis == 0 else (slice(None), slice(None, -d))] |= out[
                (slice(d, None),) if axis == 0 else (slice(None), slice(d, None))
            ]
        out = grown
    return out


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
    layer.cycles.use_denoising = False  # one sample of index masks: nothing to denoise
    layer.cycles.denoising_store_passes = False
    for role, obj in dressing_objects(scene).items():
        obj.pass_index = PASS_INDEX[role]
    for obj in scene.objects:
        if obj.get(CATCHER_TAG):
            obj.pass_index = FLOOR_INDEX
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
    catcher.pass_index = FLOOR_INDEX
    compat.set_shadow_catcher(catcher, True)
    # It only catches shadows: the garment's light from below stays the world's, as estimated.
    compat.set_ray_visibility(
        catcher, diffuse=False, glossy=False, transmission=False, volume_scatter=False, shadow=False
    )
    scene.view_layers[0].cycles.use_pass_shadow_catcher = True
    return catcher


def motion_blur(scene, shutter):
    """Cycles motion blur over `shutter` frames (0.5: a 180° shutter); 0 turns it off."""
    scene.render.use_motion_blur = shutter > 0
    if shutter > 0:
        scene.render.motion_blur_shutter = shutter


# --- the compositor ---------------------------------------------------------------------------


def _named(node, name, location):
    node.name = node.label = NODE_PREFIX + name
    node.location = location
    return node


def _node(tree, kind, name, location, **settings):
    node = _named(tree.nodes.new(kind), name, location)
    for k, v in settings.items():
        compat.set_node_setting(node, k, v)
    return node


def _math(tree, op, name, location, a=None, b=None):
    node = _named(compat.new_math_node(tree, op), name, location)
    for socket, value in ((node.inputs[0], a), (node.inputs[1], b)):
        if isinstance(value, bpy.types.NodeSocket):
            tree.links.new(value, socket)
        elif value is not None:
            socket.default_value = value
    return node


mix_sockets = compat.mix_sockets


def _mix(tree, blend, name, location, fac, a, b):
    node = _named(compat.new_mix_node(tree, blend), name, location)
    for socket, value in zip(mix_sockets(node)[:3], (fac, a, b)):
        if isinstance(value, bpy.types.NodeSocket):
            tree.links.new(value, socket)
        else:
            socket.default_value = value if socket.type == "VALUE" else tuple(value)
    return node


def _luminance(tree, name, location, image):
    node = _node(tree, "CompositorNodeRGBToBW", name, location)
    tree.links.new(image, node.inputs[0])
    return node.outputs[0]


def _grow(tree, name, location, value, distance):
    node = _node(tree, "CompositorNodeDilateErode", name, location, mode="STEP", distance=distance)
    tree.links.new(value, node.inputs[0])
    return node.outputs[0]


def plate_node(tree, plate_image):
    """The clean plate's (image, alpha) sockets."""
    node = _node(tree, "CompositorNodeImage", "Clean Plate", (-900, -420), image=plate_image)
    return node.outputs["Image"], node.outputs["Alpha"]


def shadow_mask_nodes(tree, footage, plate, index):
    """1 where the footage is the plate darkened alike in every channel on the floor near the
    body (the masks layer's shadow catcher): the person's real shadow. Closed by a pixel, so
    the noise in a shadow does not pierce it."""
    x, y = -900, -1150
    ratio = _mix(tree, "DIVIDE", "Shadow Ratio", (x + 200, y), 1.0, footage, plate)
    level = _luminance(tree, "Shadow Ratio Level", (x + 380, y), mix_sockets(ratio)[3])
    spread = _mix(tree, "DIFFERENCE", "Shadow Chroma", (x + 380, y - 160), 1.0, mix_sockets(ratio)[3], level)
    spread_level = _luminance(tree, "Shadow Chroma Level", (x + 540, y - 160), mix_sockets(spread)[3])
    limit = _math(tree, "MULTIPLY", "Shadow Chroma Limit", (x + 540, y - 320), level, SHADOW_CHROMA)
    alike = _math(tree, "LESS_THAN", "Shadow Alike", (x + 700, y - 160), spread_level, limit.outputs[0])
    darker = _math(tree, "LESS_THAN", "Shadow Darker", (x + 540, y), level, SHADOW_DARKER)
    not_black = _math(tree, "GREATER_THAN", "Shadow Not Black", (x + 540, y + 160), level, SHADOW_DARKEST)
    floor = _node(tree, "CompositorNodeIDMask", "Floor Index", (x + 540, y - 480), index=FLOOR_INDEX)
    tree.links.new(index, floor.inputs[0])
    a = _math(tree, "MULTIPLY", "Shadow Darkened", (x + 700, y), darker.outputs[0], not_black.outputs[0])
    b = _math(tree, "MULTIPLY", "Shadow Darkened Alike", (x + 860, y), a.outputs[0], alike.outputs[0])
    c = _math(tree, "MULTIPLY", "Shadow on Floor", (x + 1020, y), b.outputs[0], floor.outputs[0])
    closed = _grow(tree, "Shadow Close", (x + 1180, y), c.outputs[0], 1)
    return _grow(tree, "Shadow Closed", (x + 1340, y), closed, -1)


def erase_nodes(tree, footage, plate, masks, alpha, width, keep_shadow=False):
    """Footage with the clean plate painted where the person's own body and
    clothes show outside the new garment and the kept (holdout) parts: foreground (footage
    differs from the plate; with `keep_shadow`, not where it is the person's real shadow on the
    floor), grown, near the dressed body's silhouette, minus the bare skin Kagami keeps, with a
    soft edge, and not where the plate has no background (its alpha 0). `plate`: the plate's
    (image, alpha) sockets. Returns (the erased footage's socket, the real-shadow mask's or
    None, the erase's weight: 1 where the plate is painted)."""
    x = -900
    plate, plate_alpha = plate
    diff = _mix(tree, "DIFFERENCE", "Footage Difference", (x + 200, -300), 1.0, footage, plate)
    level = _luminance(tree, "Difference Level", (x + 380, -300), mix_sockets(diff)[3])
    fg = _math(tree, "GREATER_THAN", "Foreground Threshold", (x + 540, -300), level, FOREGROUND_THRESHOLD)
    index = compat.object_index_output(masks)
    if keep_shadow:
        shadow = shadow_mask_nodes(tree, footage, plate, index)
        fg = _math(tree, "SUBTRACT", "Foreground not Shadow", (x + 620, -200), fg.outputs[0], shadow)
        fg.use_clamp = True
    grow = max(2, round(width / 160))
    fg_grown = _node(tree, "CompositorNodeDilateErode", "Foreground Grow", (x + 700, -300), mode="STEP", distance=grow)
    tree.links.new(fg.outputs[0], fg_grown.inputs[0])
    on_body = _math(tree, "GREATER_THAN", "Dressed Index", (x + 40, -600), index, 0.5)
    not_floor = _math(tree, "LESS_THAN", "Not Floor Index", (x + 40, -700), index, FLOOR_INDEX - 0.5)
    dressed = _math(tree, "MULTIPLY", "Dressed Silhouette", (x + 200, -600), on_body.outputs[0], not_floor.outputs[0])
    reach = max(4, round(width / 12))  # a solve's miss, with room
    near = _node(tree, "CompositorNodeDilateErode", "Near Body", (x + 380, -600), mode="STEP", distance=reach)
    tree.links.new(dressed.outputs[0], near.inputs[0])
    skin = _node(tree, "CompositorNodeIDMask", "Skin Index", (x + 200, -780), index=PASS_INDEX["skin"])
    tree.links.new(index, skin.inputs[0])
    bare = _math(tree, "SUBTRACT", "Not Rendered", (x + 200, -940), 1.0, alpha)
    kept = _math(tree, "MULTIPLY", "Kept Parts", (x + 380, -860), skin.outputs[0], bare.outputs[0])
    kept_grown = _node(
        tree, "CompositorNodeDilateErode", "Kept Grow", (x + 540, -860), mode="STEP", distance=max(1, grow // 2)
    )
    tree.links.new(kept.outputs[0], kept_grown.inputs[0])
    region = _math(tree, "MULTIPLY", "Foreground near Body", (x + 900, -450), fg_grown.outputs[0], near.outputs[0])
    erase = _math(tree, "SUBTRACT", "Erase Region", (x + 1060, -500), region.outputs[0], kept_grown.outputs[0])
    erase.use_clamp = True
    soft = _node(tree, "CompositorNodeBlur", "Erase Soften", (x + 1220, -500), filter_type="GAUSS")
    compat.set_blur_size(soft, grow)
    tree.links.new(erase.outputs[0], soft.inputs[0])
    trusted = _math(tree, "MULTIPLY", "Erase where Plate", (x + 1300, -500), soft.outputs[0], plate_alpha)
    out = _mix(tree, "MIX", "Erase", (x + 1400, -200), trusted.outputs[0], footage, plate)
    return mix_sockets(out)[3], shadow if keep_shadow else None, trusted.outputs[0]


def shadow_nodes(tree, image, shadow_pass, plate, strength=1.0, blur=2, real_shadow=None, reach=8):
    """The footage darkened by the Shadow Catcher pass (never brightened: its lit values above 1
    are clamped), smoothed over `blur` pixels, and not within `reach` pixels of the person's real
    shadow (the socket `real_shadow`, 1 there: shadow_mask_nodes), whose shadow the render's is
    there, a solve's miss off. A pixel the footage already shows darker than the
    clean plate (socket `plate`: the person's real shadow) is darkened only to the rendered
    shadow's level (the factor min(1, shadow / (footage / plate))), so a shadow where the real
    one is does not double it; `plate` is its (image, alpha) sockets, a pixel of alpha 0 counts
    as not shaded. `strength` 0-1 on the node "Kagami Shadow on Footage"."""
    plate, plate_alpha = plate
    # The pass is noisy at a few samples: smoothed first, else the clamp keeps only the darker noise.
    smooth = _node(tree, "CompositorNodeBlur", "Shadow Smooth", (-420, -200), filter_type="GAUSS")
    compat.set_blur_size(smooth, blur)
    tree.links.new(shadow_pass, smooth.inputs[0])
    clamp = _math(tree, "MINIMUM", "Shadow Clamp", (-250, -200), smooth.outputs[0], 1.0)
    lit = _luminance(tree, "Footage Level", (-600, 0), image)
    bright = _luminance(tree, "Plate Level", (-600, -100), plate)
    ratio = _math(tree, "DIVIDE", "Already Shaded", (-450, -50), lit, bright)
    ratio = _math(tree, "MINIMUM", "Already Shaded at Most 1", (-300, -50), ratio.outputs[0], 1.0)
    ratio = _math(tree, "SUBTRACT", "Shade", (-300, 50), 1.0, ratio.outputs[0])
    ratio = _math(tree, "MULTIPLY", "Shade where Plate", (-300, 100), ratio.outputs[0], plate_alpha)
    ratio = _math(tree, "SUBTRACT", "Not Shade", (-300, 150), 1.0, ratio.outputs[0])
    ratio = _math(tree, "MAXIMUM", "Already Shaded at Least", (-150, -50), ratio.outputs[0], 0.01)
    extra = _math(tree, "DIVIDE", "Shadow beyond Footage's", (-100, -250), clamp.outputs[0], ratio.outputs[0])
    factor = _math(tree, "MINIMUM", "Shadow Factor", (0, -250), extra.outputs[0], 1.0).outputs[0]
    if real_shadow is not None:  # the footage's shadow there is the person's: the render adds none
        near = _grow(tree, "Near Real Shadow", (-100, -400), real_shadow, reach)
        rest = _math(tree, "SUBTRACT", "Shadow Darkening", (50, -300), 1.0, factor)
        away = _math(tree, "SUBTRACT", "Away from Real Shadow", (50, -400), 1.0, near)
        rest = _math(tree, "MULTIPLY", "Darkening away", (100, -350), rest.outputs[0], away.outputs[0])
        factor = _math(tree, "SUBTRACT", "Shadow Factor away", (120, -300), 1.0, rest.outputs[0]).outputs[0]
    mul = _mix(tree, "MULTIPLY", "Shadow on Footage", (150, -150), strength, image, (1.0, 1.0, 1.0, 1.0))
    tree.links.new(factor, mix_sockets(mul)[2])
    return mix_sockets(mul)[3]


def grain_nodes(tree, image, alpha, amount, erased=None):
    """Noise added where the picture is not the footage (which has its own): the rendered pixels
    (`alpha`) and, with `erased` (the erase's weight), the clean plate painted in, which is a
    median and as smooth as a render. Per-pixel random values from a noise texture
    (compat.new_noise_nodes), centred on its mean and scaled to `amount`, the linear standard
    deviation (node "Kagami Grain Amount")."""
    made, value, mean, deviation = compat.new_noise_nodes(tree, image, GRAIN_TEXTURE)
    for node, name, location in zip(
        made, ("Grain Texture", "Grain Pixels", "Grain Frame"), ((250, -350), (-50, -420), (-50, -560))
    ):
        _named(node, name, location)
    centred = _math(tree, "SUBTRACT", "Grain Centre", (420, -350), value, mean)
    scaled = _math(tree, "MULTIPLY", "Grain Amount", (580, -350), centred.outputs[0], amount / deviation)
    if erased is not None:
        alpha = _math(tree, "MAXIMUM", "Render or Plate", (580, -480), alpha, erased).outputs[0]
    masked = _math(tree, "MULTIPLY", "Grain on Render", (740, -350), scaled.outputs[0], alpha)
    add = _mix(tree, "ADD", "Grain", (900, -100), 1.0, image, (0.0, 0.0, 0.0, 1.0))
    tree.links.new(masked.outputs[0], mix_sockets(add)[2])
    return mix_sockets(add)[3]


def render_main_layer(scene, path, samples=None):
    """The current frame rendered to `path` (PNG, RGBA) without the compositor, the main layer
    alone (only_the_main_layer) on a transparent film; with `samples`, at that many and without
    adaptive sampling. Returns its pixels (load_pixels); the render settings are restored."""
    r, cy = scene.render, scene.cycles
    keep = (cy.samples, cy.use_adaptive_sampling, r.use_compositing, compat.file_format(r.image_settings))
    keep += (r.image_settings.color_mode, r.filepath, r.film_transparent)
    try:
        if samples is not None:
            cy.samples, cy.use_adaptive_sampling = samples, False
        r.use_compositing, r.film_transparent = False, True
        compat.set_file_format(r.image_settings, "PNG")
        r.image_settings.color_mode = "RGBA"
        r.filepath = path
        with only_the_main_layer(scene):
            bpy.ops.render.render(write_still=True)
    finally:
        (cy.samples, cy.use_adaptive_sampling, r.use_compositing, fmt) = keep[:4]
        (r.image_settings.color_mode, r.filepath, r.film_transparent) = keep[4:]
        compat.set_file_format(r.image_settings, fmt)
    return load_pixels(path)


def render_noise(scene):
    """The render's own noise at the scene's samples, sRGB 0-1 as the footage's: the standard
    deviation over the rendered pixels of the difference of two renders of the current frame
    with different seeds, over √2 (render_main_layer, at most RENDER_NOISE_WIDTH wide: the noise
    is per pixel, the samples, not the size, set it). None when nothing of the dressing is in
    view."""
    r, cy = scene.render, scene.cycles
    keep = (cy.seed, r.resolution_percentage)
    folder = tempfile.mkdtemp(prefix="kagami-render-noise-")
    try:
        r.resolution_percentage = max(1, min(100, int(100 * RENDER_NOISE_WIDTH / max(1, r.resolution_x))))
        shots = []
        for seed in (1, 2):
            cy.seed = seed
            shots.append(render_main_layer(scene, os.path.join(folder, f"{seed}.png")))
    finally:
        cy.seed, r.resolution_percentage = keep
        shutil.rmtree(folder, ignore_errors=True)
    a, b = shots
    covered = (a[..., 3] > 0.99) & (b[..., 3] > 0.99)
    if covered.sum() < 50:
        return None
    return float(np.std((a[..., :3] - b[..., :3])[covered]) / math.sqrt(2.0))


def setup(
    context, tree, footage_socket, layers, erase=True, shadows=True, shutter=0.5, grain=1.0, render_denoised=False
):
    """The realism steps between the footage and the Alpha Over: returns (the background socket
    to lay the render over, a function taking the composited socket and returning the final
    one, a report {"erase", "shadows", "shutter", "grain", "warnings", ...}). The grain brings
    the render's noise up to `grain` times the footage's: a render that is not denoised
    (`render_denoised` False) has noise of its own (render_noise, "render_noise" in the
    report), and only what it lacks is added."""
    scene = context.scene
    report = {"erase": False, "shadows": False, "shutter": shutter, "grain": 0.0, "warnings": []}
    report["denoised"] = render_denoised
    motion_blur(scene, shutter)
    _remove_realism(scene, keep_catcher=shadows, keep_layer=erase)
    background = footage_socket
    stats = plate = plate_socket = real_shadow = erased = None
    if erase or shadows or grain > 0:
        t0 = time.time()
        try:
            plate, stats = clean_plate(scene)
            report["plate_seconds"] = time.time() - t0
        except RealismError as exc:
            report["warnings"].append(f"No clean plate, so no erase or grain: {exc}")
        if stats is not None:
            report.update(
                foreground_share=stats["foreground_share"],
                footage_noise=stats["noise"],
                plate_filled=stats.get("filled_share", 0.0),  # a plate stored before the fill has none
            )
            if not stats["moving_camera"]:
                plate_socket = plate_node(tree, plate)
    alpha = layers.outputs["Alpha"]
    if shadows:  # before the masks layer: the catcher is its floor
        shadow_catcher(scene)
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
            background, real_shadow, erased = erase_nodes(
                tree, footage_socket, plate_socket, masks, alpha, scene.render.resolution_x, keep_shadow=shadows
            )
            report["erase"] = True
    if shadows:
        blur = max(2, round(scene.render.resolution_x / 160))
        # Without a plate (a moving camera) the footage stands in for it: no pixel counts as shaded
        # already, and the nodes are the same.
        footage_alpha = footage_socket.node.outputs["Alpha"]
        plate_or_footage = (footage_socket, footage_alpha) if plate_socket is None else plate_socket
        background = shadow_nodes(
            tree,
            background,
            layers.outputs["Shadow Catcher"],
            plate_or_footage,
            blur=blur,
            real_shadow=real_shadow,
            reach=max(4, round(scene.render.resolution_x / 40)),
        )
        report["shadows"] = True

    def finish(image):
        if grain > 0 and stats is not None and stats["noise"] > 0:
            wanted = grain * stats["noise"]
            own = None if render_denoised else render_noise(scene)
            if own is not None:
                report["render_noise"] = own
            amount = math.sqrt(max(0.0, wanted**2 - (own or 0.0) ** 2)) * SRGB_TO_LINEAR_MID
            report["grain"] = amount
            # The nodes even at 0 (a render as noisy as the footage): Kagami Grain Amount is
            # where an artist turns it up.
            return grain_nodes(tree, image, alpha, amount, erased)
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
