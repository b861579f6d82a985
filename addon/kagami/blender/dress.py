# Dressing the solved body (METHOD.md §5.1-5.2): the smooth MakeHuman body reshaped to the rig's
# links and skinned to it (a holdout: it shows the footage and hides what is behind it), a garment
# and hair cards on it, both Blender cloth pinned where they touch the skin, colliding with it.
# Everything lives in one collection per rig, so dressing again or undressing never touches the
# rig, its actions or anything else in the scene.
import os

import bpy
import numpy as np

from ..core import dress as dress_core
from ..core import hair as hair_core
from ..core import makehuman, retarget
from . import compat, materials
from . import rig as rig_glue
from .mesh import skinned_mesh, weighted_group

PIN_GROUP = "kagami_pin"
UNDERSHIRT = (0.8, 0.8, 0.76)
UNDER_INSET = 0.006  # m: the covered skin moves this far inwards
ROLE = "kagami_dress_role"  # "skin", "collision", "garment" or "hair" on each object the dressing made


def collection_name(rig, pending=False):
    return f"Kagami Dressing ({rig.name}){' (simulating)' if pending else ''}"


def dressing_objects(rig, pending=False):
    """The dressing's objects of this rig by role ({} when it is not dressed)."""
    coll = bpy.data.collections.get(collection_name(rig, pending))
    if coll is None:
        return {}
    return {obj[ROLE]: obj for obj in coll.objects if ROLE in obj}


def undress(rig, pending=False):
    """Remove the rig's dressing (its collection, objects, meshes and their caches)."""
    coll = bpy.data.collections.get(collection_name(rig, pending))
    if coll is None:
        return False
    remove_collection(coll)
    return True


def remove_collection(coll):
    """Remove a dressing's collection with its objects, and their meshes and materials where
    nothing else uses them."""
    used = set()
    for obj in list(coll.objects):
        mesh = obj.data
        if mesh is not None:
            used.update(m for m in mesh.materials if m is not None)
        bpy.data.objects.remove(obj, do_unlink=True)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)
    for mat in used:
        if mat.users == 0:
            bpy.data.materials.remove(mat)
    bpy.data.collections.remove(coll)


def holdout_material():
    mat = bpy.data.materials.get("Kagami Skin (footage)")
    if mat is None:
        mat = bpy.data.materials.new("Kagami Skin (footage)")
        nt = compat.use_nodes(mat)
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        hold = nt.nodes.new("ShaderNodeHoldout")
        nt.links.new(hold.outputs[0], out.inputs["Surface"])
        mat.diffuse_color = (0.9, 0.75, 0.65, 0.35)  # how the viewport shows it
    return mat


def _cloth(obj, frame_start, frame_end, hair=False):
    mod = obj.modifiers.new("Cloth", "CLOTH")
    s = mod.settings
    s.quality = 4  # simulation steps per frame: 6 costs 1.6x the time for the same look
    s.mass = 0.15 if hair else 0.3
    s.air_damping = 2.0 if hair else 1.0
    s.tension_stiffness = s.compression_stiffness = 40.0 if hair else 15.0
    s.shear_stiffness = 20.0 if hair else 5.0
    s.bending_stiffness = 5.0 if hair else 0.5
    s.vertex_group_mass = PIN_GROUP
    s.pin_stiffness = 1.0
    c = mod.collision_settings
    c.use_collision = True
    c.distance_min = 0.006
    c.use_self_collision = False  # doubles the time; the hem over the waist is pinned instead
    cache = mod.point_cache
    cache.frame_start = frame_start
    cache.frame_end = frame_end
    return mod


