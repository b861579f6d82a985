# The shot's body as the artist fitted it: reads bone lengths/offsets and per-bone radii back into
# a contract body, and edits a link's length keeping the attached children on its tip.
import json

import numpy as np
from mathutils import Vector

from ..core import body_fit, pose_math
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


def apply_body(context, rig, body):
    """Give the rig's bones the rest dimensions of `body` (a body_from_rig with changed lengths,
    offsets or widths): every bone's head on its joint and its tail on joint + tip, directions and
    rolls kept where the tip's direction is. The root bone stays where it is, so the keyed root
    locations (relative to its rest head) keep their meaning; the action is not touched."""
    import bpy

    missing = [link["name"] for link in body["links"] if link["name"] not in rig.data.bones]
    if missing:
        raise ValueError(f"{rig.name}: the bone of link {missing[0]!r} was deleted")
    root_head = tuple(rig.data.bones[body["links"][0]["name"]].head_local)
    _, joints, _ = pose_math.world_frames(body, pose_math.identity_pose(body, root_position=root_head))
    previous_mode = rig.mode
    previous_active = context.view_layer.objects.active
    context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        edit_bones = rig.data.edit_bones
        for i, link in enumerate(body["links"]):
            eb = edit_bones[link["name"]]
            tip = np.asarray(link["tip"], dtype=float)
            if np.linalg.norm(tip) < rig_module.MIN_BONE_LENGTH:
                tip = np.array([0.0, 0.0, rig_module.MIN_BONE_LENGTH])
            roll = eb.roll
            eb.head = Vector(joints[i].tolist())
            eb.tail = Vector((joints[i] + tip).tolist())
            eb.roll = roll
    finally:
        bpy.ops.object.mode_set(mode=previous_mode if previous_mode != "EDIT" else "OBJECT")
        context.view_layer.objects.active = previous_active


def set_link_length(context, rig, bone_name, length):
    """Give a link a new length along its direction; children whose joint sits on its tip move
    with the tip (with their whole subtree), as a longer thigh moves the knee down."""
    if length <= 0:
        raise ValueError("the length must be positive")
    apply_body(context, rig, body_fit.with_link_length(body_from_rig(rig), bone_name, length))


def set_width(context, rig, which, value):
    """Set the shoulders' or hips' width (body_fit.WIDTHS) between the pair's joints."""
    apply_body(context, rig, body_fit.with_width(body_from_rig(rig), which, value))


def bone_length(rig, bone_name):
    bone = rig.data.bones[bone_name]
    return (Vector(bone.tail_local) - Vector(bone.head_local)).length
