# BVH motion -> contract poses of the 17-link body: each link takes the world orientation of the BVH
# joint that orients the matching BVH bone, composed with the fixed rotation between the two rests.
"""Retargeting of CMU BVH motion onto Kagami's 17-link body.

For a link l with rest direction d_l (its tip, world axes) and the matching BVH bone with rest
direction e_l (Blender axes), A_l is the smallest rotation taking d_l to e_l. At BVH frame f,
R_world(l) = R_bvh_world(S_l)(f) · A_l, where S_l is the BVH joint whose rotation swings that bone;
so every link points exactly along its BVH bone and twists with it. Local rotations follow from
the world ones (R_local = R_world(parent)ᵀ R_world(l)); the root position is the BVH root's,
shifted vertically once per clip so the feet meet the ground as they do in the body's rest pose.
"""
import numpy as np

from . import pose_math
from .bvh import BvhError

LINKS_17 = [
    "pelvis",
    "spine",
    "chest",
    "neck",
    "head",
    "upperarm_l",
    "forearm_l",
    "hand_l",
    "upperarm_r",
    "forearm_r",
    "hand_r",
    "thigh_l",
    "shin_l",
    "foot_l",
    "thigh_r",
    "shin_r",
    "foot_r",
]
PARENTS_17 = {
    "pelvis": None,
    "spine": "pelvis",
    "chest": "spine",
    "neck": "chest",
    "head": "neck",
    "upperarm_l": "chest",
    "forearm_l": "upperarm_l",
    "hand_l": "forearm_l",
    "upperarm_r": "chest",
    "forearm_r": "upperarm_r",
    "hand_r": "forearm_r",
    "thigh_l": "pelvis",
    "shin_l": "thigh_l",
    "foot_l": "shin_l",
    "thigh_r": "pelvis",
    "shin_r": "thigh_r",
    "foot_r": "shin_r",
}

# CMU skeleton (as in the CMU BVH releases used by ../shared/data/bvh):
# link: (BVH joint whose world rotation drives the link, BVH bone start, BVH bone end).
# "X/end" is joint X's End Site.
CMU_ROLES = {
    "pelvis": ("Hips", "Hips", "Chest"),
    "spine": ("lowerback", "Hips", "Chest"),
    "chest": ("Chest2", "Chest2", "Neck"),
    "neck": ("Neck", "Neck", "Head"),
    "head": ("Head", "Head", "Head/end"),
    "upperarm_l": ("LeftShoulder", "LeftShoulder", "LeftElbow"),
    "forearm_l": ("LeftElbow", "LeftElbow", "LeftWrist"),
    "hand_l": ("lhand", "LeftWrist", "LFingers/end"),
    "upperarm_r": ("RightShoulder", "RightShoulder", "RightElbow"),
    "forearm_r": ("RightElbow", "RightElbow", "RightWrist"),
    "hand_r": ("rhand", "RightWrist", "RFingers/end"),
    "thigh_l": ("LeftHip", "LeftHip", "LeftKnee"),
    "shin_l": ("LeftKnee", "LeftKnee", "LeftAnkle"),
    "foot_l": ("LeftAnkle", "LeftAnkle", "LeftToe"),
    "thigh_r": ("RightHip", "RightHip", "RightKnee"),
    "shin_r": ("RightKnee", "RightKnee", "RightAnkle"),
    "foot_r": ("RightAnkle", "RightAnkle", "RightToe"),
}
FOOT_LINKS = ("foot_l", "foot_r", "shin_l", "shin_r")


def check_roles(bvh, roles=CMU_ROLES):
    missing = set()
    for src, a, b in roles.values():
        for name in (src, a, b.split("/")[0]):
            if name not in bvh.index:
                missing.add(name)
    if missing:
        raise BvhError(
            f"{bvh.path}: not a CMU-style skeleton, missing joints {sorted(missing)} "
            f"(joints present: {', '.join(j.name for j in bvh.joints[:12])}, ...)"
        )


