# The composite's light from the footage: the dressed body's world normals rendered at a few
# frames (one Cycles sample, each pixel its body part too), the footage's pixels on the person
# fitted by core.lighting, and the result as the Kagami key light (a sun) and world.
import math
import os
import tempfile

import bpy
import numpy as np
from mathutils import Vector

from .. import native
from ..core import lighting as lighting_core
from ..core import retarget
from . import compat, dress
from .images import load_pixels

KEY_LIGHT = "Kagami Key Light"
WORLD = "Kagami World"
PART_ATTRIBUTE = "kagami_part"
NORMALS_MATERIAL = "Kagami Normals (light estimate)"
ESTIMATE_FRAMES = 3  # frames spread over the scene's range
ESTIMATE_WIDTH = 320  # about this many pixels across: the footage is averaged down to it
FIXED = {"direction": None, "key_strength": 3.0, "key_colour": [1.0, 1.0, 1.0], "ambient": [0.44, 0.48, 0.544]}


class LightEstimateError(ValueError):
    """Why the light cannot be estimated from the footage, in one line."""


def _normals_material():
    """Emits the world normal (0.5 n + 0.5) plus 2 x the body part: each channel decodes both."""
    mat = bpy.data.materials.get(NORMALS_MATERIAL)
    if mat is not None:
        return mat
    mat = bpy.data.materials.new(NORMALS_MATERIAL)
    nt = compat.use_nodes(mat)
    nt.nodes.clear()
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    part = nt.nodes.new("ShaderNodeAttribute")
    part.attribute_name = PART_ATTRIBUTE
    half = nt.nodes.new("ShaderNodeVectorMath")
    half.operation = "MULTIPLY_ADD"
    nt.links.new(geo.outputs["Normal"], half.inputs[0])
    half.inputs[1].default_value = (0.5, 0.5, 0.5)
    half.inputs[2].default_value = (0.5, 0.5, 0.5)
    offset = nt.nodes.new("ShaderNodeVectorMath")
    offset.operation = "MULTIPLY_ADD"
    nt.links.new(part.outputs["Fac"], offset.inputs[0])
    offset.inputs[1].default_value = (2.0, 2.0, 2.0)
    nt.links.new(half.outputs["Vector"], offset.inputs[2])
    emit = nt.nodes.new("ShaderNodeEmission")
    nt.links.new(offset.outputs["Vector"], emit.inputs["Color"])
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(emit.outputs["Emission"], out.inputs["Surface"])
    return mat


def _label_parts(skin):
    """Each skin vertex's strongest link, as a point attribute (whole numbers)."""
    groups = {vg.index: retarget.LINKS_17.index(vg.name) for vg in skin.vertex_groups if vg.name in retarget.LINKS_17}
    part = np.zeros(len(skin.data.vertices))
    for v in skin.data.vertices:
        best = max(((g.weight, g.group) for g in v.groups if g.group in groups), default=None)
        if best is not None:
            part[v.index] = groups[best[1]]
    attr = skin.data.attributes.get(PART_ATTRIBUTE) or skin.data.attributes.new(PART_ATTRIBUTE, "FLOAT", "POINT")
    attr.data.foreach_set("value", part)


