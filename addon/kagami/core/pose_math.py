# Contract maths without Blender: quaternions [w,x,y,z], forward kinematics of a body dict under a
# pose dict, pinhole projection, and the contract-camera <-> Blender-camera parameter conversion.
"""Pose and camera maths of the fixed contracts (../shared/DESIGN.md), numpy only.

Conventions: quaternions are ``[w, x, y, z]``, unit, Hamilton product; rotation matrices act on
column vectors. A *body* is the contract's ``{"links": [...]}``; a *pose* is
``{"root_position", "root_rotation", "rotations": {name: quat}}``; a *camera* is the contract's
dict (``width, height, fx, fy, cx, cy, world_to_camera``).
"""
import math

import numpy as np

IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)

# Blender's camera looks down its local -Z with +Y up; the contract's (OpenCV) camera looks down
# +Z with +Y down. The two camera frames differ by a half-turn about X.
CV_FROM_BLENDER_CAMERA = np.diag([1.0, -1.0, -1.0, 1.0])


# ----------------------------------------------------------------------------- quaternions
def quat_normalize(q):
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"quaternion {list(q)} has no direction (norm {n})")
    return q / n


def quat_mul(a, b):
    """Hamilton product a*b (rotate by b, then by a)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]], dtype=float)


def quat_from_axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=float)
    n = np.linalg.norm(axis)
    if n < 1e-12:
        return np.array(IDENTITY_QUAT)
    s = math.sin(0.5 * angle) / n
    return np.array([math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s])


def quat_to_axis_angle(q):
    q = quat_normalize(q)
    if q[0] < 0:
        q = -q
    s = np.linalg.norm(q[1:])
    angle = 2.0 * math.atan2(s, q[0])
    axis = q[1:] / s if s > 1e-12 else np.array([1.0, 0.0, 0.0])
    return axis, angle


def quat_to_matrix(q):
    w, x, y, z = quat_normalize(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(m):
    """Unit quaternion (w >= 0) of a rotation matrix; the matrix is orthonormalised first."""
    m = np.asarray(m, dtype=float)[:3, :3]
    u, _, vt = np.linalg.svd(m)
    r = u @ vt
    if np.linalg.det(r) < 0:
        raise ValueError("matrix is a reflection, not a rotation")
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = quat_normalize(q)
    return -q if q[0] < 0 else q


def quat_rotate(q, v):
    return quat_to_matrix(q) @ np.asarray(v, dtype=float)


def quat_angle_between(a, b):
    """Rotation angle (radians, 0..pi) of a^-1 * b; sign-insensitive."""
    d = abs(float(np.dot(quat_normalize(a), quat_normalize(b))))
    return 2.0 * math.acos(min(1.0, d))


def quat_align(q, reference):
    """q or -q, whichever lies in the hemisphere of reference (keeps F-curves continuous)."""
    q = np.asarray(q, dtype=float)
    return -q if float(np.dot(q, reference)) < 0 else q


def quat_slerp(a, b, t):
    a = quat_normalize(a)
    b = quat_align(quat_normalize(b), a)
    d = min(1.0, float(np.dot(a, b)))
    if d > 0.9995:
        return quat_normalize(a + t * (b - a))
    th = math.acos(d)
    return (math.sin((1 - t) * th) * a + math.sin(t * th) * b) / math.sin(th)


def euler_to_matrix(angles_deg, order):
    """Rotation of intrinsic rotations in `order` (e.g. "ZYX": first about Z, then the rotated Y,
    then X), i.e. R = R_order[0] · R_order[1] · R_order[2] -- BVH's channel convention."""
    r = np.eye(3)
    for axis, a in zip(order, angles_deg):
        r = r @ _axis_matrix(axis, math.radians(a))
    return r


def _axis_matrix(axis, a):
    c, s = math.cos(a), math.sin(a)
    if axis == "X":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "Y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    if axis == "Z":
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    raise ValueError(f"unknown rotation axis {axis!r}")


# ----------------------------------------------------------------------------- body and pose
def link_names(body):
    return [link["name"] for link in body["links"]]


def parent_indices(body):
    """Parent index per link (-1 for the root); checks parents come before children."""
    index = {}
    parents = []
    for i, link in enumerate(body["links"]):
        name = link.get("name")
        if not name or name in index:
            raise ValueError(f"body: links[{i}].name: missing or repeated ({name!r})")
        parent = link.get("parent")
        if parent is None:
            if i != 0:
                raise ValueError(f"body: links[{i}] ({name}): only the first link may be the root")
            parents.append(-1)
        else:
            if parent not in index:
                raise ValueError(f"body: links[{i}] ({name}).parent: {parent!r} is not an earlier link")
            parents.append(index[parent])
        index[name] = i
    if not parents:
        raise ValueError("body: links: empty")
    return parents


