# Procedural materials for the ground-truth person and set: clothes with woven patterns, folds and
# seeded colour variation (the photometric term needs texture, as real clothing has), skin, hair;
# and the dressing's garments in the artist's colours and its hair cards.
import colorsys
import random

import bpy

from . import compat

# Texture coordinates: "Generated" (the undeformed mesh's bounding box) stays glued to the skin
# while the armature deforms it; scaled by the mesh's rest size it is in metres.


def _nodes(mat):
    nt = compat.use_nodes(mat)
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return nt, bsdf


def _metric_coords(nt, size):
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mp = nt.nodes.new("ShaderNodeMapping")
    mp.inputs["Scale"].default_value = size
    nt.links.new(tc.outputs["Generated"], mp.inputs["Vector"])
    return mp.outputs["Vector"]


def _mix(nt, a, b, fac, blend="MIX"):
    m = nt.nodes.new("ShaderNodeMixRGB")
    m.blend_type = blend
    _in(nt, m.inputs["Fac"], fac)
    _in(nt, m.inputs["Color1"], a)
    _in(nt, m.inputs["Color2"], b)
    return m.outputs["Color"]


def _in(nt, socket, value):
    if isinstance(value, bpy.types.NodeSocket):
        nt.links.new(value, socket)
    else:
        socket.default_value = value


def _noise(nt, vec, scale, detail=4.0, distortion=0.0, roughness=0.55):
    n = nt.nodes.new("ShaderNodeTexNoise")
    n.inputs["Scale"].default_value = scale
    n.inputs["Detail"].default_value = detail
    n.inputs["Roughness"].default_value = roughness
    n.inputs["Distortion"].default_value = distortion
    nt.links.new(vec, n.inputs["Vector"])
    return n


def _ramp(nt, fac, lo, hi, c0=(0, 0, 0, 1), c1=(1, 1, 1, 1)):
    r = nt.nodes.new("ShaderNodeValToRGB")
    r.color_ramp.elements[0].position = lo
    r.color_ramp.elements[0].color = c0
    r.color_ramp.elements[1].position = hi
    r.color_ramp.elements[1].color = c1
    nt.links.new(fac, r.inputs["Fac"])
    return r.outputs["Color"]


def _folds(nt, vec, bsdf, colour, scale, strength, rng):
    """Cloth folds: stretched low-frequency noise drives a bump and darkens the creases."""
    stretch = nt.nodes.new("ShaderNodeMapping")
    stretch.inputs["Scale"].default_value = (1.0, 1.0, rng.uniform(0.25, 0.45))
    stretch.inputs["Rotation"].default_value = (0.0, 0.0, rng.uniform(0, 3.14))
    nt.links.new(vec, stretch.inputs["Vector"])
    fold = _noise(nt, stretch.outputs["Vector"], scale, detail=3.0, distortion=0.6)
    crease = _ramp(nt, fold.outputs["Fac"], 0.35, 0.65, (0.55, 0.55, 0.55, 1), (1, 1, 1, 1))
    bump = nt.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = strength
    bump.inputs["Distance"].default_value = 0.02
    nt.links.new(fold.outputs["Fac"], bump.inputs["Height"])
    weave = _noise(nt, vec, 180.0, detail=2.0)
    fine = _ramp(nt, weave.outputs["Fac"], 0.3, 0.7, (0.85, 0.85, 0.85, 1), (1, 1, 1, 1))
    nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    shaded = _mix(nt, colour, crease, 1.0, "MULTIPLY")
    return _mix(nt, shaded, fine, 1.0, "MULTIPLY")


def _hsv(h, s, v):
    r, g, b = colorsys.hsv_to_rgb(h % 1.0, max(0.0, min(1.0, s)), max(0.0, min(1.0, v)))
    return (r, g, b, 1.0)