class _NormalPass:
    """The scene set to render the skin alone with the normals material, one unfiltered sample,
    to float EXR; everything it changes comes back on exit (the artist's scene untouched)."""

    def __init__(self, scene, skin, percentage):
        self.scene, self.skin, self.percentage = scene, skin, percentage

    def __enter__(self):
        s, r = self.scene, self.scene.render
        layer = bpy.context.view_layer
        self.keep = {
            "engine": r.engine,
            "pct": r.resolution_percentage,
            "transparent": r.film_transparent,
            "compositing": r.use_compositing,
            "format": compat.file_format(r.image_settings),
            "mode": r.image_settings.color_mode,
            "depth": r.image_settings.color_depth,
            "path": r.filepath,
            "override": layer.material_override,
            "frame": s.frame_current,
            "view": s.view_settings.view_transform,
        }
        self.layer = layer
        self.hidden = [o for o in s.objects if o is not self.skin and not o.hide_render]
        for o in self.hidden:
            o.hide_render = True
        r.engine = "CYCLES"
        cy = s.cycles
        self.keep_cycles = (cy.samples, cy.use_adaptive_sampling, cy.filter_width, cy.use_denoising, cy.device)
        cy.samples, cy.use_adaptive_sampling, cy.filter_width, cy.use_denoising, cy.device = (
            1,
            False,
            0.01,
            False,
            "CPU",
        )
        r.resolution_percentage = self.percentage
        r.film_transparent, r.use_compositing = True, False
        compat.set_file_format(r.image_settings, "OPEN_EXR")
        r.image_settings.color_mode, r.image_settings.color_depth = "RGBA", "32"
        s.view_settings.view_transform = "Standard"
        _label_parts(self.skin)
        layer.material_override = _normals_material()
        return self

    def render(self, frame, path):
        """[h,w,3] world normals, [h,w] body part (-1 off the body or where a pixel is mixed),
        [h,w] coverage."""
        self.scene.frame_set(frame)
        self.scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        px = load_pixels(path)
        part = np.floor(px[..., :3] / 2.0)
        normal = (px[..., :3] - 2.0 * part) * 2.0 - 1.0
        length = np.linalg.norm(normal, axis=2)
        ok = (px[..., 3] > 0.999) & (part.min(axis=2) == part.max(axis=2)) & (np.abs(length - 1.0) < 0.05)
        return normal / np.maximum(length, 1e-6)[..., None], np.where(ok, part[..., 0], -1).astype(int), px[..., 3]

    def __exit__(self, *exc):
        s, r, k = self.scene, self.scene.render, self.keep
        self.layer.material_override = k["override"]
        for o in self.hidden:
            o.hide_render = False
        cy = s.cycles
        cy.samples, cy.use_adaptive_sampling, cy.filter_width, cy.use_denoising, cy.device = self.keep_cycles
        r.engine, r.resolution_percentage = k["engine"], k["pct"]
        r.film_transparent, r.use_compositing = k["transparent"], k["compositing"]
        compat.set_file_format(r.image_settings, k["format"])
        r.image_settings.color_mode, r.image_settings.color_depth = k["mode"], k["depth"]
        r.filepath = k["path"]
        s.view_settings.view_transform = k["view"]
        attr = self.skin.data.attributes.get(PART_ATTRIBUTE)
        if attr is not None:
            self.skin.data.attributes.remove(attr)
        mat = bpy.data.materials.get(NORMALS_MATERIAL)
        if mat is not None and mat.users == 0:
            bpy.data.materials.remove(mat)
        s.frame_set(k["frame"])
        return False


def _shrink(image, factor):
    """Block mean of an [H,W,C] image by an integer factor (the edges that do not fill a block dropped)."""
    if factor == 1:
        return image
    h, w = image.shape[0] // factor, image.shape[1] // factor
    return image[: h * factor, : w * factor].reshape(h, factor, w, factor, -1).mean(axis=(1, 3))


def _erode(mask, steps):
    m = mask.copy()
    for _ in range(steps):
        m[1:] &= m[:-1].copy()
        m[:-1] &= m[1:].copy()
        m[:, 1:] &= m[:, :-1].copy()
        m[:, :-1] &= m[:, 1:].copy()
    return m


def estimate_frames(scene, count=ESTIMATE_FRAMES):
    a, b = scene.frame_start, scene.frame_end
    if count <= 1 or a == b:
        return [(a + b) // 2]
    return sorted({int(round(a + (b - a) * (k + 0.5) / count)) for k in range(count)})


def _skin(context):
    from . import solve as solve_glue

    rig = solve_glue.find_rig(context)
    skin = dress.dressing_objects(rig).get("skin")
    if skin is None:
        raise LightEstimateError(f"'{rig.name}' is not dressed yet: the light is read against the dressed body")
    return skin


def gather_pixels(context, frames=None, progress=None, max_pixels=30000):
    """The footage's linear RGB on the person with the body's normals and parts there, and the
    footage off the person: (normals [n,3], colours [n,3], parts [n], background [m,3])."""
    scene = context.scene
    settings = scene.kagami
    skin = _skin(context)
    if not settings.footage_path:
        raise LightEstimateError("No footage to read the light from: import the footage first (Kagami > Footage)")
    path = bpy.path.abspath(settings.footage_path)
    kn = native.require("footage_images")
    r = scene.render
    factor = max(1, int(round(r.resolution_x / ESTIMATE_WIDTH)))
    factor = min((1, 2, 4, 5, 10), key=lambda f: abs(f - factor))  # whole percentages
    frames = frames or estimate_frames(scene)
    normals, colours, parts, background = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="kagami-light-") as tmp, _NormalPass(
        scene, skin, 100 // factor
    ) as normal_pass:
        for k, frame in enumerate(frames):
            try:
                images = kn.footage_images(path, settings.footage_first_frame, frame, frame)
            except ValueError as e:
                raise LightEstimateError(f"cannot read frame {frame} of the footage: {e}")
            if not images:
                raise LightEstimateError(f"the footage has no image for frame {frame}")
            image = np.asarray(images[0], dtype=np.float64)
            image = image / (65535.0 if images[0].dtype == np.uint16 else 255.0 if images[0].dtype == np.uint8 else 1.0)
            linear = _shrink(lighting_core.srgb_to_linear(image[..., :3]), factor)
            n, part, cover = normal_pass.render(frame, os.path.join(tmp, f"n{frame}.exr"))
            h, w = min(n.shape[0], linear.shape[0]), min(n.shape[1], linear.shape[1])
            n, part, cover, linear = n[:h, :w], part[:h, :w], cover[:h, :w], linear[:h, :w]
            # Off the silhouette's edge (footage and render disagree by a pixel there), not clipped.
            on = _erode(part >= 0, 1) & (linear.max(axis=2) < 0.98) & (linear @ lighting_core.LUMA > 0.002)
            off = _erode(cover < 0.001, 3)
            normals.append(n[on])
            colours.append(linear[on])
            parts.append(part[on])
            background.append(linear[off])
            if progress is not None:
                progress((k + 1) / len(frames))
    normals, colours, parts = np.concatenate(normals), np.concatenate(colours), np.concatenate(parts)
    if len(normals) > max_pixels:
        pick = np.random.default_rng(0).choice(len(normals), max_pixels, replace=False)
        normals, colours, parts = normals[pick], colours[pick], parts[pick]
    return normals, colours, parts, np.concatenate(background)


