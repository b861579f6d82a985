# Body dimensions the artist edits (a link's length, the shoulders' and hips' width) as changes of
# a contract body, and the dimensions BlazePose's world landmarks measure on the person, for Fit
# Body to Landmarks. Pure numpy: the rig follows through blender/body.py.
import copy

import numpy as np

from . import pose_math

ON_TIP = 1e-3  # a child's joint this close to its parent's tip sits on it (moves with the tip)

# Widths between the joints of a left/right pair of links with one parent, by BlazePose's landmarks
# of those joints (docs/landmarks.md: the person's left is the body's "_l").
WIDTHS = {
    "shoulders": ("upperarm_l", "upperarm_r", 11, 12),
    "hips": ("thigh_l", "thigh_r", 23, 24),
}
# A link's length from its joint's landmark to the next one, per side (left, right).
LENGTHS = {
    "upperarm": ((11, 13), (12, 14)),
    "forearm": ((13, 15), (14, 16)),
    "thigh": ((23, 25), (24, 26)),
    "shin": ((25, 27), (26, 28)),
    "foot": ((27, 31), (28, 32)),  # ankle to the foot's index toe: the link's tip
}
# The trunk from the hips' centre to the shoulders' centre is the chain of these links (scaled
# together; neck and head keep their lengths, hands too: no landmark marks a fingertip).
TRUNK_LINKS = ("pelvis", "spine", "chest")
MIN_VISIBILITY = 0.5
MIN_SCORE = 0.5
MIN_SAMPLES = 5


class BodyFitError(ValueError):
    """Why the body cannot be changed or fitted, in one line."""


def _links(body):
    return {link["name"]: link for link in body["links"]}


def _children(body, name):
    return [link for link in body["links"] if link.get("parent") == name]


def link_length(body, name):
    return float(np.linalg.norm(np.asarray(_links(body)[name]["tip"], dtype=float)))


def with_link_length(body, name, length):
    """A copy of `body` whose link `name` is `length` long along its direction; the children whose
    joint sits on its tip move with the tip (with their subtrees, which hang off them)."""
    if not np.isfinite(length) or length <= 0:
        raise BodyFitError(f"{name}: the length must be a positive number of metres, not {length!r}")
    out = copy.deepcopy(body)
    links = _links(out)
    if name not in links:
        raise BodyFitError(f"the body has no link {name!r}")
    tip = np.asarray(links[name]["tip"], dtype=float)
    old = float(np.linalg.norm(tip))
    if old < 1e-9:
        raise BodyFitError(f"{name}: a link of zero length has no direction to lengthen along")
    new_tip = tip * (length / old)
    for child in _children(out, name):
        offset = np.asarray(child["offset"], dtype=float)
        if np.linalg.norm(offset - tip) < ON_TIP:
            child["offset"] = [round(float(v), 6) for v in offset + (new_tip - tip)]
    links[name]["tip"] = [round(float(v), 6) for v in new_tip]
    return out


def width_pair(body, which):
    """The (left, right) links of a WIDTHS entry when the body has both with one parent, else None."""
    left, right = WIDTHS[which][:2]
    links = _links(body)
    if left not in links or right not in links:
        return None
    if links[left].get("parent") is None or links[left].get("parent") != links[right].get("parent"):
        return None
    return left, right


def width(body, which):
    """Distance between the joints of the pair (the shoulders' or the hips' joint centres)."""
    pair = width_pair(body, which)
    if pair is None:
        raise BodyFitError(f"this body has no {which} pair ({' and '.join(WIDTHS[which][:2])} on one parent)")
    links = _links(body)
    a, b = (np.asarray(links[n]["offset"], dtype=float) for n in pair)
    return float(np.linalg.norm(a - b))


def with_width(body, which, value):
    """A copy of `body` with the pair's joints `value` apart, each moved by half the change along
    the line between them (their subtrees with them)."""
    current = width(body, which)
    if not np.isfinite(value) or value <= 0:
        raise BodyFitError(f"{which}: the width must be a positive number of metres, not {value!r}")
    if current < 1e-9:
        raise BodyFitError(f"{which}: the two joints coincide, so there is no line to widen along")
    out = copy.deepcopy(body)
    links = _links(out)
    left, right = width_pair(out, which)
    a = np.asarray(links[left]["offset"], dtype=float)
    b = np.asarray(links[right]["offset"], dtype=float)
    unit = (a - b) / current
    shift = unit * (value - current) / 2
    links[left]["offset"] = [round(float(v), 6) for v in a + shift]
    links[right]["offset"] = [round(float(v), 6) for v in b - shift]
    return out


def trunk_length(body):
    """Hips' centre to shoulders' centre in the rest pose (the chain TRUNK_LINKS carries)."""
    _, joints, _ = pose_math.world_frames(body, pose_math.identity_pose(body))
    names = [link["name"] for link in body["links"]]
    hips = [names.index(n) for n in WIDTHS["hips"][:2]]
    shoulders = [names.index(n) for n in WIDTHS["shoulders"][:2]]
    return float(np.linalg.norm(joints[shoulders].mean(axis=0) - joints[hips].mean(axis=0)))


