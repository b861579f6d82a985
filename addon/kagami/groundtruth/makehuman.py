# The CC0 MakeHuman base body as Kagami's 17-link body: mesh (group "body" only), skeleton joints
# (vertex-group centres of default.mhskel) and skin weights (default_weights.mhw) merged per link.
import json
import os

import numpy as np

from ..core import retarget

MH_UNIT = 0.1  # MakeHuman's base mesh is modelled in decimetres

# Our link: (joint = head of this MakeHuman bone, tip = this MakeHuman joint point).
LINK_POINTS = {
    "pelvis": ("spine05____head", "spine03____head"),
    "spine": ("spine03____head", "spine02____head"),
    "chest": ("spine02____head", "neck01____head"),
    "neck": ("neck01____head", "head____head"),
    "head": ("head____head", "head____tail"),
    "upperarm_l": ("upperarm01.L____head", "lowerarm01.L____head"),
    "forearm_l": ("lowerarm01.L____head", "wrist.L____head"),
    "hand_l": ("wrist.L____head", "finger3-3.L____tail"),
    "upperarm_r": ("upperarm01.R____head", "lowerarm01.R____head"),
    "forearm_r": ("lowerarm01.R____head", "wrist.R____head"),
    "hand_r": ("wrist.R____head", "finger3-3.R____tail"),
    "thigh_l": ("upperleg01.L____head", "lowerleg01.L____head"),
    "shin_l": ("lowerleg01.L____head", "foot.L____head"),
    "foot_l": ("foot.L____head", "toe3-1.L____head"),
    "thigh_r": ("upperleg01.R____head", "lowerleg01.R____head"),
    "shin_r": ("lowerleg01.R____head", "foot.R____head"),
    "foot_r": ("foot.R____head", "toe3-1.R____head"),
}

# MakeHuman bone -> our link; bones not listed take their nearest listed ancestor's link.
BONE_LINKS = {
    "root": "pelvis", "spine05": "pelvis", "spine04": "pelvis", "pelvis.L": "pelvis", "pelvis.R": "pelvis",
    "spine03": "spine", "spine02": "chest", "spine01": "chest",
    "breast.L": "chest", "breast.R": "chest", "clavicle.L": "chest", "clavicle.R": "chest",
    "shoulder01.L": "chest", "shoulder01.R": "chest",
    "neck01": "neck", "neck02": "neck", "neck03": "neck", "head": "head",
}
for _side, _s in (("L", "l"), ("R", "r")):
    BONE_LINKS.update({
        f"upperarm01.{_side}": f"upperarm_{_s}", f"upperarm02.{_side}": f"upperarm_{_s}",
        f"lowerarm01.{_side}": f"forearm_{_s}", f"lowerarm02.{_side}": f"forearm_{_s}",
        f"wrist.{_side}": f"hand_{_s}",
        f"upperleg01.{_side}": f"thigh_{_s}", f"upperleg02.{_side}": f"thigh_{_s}",
        f"lowerleg01.{_side}": f"shin_{_s}", f"lowerleg02.{_side}": f"shin_{_s}",
        f"foot.{_side}": f"foot_{_s}",
    })


def default_asset_dir():
    here = os.path.dirname(os.path.abspath(__file__))
    # addon/kagami/groundtruth -> project root -> ../shared
    root = os.path.dirname(os.path.dirname(os.path.dirname(here)))
    return os.path.join(os.path.dirname(root), "shared", "assets", "makehuman")


def _to_z_up(v):
    """MakeHuman axes (Y up, facing +Z, decimetres) -> Blender (Z up, facing -Y, metres)."""
    v = np.asarray(v, dtype=float) * MH_UNIT
    return np.stack([v[..., 0], -v[..., 2], v[..., 1]], axis=-1)


class MakeHumanBody:
    """Body mesh (vertices [n,3] in metres, Blender axes, feet on z = 0, performer-scaled),
    faces (lists of vertex indices), uv per face corner, per-link vertex weights [n,17], and the
    contract body (17 links)."""

    def __init__(self, vertices, faces, face_uvs, weights, body):
        self.vertices = vertices
        self.faces = faces
        self.face_uvs = face_uvs
        self.weights = weights  # [n_vertices, len(LINKS_17)], rows sum to 1
        self.body = body


def _read_obj_group(path, group):
    verts, uvs, faces, face_uvs = [], [], [], []
    current = None
    with open(path, "r", encoding="utf-8") as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("vt "):
                uvs.append([float(x) for x in line.split()[1:3]])
            elif line.startswith("g "):
                current = line.split(maxsplit=1)[1].strip()
            elif line.startswith("f ") and current == group:
                idx, tex = [], []
                for corner in line.split()[1:]:
                    parts = corner.split("/")
                    idx.append(int(parts[0]) - 1)
                    tex.append(int(parts[1]) - 1 if len(parts) > 1 and parts[1] else -1)
                faces.append(idx)
                face_uvs.append(tex)
    return np.array(verts), np.array(uvs), faces, face_uvs