def identity_pose(body, root_position=None):
    return {
        "root_position": list(map(float, rest_root_position(body) if root_position is None else root_position)),
        "root_rotation": list(IDENTITY_QUAT),
        "rotations": {},
    }


def rest_root_position(body):
    """Where the root's joint sits in the rest pose: above the world origin, with the lowest rest
    joint or tip on the ground (z = 0). A body may fix it with an optional "rest_root_position"."""
    if "rest_root_position" in body:
        return np.asarray(body["rest_root_position"], dtype=float)
    parents = parent_indices(body)
    joints = []
    for i, link in enumerate(body["links"]):
        p = np.zeros(3) if parents[i] < 0 else joints[parents[i]] + np.asarray(link["offset"], float)
        joints.append(p)
    lowest = min(min(j[2], j[2] + float(link["tip"][2])) for j, link in zip(joints, body["links"]))
    return np.array([0.0, 0.0, -lowest])


def world_frames(body, pose):
    """Forward kinematics: (R_world [n,3,3], joints [n,3], tips [n,3]) in link order."""
    parents = parent_indices(body)
    links = body["links"]
    n = len(links)
    rot = np.zeros((n, 3, 3))
    joints = np.zeros((n, 3))
    tips = np.zeros((n, 3))
    rotations = pose.get("rotations", {})
    names = set(link_names(body))
    for name in rotations:
        if name not in names:
            raise ValueError(f"pose: rotations: {name!r} is not a link of the body")
    for i, link in enumerate(links):
        if parents[i] < 0:
            rot[i] = quat_to_matrix(pose.get("root_rotation", IDENTITY_QUAT))
            joints[i] = np.asarray(pose["root_position"], dtype=float)
        else:
            p = parents[i]
            local = rotations.get(link["name"])
            r_local = np.eye(3) if local is None else quat_to_matrix(local)
            rot[i] = rot[p] @ r_local
            joints[i] = joints[p] + rot[p] @ np.asarray(link["offset"], dtype=float)
        tips[i] = joints[i] + rot[i] @ np.asarray(link["tip"], dtype=float)
    return rot, joints, tips


def forward_kinematics(body, pose):
    """{"joints": {name: [x,y,z]}, "tips": {name: [x,y,z]}} -- same shape as kagami_native's."""
    _, joints, tips = world_frames(body, pose)
    names = link_names(body)
    return {
        "joints": {n: joints[i].tolist() for i, n in enumerate(names)},
        "tips": {n: tips[i].tolist() for i, n in enumerate(names)},
    }


def pose_from_world_rotations(body, root_position, world_rotations):
    """Contract pose from world rotation matrices per link (list in link order)."""
    parents = parent_indices(body)
    names = link_names(body)
    pose = {"root_position": [float(x) for x in root_position], "rotations": {}}
    for i, name in enumerate(names):
        if parents[i] < 0:
            pose["root_rotation"] = matrix_to_quat(world_rotations[i]).tolist()
        else:
            local = world_rotations[parents[i]].T @ world_rotations[i]
            pose["rotations"][name] = matrix_to_quat(local).tolist()
    return pose


# ----------------------------------------------------------------------------- camera
def camera_matrix(camera):
    return np.array([[camera["fx"], 0.0, camera["cx"]], [0.0, camera["fy"], camera["cy"]], [0.0, 0.0, 1.0]])


def world_to_camera(camera):
    m = np.asarray(camera["world_to_camera"], dtype=float)
    if m.shape != (4, 4):
        raise ValueError(f"camera: world_to_camera: expected 4x4, got shape {m.shape}")
    return m


