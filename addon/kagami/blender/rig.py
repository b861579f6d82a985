# Body rig: an armature with a bone per contract link, and the conversion between contract poses
# and pose bones (R_local = B·R_basis·Bᵀ with B the bone's rest rotation in armature space).
import json

import bpy
import numpy as np
from mathutils import Quaternion, Vector

from ..core import pose_math

MIN_BONE_LENGTH = 0.02  # a link with a (near) zero tip still needs a bone with a direction


def body_of(rig):
    """The contract body stored on a rig by create_rig."""
    text = rig.get("kagami_body")
    if not text:
        raise ValueError(f"{rig.name} is not a Kagami body rig (no 'kagami_body' property)")
    return json.loads(text)


def rest_joints(body):
    """Rest-pose joint positions [n,3] with the root at rest_root_position(body)."""
    _, joints, _ = pose_math.world_frames(body, pose_math.identity_pose(body))
    return joints


def create_rig(body, name="KagamiBody", collection=None):
    """Armature object with a bone per link named as the link: rest head = joint, tail = joint + tip
    (a short +Z tail when the tip is zero), the root's head at rest_root_position(body).
    Bones are not connected (offsets need not meet the parent's tip). Every pose bone starts in
    QUATERNION mode. The object sits at the world origin; obj["kagami_body"] holds the body JSON."""
    parents = pose_math.parent_indices(body)
    joints = rest_joints(body)
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    (collection or bpy.context.scene.collection).objects.link(obj)
    obj["kagami_body"] = json.dumps(body)
    view_layer = bpy.context.view_layer
    previous_active = view_layer.objects.active
    if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    edit_bones = []
    for i, link in enumerate(body["links"]):
        eb = arm.edit_bones.new(link["name"])
        head = joints[i]
        tip = np.asarray(link["tip"], dtype=float)
        if np.linalg.norm(tip) < MIN_BONE_LENGTH:
            tip = np.array([0.0, 0.0, MIN_BONE_LENGTH])
        eb.head = Vector(head.tolist())
        eb.tail = Vector((head + tip).tolist())
        eb.roll = 0.0
        eb.use_connect = False
        if parents[i] >= 0:
            eb.parent = edit_bones[parents[i]]
        edit_bones.append(eb)
    bpy.ops.object.mode_set(mode="OBJECT")
    for pb in obj.pose.bones:
        pb.rotation_mode = "QUATERNION"
    view_layer.objects.active = previous_active if previous_active is not None else obj
    return obj


def _rig_transform(rig):
    """Rotation (3x3) and translation of the rig object, scale removed."""
    m = np.array(rig.matrix_world)
    scale = np.linalg.norm(m[:3, :3], axis=0)
    if np.any(np.abs(scale - 1.0) > 1e-4):
        raise ValueError(
            f"{rig.name}: a scaled rig ({scale.round(4).tolist()}) would change the body's lengths; "
            "apply the scale first"
        )
    return m[:3, :3], m[:3, 3]


def _bone_rest(rig, name):
    bone = rig.data.bones[name]
    m = np.array(bone.matrix_local)
    return m[:3, :3], m[:3, 3]


def _set_basis_rotation(pb, r_basis):
    q = Quaternion(pose_math.matrix_to_quat(r_basis).tolist())
    mode = pb.rotation_mode
    if mode == "QUATERNION":
        if q.dot(pb.rotation_quaternion) < 0:  # keep the hemisphere: F-curves stay continuous
            q.negate()
        pb.rotation_quaternion = q
    elif mode == "AXIS_ANGLE":
        axis, angle = q.to_axis_angle()
        pb.rotation_axis_angle = (angle, axis.x, axis.y, axis.z)
    else:
        pb.rotation_euler = q.to_euler(mode, pb.rotation_euler)


def set_pose(rig, pose):
    """Contract pose -> pose bones (rotation in each bone's own rotation mode; the root's location).
    Links missing from pose["rotations"] get the identity. Inserting keyframes is the caller's."""
    body = body_of(rig)
    parents = pose_math.parent_indices(body)
    rig_rot, rig_loc = _rig_transform(rig)
    rotations = pose.get("rotations", {})
    for i, link in enumerate(body["links"]):
        name = link["name"]
        pb = rig.pose.bones.get(name)
        if pb is None:
            raise ValueError(f"{rig.name}: no bone for link {name!r}")
        b, head = _bone_rest(rig, name)
        if parents[i] < 0:
            r_world = rig_rot.T @ pose_math.quat_to_matrix(pose["root_rotation"])
            p_arm = rig_rot.T @ (np.asarray(pose["root_position"], dtype=float) - rig_loc)
            pb.location = Vector((b.T @ (p_arm - head)).tolist())
            _set_basis_rotation(pb, b.T @ r_world @ b)
        else:
            q = rotations.get(name)
            r_local = np.eye(3) if q is None else pose_math.quat_to_matrix(q)
            pb.location = (0.0, 0.0, 0.0)
            _set_basis_rotation(pb, b.T @ r_local @ b)
        pb.scale = (1.0, 1.0, 1.0)


def get_pose(rig):
    """Pose bones (any rotation mode) -> contract pose, composed with the rig object's transform."""
    body = body_of(rig)
    parents = pose_math.parent_indices(body)
    rig_rot, rig_loc = _rig_transform(rig)
    pose = {"rotations": {}}
    for i, link in enumerate(body["links"]):
        name = link["name"]
        pb = rig.pose.bones[name]
        b, head = _bone_rest(rig, name)
        basis = np.array(pb.matrix_basis)
        r_basis = basis[:3, :3] / np.linalg.norm(basis[:3, :3], axis=0)
        r = b @ r_basis @ b.T
        if parents[i] < 0:
            pose["root_position"] = (rig_rot @ (head + b @ basis[:3, 3]) + rig_loc).tolist()
            pose["root_rotation"] = pose_math.matrix_to_quat(rig_rot @ r).tolist()
        else:
            pose["rotations"][name] = pose_math.matrix_to_quat(r).tolist()
    return pose


def posed_joints(rig, depsgraph=None):
    """World joints and tips of the evaluated rig, read from Blender's posed bones (not from the
    contract FK): {"joints": {name: xyz}, "tips": {name: xyz}}. Call after a depsgraph update."""
    body = body_of(rig)
    m = np.array(rig.matrix_world)
    out = {"joints": {}, "tips": {}}
    for link in body["links"]:
        name = link["name"]
        pb = rig.pose.bones[name]
        b, _ = _bone_rest(rig, name)
        pm = np.array(pb.matrix)  # armature space, evaluated
        r_world = pm[:3, :3] @ b.T
        head = pm[:3, 3]
        tip = head + r_world @ np.asarray(link["tip"], dtype=float)
        out["joints"][name] = (m[:3, :3] @ head + m[:3, 3]).tolist()
        out["tips"][name] = (m[:3, :3] @ tip + m[:3, 3]).tolist()
    return out