def load_makehuman(asset_dir=None, leg_length=None):
    """Load the MakeHuman base body; scale it uniformly so its hip-to-ankle length is
    `leg_length` (the performer's), if given."""
    asset_dir = asset_dir or default_asset_dir()
    paths = {k: os.path.join(asset_dir, f) for k, f in
             (("obj", "base.obj"), ("skel", "default.mhskel"), ("weights", "default_weights.mhw"))}
    for k, p in paths.items():
        if not os.path.isfile(p):
            raise FileNotFoundError(f"MakeHuman asset missing: {p}")
    all_verts, all_uvs, faces, face_uvs = _read_obj_group(paths["obj"], "body")
    if not faces:
        raise ValueError(f"{paths['obj']}: no faces in group 'body'")
    with open(paths["skel"], encoding="utf-8") as f:
        skel = json.load(f)
    with open(paths["weights"], encoding="utf-8") as f:
        mhw = json.load(f)["weights"]

    # Joint points: centres of their vertex groups (all vertices, helpers included, as MakeHuman does).
    all_z = _to_z_up(all_verts)
    points = {name: all_z[idx].mean(axis=0) for name, idx in skel["joints"].items()}

    # Keep only the vertices the body faces use, re-indexed.
    used = sorted({i for face in faces for i in face})
    remap = np.full(len(all_verts), -1, dtype=int)
    remap[used] = np.arange(len(used))
    verts = all_z[used]
    faces = [[int(remap[i]) for i in face] for face in faces]
    uv_list = [[all_uvs[t].tolist() if t >= 0 else [0.0, 0.0] for t in tex] for tex in face_uvs]

    ground = verts[:, 2].min()
    verts = verts - [0.0, 0.0, ground]
    points = {k: v - [0.0, 0.0, ground] for k, v in points.items()}

    # Merge the MakeHuman bones' weights into our links.
    link_of = {}
    for bone in skel["bones"]:
        b = bone
        while b is not None and b not in BONE_LINKS:
            b = skel["bones"][b]["parent"]
        link_of[bone] = BONE_LINKS.get(b, "pelvis") if b else "pelvis"
    col = {n: i for i, n in enumerate(retarget.LINKS_17)}
    weights = np.zeros((len(all_verts), len(retarget.LINKS_17)))
    for bone, pairs in mhw.items():
        if bone not in link_of:
            continue
        c = col[link_of[bone]]
        for vi, w in pairs:
            weights[vi, c] += w
    weights = weights[used]
    total = weights.sum(axis=1)
    orphan = total < 1e-9
    if orphan.any():  # give unweighted vertices their nearest weighted neighbour's link
        weighted = np.where(~orphan)[0]
        for vi in np.where(orphan)[0]:
            j = weighted[np.argmin(np.linalg.norm(verts[weighted] - verts[vi], axis=1))]
            weights[vi] = weights[j]
        total = weights.sum(axis=1)
    weights /= total[:, None]

    body = _body_from_points(points, verts, weights)
    if leg_length is not None:
        s = leg_length / retarget.body_leg_length(body)
        verts = verts * s
        points = {k: v * s for k, v in points.items()}
        body = _body_from_points(points, verts, weights)
    return MakeHumanBody(verts, faces, uv_list, weights, body)


def _body_from_points(points, verts, weights):
    joints = {n: points[a] for n, (a, _) in LINK_POINTS.items()}
    tips = {n: points[b] for n, (_, b) in LINK_POINTS.items()}
    links = []
    for i, name in enumerate(retarget.LINKS_17):
        parent = retarget.PARENTS_17[name]
        j, t = joints[name], tips[name]
        r0, r1 = _link_radii(verts, weights[:, i], j, t)
        link = {
            "name": name,
            "parent": parent,
            "offset": (j - joints[parent]).round(6).tolist() if parent else [0.0, 0.0, 0.0],
            "tip": (t - j).round(6).tolist(),
            "radii": [round(r0, 4), round(r1, 4)],
        }
        links.append(link)
    root = joints["pelvis"]
    return {"links": links, "rest_root_position": root.round(6).tolist()}


def _link_radii(verts, w, joint, tip):
    """Median distance of the link's own vertices to its axis, near the joint and near the tip."""
    own = verts[w > 0.6]
    axis = tip - joint
    length = np.linalg.norm(axis)
    axis = axis / length
    rel = own - joint
    t = rel @ axis / length
    d = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    near_joint = d[(t > 0.0) & (t < 0.4)]
    near_tip = d[(t > 0.6) & (t < 1.0)]
    r_all = float(np.median(d)) if len(d) else 0.05
    r0 = float(np.median(near_joint)) if len(near_joint) > 10 else r_all
    r1 = float(np.median(near_tip)) if len(near_tip) > 10 else r_all
    return r0, r1