def project(camera, points):
    """Project world points [N,3] (or one [3]) to pixels: returns (uv [N,2], depth [N]).
    u = fx·Xc/Zc + cx, v = fy·Yc/Zc + cy; pixel (0,0) is the centre of the top-left pixel."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    m = world_to_camera(camera)
    pc = pts @ m[:3, :3].T + m[:3, 3]
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = camera["fx"] * pc[:, 0] / z + camera["cx"]
        v = camera["fy"] * pc[:, 1] / z + camera["cy"]
    return np.stack([u, v], axis=1), z


def look_at_world_to_camera(eye, target, up=(0.0, 0.0, 1.0)):
    """OpenCV-axes world_to_camera (4x4) of a camera at `eye` looking at `target`."""
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=float))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look-at: view direction is parallel to up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z])  # rows: camera axes in world
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = -r @ eye
    return m


def make_camera(width, height, fx, eye, target, fy=None, cx=None, cy=None):
    """A contract camera dict looking from eye at target, principal point at the image centre."""
    return {
        "width": int(width),
        "height": int(height),
        "fx": float(fx),
        "fy": float(fx if fy is None else fy),
        "cx": float((width - 1) / 2.0 if cx is None else cx),
        "cy": float((height - 1) / 2.0 if cy is None else cy),
        "world_to_camera": look_at_world_to_camera(eye, target).tolist(),
    }


def blender_camera_params(camera, sensor_width=36.0):
    """Blender camera settings that render exactly the contract camera.

    Returns a dict: matrix_world (4x4 camera-to-world, Blender camera axes), lens (mm),
    sensor_width (mm), sensor_fit "HORIZONTAL", shift_x, shift_y, resolution_x/y,
    pixel_aspect_x/y. Derivation (Blender's camera viewplane with horizontal sensor fit, W×H
    pixels, ycor = aspect_y/aspect_x): fx = lens·W/sensor, fy = fx/ycor, the optical axis meets
    the image at u = (W-1)/2 − shift_x·W, v = (H-1)/2 + shift_y·W/ycor, with u, v measured from the
    centre of the top-left pixel as the contract does.
    """
    w, h = int(camera["width"]), int(camera["height"])
    fx, fy, cx, cy = (float(camera[k]) for k in ("fx", "fy", "cx", "cy"))
    if w <= 0 or h <= 0:
        raise ValueError(f"camera: width/height must be positive, got {w}x{h}")
    if fx <= 0 or fy <= 0:
        raise ValueError(f"camera: fx/fy must be positive, got {fx}, {fy}")
    ycor = fx / fy
    # Blender's pixel aspect values are >= 1: put the larger on the axis that needs it.
    aspect_x, aspect_y = (1.0, ycor) if ycor >= 1.0 else (1.0 / ycor, 1.0)
    m = world_to_camera(camera)
    r = m[:3, :3]
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        raise ValueError("camera: world_to_camera: rotation part is not a proper rotation")
    cam_to_world = np.linalg.inv(m) @ CV_FROM_BLENDER_CAMERA
    return {
        "matrix_world": cam_to_world,
        "lens": fx * sensor_width / w,
        "sensor_width": float(sensor_width),
        "sensor_fit": "HORIZONTAL",
        "shift_x": ((w - 1) / 2.0 - cx) / w,
        "shift_y": (cy - (h - 1) / 2.0) * ycor / w,
        "resolution_x": w,
        "resolution_y": h,
        "pixel_aspect_x": aspect_x,
        "pixel_aspect_y": aspect_y,
    }


def contract_camera_from_blender(
    matrix_world,
    lens,
    sensor_width,
    sensor_height,
    sensor_fit,
    shift_x,
    shift_y,
    width,
    height,
    pixel_aspect_x=1.0,
    pixel_aspect_y=1.0,
):
    """Inverse of blender_camera_params for any sensor fit (AUTO, HORIZONTAL, VERTICAL).
    width/height are the rendered pixel size (resolution × percentage)."""
    ycor = pixel_aspect_y / pixel_aspect_x
    if sensor_fit == "AUTO":
        fit = "HORIZONTAL" if pixel_aspect_x * width >= pixel_aspect_y * height else "VERTICAL"
        sensor = sensor_width
    elif sensor_fit == "HORIZONTAL":
        fit, sensor = "HORIZONTAL", sensor_width
    elif sensor_fit == "VERTICAL":
        fit, sensor = "VERTICAL", sensor_height
    else:
        raise ValueError(f"camera: unknown sensor fit {sensor_fit!r}")
    viewfac = width if fit == "HORIZONTAL" else ycor * height
    fx = lens * viewfac / sensor
    fy = fx / ycor
    cx = (width - 1) / 2.0 - shift_x * viewfac
    cy = (height - 1) / 2.0 + shift_y * viewfac / ycor
    mw = np.asarray(matrix_world, dtype=float)
    # Drop any object scale: the camera's pose is its rotation and location.
    rot = mw[:3, :3] / np.linalg.norm(mw[:3, :3], axis=0)
    rigid = np.eye(4)
    rigid[:3, :3] = rot
    rigid[:3, 3] = mw[:3, 3]
    w2c = CV_FROM_BLENDER_CAMERA @ np.linalg.inv(rigid)
    return {
        "width": int(width),
        "height": int(height),
        "fx": float(fx),
        "fy": float(fy),
        "cx": float(cx),
        "cy": float(cy),
        "world_to_camera": w2c.tolist(),
    }