def dress(
    context,
    rig,
    garment="suit",
    hair="short02",
    seed=0,
    assets=None,
    simulate=True,
    top_colour=dress_core.DEFAULT_TOP,
    bottom_colour=dress_core.DEFAULT_BOTTOM,
    hair_colour=None,
):
    """Dress `rig` (a Kagami body rig with the 17 default links): returns {role: object}.
    `garment` is a key of core.dress.GARMENTS or None, `hair` a key of HAIRS or None; the hair is
    `hair_colour` (R,G,B) or, when None, the colour `seed` picks. The cloth
    caches span the scene's frame range; they fill as frames are stepped in order (bake()).
    The new dressing is *pending* (its own collection) until commit() replaces the rig's earlier
    dressing with it, so a cancelled simulation leaves that one as it was (discard())."""
    body = rig_glue.body_of(rig)
    dress_core.check_body(body)
    if garment is not None and garment not in dress_core.GARMENTS:
        raise dress_core.DressError(f"unknown garment {garment!r} (one of {', '.join(dress_core.GARMENTS)})")
    if hair is not None and hair not in dress_core.HAIRS:
        raise dress_core.DressError(f"unknown hairstyle {hair!r} (one of {', '.join(dress_core.HAIRS)})")
    asset_dir = assets or makehuman.default_asset_dir()
    mh = makehuman.load_makehuman(asset_dir, leg_length=retarget.body_leg_length(body))
    maps = dress_core.link_maps(mh.body, body)
    pieces = []
    if garment is not None:
        g = makehuman.load_garment(os.path.join(asset_dir, "clothes", dress_core.GARMENTS[garment][0] + ".mhclo"), mh)
        pieces.append(("garment", g))
    if hair is not None:
        pieces.append(("hair", makehuman.load_garment(os.path.join(asset_dir, "hair", hair + ".mhclo"), mh)))

    undress(rig, pending=True)
    try:
        if hair_colour is None:
            hair_colour = materials.seeded_hair_colour(seed)
        return _build(context, rig, mh, maps, pieces, hair_colour, simulate, top_colour, bottom_colour)
    except BaseException:
        undress(rig, pending=True)  # never half a dressing
        raise


def _under_garment(skin, skin_vertices, mh, garment, vertices, lower, bottom_colour):
    """The skin a garment is made to cover (MakeHuman's delete_verts) is not a holdout: through
    an open jacket's front the footage's own shirt would show, so there it wears an undershirt,
    and under the lower piece the lower piece's colour (where a bent knee pokes through the
    trousers). It also sits a little inside, so it pokes through less. `vertices` are the garment's
    reshaped ones, `lower` its lower_piece() per face."""
    under = np.array(mh.faces_touching(garment.deleted))
    centres = np.array([skin_vertices[face].mean(axis=0) for face in mh.faces])
    piece = dress_core.vertex_pieces(len(vertices), garment.faces, lower)
    index = np.zeros(len(mh.faces), dtype=int)
    if under.any():
        _, nearest = dress_core.nearest_distance(centres[under], vertices, index=True)
        index[under] = 1 + piece[nearest]
    skin.data.materials.append(materials.garment_material("Kagami undershirt", UNDERSHIRT, (1.0, 1.0, 1.0)))
    skin.data.materials.append(
        materials.garment_material("Kagami under the lower piece", bottom_colour, (1.0, 1.0, 1.0))
    )
    skin.data.polygons.foreach_set("material_index", index.tolist())
    covered = np.zeros(len(skin_vertices), dtype=bool)
    for face, u in zip(mh.faces, under):
        if u:
            covered[face] = True
    normals = np.empty(3 * len(skin.data.vertices))
    skin.data.vertices.foreach_get("normal", normals)
    moved = skin_vertices - UNDER_INSET * covered[:, None] * normals.reshape(-1, 3)
    skin.data.vertices.foreach_set("co", moved.ravel())
    skin.data.update()


