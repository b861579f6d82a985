# The add-on's side of the fixed files (DESIGN.md): builds and checks kagami-shot/1 dicts, reads
# kagami-motion/1 files, and turns the solver's Hermite spline into Bezier keys and handles.
import json
import math
import os

import numpy as np

from . import atomic_write
from .pose_math import matrix_to_quat, quat_align, quat_conj
from .rotations import conjugation_matrix, left_multiplication_matrix

SHOT_FORMAT = "kagami-shot/1"
MOTION_FORMAT = "kagami-motion/1"


class FormatError(ValueError):
    """A shot or motion that breaks the contract; the message names the field."""


def check_format(doc, expected):
    """FormatError when a file's "format" is not `expected` ("kagami-shot/1"), saying so plainly
    for a newer version of the same format; a file without the field passes (its other fields are
    checked)."""
    found = doc.get("format") if isinstance(doc, dict) else None
    if found is None or found == expected:
        return
    kind, _, version = expected.rpartition("/")
    head, _, theirs = str(found).rpartition("/")
    if head == kind and theirs.isdigit() and int(theirs) > int(version):
        raise FormatError(f"format: {found} is newer than this Kagami reads ({expected}): update Kagami")
    raise FormatError(f"format: expected {expected!r}, got {found!r}")


def _vec(value, size, where):
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise FormatError(f"{where}: expected {size} numbers")
    try:
        out = [float(v) for v in value]
    except (TypeError, ValueError):
        raise FormatError(f"{where}: expected {size} numbers") from None
    if not all(math.isfinite(v) for v in out):
        raise FormatError(f"{where}: numbers must be finite")
    return out


def validate_camera(camera, where="camera"):
    if not isinstance(camera, dict):
        raise FormatError(f"{where}: expected an object")
    for key in ("width", "height"):
        if not isinstance(camera.get(key), int) or camera[key] <= 0:
            raise FormatError(f"{where}.{key}: expected a positive integer")
    for key in ("fx", "fy", "cx", "cy"):
        if not isinstance(camera.get(key), (int, float)):
            raise FormatError(f"{where}.{key}: expected a number")
    if camera["fx"] <= 0 or camera["fy"] <= 0:
        raise FormatError(f"{where}.fx/fy: must be positive")
    m = camera.get("world_to_camera")
    if not isinstance(m, list) or len(m) != 4:
        raise FormatError(f"{where}.world_to_camera: expected a 4x4 matrix")
    for i, row in enumerate(m):
        _vec(row, 4, f"{where}.world_to_camera[{i}]")


def validate_pose(pose, where, link_names=None):
    if not isinstance(pose, dict):
        raise FormatError(f"{where}: expected an object")
    _vec(pose.get("root_position"), 3, f"{where}.root_position")
    q = _vec(pose.get("root_rotation"), 4, f"{where}.root_rotation")
    if abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise FormatError(f"{where}.root_rotation: not a unit quaternion")
    rotations = pose.get("rotations", {})
    if not isinstance(rotations, dict):
        raise FormatError(f"{where}.rotations: expected an object")
    for name, value in rotations.items():
        if link_names is not None and name not in link_names:
            raise FormatError(f"{where}.rotations.{name}: no such link in the body")
        _vec(value, 4, f"{where}.rotations.{name}")


def build_shot(
    footage, first_frame, frames, fps, camera, body, keyframes, solver=None, footage_fields=None, floor_z=None
):
    """A kagami-shot/1 dict, checked; `footage` is a path as it will appear in the file;
    `footage_fields`: the optional footage_frames, footage_source and conformed (docs/formats.md);
    `floor_z`: the optional floor's height (None: no floor field)."""
    shot = {
        "format": SHOT_FORMAT,
        "footage": footage,
        "first_frame": int(first_frame),
        "frames": [int(frames[0]), int(frames[1])],
        "fps": float(fps),
        "camera": camera,
        "body": body,
        "keyframes": keyframes,
        "solver": dict(solver or {}),
        **dict(footage_fields or {}),
    }
    if floor_z is not None:
        shot["floor"] = {"z": float(floor_z)}
    validate_shot(shot)
    return shot