def _pattern(nt, vec, kind, c0, c1, rng):
    if kind == "stripes":
        w = nt.nodes.new("ShaderNodeTexWave")
        w.wave_type = "BANDS"
        w.bands_direction = "Z"
        w.inputs["Scale"].default_value = rng.uniform(5.0, 9.0)  # 3.5-6 cm stripes
        w.inputs["Distortion"].default_value = 0.0
        nt.links.new(vec, w.inputs["Vector"])
        return _mix(nt, c0, c1, _ramp(nt, w.outputs["Fac"], 0.45, 0.55))
    if kind == "checks":
        ch = nt.nodes.new("ShaderNodeTexChecker")
        ch.inputs["Scale"].default_value = rng.uniform(14.0, 24.0)
        ch.inputs["Color1"].default_value = c0
        ch.inputs["Color2"].default_value = c1
        nt.links.new(vec, ch.inputs["Vector"])
        # a second, finer and rotated check gives a plaid
        rot = nt.nodes.new("ShaderNodeMapping")
        rot.inputs["Rotation"].default_value = (0.0, 0.0, 0.785)
        nt.links.new(vec, rot.inputs["Vector"])
        ch2 = nt.nodes.new("ShaderNodeTexChecker")
        ch2.inputs["Scale"].default_value = 60.0
        ch2.inputs["Color1"].default_value = (1, 1, 1, 1)
        ch2.inputs["Color2"].default_value = (0.8, 0.8, 0.8, 1)
        nt.links.new(rot.outputs["Vector"], ch2.inputs["Vector"])
        return _mix(nt, ch.outputs["Color"], ch2.outputs["Color"], 1.0, "MULTIPLY")
    # "print": blotchy two-colour print
    n = _noise(nt, vec, rng.uniform(8.0, 14.0), detail=2.0, distortion=1.5)
    return _mix(nt, c0, c1, _ramp(nt, n.outputs["Fac"], 0.48, 0.52))


