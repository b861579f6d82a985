# Actions and F-curves: reads an action's poses at any frame (whatever rotation mode each bone was
# keyed in) and writes the solver's motion as a new action of Bezier keys with the spline's handles.
import json

import numpy as np

from ..core import keys, shot_io
from . import compat
from . import rig as rig_module

ERROR_PROPERTY = "kagami_solve_error"
ERROR_PATH = f'["{ERROR_PROPERTY}"]'
ROTATION_CHANNELS = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}


class KeyValueError(ValueError):
    """A key of the artist's action that gives no pose (not a number, a zero-length rotation),
    naming the bone and the frame."""


def rest_frames(rig):
    """{bone: (B 3x3, head_rest)} in armature space, and the root bone's name."""
    body = rig_module.body_of(rig)
    rest = {}
    root = None
    for link in body["links"]:
        bone = rig.data.bones[link["name"]]
        m = np.array(bone.matrix_local)
        rest[link["name"]] = (m[:3, :3], m[:3, 3])
        if link.get("parent") is None:
            root = link["name"]
    return rest, root


def _bone_fcurves(action):
    """{bone: {channel: {index: fcurve}}} of an action's pose-bone transform curves."""
    out = {}
    for fc in compat.fcurves(action):
        parsed = keys.parse_bone_path(fc.data_path)
        if parsed:
            out.setdefault(parsed[0], {}).setdefault(parsed[1], {})[fc.array_index] = fc
    return out


def keyed_rotation_mode(pose_bone, channels, fallback_modes=None):
    """The rotation mode the action's curves of a bone are in: quaternion/axis-angle curves say so;
    Euler curves use the bone's current Euler order (or the one remembered for the artist)."""
    if "rotation_quaternion" in channels:
        return "QUATERNION"
    if "rotation_axis_angle" in channels:
        return "AXIS_ANGLE"
    mode = pose_bone.rotation_mode
    if "rotation_euler" in channels and mode in ("QUATERNION", "AXIS_ANGLE"):
        mode = (fallback_modes or {}).get(pose_bone.name, "XYZ")
        if mode in ("QUATERNION", "AXIS_ANGLE"):
            mode = "XYZ"
    return mode


def _channel_value(pose_bone, channels, channel, frame):
    current = list(getattr(pose_bone, channel))
    for index, fc in channels.get(channel, {}).items():
        if index < len(current):
            current[index] = fc.evaluate(frame)
    return current


def poses_at(rig, action, frames, fallback_modes=None):
    """Contract poses the action gives at each of `frames` (curves evaluated directly: the scene's
    frame and the rig's assigned action are left alone). Channels without curves keep the bones'
    values. The rest frames, curves and rotation modes are read once for all frames."""
    rest, root = rest_frames(rig)
    curves = _bone_fcurves(action)
    object_matrix = np.array(rig.matrix_world)
    bones = []
    for name in rest:
        pb = rig.pose.bones[name]
        channels = curves.get(name, {})
        bones.append((name, pb, channels, keyed_rotation_mode(pb, channels, fallback_modes)))
    poses = []
    for frame in frames:
        basis = {}
        for name, pb, channels, mode in bones:
            values = {
                channel: _channel_value(pb, channels, channel, frame)
                for channel in ("rotation_quaternion", "rotation_euler", "rotation_axis_angle", "location")
            }
            used = (ROTATION_CHANNELS.get(mode, "rotation_euler"), "location")
            if not all(np.all(np.isfinite(values[channel])) for channel in used):
                raise KeyValueError(
                    f"The keys of '{name}' give no number (NaN or infinite) at frame {frame:g}: "
                    "fix or delete the bad key in the Graph Editor"
                )
            try:
                q = keys.basis_quaternion(
                    mode,
                    quaternion=values["rotation_quaternion"],
                    euler=values["rotation_euler"],
                    axis_angle=values["rotation_axis_angle"],
                )
            except ValueError:
                raise KeyValueError(
                    f"The keys of '{name}' give a zero-length rotation at frame {frame:g}: key a real rotation there"
                ) from None
            basis[name] = (q, values["location"])
        poses.append(keys.contract_pose(rest, root, basis, object_matrix))
    return poses


def pose_at(rig, action, frame, fallback_modes=None):
    """Contract pose the action gives at one frame (see poses_at)."""
    return poses_at(rig, action, [frame], fallback_modes)[0]


def key_frames(rig, action, frame_range=None):
    """Frames where the artist keyed a Kagami bone's transform."""
    bone_names = [link["name"] for link in rig_module.body_of(rig)["links"]]
    fcurve_keys = [(fc.data_path, [kp.co[0] for kp in fc.keyframe_points]) for fc in compat.fcurves(action)]
    return keys.keyed_frames(fcurve_keys, bone_names, frame_range)


