# The shot's body as the artist fitted it: reads bone lengths/offsets and per-bone radii back into
# a contract body, and edits a link's length keeping the attached children on its tip.
import json

import numpy as np
from mathutils import Vector

from . import rig as rig_module

TOLERANCE = 1e-4  # bone coordinates are float32: closer than this to the stored body = unchanged


def is_kagami_rig(obj):
    return obj is not None and obj.type == "ARMATURE" and bool(obj.get("kagami_body"))


def link_radii(link):
    if "radii" in link:
        return float(link["radii"][0]), float(link["radii"][1])
    r = float(link.get("radius", 0.05))
    return r, r


def init_bone_radii(rig, body=None):
    """Copy the body's radii onto the bones' Kagami radius properties (what the panel edits)."""
    body = body or rig_module.body_of(rig)
    for link in body["links"]:
        bone = rig.data.bones.get(link["name"])
        if bone is not None:
            bone.kagami_radius, bone.kagami_radius_tip = link_radii(link)


def body_from_rig(rig):
    """The contract body with the rig's current rest dimensions and the bones' radii.

    Fields the artist did not change (within float32 noise) keep the stored body's exact values,
    so an untouched rig gives back the very body it was made from."""
    body = json.loads(json.dumps(rig_module.body_of(rig)))
    bones = rig.data.bones
    heads = {}
    for link in body["links"]:
        bone = bones.get(link["name"])
        if bone is None:
            raise ValueError(f"{rig.name}: the bone of link {link['name']!r} was deleted")
        heads[link["name"]] = np.array(bone.head_local)
    for link in body["links"]:
        bone = bones[link["name"]]
        head = heads[link["name"]]
        if link.get("parent") is not None:
            offset = head - heads[link["parent"]]
            if np.max(np.abs(offset - np.asarray(link["offset"], dtype=float))) > TOLERANCE:
                link["offset"] = [round(float(v), 6) for v in offset]
        stored_tip = np.asarray(link["tip"], dtype=float)
        bone_tip = np.array(bone.tail_local) - head
        expected = stored_tip
        if np.linalg.norm(stored_tip) < rig_module.MIN_BONE_LENGTH:
            expected = np.array([0.0, 0.0, rig_module.MIN_BONE_LENGTH])
        if np.max(np.abs(bone_tip - expected)) > TOLERANCE:
            link["tip"] = [round(float(v), 6) for v in bone_tip]
        r0, r1 = link_radii(link)
        b0, b1 = float(bone.kagami_radius), float(bone.kagami_radius_tip)
        if abs(b0 - r0) > TOLERANCE or abs(b1 - r1) > TOLERANCE:
            link.pop("radius", None)
            link["radii"] = [round(b0, 6), round(b1, 6)]
    return body


def store_body(rig, body):
    rig["kagami_body"] = json.dumps(body)


def set_link_length(context, rig, bone_name, length):
    """Give a link a new length along its direction; children whose joint sits on its tip move
    with the tip (with their whole subtree), as a longer thigh moves the knee down."""
    if length <= 0:
        raise ValueError("the length must be positive")
    previous_mode = rig.mode
    previous_active = context.view_layer.objects.active
    context.view_layer.objects.active = rig
    import bpy

    bpy.ops.object.mode_set(mode="EDIT")
    try:
        edit_bones = rig.data.edit_bones
        eb = edit_bones[bone_name]
        old_tail = eb.tail.copy()
        direction = (eb.tail - eb.head).normalized()
        eb.tail = eb.head + direction * length
        delta = eb.tail - old_tail
        for child in eb.children:
            if (child.head - old_tail).length < 1e-3:
                for moved in [child] + list(child.children_recursive):
                    moved.head += delta
                    moved.tail += delta
    finally:
        bpy.ops.object.mode_set(mode=previous_mode if previous_mode != "EDIT" else "OBJECT")
        context.view_layer.objects.active = previous_active


def bone_length(rig, bone_name):
    bone = rig.data.bones[bone_name]
    return (Vector(bone.tail_local) - Vector(bone.head_local)).length