def clothing_materials(seed, size):
    """Materials {"shirt", "trousers", "shoes", "skin", "hair"} with seeded colours and patterns.
    size: the mesh's rest bounding-box size (m), to make texture scales metric."""
    rng = random.Random(seed)
    mats = {}

    m = bpy.data.materials.new("kagami_shirt")
    nt, bsdf = _nodes(m)
    vec = _metric_coords(nt, size)
    h = rng.random()
    c0 = _hsv(h, rng.uniform(0.6, 0.9), rng.uniform(0.35, 0.7))
    c1 = _hsv(h + rng.uniform(0.3, 0.6), rng.uniform(0.35, 0.75), rng.uniform(0.75, 0.95))
    kind = rng.choice(["stripes", "checks", "print"])
    base = _pattern(nt, vec, kind, c0, c1, rng)
    nt.links.new(_folds(nt, vec, bsdf, base, 9.0, 0.35, rng), bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.85
    m["kagami_pattern"] = kind
    mats["shirt"] = m

    m = bpy.data.materials.new("kagami_trousers")
    nt, bsdf = _nodes(m)
    vec = _metric_coords(nt, size)
    # denim blue, navy, khaki, olive, rust (hue, saturation, value)
    tone = rng.choice([(0.6, 0.6, 0.35), (0.63, 0.7, 0.18), (0.11, 0.45, 0.45), (0.2, 0.5, 0.3), (0.03, 0.6, 0.35)])
    dark = _hsv(tone[0], tone[1], tone[2])
    light = _hsv(tone[0], tone[1] * 0.7, min(1.0, tone[2] * 1.8 + 0.1))
    twill = nt.nodes.new("ShaderNodeTexWave")
    twill.wave_type = "BANDS"
    twill.bands_direction = "DIAGONAL"
    twill.inputs["Scale"].default_value = 90.0
    nt.links.new(vec, twill.inputs["Vector"])
    wash = _noise(nt, vec, 4.0, detail=3.0)
    base = _mix(nt, dark, light, _ramp(nt, wash.outputs["Fac"], 0.3, 0.75))
    base = _mix(nt, base, _ramp(nt, twill.outputs["Fac"], 0.2, 0.8, (0.8, 0.8, 0.8, 1)), 1.0, "MULTIPLY")
    nt.links.new(_folds(nt, vec, bsdf, base, 7.0, 0.5, rng), bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.9
    mats["trousers"] = m

    m = bpy.data.materials.new("kagami_shoes")
    nt, bsdf = _nodes(m)
    vec = _metric_coords(nt, size)
    c = _hsv(rng.random(), rng.uniform(0.0, 0.4), rng.uniform(0.05, 0.25))
    n = _noise(nt, vec, 60.0)
    nt.links.new(
        _mix(nt, c, _ramp(nt, n.outputs["Fac"], 0.3, 0.7, (0.6, 0.6, 0.6, 1)), 1.0, "MULTIPLY"),
        bsdf.inputs["Base Color"],
    )
    bsdf.inputs["Roughness"].default_value = 0.5
    mats["shoes"] = m

    m = bpy.data.materials.new("kagami_skin")
    nt, bsdf = _nodes(m)
    vec = _metric_coords(nt, size)
    skin = _hsv(rng.uniform(0.04, 0.08), rng.uniform(0.3, 0.55), rng.uniform(0.45, 0.9))
    n = _noise(nt, vec, 40.0, detail=3.0)
    nt.links.new(
        _mix(nt, skin, _ramp(nt, n.outputs["Fac"], 0.3, 0.7, (0.85, 0.8, 0.8, 1)), 1.0, "MULTIPLY"),
        bsdf.inputs["Base Color"],
    )
    bsdf.inputs["Roughness"].default_value = 0.6
    mats["skin"] = m

    m = bpy.data.materials.new("kagami_hair")
    nt, bsdf = _nodes(m)
    vec = _metric_coords(nt, size)
    hair = _hsv(rng.uniform(0.05, 0.1), rng.uniform(0.4, 0.8), rng.choice([0.04, 0.1, 0.25, 0.6]))
    strands = nt.nodes.new("ShaderNodeMapping")
    strands.inputs["Scale"].default_value = (1.0, 1.0, 0.08)
    nt.links.new(vec, strands.inputs["Vector"])
    n = _noise(nt, strands.outputs["Vector"], 120.0, detail=2.0)
    nt.links.new(
        _mix(nt, hair, _ramp(nt, n.outputs["Fac"], 0.3, 0.7, (0.5, 0.5, 0.5, 1)), 1.0, "MULTIPLY"),
        bsdf.inputs["Base Color"],
    )
    bsdf.inputs["Roughness"].default_value = 0.45
    m["kagami_colour"] = hair[:3]
    mats["hair"] = m
    return mats


def plain_material(name, colour, pattern=None, scale=4.0, seed=0):
    """A set material: flat colour, or a procedural "tiles", "bricks", "noise" or "checker" pattern."""
    rng = random.Random(seed)
    m = bpy.data.materials.new(name)
    nt, bsdf = _nodes(m)
    bsdf.inputs["Roughness"].default_value = 0.8
    if pattern is None:
        bsdf.inputs["Base Color"].default_value = colour
        return m
    tc = nt.nodes.new("ShaderNodeTexCoord")
    vec = tc.outputs["Object"]
    c2 = tuple(min(1.0, c * rng.uniform(0.5, 0.8)) for c in colour[:3]) + (1.0,)
    if pattern == "bricks":
        t = nt.nodes.new("ShaderNodeTexBrick")
        t.inputs["Scale"].default_value = scale
        t.inputs["Color1"].default_value = colour
        t.inputs["Color2"].default_value = c2
        t.inputs["Mortar"].default_value = (0.75, 0.75, 0.72, 1)
        nt.links.new(vec, t.inputs["Vector"])
        colour_out = t.outputs["Color"]
    elif pattern == "checker" or pattern == "tiles":
        t = nt.nodes.new("ShaderNodeTexChecker")
        t.inputs["Scale"].default_value = scale
        t.inputs["Color1"].default_value = colour
        t.inputs["Color2"].default_value = c2
        nt.links.new(vec, t.inputs["Vector"])
        colour_out = t.outputs["Color"]
    else:
        n = _noise(nt, vec, scale, detail=6.0, distortion=0.5)
        colour_out = _mix(nt, colour, c2, n.outputs["Fac"])
    grain = _noise(nt, vec, scale * 25.0, detail=2.0)
    nt.links.new(
        _mix(nt, colour_out, _ramp(nt, grain.outputs["Fac"], 0.3, 0.7, (0.8, 0.8, 0.8, 1)), 1.0, "MULTIPLY"),
        bsdf.inputs["Base Color"],
    )
    return m


def hair_card_material(seed, size):
    """The ground-truth person's hair cards (tools/make_shot.py): the scalp hair's colour (same
    seed) in coarse wavy bands across the cards, the gaps see-through. The dressing's cards use
    hair_material()."""
    rng = random.Random(seed)
    body = clothing_materials(seed, size)  # same draws, so the cards match the painted scalp
    m = body["hair"]
    m.name = "kagami_hair_cards"
    for name in ("shirt", "trousers", "shoes", "skin"):
        bpy.data.materials.remove(body[name])
    nt = m.node_tree
    out = next(n for n in nt.nodes if n.type == "OUTPUT_MATERIAL")
    bsdf = next(n for n in nt.nodes if n.type == "BSDF_PRINCIPLED")
    uv = nt.nodes.new("ShaderNodeTexCoord")
    strands = nt.nodes.new("ShaderNodeTexWave")
    strands.wave_type = "BANDS"
    strands.bands_direction = "X"
    strands.inputs["Scale"].default_value = rng.uniform(6.0, 9.0)
    strands.inputs["Distortion"].default_value = 2.0
    strands.inputs["Detail"].default_value = 1.0
    nt.links.new(uv.outputs["UV"], strands.inputs["Vector"])
    alpha = _ramp(nt, strands.outputs["Fac"], 0.15, 0.35)
    transparent = nt.nodes.new("ShaderNodeBsdfTransparent")
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(alpha, mix.inputs["Fac"])
    nt.links.new(transparent.outputs["BSDF"], mix.inputs[1])
    nt.links.new(bsdf.outputs["BSDF"], mix.inputs[2])
    nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])
    m.blend_method = "HASHED"
    return m