def _collision_proxy(skin, rig, coll, ratio=0.25):
    """What the cloth collides with: a copy of the skin decimated once at rest to a quarter of its
    faces (its vertex groups carried along), deformed by the rig, never rendered. Collision
    against the whole 13k-vertex skin took half of the simulation's time."""
    proxy = bpy.data.objects.new(skin.name + " collision", skin.data.copy())
    proxy.data.name = proxy.name
    coll.objects.link(proxy)
    for vg in skin.vertex_groups:
        proxy.vertex_groups.new(name=vg.name)
    dec = proxy.modifiers.new("Decimate", "DECIMATE")
    dec.ratio = ratio
    deps = bpy.context.evaluated_depsgraph_get()
    low = bpy.data.meshes.new_from_object(proxy.evaluated_get(deps), preserve_all_data_layers=True, depsgraph=deps)
    proxy.modifiers.remove(dec)
    full = proxy.data
    proxy.data = low
    low.name = proxy.name
    bpy.data.meshes.remove(full)
    proxy.parent = rig
    arm = proxy.modifiers.new("Armature", "ARMATURE")
    arm.object = rig
    proxy.modifiers.new("Collision", "COLLISION")
    proxy.collision.thickness_outer = 0.004
    proxy.collision.cloth_friction = 5.0
    proxy.collision.damping = 0.5
    proxy.hide_render = True
    proxy.display_type = "BOUNDS"  # hidden objects do not collide: it stays, as a box
    proxy.hide_select = True
    proxy[ROLE] = "collision"
    return proxy


def _build(context, rig, mh, maps, pieces, hair_colour, simulate, top_colour, bottom_colour):
    scene = context.scene
    coll = bpy.data.collections.new(collection_name(rig, pending=True))
    scene.collection.children.link(coll)
    skin_vertices = dress_core.reshape(mh.vertices, mh.weights, maps)
    skin = skinned_mesh("KagamiSkin", skin_vertices, mh.faces, mh.face_uvs, mh.weights, rig, coll, subdivide=False)
    skin[ROLE] = "skin"
    skin.data.materials.append(holdout_material())
    shaped = {role: dress_core.reshape(piece.vertices, piece.weights, maps) for role, piece in pieces}
    lower = {role: dress_core.lower_piece(shaped[role], piece.faces) for role, piece in pieces if role == "garment"}
    for role, piece in pieces:
        if role == "garment":
            _under_garment(skin, skin_vertices, mh, piece, shaped[role], lower[role], bottom_colour)
    made = {"skin": skin, "collision": _collision_proxy(skin, rig, coll)}
    head = retarget.LINKS_17.index("head")
    for role, piece in pieces:
        v = shaped[role]
        obj = skinned_mesh(
            f"Kagami{role.title()} {piece.name}",
            v,
            piece.faces,
            piece.face_uvs,
            piece.weights,
            rig,
            coll,
            subdivide=False,
        )
        obj[ROLE] = role
        size = tuple(float(x) for x in (v.max(0) - v.min(0)))
        if role == "hair":
            scalp = skin_vertices[mh.weights[:, head] > 0.5]
            pins = dress_core.pin_weights(v, scalp, dress_core.HAIR_PIN_NEAR, dress_core.HAIR_PIN_FAR)
            metres_per_uv = hair_core.uv_metres(v, piece.faces, piece.face_uvs)
            obj.data.materials.append(materials.hair_material(hair_colour, metres_per_uv))
        else:
            pins = dress_core.pin_weights(v, skin_vertices)
            obj.data.materials.append(materials.garment_material(f"Kagami {piece.name} top", top_colour, size))
            obj.data.materials.append(materials.garment_material(f"Kagami {piece.name} bottom", bottom_colour, size))
            obj.data.polygons.foreach_set("material_index", lower[role])
            # Where the upper piece's hem hangs over the lower piece's waist both follow the body:
            # the cloth does not collide with itself (that doubles the time), so a free hem would
            # sink through the waistband.
            pins = np.maximum(pins, dress_core.hem_overlap(v, piece.faces, lower[role]))
        weighted_group(obj, PIN_GROUP, pins, decimals=2)
        obj["kagami_pinned_share"] = float(np.mean(pins > 0.99))
        if simulate and np.any(pins < 0.99):
            _cloth(obj, scene.frame_start, scene.frame_end, hair=(role == "hair"))
        made[role] = obj
    labels = {stem: label for stem, label in dress_core.GARMENTS.values()}
    labels.update({stem: f"{label} hair" for stem, label in dress_core.HAIRS.items()})
    coll["kagami_dressing"] = {role: labels.get(piece.name, piece.name) for role, piece in pieces}
    return made