def validate_shot(shot):
    """Checks what the add-on is responsible for; the native load_shot checks the rest."""
    if shot.get("format") != SHOT_FORMAT:
        raise FormatError(f"format: expected {SHOT_FORMAT!r}")
    if not isinstance(shot.get("footage"), str) or not shot["footage"]:
        raise FormatError("footage: no footage (import a movie or an image sequence first)")
    begin, end = shot["frames"]
    if begin > end:
        raise FormatError(f"frames: [{begin}, {end}] is empty")
    if shot["fps"] <= 0:
        raise FormatError("fps: must be positive")
    validate_footage_fields(shot)
    floor = shot.get("floor")
    if floor is not None:
        z = floor.get("z") if isinstance(floor, dict) else None
        if not isinstance(z, (int, float)) or isinstance(z, bool) or not math.isfinite(z) or abs(z) > 1000:
            raise FormatError(f'floor: expected {{"z": height in metres}}, got {floor!r}')
    validate_camera(shot["camera"])
    links = shot["body"].get("links") if isinstance(shot.get("body"), dict) else None
    if not links:
        raise FormatError("body.links: the body has no links")
    names = {link["name"] for link in links}
    keyframes = shot["keyframes"]
    if len(keyframes) < 2:
        raise FormatError(
            f"keyframes: {len(keyframes)} keyframe(s) in frames [{begin}, {end}]; " "the solve needs at least two"
        )
    last = None
    for i, key in enumerate(keyframes):
        frame = key.get("frame")
        if not isinstance(frame, int) or not begin <= frame <= end:
            raise FormatError(f"keyframes[{i}].frame: {frame} is outside frames [{begin}, {end}]")
        if last is not None and frame <= last:
            raise FormatError(f"keyframes[{i}].frame: frames must increase")
        last = frame
        validate_pose(key, f"keyframes[{i}]", names)


def validate_footage_fields(shot):
    """The optional footage_frames, footage_source and conformed fields, when present."""
    frames = shot.get("footage_frames")
    if frames is not None:
        if not isinstance(frames, int) or isinstance(frames, bool) or frames < 1:
            raise FormatError(f"footage_frames: expected a positive integer, got {frames!r}")
        last = shot["first_frame"] + frames - 1
        if shot["frames"][1] > last:
            raise FormatError(
                f"frames: [{shot['frames'][0]}, {shot['frames'][1]}] runs past the footage's {frames} images "
                f"(frames [{shot['first_frame']}, {last}])"
            )
    source = shot.get("footage_source")
    if source is not None and (not isinstance(source, str) or not source):
        raise FormatError("footage_source: expected a file name")
    conformed = shot.get("conformed")
    if conformed is not None:
        if not isinstance(conformed, dict):
            raise FormatError("conformed: expected an object")
        rate, count, method = conformed.get("rate"), conformed.get("frames"), conformed.get("method")
        if not isinstance(rate, (int, float)) or not rate > 0:
            raise FormatError("conformed.rate: expected a positive number")
        if not isinstance(count, int) or count < 1:
            raise FormatError("conformed.frames: expected a positive integer")
        if not isinstance(method, str):
            raise FormatError("conformed.method: expected a string")


def footage_path_for(shot_path, footage_abs):
    """The footage path as the shot file stores it: relative to the file where possible."""
    shot_dir = os.path.dirname(os.path.abspath(shot_path))
    try:
        return os.path.relpath(footage_abs, shot_dir)
    except ValueError:  # another drive on Windows
        return footage_abs


def write_json(path, data):
    """Write `data` as JSON to `path`, complete or not at all (atomic_write)."""
    with atomic_write.writing(path) as f:
        json.dump(data, f, indent=1)


