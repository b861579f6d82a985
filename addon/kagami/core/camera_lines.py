# The camera's focal length, pitch and roll from lines the artist marks on the footage: two groups
# of lines that are parallel in the world, the groups perpendicular to each other (two directions
# on the floor, or one on the floor and the vertical). Each group meets at a vanishing point; for
# perpendicular directions d1 ⟂ d2 with K⁻¹v ∝ d, (v1 − c)·(v2 − c) = −f² (square pixels, the
# principal point c known), and the two directions give the floor's normal in the camera.
import numpy as np

NOISE_PX = 1.0  # the uncertainty reported: endpoints moved by this much (a click's precision)
NOISE_TRIALS = 64


class CameraLinesError(ValueError):
    """Why the lines do not determine the camera, in one line."""


def vanishing_point(segments):
    """The least-squares meeting point of image segments [[x1, y1], [x2, y2]] as a homogeneous
    3-vector (unit length), and the largest angle (degrees) by which a segment misses it."""
    lines = []
    for (x1, y1), (x2, y2) in segments:
        line = np.cross([x1, y1, 1.0], [x2, y2, 1.0])
        norm = np.hypot(line[0], line[1])
        if norm < 1e-9:
            raise CameraLinesError("a line has both ends on the same point: draw each line from one end to the other")
        lines.append(line / norm)
    lines = np.array(lines)
    # Homogeneous, so a meeting point at infinity (parallel image lines) is found as well.
    _, _, vt = np.linalg.svd(lines)
    v = vt[-1]
    v = v / np.linalg.norm(v)
    worst = 0.0
    for (x1, y1), (x2, y2) in segments:
        mid = np.array([(x1 + x2) / 2, (y1 + y2) / 2])
        seg = np.array([x2 - x1, y2 - y1])
        to_v = v[:2] - mid * v[2]  # direction from the midpoint towards v (v may be at infinity)
        cos = abs(seg @ to_v) / (np.linalg.norm(seg) * np.linalg.norm(to_v) + 1e-12)
        worst = max(worst, float(np.degrees(np.arccos(min(1.0, cos)))))
    return v, worst


def _direction(v, f, c):
    """The camera-space unit direction of a vanishing point (homogeneous) for focal f."""
    d = np.array([v[0] - c[0] * v[2], v[1] - c[1] * v[2], f * v[2]])
    return d / np.linalg.norm(d)


def solve(group_a, group_b, width, height, second="FLOOR", cx=None, cy=None):
    """The camera from two groups of segments: {"fx", "rotation" (world -> camera, 3x3, the world
    Z up and X along group A's direction), "pitch_deg", "roll_deg", "misfit_deg"}. `second` says
    what group B is: "FLOOR" (on the floor, perpendicular to A) or "VERTICAL"."""
    if len(group_a) < 2 or len(group_b) < 2:
        raise CameraLinesError(
            f"two lines at least in each group are needed (got {len(group_a)} and {len(group_b)}): "
            "draw them as annotation strokes, one layer per group"
        )
    c = np.array([(width - 1) / 2.0 if cx is None else cx, (height - 1) / 2.0 if cy is None else cy])
    va, miss_a = vanishing_point(group_a)
    vb, miss_b = vanishing_point(group_b)
    scale = max(width, height)
    for name, v in (("first", va), ("second", vb)):
        if abs(v[2]) * 50 * scale < np.hypot(v[0], v[1]):  # meeting more than 50 image widths away
            raise CameraLinesError(
                f"the {name} group's lines are parallel in the image too, so they do not fix the focal "
                "length: the camera looks square onto them; mark lines that converge, e.g. ones going "
                "away from the camera"
            )
    pa, pb = va[:2] / va[2], vb[:2] / vb[2]
    f2 = -float((pa - c) @ (pb - c))
    if f2 <= (0.05 * scale) ** 2:
        raise CameraLinesError(
            "the two groups do not look perpendicular from any camera (their vanishing points lie on one "
            "side of the image centre): check that each layer holds one direction only"
        )
    f = float(np.sqrt(f2))
    da, db = _direction(va, f, c), _direction(vb, f, c)
    if second == "VERTICAL":
        up = db
    else:
        up = np.cross(da, db)
        up /= np.linalg.norm(up)
    if up[1] > 0:  # camera y points down the image: the world's up has a negative y in it
        up = -up
    ex = da - up * (da @ up)  # group A's direction, made exactly horizontal
    ex /= np.linalg.norm(ex)
    if ex[2] < 0:  # along A away from the camera rather than towards it
        ex = -ex
    ey = np.cross(up, ex)
    rotation = np.stack([ex, ey, up], axis=1)  # columns: the world's axes in camera coordinates
    pitch, roll = pitch_roll(rotation)
    return {
        "fx": f,
        "rotation": rotation,
        "pitch_deg": pitch,
        "roll_deg": roll,
        "misfit_deg": max(miss_a, miss_b),
        "cx": float(c[0]),
        "cy": float(c[1]),
    }


def pitch_roll(rotation):
    """(pitch, roll) in degrees of a world -> camera rotation (3x3) with the world Z up: the optical
    axis's angle above the horizon and the camera x axis's rise."""
    r = np.asarray(rotation, dtype=float)
    axis_w, x_w = r.T @ np.array([0.0, 0.0, 1.0]), r.T @ np.array([1.0, 0.0, 0.0])
    return float(np.degrees(np.arcsin(np.clip(axis_w[2], -1, 1)))), float(np.degrees(np.arcsin(np.clip(x_w[2], -1, 1))))


def uncertainty(group_a, group_b, width, height, second="FLOOR", cx=None, cy=None, seed=0):
    """Standard deviations of the focal length (share of it), pitch and roll (degrees) when every
    endpoint moves by NOISE_PX (normal, per axis): {"fx_share", "pitch_deg", "roll_deg"}; trials
    the noise makes unsolvable are left out (when most are, the lines barely fix the camera)."""
    rng = np.random.default_rng(seed)
    base = solve(group_a, group_b, width, height, second, cx, cy)
    fs, pitches, rolls = [], [], []
    for _ in range(NOISE_TRIALS):
        noisy = [
            [np.asarray(s, dtype=float) + rng.normal(0, NOISE_PX, (2, 2)) for s in group]
            for group in (group_a, group_b)
        ]
        try:
            r = solve(noisy[0], noisy[1], width, height, second, cx, cy)
        except CameraLinesError:
            continue
        fs.append(r["fx"])
        pitches.append(r["pitch_deg"])
        rolls.append(r["roll_deg"])
    if len(fs) < NOISE_TRIALS // 2:
        return {"fx_share": float("inf"), "pitch_deg": float("inf"), "roll_deg": float("inf")}
    return {
        "fx_share": float(np.std(fs) / base["fx"]),
        "pitch_deg": float(np.std(pitches)),
        "roll_deg": float(np.std(rolls)),
    }


def world_to_camera(rotation, eye, yaw_deg):
    """A 4x4 world_to_camera with the lines' pitch and roll, looking along `yaw_deg` (the optical
    axis's heading on the floor, degrees from +X towards +Y), its centre at `eye`."""
    axis_w = rotation.T @ np.array([0.0, 0.0, 1.0])
    lines_yaw = np.arctan2(axis_w[1], axis_w[0])
    delta = lines_yaw - np.radians(yaw_deg)
    cz, sz = np.cos(delta), np.sin(delta)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    r = rotation @ rz
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = -r @ np.asarray(eye, dtype=float)
    return m