def motion_signature(rig, scene):
    """What the cloth was simulated on: the rig's action (every key, exactly) and the frames."""
    import hashlib

    from . import fcurves

    action = rig.animation_data.action if rig.animation_data else None
    keys = repr(fcurves.snapshot(action)) if action is not None else ""
    return {
        "action": action.name if action else "",
        "frames": f"{scene.frame_start}-{scene.frame_end}",
        "keys": hashlib.sha1(keys.encode()).hexdigest(),
    }


def stale(rig, scene):
    """Why the rig's dressing no longer matches its motion ("" when it does or it is not dressed)."""
    coll = bpy.data.collections.get(collection_name(rig))
    if coll is None or "kagami_motion" not in coll:
        return ""
    then, now = coll["kagami_motion"].to_dict(), motion_signature(rig, scene)
    if then["action"] != now["action"]:
        return f"The rig plays '{now['action']}', the cloth was simulated on '{then['action']}': Dress again"
    if then["frames"] != now["frames"]:
        return f"The cloth covers frames {then['frames']}, the scene {now['frames']}: Dress again"
    if then["keys"] != now["keys"]:
        return "The motion changed since dressing: Dress again"
    return ""


def commit(rig, scene=None):
    """The pending dressing becomes the rig's dressing (the earlier one is removed)."""
    coll = bpy.data.collections.get(collection_name(rig, pending=True))
    if coll is None:
        raise dress_core.DressError(f"'{rig.name}' has no new dressing to keep")
    undress(rig)
    coll.name = collection_name(rig)
    coll["kagami_motion"] = motion_signature(rig, scene or bpy.context.scene)
    return dressing_objects(rig)


def discard(rig):
    """Drop the pending dressing (a cancelled one); the rig's earlier dressing stays."""
    return undress(rig, pending=True)


def cloth_modifiers(rig, pending=False):
    return [(obj, m) for obj in dressing_objects(rig, pending).values() for m in obj.modifiers if m.type == "CLOTH"]


class Simulation:
    """Steps the pending dressing's cloth through the scene's range one frame per step() (what
    fills a cache), so a modal operator can show progress and stop on Esc; finish() marks the
    caches baked, stop() frees them. The scene's current frame comes back either way."""

    def __init__(self, context, rig):
        self.context = context
        scene = context.scene
        self.keep = scene.frame_current
        self.frames = list(range(scene.frame_start, scene.frame_end + 1))  # the caches' range (_cloth)
        self.done = 0
        self.mods = cloth_modifiers(rig, pending=True)

    @property
    def fraction(self):
        return self.done / len(self.frames) if self.mods else 1.0

    def step(self):
        """Simulate the next frame; False once every frame is done."""
        if not self.mods or self.done >= len(self.frames):
            return False
        self.context.scene.frame_set(self.frames[self.done])
        self.done += 1
        return self.done < len(self.frames)

    def finish(self):
        for obj, m in self.mods:
            with self.context.temp_override(scene=self.context.scene, active_object=obj, point_cache=m.point_cache):
                bpy.ops.ptcache.bake_from_cache()
        self.context.scene.frame_set(self.keep)

    def stop(self):
        self._free()
        self.context.scene.frame_set(self.keep)

    def _free(self):
        for obj, m in self.mods:
            if m.point_cache.is_baked:
                with self.context.temp_override(scene=self.context.scene, active_object=obj, point_cache=m.point_cache):
                    bpy.ops.ptcache.free_bake()


def bake(context, rig, progress=None, cancelled=None):
    """Simulate the pending dressing over the scene's range and keep it (commit()).
    `progress(fraction)` after every frame; `cancelled()` true stops: the pending dressing is
    dropped, the earlier one kept, and False returned."""
    sim = Simulation(context, rig)
    try:
        while sim.step():
            if progress is not None:
                progress(sim.fraction)
            if cancelled is not None and cancelled():
                sim.stop()
                discard(rig)
                return False
        sim.finish()
    except BaseException:
        sim.stop()
        discard(rig)
        raise
    if progress is not None:
        progress(1.0)
    commit(rig)
    return True