def read_motion(path):
    """A kagami-motion/1 file as a dict, checked; FormatError names the file and field."""
    name = os.path.basename(path)
    try:
        with open(path, encoding="utf-8") as f:
            motion = json.load(f)
    except OSError as exc:
        raise FormatError(f"{name}: cannot read: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise FormatError(f"{name}: not JSON: {exc}") from None
    except RecursionError:  # Python's json parses nesting recursively
        raise FormatError(f"{name}: not a motion file: nested too deep to read") from None
    except UnicodeDecodeError as exc:
        raise FormatError(f"{name}: not a motion file: not UTF-8 text ({exc.reason})") from None
    try:
        validate_motion(motion)
    except FormatError as exc:
        raise FormatError(f"{name}: {exc}") from None
    return motion


def validate_motion(motion):
    check_format(motion, MOTION_FORMAT)
    if not isinstance(motion, dict) or motion.get("format") != MOTION_FORMAT:
        raise FormatError(f"format: expected {MOTION_FORMAT!r}")
    if not isinstance(motion.get("fps"), (int, float)) or motion["fps"] <= 0:
        raise FormatError("fps: expected a positive number")
    frames = motion.get("frames")
    if not isinstance(frames, list) or not frames:
        raise FormatError("frames: expected a non-empty list")
    last = None
    for i, frame in enumerate(frames):
        validate_pose(frame, f"frames[{i}]")
        if not isinstance(frame.get("frame"), int):
            raise FormatError(f"frames[{i}].frame: expected an integer")
        if last is not None and frame["frame"] <= last:
            raise FormatError(f"frames[{i}].frame: frames must increase")
        last = frame["frame"]
        err = frame.get("error")
        if err is not None and not isinstance(err, (int, float)):
            raise FormatError(f"frames[{i}].error: expected a number")
    spline = motion.get("spline")
    if spline is not None:
        if not isinstance(spline, dict) or "root_position" not in spline:
            raise FormatError("spline: expected root_position and rotations tracks")
        validate_track(spline["root_position"], 3, "spline.root_position")
        for link, track in spline.get("rotations", {}).items():
            validate_track(track, 4, f"spline.rotations.{link}")


def validate_track(track, dim, where):
    knots = track.get("knots") if isinstance(track, dict) else None
    if not isinstance(knots, list) or not knots:
        raise FormatError(f"{where}.knots: expected a non-empty list")
    for i in range(1, len(knots)):
        if not knots[i] > knots[i - 1]:
            raise FormatError(f"{where}.knots: must increase strictly")
    for key in ("value", "tangent_in", "tangent_out"):
        rows = track.get(key)
        if not isinstance(rows, list) or len(rows) != len(knots):
            raise FormatError(f"{where}.{key}: expected one row per knot")
        for i, row in enumerate(rows):
            _vec(row, dim, f"{where}.{key}[{i}]")


# --- Bezier keys -------------------------------------------------------------------------------


def hermite_to_bezier(knots, values, tangent_in, tangent_out):
    """Bezier key points of a 1-D cubic Hermite curve over frames.

    Returns [(co, handle_left, handle_right)] with co = (t_k, v_k); with Δ the spacing to the
    neighbouring knot on each side, handle_left = (t_k - Δ/3, v_k - m_in Δ/3) and
    handle_right = (t_k + Δ/3, v_k + m_out Δ/3). Blender's Bezier segment with handles at a third
    of the spacing is then exactly the Hermite segment (time stays linear in the parameter).
    """
    n = len(knots)
    keys = []
    for k in range(n):
        t = float(knots[k])
        left = (t - float(knots[k - 1])) if k > 0 else (float(knots[1]) - t if n > 1 else 1.0)
        right = (float(knots[k + 1]) - t) if k + 1 < n else left
        v = float(values[k])
        keys.append(
            (
                (t, v),
                (t - left / 3.0, v - float(tangent_in[k]) * left / 3.0),
                (t + right / 3.0, v + float(tangent_out[k]) * right / 3.0),
            )
        )
    return keys


def catmull_rom_track(frames, values):
    """A Hermite track through per-frame samples (used when a motion carries no spline)."""
    t = np.asarray(frames, dtype=float)
    v = np.asarray(values, dtype=float)
    m = np.zeros_like(v)
    if len(t) > 1:
        m[1:-1] = (v[2:] - v[:-2]) / (t[2:] - t[:-2])[:, None]
        m[0] = (v[1] - v[0]) / (t[1] - t[0])
        m[-1] = (v[-1] - v[-2]) / (t[-1] - t[-2])
    return {"knots": t.tolist(), "value": v.tolist(), "tangent_in": m.tolist(), "tangent_out": m.tolist()}


def aligned_quaternions(quats):
    """Quaternions flipped into one hemisphere frame to frame, so components interpolate."""
    out = []
    for q in quats:
        q = np.asarray(q, dtype=float)
        out.append(quat_align(q, out[-1]) if out else q)
    return out


def motion_tracks(motion):
    """The motion's spline tracks, or Catmull-Rom tracks through its frames when it has none."""
    spline = motion.get("spline")
    if spline:
        return spline["root_position"], spline.get("rotations", {}), spline.get("root_rotation")
    frames = [f["frame"] for f in motion["frames"]]
    root_position = catmull_rom_track(frames, [f["root_position"] for f in motion["frames"]])
    names = set()
    for f in motion["frames"]:
        names.update(f.get("rotations", {}))
    rotations = {}
    for name in sorted(names):
        quats = aligned_quaternions([f.get("rotations", {}).get(name, [1, 0, 0, 0]) for f in motion["frames"]])
        rotations[name] = catmull_rom_track(frames, quats)
    root_rotation = catmull_rom_track(frames, aligned_quaternions([f["root_rotation"] for f in motion["frames"]]))
    return root_position, rotations, root_rotation


def transform_track(track, matrix, offset=None):
    """The track mapped by v -> matrix v + offset (tangents by matrix alone): exact for Hermite."""
    a = np.asarray(matrix, dtype=float)
    value = np.asarray(track["value"], dtype=float) @ a.T
    if offset is not None:
        value = value + np.asarray(offset, dtype=float)
    return {
        "knots": list(track["knots"]),
        "value": value.tolist(),
        "tangent_in": (np.asarray(track["tangent_in"], dtype=float) @ a.T).tolist(),
        "tangent_out": (np.asarray(track["tangent_out"], dtype=float) @ a.T).tolist(),
    }


def bone_channel_tracks(motion, rest, root, object_matrix=None):
    """Per pose bone, the Hermite tracks of its basis channels (QUATERNION mode).

    rest: {bone: (B 3x3, head_rest [3])}. The contract's local rotation is R_local = B R_basis B^T,
    so q_basis = conj(b) q_local b, a fixed orthogonal linear map of the four components: the
    solver's quaternion-component spline maps exactly onto basis-quaternion F-curves. The root's
    location = B^T (root_position - head_rest) is affine in root_position, so likewise exact.
    Returns {bone: {"rotation_quaternion": track, "location": track (root only)}}.
    """
    obj = np.eye(4) if object_matrix is None else np.asarray(object_matrix, dtype=float)
    obj_inv_r = obj[:3, :3].T
    root_position, rotations, root_rotation = motion_tracks(motion)
    out = {}
    for name, (b_matrix, head) in rest.items():
        b = matrix_to_quat(b_matrix)
        to_basis = conjugation_matrix(quat_conj(b))
        if name == root:
            if root_rotation is None:
                root_rotation = rotations.get(name)
            if root_rotation is None:
                raise FormatError("spline: no root_rotation track")
            # R_world = R_obj B R_basis B^T, so q_basis = conj(b) (conj(o) q_world) b
            world_to_basis = to_basis @ left_multiplication_matrix(matrix_to_quat(obj_inv_r))
            # root_position -> B^T (R_obj^T (p - t_obj) - head)
            bt = np.asarray(b_matrix, dtype=float).T
            lin = bt @ obj_inv_r
            off = -bt @ (obj_inv_r @ obj[:3, 3] + np.asarray(head, dtype=float))
            out[name] = {
                "rotation_quaternion": transform_track(root_rotation, world_to_basis),
                "location": transform_track(root_position, lin, off),
            }
        elif name in rotations:
            out[name] = {"rotation_quaternion": transform_track(rotations[name], to_basis)}
        else:
            frames = motion_tracks_frames(motion)
            ident = {
                "knots": frames,
                "value": [[1, 0, 0, 0]] * len(frames),
                "tangent_in": [[0, 0, 0, 0]] * len(frames),
                "tangent_out": [[0, 0, 0, 0]] * len(frames),
            }
            out[name] = {"rotation_quaternion": ident}
    return out


def motion_tracks_frames(motion):
    frames = [f["frame"] for f in motion["frames"]]
    return [frames[0], frames[-1]] if len(frames) > 1 else frames


def frame_errors(motion):
    """[(frame, error)] for the frames that carry a per-frame solve error."""
    out = []
    for f in motion["frames"]:
        err = f.get("error")
        if err is not None and math.isfinite(err):
            out.append((f["frame"], float(err)))
    return out


def motion_from_poses(fps, poses, report=None):
    """A kagami-motion/1 dict from [(frame, contract pose, joints or None, tips or None)]."""
    frames = []
    for frame, pose, joints, tips in poses:
        entry = {"frame": int(frame), **pose}
        if joints is not None:
            entry["joints"] = joints
            entry["tips"] = tips
        frames.append(entry)
    return {"format": MOTION_FORMAT, "fps": float(fps), "frames": frames, "report": dict(report or {})}