def snapshot(action):
    """Every F-curve key of an action, exactly (for bit-for-bit comparisons)."""
    out = []
    for fc in compat.fcurves(action):
        points = []
        for kp in fc.keyframe_points:
            points.append(
                (
                    tuple(kp.co),
                    tuple(kp.handle_left),
                    tuple(kp.handle_right),
                    kp.interpolation,
                    kp.handle_left_type,
                    kp.handle_right_type,
                    kp.easing,
                )
            )
        out.append((fc.data_path, fc.array_index, fc.extrapolation, fc.mute, tuple(points)))
    return out


def _fill_fcurve(fcurve, bezier_keys):
    points = fcurve.keyframe_points
    points.add(len(bezier_keys))
    for kp, (co, left, right) in zip(points, bezier_keys):
        kp.interpolation = "BEZIER"
        kp.handle_left_type = "FREE"
        kp.handle_right_type = "FREE"
        kp.co = co
        kp.handle_left = left
        kp.handle_right = right


def _copy_keys_outside(source, target, frame_range):
    """Copy the keys of `source` lying outside frame_range onto `target` (same curves), exactly."""
    begin, end = frame_range
    for fc in compat.fcurves(source):
        keep = [kp for kp in fc.keyframe_points if kp.co[0] < begin or kp.co[0] > end]
        if not keep:
            continue
        dst = compat.find_fcurve(target, fc.data_path, index=fc.array_index)
        if dst is None:
            dst = compat.new_fcurve(target, fc.data_path, fc.array_index, fc.group.name if fc.group else "")
        start = len(dst.keyframe_points)
        dst.keyframe_points.add(len(keep))
        for kp, src in zip(list(dst.keyframe_points)[start:], keep):
            kp.interpolation = src.interpolation
            kp.handle_left_type = src.handle_left_type
            kp.handle_right_type = src.handle_right_type
            kp.co = src.co
            kp.handle_left = src.handle_left
            kp.handle_right = src.handle_right


def write_solved_action(rig, motion, name, keep_outside=None):
    """New action with the motion: per bone, rotation_quaternion (and the root's location) as
    Bezier keys whose points and handles are the solver's spline control points; the per-frame
    solve error as keys on the rig's "kagami_solve_error" property. Returns the action.

    keep_outside=(action, (begin, end)): a sub-range solve; the keys of that earlier solved
    action outside [begin, end] are kept, so re-solving part of a shot leaves the rest as it was."""
    rest, root = rest_frames(rig)
    tracks = shot_io.bone_channel_tracks(motion, rest, root, np.array(rig.matrix_world))
    action = compat.new_object_action(name)
    for bone_name in rest:
        for channel, track in tracks[bone_name].items():
            values = np.asarray(track["value"], dtype=float)
            tin = np.asarray(track["tangent_in"], dtype=float)
            tout = np.asarray(track["tangent_out"], dtype=float)
            path = f'pose.bones["{bone_name}"].{channel}'
            for i in range(values.shape[1]):
                fc = compat.new_fcurve(action, path, i, bone_name)
                _fill_fcurve(fc, shot_io.hermite_to_bezier(track["knots"], values[:, i], tin[:, i], tout[:, i]))
    errors = shot_io.frame_errors(motion)
    if errors:
        if ERROR_PROPERTY not in rig:
            rig[ERROR_PROPERTY] = 0.0
        fc = compat.new_fcurve(action, ERROR_PATH, 0, "Kagami")
        fc.keyframe_points.add(len(errors))
        for kp, (frame, err) in zip(fc.keyframe_points, errors):
            kp.co = (frame, err)
            kp.interpolation = "LINEAR"
    if keep_outside is not None:
        _copy_keys_outside(keep_outside[0], action, keep_outside[1])
    for fc in compat.fcurves(action):
        fc.update()
    return action


def action_motion(rig, action, frames, fps, fallback_modes=None):
    """kagami-motion/1 dict of an action sampled at `frames` (joints and tips by contract FK)."""
    from ..core import pose_math

    body = rig_module.body_of(rig)
    frames = list(frames)
    poses = []
    for frame, pose in zip(frames, poses_at(rig, action, frames, fallback_modes)):
        fk = pose_math.forward_kinematics(body, pose)
        poses.append((frame, pose, fk["joints"], fk["tips"]))
    return shot_io.motion_from_poses(fps, poses, {"source": f"Blender action {action.name}"})


def remembered_modes(rig):
    text = rig.get("kagami_artist_rotation_modes")
    return json.loads(text) if text else {}