def estimate(context, frames=None, progress=None):
    """Estimate the key light and ambient from the footage (core.lighting.fit_light's dict, plus
    the frames read)."""
    normals, colours, parts, background = gather_pixels(context, frames, progress)
    try:
        est = lighting_core.fit_light(normals, colours, groups=parts, background=background)
    except lighting_core.LightingError as e:
        raise LightEstimateError(str(e))
    est["frames"] = list(frames or estimate_frames(context.scene))
    return est


def store(scene, est):
    """Put an estimate into the panel's light settings."""
    s = scene.kagami
    s.light_direction = est["direction"]
    s.light_strength = est["key_strength"]
    s.light_colour = est["key_colour"]
    s.light_ambient = [min(x, 100.0) for x in est["ambient"]]


def _fixed_direction(scene):
    """From above and behind the camera's left shoulder: the sun Set Up Composite used before."""
    cam = scene.camera.matrix_world
    forward = -(cam.to_3x3().col[2])
    yaw = math.atan2(forward.y, forward.x) + math.radians(90 - 30)
    pitch = math.radians(45)
    return Vector((math.sin(pitch) * math.sin(yaw), -math.sin(pitch) * math.cos(yaw), math.cos(pitch)))


def apply(scene, key_light=True):
    """The Kagami key light and world from the panel's light settings. The key light is made only
    when the scene has no light of its own; a world the artist made stays."""
    s = scene.kagami
    light = scene.objects.get(KEY_LIGHT)
    if light is None and key_light and not any(o.type == "LIGHT" for o in scene.objects):
        light = bpy.data.objects.new(KEY_LIGHT, bpy.data.lights.new(KEY_LIGHT, "SUN"))
        light.data.angle = math.radians(10.0)
        scene.collection.objects.link(light)
    if light is not None and light.type == "LIGHT":
        light.data.energy = s.light_strength
        light.data.color = s.light_colour
        light.rotation_euler = Vector(s.light_direction).normalized().to_track_quat("Z", "Y").to_euler()
    if scene.world is None or scene.world.name.startswith(WORLD):
        world = scene.world or bpy.data.worlds.new(WORLD)
        bg = compat.use_nodes(world).nodes.get("Background")
        if bg is None:
            bg = world.node_tree.nodes.new("ShaderNodeBackground")
        level = max(max(s.light_ambient), 1e-6)
        bg.inputs["Color"].default_value = tuple(c / level for c in s.light_ambient) + (1.0,)
        bg.inputs["Strength"].default_value = level
        scene.world = world
    return light


def light_scene(context, key_light=True):
    """Set Up Composite's light: estimated from the footage (light source Estimated; where that
    cannot be done, the fixed sun and grey sky, and why in the result), or the panel's values
    (Manual). Returns what was used (a dict, also kept in scene["kagami_light"])."""
    scene = context.scene
    s = scene.kagami
    used = {"source": s.light_source.lower()}
    if s.light_source == "ESTIMATED":
        try:
            est = estimate(context)
            store(scene, est)
            used.update(est)
        except (LightEstimateError, native.NativeMissing) as e:
            used.update(source="fixed", why=str(e))
            fixed = dict(FIXED, direction=list(_fixed_direction(scene)))
            store(scene, fixed)
    apply(scene, key_light)
    used.update(
        direction=list(s.light_direction),
        key_strength=s.light_strength,
        key_colour=list(s.light_colour),
        ambient=list(s.light_ambient),
    )
    scene["kagami_light"] = {k: v for k, v in used.items() if k != "frames" and v is not None}
    return used
