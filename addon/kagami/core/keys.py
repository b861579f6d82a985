# Reads the artist's keyed poses (any rotation mode) into contract poses; bpy-free: the Blender
# layer passes F-curve samples and rest matrices in as plain numbers.
import re

import numpy as np

from .pose_math import matrix_to_quat, quat_conj, quat_from_axis_angle, quat_mul, quat_normalize
from .rotations import q_from_blender_euler

_BONE_PATH = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]\.(\w+)$')
TRANSFORM_CHANNELS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle")


def parse_bone_path(data_path):
    """('bone', 'channel') for 'pose.bones["bone"].channel', else None."""
    m = _BONE_PATH.match(data_path)
    if not m:
        return None
    return m.group(1).replace('\\"', '"').replace("\\\\", "\\"), m.group(2)


def keyed_frames(fcurve_keys, bone_names, frame_range=None):
    """Sorted integer frames holding a key on a transform channel of one of `bone_names`.

    fcurve_keys: iterable of (data_path, [key frame, ...]). A key off an integer frame is rounded:
    the shot's keyframes are footage frames.
    """
    bones = set(bone_names)
    frames = set()
    for data_path, key_frames in fcurve_keys:
        parsed = parse_bone_path(data_path)
        if not parsed or parsed[0] not in bones or parsed[1] not in TRANSFORM_CHANNELS:
            continue
        for f in key_frames:
            frame = int(round(f))
            if frame_range is None or frame_range[0] <= frame <= frame_range[1]:
                frames.add(frame)
    return sorted(frames)


def basis_quaternion(rotation_mode, quaternion=None, euler=None, axis_angle=None):
    """The pose bone's basis rotation as a unit quaternion, whatever its rotation mode."""
    if rotation_mode == "QUATERNION":
        return quat_normalize(quaternion)
    if rotation_mode == "AXIS_ANGLE":
        angle, x, y, z = axis_angle
        return quat_from_axis_angle((x, y, z), angle)
    if rotation_mode in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"):
        return q_from_blender_euler(euler, rotation_mode)
    raise ValueError(f"unknown rotation mode {rotation_mode!r}")


def contract_pose(rest, root, basis, object_matrix=None):
    """Contract pose from pose-bone basis transforms.

    rest: {bone: (B 3x3 rest rotation in armature space, head_rest [3])} for every Kagami bone;
    root: the root bone's name; basis: {bone: (basis quaternion, basis location)};
    object_matrix: the rig object's 4x4 world matrix (rigid), identity when None.
    R_local = B R_basis B^T; root_position = head_rest + B location (then the object transform).
    """
    obj = np.eye(4) if object_matrix is None else np.asarray(object_matrix, dtype=float)
    obj_q = matrix_to_quat(obj[:3, :3])
    rotations = {}
    root_rotation = None
    root_position = None
    for name, (b_matrix, head) in rest.items():
        b = matrix_to_quat(b_matrix)
        q_basis, location = basis[name]
        q_local = quat_normalize(quat_mul(quat_mul(b, q_basis), quat_conj(b)))
        if q_local[0] < 0:
            q_local = -q_local
        if name == root:
            root_rotation = quat_normalize(quat_mul(obj_q, q_local))
            p = np.asarray(head, dtype=float) + np.asarray(b_matrix, dtype=float) @ np.asarray(location)
            root_position = obj[:3, :3] @ p + obj[:3, 3]
        else:
            rotations[name] = q_local
    if root_rotation is None:
        raise ValueError(f"the root bone {root!r} is not in the rig")
    return {
        "root_position": [float(v) for v in root_position],
        "root_rotation": [float(v) for v in root_rotation],
        "rotations": {n: [float(v) for v in q] for n, q in rotations.items()},
    }


def out_of_frame(shot, margin=0.0):
    """The shot's keys at which a joint or a link's far end falls outside the image (or behind the
    camera): [(frame, [link, ...])], the links in body order. The footage cannot show those parts
    at that key, so the solve there rests on the key alone."""
    from . import pose_math

    body, camera = shot["body"], shot["camera"]
    names = pose_math.link_names(body)
    w, h = camera["width"], camera["height"]
    out = []
    for key in shot["keyframes"]:
        _, joints, tips = pose_math.world_frames(body, key)
        uv, z = pose_math.project(camera, np.vstack([joints, tips]))
        with np.errstate(invalid="ignore"):
            inside = (
                (z > 1e-6)
                & (uv[:, 0] >= -0.5 - margin)
                & (uv[:, 0] <= w - 0.5 + margin)
                & (uv[:, 1] >= -0.5 - margin)
                & (uv[:, 1] <= h - 0.5 + margin)
            )
        n = len(names)
        outside = [names[i] for i in range(n) if not (inside[i] and inside[n + i])]
        if outside:
            out.append((int(key["frame"]), outside))
    return out


def out_of_frame_notes(shot, most=3):
    """One line per key with parts outside the image (the first `most`, then a count)."""
    found = out_of_frame(shot)
    notes = []
    for frame, links in found[:most]:
        shown = ", ".join(links[:4]) + (f" and {len(links) - 4} more" if len(links) > 4 else "")
        notes.append(
            f"at key {frame} {shown} {'is' if len(links) == 1 else 'are'} outside the image: the footage cannot "
            "show them there, so the solve near that key rests on the key alone"
        )
    if len(found) > most:
        notes.append(f"{len(found) - most} more key(s) have parts outside the image")
    return notes