def garment_material(name, colour, size, sheen=0.3):
    """A virtual garment's cloth: the artist's colour, a fine woven grain and soft tonal variation
    on the garment's undeformed coordinates (they stay on the cloth while it moves)."""
    m = bpy.data.materials.new(name)
    nt, bsdf = _nodes(m)
    bsdf.inputs["Roughness"].default_value = 0.85
    compat.principled_input(bsdf, "Sheen").default_value = sheen
    vec = _metric_coords(nt, size)
    colour = tuple(colour[:3]) + (1.0,)
    darker = tuple(c * 0.7 for c in colour[:3]) + (1.0,)
    tone = _noise(nt, vec, 3.0, detail=3.0)
    grain = _noise(nt, vec, 220.0, detail=1.0)
    base = _mix(nt, colour, darker, _ramp(nt, tone.outputs["Fac"], 0.35, 0.75))
    nt.links.new(
        _mix(nt, base, _ramp(nt, grain.outputs["Fac"], 0.3, 0.7, (0.85, 0.85, 0.85, 1)), 1.0, "MULTIPLY"),
        bsdf.inputs["Base Color"],
    )
    m.diffuse_color = colour  # the viewport's solid colour
    return m


def seeded_hair_colour(seed):
    """The hair colour `seed` picks: the same draw as the ground-truth person's hair (clothing_materials)."""
    mats = clothing_materials(seed, (1.0, 1.0, 1.0))
    colour = tuple(mats["hair"]["kagami_colour"])
    for m in mats.values():
        bpy.data.materials.remove(m)
    return colour