def with_trunk_length(body, value):
    """A copy of `body` whose TRUNK_LINKS (and the shoulders' height on the chest) are scaled by
    one factor so that the hips' centre is `value` from the shoulders' centre."""
    if not np.isfinite(value) or value <= 0:
        raise BodyFitError(f"trunk: the length must be a positive number of metres, not {value!r}")
    out = body
    for _ in range(20):  # the hips' offset on the pelvis does not scale: a few steps close the gap
        current = trunk_length(out)
        if abs(current - value) < 1e-5:
            break
        factor = value / current
        for name in TRUNK_LINKS:
            out = with_link_length(out, name, link_length(out, name) * factor)
        links = _links(out)
        for name in WIDTHS["shoulders"][:2]:
            offset = np.asarray(links[name]["offset"], dtype=float)
            chest_tip = np.asarray(links[links[name]["parent"]]["tip"], dtype=float)
            axis = chest_tip / max(np.linalg.norm(chest_tip), 1e-9)
            along = offset @ axis
            links[name]["offset"] = [round(float(v), 6) for v in offset + axis * along * (factor - 1)]
    return out


def fits_landmarks(body):
    """The WIDTHS and LENGTHS entries this body's links allow, and the trunk when it has it."""
    links = _links(body)
    widths = [w for w in WIDTHS if width_pair(body, w) is not None]
    lengths = [s for s in LENGTHS if f"{s}_l" in links and f"{s}_r" in links]
    trunk = all(n in links for n in TRUNK_LINKS) and len(widths) == 2
    return widths, lengths, trunk


def dimensions(body):
    """{dimension: metres} of every WIDTHS, LENGTHS (both sides' mean) and trunk entry the body has."""
    widths, lengths, trunk = fits_landmarks(body)
    out = {w: width(body, w) for w in widths}
    out.update({n: (link_length(body, n + "_l") + link_length(body, n + "_r")) / 2 for n in lengths})
    if trunk:
        out["trunk"] = trunk_length(body)
    return out


def measure(frames, first=None, last=None):
    """Dimensions of the person from BlazePose's world landmarks (metres) over the frames of a
    kagami-landmarks/1 file within [first, last]: per dimension the median over every frame where
    the network found the person (score >= MIN_SCORE) and both landmarks are visible
    (>= MIN_VISIBILITY), both sides pooled. {name: (metres, samples)}; a dimension seen in fewer
    than MIN_SAMPLES frames is left out."""
    world, vis = [], []
    for f in frames:
        if first is not None and f["frame"] < first or last is not None and f["frame"] > last:
            continue
        if f.get("score", 0.0) < MIN_SCORE or not f.get("world") or not f.get("points"):
            continue
        world.append(np.asarray(f["world"], dtype=float))
        vis.append(np.asarray(f["points"], dtype=float)[:, 3])
    out = {}
    if not world:
        return out
    world, vis = np.array(world), np.array(vis)
    seen = vis >= MIN_VISIBILITY

    def pooled(pairs):
        values = []
        for a, b in pairs:
            ok = seen[:, a] & seen[:, b]
            values.extend(np.linalg.norm(world[ok, a] - world[ok, b], axis=1).tolist())
        return values

    for name, (_, _, a, b) in WIDTHS.items():
        out[name] = pooled([(a, b)])
    for name, pairs in LENGTHS.items():
        out[name] = pooled(pairs)
    ok = seen[:, [11, 12, 23, 24]].all(axis=1)
    mid = lambda i, j: (world[ok, i] + world[ok, j]) / 2  # noqa: E731
    out["trunk"] = np.linalg.norm(mid(11, 12) - mid(23, 24), axis=1).tolist()
    return {k: (float(np.median(v)), len(v)) for k, v in out.items() if len(v) >= MIN_SAMPLES}


def fit(body, measured):
    """The body with every dimension `measured` holds that its links allow: (new body, changes),
    changes a list of (dimension, before, after) in metres. Lengths apply to both sides."""
    widths, lengths, trunk = fits_landmarks(body)
    changes = []
    out = body
    if trunk and "trunk" in measured:
        before = trunk_length(out)
        out = with_trunk_length(out, measured["trunk"][0])
        changes.append(("trunk", before, trunk_length(out)))
    for name in widths:
        if name in measured:
            before = width(out, name)
            out = with_width(out, name, measured[name][0])
            changes.append((name, before, width(out, name)))
    for name in lengths:
        if name in measured:
            before = (link_length(out, f"{name}_l") + link_length(out, f"{name}_r")) / 2
            for side in ("_l", "_r"):
                out = with_link_length(out, name + side, measured[name][0])
            changes.append((name, before, measured[name][0]))
    if not changes:
        raise BodyFitError(
            "no dimension could be fitted: the landmarks show no joint pair clearly in enough frames "
            f"(each needs {MIN_SAMPLES} frames with both joints visible), or the body has none of the links"
        )
    return out, changes
