# Dressing without Blender: the smooth MakeHuman body reshaped onto a shot's body (the same segment
# dimensions as the solver's cylinders, METHOD.md §5.1), pin weights that keep a garment or hair
# cards on it.
import numpy as np

from . import pose_math, retarget

# Garments and hairstyles of the CC0 MakeHuman assets: option -> (file stem, what it is).
GARMENTS = {
    "casual": ("male_casualsuit02", "T-shirt and jeans"),
    "casual2": ("female_casualsuit01", "T-shirt and jeans (fitted)"),
    "suit": ("male_elegantsuit01", "Suit: jacket and trousers"),
    "blouse-skirt": ("female_elegantsuit01", "Blouse and skirt"),
}
HAIRS = {
    "short02": "Short",
    "bob02": "Bob",
    "ponytail01": "Ponytail",
    "long01": "Long",
}

DEFAULT_TOP = (0.42, 0.06, 0.07)  # colours: a deep red jacket or shirt ...
DEFAULT_BOTTOM = (0.06, 0.07, 0.1)  # ... over charcoal trousers or skirt

PIN_NEAR = 0.012  # m: a garment vertex this close to the skin follows the body exactly ...
PIN_FAR = 0.045  # ... and from this far on it is free cloth; linear in between
HAIR_PIN_NEAR = 0.02  # m from the scalp (the head's own skin)
HAIR_PIN_FAR = 0.06


class DressError(ValueError):
    """What is wrong with a body or a request to dress it, in one line."""


def check_body(body):
    """The dressing maps the MakeHuman body link by link: the body needs the 17 default links."""
    names = {link.get("name") for link in body.get("links", [])}
    missing = [n for n in retarget.LINKS_17 if n not in names]
    if missing:
        raise DressError(
            "dressing needs the 17-link Kagami body (links named pelvis ... foot_r); "
            f"this body has no {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}"
        )
    for link in body["links"]:
        if link["name"] in retarget.LINKS_17 and link["name"] not in ("hand_l", "hand_r", "foot_l", "foot_r"):
            if np.linalg.norm(np.asarray(link["tip"], float)) < 1e-3:
                raise DressError(f"body: link {link['name']} has no length (its tip is at its joint)")


def _rest(body):
    _, joints, tips = pose_math.world_frames(body, pose_math.identity_pose(body))
    names = pose_math.link_names(body)
    return ({n: joints[i] for i, n in enumerate(names)}, {n: tips[i] for i, n in enumerate(names)})


def _mean_radius(link):
    if "radii" in link:
        return 0.5 * (float(link["radii"][0]) + float(link["radii"][1]))
    return float(link.get("radius", 0.05))


class LinkMap:
    """Carries points near one rest link of a source body onto the same link of a target body:
    the source joint onto the target joint, the link's direction turned onto the target's by the
    shortest arc, the part along the segment stretched to the target's length (beyond either end
    it moves rigidly with that end, so far points are not flung away) and the part across it
    scaled by the radii's ratio."""

    def __init__(self, joint_s, tip_s, radius_s, joint_t, tip_t, radius_t):
        ds, dt = tip_s - joint_s, tip_t - joint_t
        self.ls, self.lt = float(np.linalg.norm(ds)), float(np.linalg.norm(dt))
        if self.ls < 1e-6 or self.lt < 1e-6:
            self.axis, self.rot = np.array([0.0, 0.0, 1.0]), np.eye(3)
            self.ls = self.lt = 1.0
        else:
            self.axis, self.rot = ds / self.ls, retarget.min_rotation(ds, dt)
        self.js, self.jt = joint_s, joint_t
        self.across = float(np.clip(radius_t / max(radius_s, 1e-6), 0.5, 2.0))

    def __call__(self, points):
        d = np.asarray(points, float) - self.js
        a = d @ self.axis
        radial = d - np.outer(a, self.axis)
        stretched = np.where(a < 0, a, np.where(a > self.ls, a - self.ls + self.lt, a * (self.lt / self.ls)))
        local = np.outer(stretched, self.axis) + self.across * radial
        return self.jt + local @ self.rot.T


