# The solver's body model drawn over the footage: one wireframe cylinder mesh per link, parented to
# its bone so it follows the animation; lengths are the bones', radii the bones' Kagami radii.
import math

import bpy
from mathutils import Matrix, Vector

from . import rig as rig_module

SEGMENTS = 12
COLLECTION_SUFFIX = " Overlay"


def _collection(context, rig):
    name = rig.name + COLLECTION_SUFFIX
    coll = bpy.data.collections.get(name)
    if coll is None:
        coll = bpy.data.collections.new(name)
        context.scene.collection.children.link(coll)
    coll.hide_render = True
    return coll


def overlay_objects(rig):
    return [o for o in bpy.data.objects if o.get("kagami_overlay_of") == rig.name]


def _cylinder_mesh(mesh, length, r0, r1):
    """A cylinder along the bone's +Y (head at the origin, tip at y = length), bone space."""
    verts = []
    for y, r in ((0.0, r0), (length, r1)):
        for k in range(SEGMENTS):
            a = 2 * math.pi * k / SEGMENTS
            verts.append((r * math.cos(a), y, r * math.sin(a)))
    edges = [(k, (k + 1) % SEGMENTS) for k in range(SEGMENTS)]
    edges += [(SEGMENTS + k, SEGMENTS + (k + 1) % SEGMENTS) for k in range(SEGMENTS)]
    edges += [(k, SEGMENTS + k) for k in range(0, SEGMENTS, 3)]
    mesh.clear_geometry()
    mesh.from_pydata(verts, edges, [])
    mesh.update()


def build(context, rig):
    """Create or refresh the cylinders of every link of the rig."""
    body = rig_module.body_of(rig)
    coll = _collection(context, rig)
    existing = {o.get("kagami_link"): o for o in overlay_objects(rig)}
    for link in body["links"]:
        bone = rig.data.bones.get(link["name"])
        if bone is None:
            continue
        obj = existing.pop(link["name"], None)
        if obj is None:
            mesh = bpy.data.meshes.new(f"{rig.name}.{link['name']}.cylinder")
            obj = bpy.data.objects.new(mesh.name, mesh)
            coll.objects.link(obj)
            obj["kagami_overlay_of"] = rig.name
            obj["kagami_link"] = link["name"]
            obj.display_type = "WIRE"
            obj.show_in_front = True
            obj.hide_render = True
            obj.hide_select = True
            obj.color = (0.1, 1.0, 0.4, 1.0)
        update_link(rig, obj, link)
    for stale in existing.values():
        _remove_object(stale)


def update_link(rig, obj, link=None):
    """Reshape one cylinder from its bone (length, radii) and re-seat it on the bone; `link` is the
    body's link of that bone (looked up in the rig's body when not given)."""
    bone = rig.data.bones[obj["kagami_link"]]
    head = Vector(bone.head_local)
    tip = Vector(bone.tail_local) - head
    if link is None:
        link = next(l for l in rig_module.body_of(rig)["links"] if l["name"] == bone.name)
    if Vector(link["tip"]).length < rig_module.MIN_BONE_LENGTH:
        length = Vector(link["tip"]).length  # a near-zero link is drawn as a disc, as the solver sees it
    else:
        length = tip.length
    _cylinder_mesh(obj.data, length, bone.kagami_radius, bone.kagami_radius_tip)
    obj.parent = rig
    obj.parent_type = "BONE"
    obj.parent_bone = bone.name
    # Bone parenting places the child at the bone's tail: undo that so the mesh sits in bone space
    # with its origin on the joint.
    obj.matrix_parent_inverse = Matrix.Translation((0.0, -bone.length, 0.0))
    obj.matrix_basis = Matrix.Identity(4)


def update_for_bone(rig, bone_name):
    for obj in overlay_objects(rig):
        if obj.get("kagami_link") == bone_name:
            update_link(rig, obj)


def _remove_object(obj):
    """Remove a cylinder object and its mesh (unless something else uses the mesh)."""
    mesh = obj.data
    bpy.data.objects.remove(obj)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)


def remove(rig):
    for obj in overlay_objects(rig):
        _remove_object(obj)
    coll = bpy.data.collections.get(rig.name + COLLECTION_SUFFIX)
    if coll is not None and not coll.objects:
        bpy.data.collections.remove(coll)
