# Camera from the person: the native estimate run in a thread of its own over the scene's footage
# and frame range (its landmarks kept in the scene's landmarks file), and the scene camera placed
# from the result in one step.
import json
import math
import os
import threading

from .. import native
from . import body as body_module
from . import camera as camera_module
from . import landmarks as landmarks_module
from . import solve as solve_module
from .solve import SolveError


def person_height(context):
    """(standing height in metres, where it came from): the Kagami rig's, else Body > Height."""
    try:
        rig = solve_module.find_rig(context)
    except SolveError:
        rig = None
    if rig is not None:
        kn = native.require("standing_height")
        try:
            return kn.standing_height(body_module.body_from_rig(rig)), f"the rig '{rig.name}'"
        except ValueError as exc:
            raise SolveError(f"The rig '{rig.name}' is not a valid body: {exc}") from None
    return context.scene.kagami.body_height, "Body > Height"


class CameraRun:
    """One estimate over the scene's footage and range, in a thread of its own."""

    def __init__(self, context, keep_focal=False):
        self.kn = native.require("camera_from_person")
        scene = context.scene
        self.footage = solve_module.footage_path(context)
        self.frames = solve_module.solve_range(context)
        self.first_frame = scene.kagami.footage_first_frame
        self.height, self.height_from = person_height(context)
        self.focal = None
        if keep_focal:
            if scene.camera is None or scene.camera.type != "CAMERA":
                raise SolveError("Keep Focal Length: the scene has no camera whose focal length to keep")
            try:
                self.focal = camera_module.read_camera(scene.camera, scene)["fx"]
            except ValueError as exc:
                raise SolveError(f"Keep Focal Length: {exc}") from None
        self.landmarks = landmarks_module.cache_path(context)
        os.makedirs(os.path.dirname(self.landmarks), exist_ok=True)
        self.state = {"state": "running", "fraction": 0.0, "message": "landmarks: starting"}
        self.result = None
        self._cancel = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _progress(self, p):
        self.state = {"state": "running", "fraction": p.get("fraction", 0.0), "message": p.get("message", "")}
        return not self._cancel

    def _run(self):
        try:
            self.result = self.kn.camera_from_person(
                self.footage,
                self.height,
                first_frame=self.first_frame,
                frames=self.frames,
                landmarks_path=self.landmarks,
                remake_stale=True,
                focal_px=self.focal,
                models_dir=landmarks_module.models_dir(),
                progress=self._progress,
            )
            self.state = {"state": "done", "fraction": 1.0, "message": "camera found"}
        except Exception as exc:  # reported by the operator; the scene is not touched here
            cancelled = self._cancel or type(exc).__name__ == "SolveCancelled"
            self.state = {"state": "cancelled" if cancelled else "failed", "fraction": 0.0, "message": str(exc)}

    def cancel(self):
        self._cancel = True

    def wait(self):
        self.thread.join()


def _show_footage(cam_obj, clip):
    """The footage behind a camera made here (Import Footage does it for the camera it makes)."""
    if clip is None:
        return
    bg = cam_obj.data.background_images.new()
    bg.source = "MOVIE_CLIP"
    bg.clip = clip
    bg.alpha = 1.0
    bg.display_depth = "BACK"
    bg.frame_method = "FIT"
    cam_obj.data.show_background_images = True


def apply(context, result):
    """Place the scene camera (a new one when there is none) as the estimate says; returns it."""
    scene = context.scene
    camera = result["camera"]
    if scene.camera is not None and scene.camera.type == "CAMERA":
        cam_obj = camera_module.apply_camera(scene.camera, camera, scene)
    else:
        cam_obj = camera_module.create_camera(camera, scene=scene)
        _show_footage(cam_obj, scene.kagami.footage_clip)
    cam_obj["kagami_camera_from_person"] = json.dumps(
        {k: result[k] for k in ("estimate", "sd", "focal_fixed", "frames", "person", "report")}
    )
    return cam_obj


def summary(result, height_from):
    """One line for the status bar: what was found and how well."""
    e, sd = result["estimate"], result["sd"]
    width = result["camera"]["width"]
    fov = math.degrees(2 * math.atan(0.5 * width / e["focal_px"]))
    focal = (
        f"focal {e['focal_px']:.0f} px (kept)"
        if result["focal_fixed"]
        else f"focal {e['focal_px']:.0f} px ± {100 * sd['focal_px'] / e['focal_px']:.0f} % ({fov:.0f}° across)"
    )
    person = result["person"]["height_m"]
    used = result["report"]["frames_used"]
    return (
        f"Camera from Person: {focal}, {e['height_m']:.2f} m high ± {100 * sd['height_m']:.0f} cm, "
        f"pitch {e['pitch_deg']:.1f}° ± {sd['pitch_deg']:.1f}, roll {e['roll_deg']:.1f}° ± {sd['roll_deg']:.1f} "
        f"({used} frames, a {person:.2f} m person from {height_from})"
    )
