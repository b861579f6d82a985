# Camera from Floor Lines in the scene: the lines are the scene's annotation strokes (the Annotate
# tool, drawn looking through the camera), one layer per direction; each stroke's points are seen
# through the scene camera as image points and fitted with a segment. The camera keeps its place
# and heading and gets the lines' focal length, pitch and roll; the strokes are moved onto the new
# camera's rays so that they stay on the footage's lines (and a second run reads the same lines).
import numpy as np
from mathutils import Vector

from ..core import camera_lines, pose_math
from . import camera as camera_module
from . import compat


def _stroke_frame(layer, frame):
    frames = sorted(layer.frames, key=lambda f: f.frame_number)
    before = [f for f in frames if f.frame_number <= frame]
    return before[-1] if before else (frames[0] if frames else None)


def line_layers(scene):
    """[(layer name, [stroke, ...])] of the visible annotation layers holding strokes at the current
    frame (strokes of two points or more), in the layers' order."""
    data = compat.scene_annotation(scene)
    out = []
    if data is None:
        return out
    for layer in data.layers:
        if compat.annotation_layer_hidden(layer):
            continue
        frame = _stroke_frame(layer, scene.frame_current)
        strokes = [s for s in frame.strokes if len(s.points) >= 2] if frame is not None else []
        if strokes:
            out.append((layer.info, strokes))
    return out


def segment(camera, stroke):
    """The image segment (2x2) a stroke draws through `camera`: its points' best line, between
    the extreme points' feet on it."""
    pts = np.array([tuple(p.co) for p in stroke.points], dtype=float)
    uv, z = pose_math.project(camera, pts)
    if (z <= 0).any():
        raise camera_lines.CameraLinesError("a line is drawn behind the camera: draw the lines looking through it")
    centre = uv.mean(axis=0)
    _, _, vt = np.linalg.svd(uv - centre)
    direction = vt[0]
    t = (uv - centre) @ direction
    return np.array([centre + t.min() * direction, centre + t.max() * direction])


def from_scene(scene, second="FLOOR"):
    """(result, uncertainty, groups of image segments, the camera they were read through, the two
    layers' names) from the scene's first two line layers and its camera."""
    if scene.camera is None or scene.camera.type != "CAMERA":
        raise camera_lines.CameraLinesError(
            "No camera: the scene needs a camera looking at the footage (Kagami > Footage)"
        )
    layers = line_layers(scene)
    if len(layers) < 2:
        raise camera_lines.CameraLinesError(
            f"two annotation layers with lines are needed, one per direction (found {len(layers)}): draw the lines "
            "of one floor direction with the Annotate Line tool looking through the camera, then add a layer for the "
            "perpendicular direction"
        )
    camera = camera_module.read_camera(scene.camera, scene)
    groups = [[segment(camera, s) for s in strokes] for _, strokes in layers[:2]]
    w, h = camera["width"], camera["height"]
    result = camera_lines.solve(groups[0], groups[1], w, h, second, camera["cx"], camera["cy"])
    spread = camera_lines.uncertainty(groups[0], groups[1], w, h, second, camera["cx"], camera["cy"])
    return result, spread, groups, camera, [name for name, _ in layers[:2]]


def apply(scene, result, camera):
    """The scene camera with the lines' focal length, pitch and roll, its place and heading kept;
    the annotation strokes moved onto the new camera's rays at their depth."""
    m = np.asarray(camera["world_to_camera"], dtype=float)
    eye = -m[:3, :3].T @ m[:3, 3]
    axis = m[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    yaw = float(np.degrees(np.arctan2(axis[1], axis[0])))
    new = dict(camera)
    new["fx"] = new["fy"] = result["fx"]
    new["world_to_camera"] = camera_lines.world_to_camera(result["rotation"], eye, yaw).tolist()
    strokes = [s for _, layer_strokes in line_layers(scene) for s in layer_strokes]
    moved = []
    for stroke in strokes:
        pts = np.array([tuple(p.co) for p in stroke.points], dtype=float)
        uv, depth = pose_math.project(camera, pts)
        rays = np.stack([(uv[:, 0] - new["cx"]) / new["fx"], (uv[:, 1] - new["cy"]) / new["fy"], np.ones(len(uv))], 1)
        r = np.asarray(new["world_to_camera"], dtype=float)[:3, :3]
        moved.append((stroke, eye + (rays * depth[:, None]) @ r))
    camera_module.apply_camera(scene.camera, new, scene)
    for stroke, points in moved:
        for p, co in zip(stroke.points, points):
            p.co = Vector(co.tolist())
    return new


def summary(result, spread, groups, names):
    return (
        f"Camera from Floor Lines: focal {result['fx']:.0f} px ± {100 * spread['fx_share']:.1f} %, "
        f"pitch {result['pitch_deg']:.1f}° ± {spread['pitch_deg']:.1f}, roll {result['roll_deg']:.1f}° ± "
        f"{spread['roll_deg']:.1f} from {len(groups[0])} + {len(groups[1])} lines ('{names[0]}', '{names[1]}'; "
        f"the worst misses their meeting point by {result['misfit_deg']:.1f}°); place and heading kept "
        "(Camera from Person with Keep Focal finds the height)"
    )