def link_maps(source_body, target_body):
    """A LinkMap per link of LINKS_17 from the source body's rest pose onto the target's."""
    check_body(target_body)
    sj, st = _rest(source_body)
    tj, tt = _rest(target_body)
    s_links = {link["name"]: link for link in source_body["links"]}
    t_links = {link["name"]: link for link in target_body["links"]}
    return [
        LinkMap(sj[n], st[n], _mean_radius(s_links[n]), tj[n], tt[n], _mean_radius(t_links[n]))
        for n in retarget.LINKS_17
    ]


def reshape(vertices, weights, maps):
    """Vertices [n,3] carried by their links' maps, blended by their skin weights [n,17]."""
    v = np.asarray(vertices, float)
    out = np.zeros_like(v)
    for li, carry in enumerate(maps):
        w = weights[:, li]
        sel = w > 1e-6
        if sel.any():
            out[sel] += w[sel, None] * carry(v[sel])
    return out / np.maximum(weights.sum(axis=1), 1e-12)[:, None]


def lower_piece(v, faces):
    """Material index per face: 1 on the garment's lowest connected piece (trousers, skirt), else 0
    (MakeHuman suits are two connected pieces, top and bottom)."""
    parent = np.arange(len(v))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for face in faces:
        r = find(face[0])
        for i in face[1:]:
            parent[find(i)] = r
    roots = np.array([find(i) for i in range(len(v))])
    heights = {r: v[roots == r][:, 2].mean() for r in np.unique(roots)}
    lowest = min(heights.values())
    return [0 if len(heights) == 1 or heights[roots[face[0]]] > lowest else 1 for face in faces]


def vertex_pieces(count, faces, lower):
    """lower_piece's 0/1 per face as 0/1 per vertex (of `count`)."""
    piece = np.zeros(count, dtype=int)
    for face, low in zip(faces, lower):
        piece[face] = low
    return piece


def hem_overlap(vertices, faces, lower, band=0.12):
    """Vertices where a two-piece garment's upper piece hangs over its lower one: the upper
    piece's lowest `band` metres and the lower piece's vertices from just below that hem up."""
    v = np.asarray(vertices, float)
    piece = vertex_pieces(len(v), faces, lower)
    top, bottom = piece == 0, piece == 1
    if not top.any() or not bottom.any():
        return np.zeros(len(v), dtype=bool)
    hem = v[top, 2].min()
    return (top & (v[:, 2] < hem + band)) | (bottom & (v[:, 2] > hem - 0.03))


def nearest_distance(points, cloud, chunk=2048, index=False):
    """Distance from every point [n,3] to the nearest of `cloud` [m,3] (and, with `index`, which
    one it is)."""
    points, cloud = np.asarray(points, float), np.asarray(cloud, float)
    out = np.empty(len(points))
    which = np.empty(len(points), dtype=int)
    c2 = (cloud**2).sum(axis=1)
    for s in range(0, len(points), chunk):
        p = points[s : s + chunk]
        d2 = (p**2).sum(axis=1)[:, None] - 2 * p @ cloud.T + c2[None, :]
        which[s : s + chunk] = d2.argmin(axis=1)
        out[s : s + chunk] = np.sqrt(np.maximum(d2[np.arange(len(p)), which[s : s + chunk]], 0.0))
    return (out, which) if index else out


def pin_weights(vertices, skin, near=PIN_NEAR, far=PIN_FAR):
    """Cloth pin weight per vertex: 1 where it lies on the skin (it moves with the body), falling
    linearly to 0 at `far` (free cloth: a skirt's hem, a jacket's tails, long hair)."""
    d = nearest_distance(vertices, skin)
    return np.clip((far - d) / (far - near), 0.0, 1.0)
