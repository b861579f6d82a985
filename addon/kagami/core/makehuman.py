# The CC0 MakeHuman base body as Kagami's 17-link body: mesh (group "body" only), skeleton joints
# (vertex-group centres of default.mhskel) and skin weights (default_weights.mhw) merged per link.
import json
import os

import numpy as np

from . import retarget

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
    "root": "pelvis",
    "spine05": "pelvis",
    "spine04": "pelvis",
    "pelvis.L": "pelvis",
    "pelvis.R": "pelvis",
    "spine03": "spine",
    "spine02": "chest",
    "spine01": "chest",
    "breast.L": "chest",
    "breast.R": "chest",
    "clavicle.L": "chest",
    "clavicle.R": "chest",
    "shoulder01.L": "chest",
    "shoulder01.R": "chest",
    "neck01": "neck",
    "neck02": "neck",
    "neck03": "neck",
    "head": "head",
}
for _side, _s in (("L", "l"), ("R", "r")):
    BONE_LINKS.update(
        {
            f"upperarm01.{_side}": f"upperarm_{_s}",
            f"upperarm02.{_side}": f"upperarm_{_s}",
            f"lowerarm01.{_side}": f"forearm_{_s}",
            f"lowerarm02.{_side}": f"forearm_{_s}",
            f"wrist.{_side}": f"hand_{_s}",
            f"upperleg01.{_side}": f"thigh_{_s}",
            f"upperleg02.{_side}": f"thigh_{_s}",
            f"lowerleg01.{_side}": f"shin_{_s}",
            f"lowerleg02.{_side}": f"shin_{_s}",
            f"foot.{_side}": f"foot_{_s}",
        }
    )


def default_asset_dir():
    """The MakeHuman assets: shipped inside the add-on (kagami/assets/makehuman, staged there by
    the build from ../shared) or, running from a source tree, ../shared/assets/makehuman."""
    here = os.path.dirname(os.path.abspath(__file__))
    package = os.path.dirname(here)  # kagami
    shipped = os.path.join(package, "assets", "makehuman")
    if os.path.isfile(os.path.join(shipped, "base.obj")):
        return shipped
    # addon/kagami/core -> project root -> ../shared
    root = os.path.dirname(os.path.dirname(package))
    return os.path.join(os.path.dirname(root), "shared", "assets", "makehuman")


def _to_z_up(v):
    """MakeHuman axes (Y up, facing +Z, decimetres) -> Blender (Z up, facing -Y, metres)."""
    v = np.asarray(v, dtype=float) * MH_UNIT
    return np.stack([v[..., 0], -v[..., 2], v[..., 1]], axis=-1)


class MakeHumanBody:
    """Body mesh (vertices [n,3] in metres, Blender axes, feet on z = 0, performer-scaled),
    faces (lists of vertex indices), uv per face corner, per-link vertex weights [n,17], and the
    contract body (17 links). Also the whole base mesh (helpers included) as `all_vertices`,
    `all_weights`, `used` (base index of each body vertex) and `raw_to_world` for garments."""

    def __init__(
        self, vertices, faces, face_uvs, weights, body, all_vertices, all_weights, used, raw_to_world, raw_vertices
    ):
        self.vertices = vertices
        self.faces = faces
        self.face_uvs = face_uvs
        self.weights = weights  # [n_vertices, len(LINKS_17)], rows sum to 1
        self.body = body
        self.all_vertices = all_vertices
        self.all_weights = all_weights
        self.used = used
        self.raw_to_world = raw_to_world
        self.raw_vertices = raw_vertices

    def faces_touching(self, base_vertices):
        """Per body face: does it touch any of these base-mesh vertices (e.g. a garment's hidden ones)?"""
        hidden = np.zeros(len(self.raw_vertices), dtype=bool)
        hidden[np.asarray(list(base_vertices), dtype=int)] = True
        under = hidden[self.used]
        return [bool(under[face].any()) for face in self.faces]

    def without_base_vertices(self, deleted):
        """Drop the body faces that touch any of these base-mesh vertices (hidden under clothes)."""
        touching = self.faces_touching(deleted)
        keep = [k for k, t in enumerate(touching) if not t]
        self.faces = [self.faces[k] for k in keep]
        self.face_uvs = [self.face_uvs[k] for k in keep]