STRAND_WIDTH = 0.0015  # m: a clump of a few hairs, across the card
STRAND_LENGTH = 0.04  # m: how far a strand's shade runs along the card
LOCK_WIDTH = 0.012  # m: locks of lighter and darker hair
HAIR_COVER = 0.8  # share of a card that is hair (the rest lets the cards behind show through)


def _uv_noise(nt, uv, across, along, metres_per_uv, detail=2.0):
    """Noise on the cards' UVs stretched along the strands (the MakeHuman atlases run them along v),
    `across` and `along` in metres."""
    mp = nt.nodes.new("ShaderNodeMapping")
    mp.inputs["Scale"].default_value = (metres_per_uv / across, metres_per_uv / along, 1.0)
    nt.links.new(uv, mp.inputs["Vector"])
    return _noise(nt, mp.outputs["Vector"], 1.0, detail=detail, roughness=0.5)


def hair_material(colour, metres_per_uv, name="Kagami hair cards"):
    """The dressing's hair cards: fine strands along the cards in `colour` with lighter and darker
    locks, see-through between strands (the Principled BSDF's Alpha: Cycles traces through, EEVEE
    dithers, compat.alpha_cards), an anisotropic highlight across the strands and a soft sheen.
    `metres_per_uv` is core.hair.uv_metres() of the cards, so strands are as wide on every style."""
    m = bpy.data.materials.new(name)
    nt, bsdf = _nodes(m)
    uv = nt.nodes.new("ShaderNodeUVMap")
    uv.uv_map = "UVMap"
    colour = tuple(colour[:3]) + (1.0,)
    fine = _uv_noise(nt, uv.outputs["UV"], STRAND_WIDTH, STRAND_LENGTH, metres_per_uv)
    locks = _uv_noise(nt, uv.outputs["UV"], LOCK_WIDTH, 4 * STRAND_LENGTH, metres_per_uv, detail=1.0)
    gaps = _uv_noise(nt, uv.outputs["UV"], 0.6 * STRAND_WIDTH, 2 * STRAND_LENGTH, metres_per_uv, detail=1.0)
    shade = _mix(
        nt, colour, _ramp(nt, locks.outputs["Fac"], 0.3, 0.7, (0.45, 0.45, 0.45, 1), (1, 1, 1, 1)), 1.0, "MULTIPLY"
    )
    shade = _mix(
        nt, shade, _ramp(nt, fine.outputs["Fac"], 0.35, 0.65, (0.6, 0.6, 0.6, 1), (1, 1, 1, 1)), 1.0, "MULTIPLY"
    )
    nt.links.new(shade, bsdf.inputs["Base Color"])
    # The noise's Fac sits around 0.5 with a spread of about +-0.1: the ramp's window puts HAIR_COVER
    # of the card above it.
    lo = 0.5 - 0.12 * (HAIR_COVER - 0.5) / 0.5 - 0.04
    alpha = _ramp(nt, gaps.outputs["Fac"], lo, lo + 0.05)
    nt.links.new(alpha, bsdf.inputs["Alpha"])  # black to white: the colour's value is the alpha
    bsdf.inputs["Roughness"].default_value = 0.35
    compat.principled_input(bsdf, "Specular").default_value = 0.45
    bsdf.inputs["Anisotropic"].default_value = 0.8
    bsdf.inputs["Anisotropic Rotation"].default_value = 0.25  # the tangent is the cards' u: turn it along v
    tangent = nt.nodes.new("ShaderNodeTangent")
    tangent.direction_type = "UV_MAP"
    tangent.uv_map = "UVMap"
    nt.links.new(tangent.outputs["Tangent"], bsdf.inputs["Tangent"])
    compat.principled_input(bsdf, "Sheen").default_value = 0.4
    compat.alpha_cards(m)
    m.diffuse_color = colour
    m["kagami_colour"] = colour[:3]
    return m