def _rest_point(bvh, rest, name):
    if name.endswith("/end"):
        return bvh.end_site_rest(name[:-4])
    return rest[bvh.index[name]]


def bvh_rest_directions(bvh, roles=CMU_ROLES):
    """Unit rest direction of each link's BVH bone (Blender axes)."""
    check_roles(bvh, roles)
    rest = bvh.rest_positions()
    dirs = {}
    for link, (_, a, b) in roles.items():
        d = _rest_point(bvh, rest, b) - _rest_point(bvh, rest, a)
        n = np.linalg.norm(d)
        if n < 1e-6:
            raise BvhError(f"{bvh.path}: bone {a}->{b} for link {link} has zero length")
        dirs[link] = d / n
    return dirs


def bvh_leg_length(bvh, side="Left"):
    """Hip-to-ankle length along the bones (m), independent of the rest stance."""
    rest = bvh.rest_positions()
    p = [rest[bvh.index[side + n]] for n in ("Hip", "Knee", "Ankle")]
    return float(np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[1]))


def body_leg_length(body, side="l"):
    links = {l["name"]: l for l in body["links"]}
    return float(np.linalg.norm(links["thigh_" + side]["tip"]) + np.linalg.norm(links["shin_" + side]["tip"]))


def min_rotation(a, b):
    """Smallest rotation matrix taking unit vector a to unit vector b."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    s = np.linalg.norm(v)
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        # half-turn about any axis perpendicular to a
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return pose_math.quat_to_matrix(pose_math.quat_from_axis_angle(perp, np.pi))
    return pose_math.quat_to_matrix(pose_math.quat_from_axis_angle(v, np.arctan2(s, c)))


def lowest_foot_height(body, pose):
    """Lowest z of the shin and foot joints/tips: where the body touches the ground."""
    _, joints, tips = pose_math.world_frames(body, pose)
    names = pose_math.link_names(body)
    idx = [names.index(n) for n in FOOT_LINKS if n in names]
    return float(min(min(joints[i][2], tips[i][2]) for i in idx))


def retarget(bvh, body, bvh_frames, roles=CMU_ROLES, ground_percentile=10.0, ground_frames=None):
    """Contract poses of `body` (17-link names) for the given 0-based BVH frames.

    The vertical root offset is one constant per clip: the `ground_percentile` of the per-frame
    lowest foot point is put at the rest pose's lowest foot point (feet on the floor when planted),
    measured over `ground_frames` (default: bvh_frames; give the whole file so that every clip of
    one BVH stands on the same floor).
    Returns (poses, info) with info = {"ground_offset": dz}.
    """
    dirs = bvh_rest_directions(bvh, roles)
    names = pose_math.link_names(body)
    for n in names:
        if n not in roles:
            raise ValueError(f"body: link {n!r} has no BVH counterpart in the retarget table")
    links = body["links"]
    align = {}
    for link in links:
        tip = np.asarray(link["tip"], float)
        if np.linalg.norm(tip) < 1e-9:
            raise ValueError(f"body: link {link['name']}: a zero tip has no direction to retarget")
        align[link["name"]] = min_rotation(tip, dirs[link["name"]])
    src_index = {n: bvh.index[roles[n][0]] for n in names}
    root_src = bvh.index[roles[names[0]][0]]

    def pose_at(f):
        rot, pos = bvh.pose(int(f))
        world = [rot[src_index[n]] @ align[n] for n in names]
        return pose_math.pose_from_world_rotations(body, pos[root_src], world)

    poses = [pose_at(f) for f in bvh_frames]
    if not poses:
        raise ValueError("retarget: no frames selected")
    ground = poses if ground_frames is None else [pose_at(f) for f in ground_frames]
    lows = np.array([lowest_foot_height(body, p) for p in ground])
    rest_low = lowest_foot_height(body, pose_math.identity_pose(body))
    dz = rest_low - float(np.percentile(lows, ground_percentile))
    for p in poses:
        p["root_position"][2] += dz
    return poses, {"ground_offset": dz}