class Garment:
    """A MakeHuman garment fitted to the body: vertices, faces, uv per corner, link weights."""

    def __init__(self, name, vertices, faces, face_uvs, weights, deleted):
        self.name = name
        self.vertices = vertices
        self.faces = faces
        self.face_uvs = face_uvs
        self.weights = weights
        self.deleted = deleted


def load_garment(mhclo_path, mh):
    """Fit a MakeHuman garment (.mhclo + its .obj) to the loaded body: each garment vertex is a
    weighted sum of three base-mesh vertices plus a scaled offset; its skin weights are the same
    weighted sum of theirs. Returns a Garment (with the base vertices it hides, `deleted`)."""
    if not os.path.isfile(mhclo_path):
        raise FileNotFoundError(f"garment not found: {mhclo_path}")
    refs, deleted, scales, obj_file = [], [], {}, None
    mode = None
    with open(mhclo_path, encoding="utf-8") as f:
        for line in f:
            words = line.split()
            if not words or words[0].startswith("#"):
                continue
            key = words[0]
            if key in ("x_scale", "y_scale", "z_scale"):
                scales[key[0]] = (int(words[1]), int(words[2]), float(words[3]))
            elif key == "obj_file":
                obj_file = words[1]
            elif key == "verts":
                mode = "verts"
            elif key == "delete_verts":
                mode = "delete"
            elif mode == "verts" and len(words) == 9:
                refs.append(
                    (
                        int(words[0]),
                        int(words[1]),
                        int(words[2]),
                        float(words[3]),
                        float(words[4]),
                        float(words[5]),
                        float(words[6]),
                        float(words[7]),
                        float(words[8]),
                    )
                )
            elif mode == "verts" and len(words) == 1:
                refs.append((int(words[0]), 0, 0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
            elif mode == "delete":
                i = 0
                while i < len(words):
                    if i + 2 < len(words) and words[i + 1] == "-":
                        deleted.extend(range(int(words[i]), int(words[i + 2]) + 1))
                        i += 3
                    else:
                        deleted.append(int(words[i]))
                        i += 1
            # Other keys may sit inside the verts section (long01.mhclo has its "material" line
            # after "verts 0"): they are skipped, the section goes on.
    if obj_file is None or not refs:
        raise ValueError(f"{mhclo_path}: not a MakeHuman clothes file (no obj_file or verts)")
    gverts, guvs, gfaces, gface_uvs = _read_obj(os.path.join(os.path.dirname(mhclo_path), obj_file))
    if len(gverts) != len(refs):
        raise ValueError(f"{mhclo_path}: {len(refs)} fitted vertices but {obj_file} has {len(gverts)}")
    raw = mh.raw_vertices
    scale = np.ones(3)
    for axis, k in (("x", 0), ("y", 1), ("z", 2)):
        if axis in scales:
            a, b, ref = scales[axis]
            scale[k] = abs(raw[a, k] - raw[b, k]) / ref
    r = np.array(refs)
    idx = r[:, :3].astype(int)
    w = r[:, 3:6]
    offsets = r[:, 6:9] * scale
    fitted_raw = np.einsum("nk,nkd->nd", w, raw[idx]) + offsets
    vertices = mh.raw_to_world(fitted_raw)
    # The three reference weights may be negative (a point outside their triangle): skin weights
    # may not, as Blender's Armature modifier drops them (and renormalises what is left).
    weights = np.clip(np.einsum("nk,nkl->nl", w, mh.all_weights[idx]), 0.0, None)
    weights /= np.maximum(weights.sum(axis=1, keepdims=True), 1e-12)
    uv_list = [[guvs[t].tolist() if t >= 0 else [0.0, 0.0] for t in tex] for tex in gface_uvs]
    return Garment(os.path.splitext(os.path.basename(mhclo_path))[0], vertices, gfaces, uv_list, weights, deleted)


def _read_obj(path, group=None):
    """Vertices, UVs, faces and face UV indices of an OBJ file; with `group`, only the faces of
    that group (the vertex list stays whole, so face indices keep their meaning)."""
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
            elif line.startswith("f ") and (group is None or current == group):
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
    paths = {
        k: os.path.join(asset_dir, f)
        for k, f in (("obj", "base.obj"), ("skel", "default.mhskel"), ("weights", "default_weights.mhw"))
    }
    for k, p in paths.items():
        if not os.path.isfile(p):
            raise FileNotFoundError(f"MakeHuman asset missing: {p}")
    all_verts, all_uvs, faces, face_uvs = _read_obj(paths["obj"], group="body")
    if not faces:
        raise ValueError(f"{paths['obj']}: no faces in group 'body'")
    with open(paths["skel"], encoding="utf-8") as f:
        skel = json.load(f)
    with open(paths["weights"], encoding="utf-8") as f:
        mhw = json.load(f)["weights"]

    raw = np.asarray(all_verts, dtype=float)
    all_z = _to_z_up(raw)
    used = np.array(sorted({i for face in faces for i in face}))
    ground = all_z[used, 2].min()

    # Merge the MakeHuman bones' weights into our links (all base vertices, helpers included:
    # garments are fitted to helper vertices too).
    link_of = {}
    for bone in skel["bones"]:
        b = bone
        while b is not None and b not in BONE_LINKS:
            b = skel["bones"][b]["parent"]
        link_of[bone] = BONE_LINKS.get(b, "pelvis") if b else "pelvis"
    col = {n: i for i, n in enumerate(retarget.LINKS_17)}
    all_weights = np.zeros((len(raw), len(retarget.LINKS_17)))
    for bone, pairs in mhw.items():
        if bone not in link_of:
            continue
        c = col[link_of[bone]]
        for vi, w in pairs:
            all_weights[vi, c] += w
    total = all_weights.sum(axis=1)
    orphan = total < 1e-9
    if orphan.any():  # give unweighted vertices their nearest weighted neighbour's link
        weighted = np.where(~orphan)[0]
        for vi in np.where(orphan)[0]:
            j = weighted[np.argmin(np.linalg.norm(all_z[weighted] - all_z[vi], axis=1))]
            all_weights[vi] = all_weights[j]
        total = all_weights.sum(axis=1)
    all_weights /= total[:, None]

    def make(s):
        def raw_to_world(r):
            return (_to_z_up(r) - [0.0, 0.0, ground]) * s

        world = raw_to_world(raw)
        # Joint points: centres of their vertex groups (helpers included, as MakeHuman does).
        points = {name: world[idx].mean(axis=0) for name, idx in skel["joints"].items()}
        return raw_to_world, world, points

    raw_to_world, world, points = make(1.0)
    remap = np.full(len(raw), -1, dtype=int)
    remap[used] = np.arange(len(used))
    faces = [[int(remap[i]) for i in face] for face in faces]
    uv_list = [[all_uvs[t].tolist() if t >= 0 else [0.0, 0.0] for t in tex] for tex in face_uvs]
    weights = all_weights[used]
    body = _body_from_points(points, world[used], weights)
    if leg_length is not None:
        raw_to_world, world, points = make(leg_length / retarget.body_leg_length(body))
        body = _body_from_points(points, world[used], weights)
    return MakeHumanBody(world[used], faces, uv_list, weights, body, world, all_weights, used, raw_to_world, raw)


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
