# BVH motion capture reader (any channel order) with forward kinematics in Blender's world axes
# (BVH is Y up, facing +Z; Blender is Z up: the mapping (x, y, z) -> (x, -z, y) keeps the performer's
# left at +X and turns the forward +Z into -Y, as the default body faces).
import numpy as np

from . import pose_math

# Vector mapping BVH (Y up) -> Blender (Z up).
Z_UP_FROM_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

_CHANNELS = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"}


class BvhError(ValueError):
    pass


class BvhJoint:
    __slots__ = ("name", "parent", "offset", "channels", "channel_index", "end_site")

    def __init__(self, name, parent, offset):
        self.name = name
        self.parent = parent  # index, -1 for the root
        self.offset = np.asarray(offset, dtype=float)  # BVH axes
        self.channels = []
        self.channel_index = 0  # first column of this joint's channels in a frame row
        self.end_site = None  # End Site offset (BVH axes), if any


class Bvh:
    """A parsed BVH file: joints (parents before children), frame_time (s), motion [frames, channels]."""

    def __init__(self, path, joints, frame_time, motion, scale=1.0):
        self.path = path
        self.joints = joints
        self.frame_time = frame_time
        self.motion = motion
        self.scale = scale
        self.index = {j.name: i for i, j in enumerate(joints)}

    @property
    def frame_count(self):
        return self.motion.shape[0]

    @property
    def fps(self):
        return 1.0 / self.frame_time

    def joint(self, name):
        i = self.index.get(name)
        if i is None:
            raise BvhError(f"{self.path}: no joint named {name!r}")
        return self.joints[i]

    def rest_positions(self):
        """Rest joint positions [n,3] (Blender axes, metres × scale), the root at its offset."""
        out = np.zeros((len(self.joints), 3))
        for i, j in enumerate(self.joints):
            off = Z_UP_FROM_Y_UP @ j.offset * self.scale
            out[i] = off if j.parent < 0 else out[j.parent] + off
        return out

    def end_site_rest(self, name):
        j = self.joint(name)
        if j.end_site is None:
            raise BvhError(f"{self.path}: joint {name!r} has no End Site")
        return self.rest_positions()[self.index[name]] + Z_UP_FROM_Y_UP @ j.end_site * self.scale

    def pose(self, frame):
        """World rotations [n,3,3] and joint positions [n,3] at a 0-based frame, Blender axes."""
        if not 0 <= frame < self.frame_count:
            raise BvhError(f"{self.path}: frame {frame} outside 0..{self.frame_count - 1}")
        row = self.motion[frame]
        n = len(self.joints)
        rot = np.zeros((n, 3, 3))
        pos = np.zeros((n, 3))
        for i, j in enumerate(self.joints):
            translation = j.offset.copy()
            r_local = np.eye(3)
            for k, ch in enumerate(j.channels):
                value = row[j.channel_index + k]
                axis = ch[0]
                if ch.endswith("position"):
                    translation["XYZ".index(axis)] += value
                else:
                    r_local = r_local @ pose_math._axis_matrix(axis, np.radians(value))
            # Change of basis of the local rotation and the translation into Z-up axes.
            r_local = Z_UP_FROM_Y_UP @ r_local @ Z_UP_FROM_Y_UP.T
            t = Z_UP_FROM_Y_UP @ translation * self.scale
            if j.parent < 0:
                rot[i] = r_local
                pos[i] = t
            else:
                rot[i] = rot[j.parent] @ r_local
                pos[i] = pos[j.parent] + rot[j.parent] @ t
        return rot, pos


def _tokens(text):
    for line_no, line in enumerate(text.splitlines(), 1):
        for tok in line.split():
            yield line_no, tok


def read_bvh(path, scale=1.0):
    """Parse a BVH file; raises BvhError naming the file and line on malformed input."""
    try:
        with open(path, "r", encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError as e:
        raise BvhError(f"{path}: cannot read BVH file: {e.strerror}") from None
    head, sep, motion_text = text.partition("MOTION")
    if not sep:
        raise BvhError(f"{path}: not a BVH file (no MOTION section)")
    toks = list(_tokens(head))
    pos = 0

    def take(expect=None):
        nonlocal pos
        if pos >= len(toks):
            raise BvhError(f"{path}: unexpected end of HIERARCHY" + (f" (expected {expect})" if expect else ""))
        line, tok = toks[pos]
        pos += 1
        if expect is not None and tok != expect:
            raise BvhError(f"{path}: line {line}: expected {expect!r}, found {tok!r}")
        return line, tok

    def take_floats(n):
        vals = []
        for _ in range(n):
            line, tok = take()
            try:
                vals.append(float(tok))
            except ValueError:
                raise BvhError(f"{path}: line {line}: expected a number, found {tok!r}") from None
        return vals

    take("HIERARCHY")
    joints = []
    channel_count = 0
    line, tok = take()
    if tok != "ROOT":
        raise BvhError(f"{path}: line {line}: expected ROOT, found {tok!r}")
    stack = []  # joint indices; None marks an End Site block
    _, name = take()
    pending = (name, -1)
    while True:
        # a joint block: { OFFSET x y z CHANNELS n ... (JOINT|End Site|})* }
        name, parent = pending
        take("{")
        take("OFFSET")
        joint = BvhJoint(name, parent, take_floats(3))
        take("CHANNELS")
        line, tok = take()
        try:
            n = int(tok)
        except ValueError:
            raise BvhError(f"{path}: line {line}: channel count {tok!r} is not an integer") from None
        for _ in range(n):
            line, ch = take()
            if ch not in _CHANNELS:
                raise BvhError(f"{path}: line {line}: unknown channel {ch!r}")
            joint.channels.append(ch)
        joint.channel_index = channel_count
        channel_count += n
        joints.append(joint)
        stack.append(len(joints) - 1)
        pending = None
        while pending is None:
            line, tok = take()
            if tok == "JOINT":
                _, name = take()
                pending = (name, stack[-1])
            elif tok == "End":
                take("Site")
                take("{")
                take("OFFSET")
                joints[stack[-1]].end_site = np.asarray(take_floats(3))
                take("}")
            elif tok == "}":
                stack.pop()
                if not stack:
                    break
            else:
                raise BvhError(f"{path}: line {line}: unexpected {tok!r} in joint {joints[stack[-1]].name}")
        if not stack:
            break
    lines = motion_text.strip().splitlines()
    try:
        frames = int(lines[0].split(":")[1])
        frame_time = float(lines[1].split(":")[1])
    except (IndexError, ValueError):
        raise BvhError(f"{path}: MOTION section needs 'Frames: N' and 'Frame Time: T'") from None
    if frame_time <= 0:
        raise BvhError(f"{path}: Frame Time must be positive, got {frame_time}")
    rows = [ln.split() for ln in lines[2:] if ln.strip()]
    if len(rows) < frames:
        raise BvhError(f"{path}: header says {frames} frames, file has {len(rows)}")
    try:
        motion = np.array([[float(x) for x in r] for r in rows[:frames]], dtype=float)
    except ValueError:
        raise BvhError(f"{path}: MOTION rows must be numbers") from None
    if motion.ndim != 2 or motion.shape[1] != channel_count:
        raise BvhError(f"{path}: each frame needs {channel_count} values, found {motion.shape[1:] or 'ragged rows'}")
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise BvhError(f"{path}: joint names are not unique")
    return Bvh(path, joints, frame_time, motion, scale)
