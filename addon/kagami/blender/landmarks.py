# Body landmarks in the scene: the kagami-landmarks/1 file kept beside the .blend (made once for
# the footage and range, reused while fresh), the native pass run in its own thread with progress
# and cancel, and Auto Pose's keys inserted on the artist's action.
import os
import shutil
import tempfile
import threading

import bpy

from .. import native
from ..core import shot_io
from . import body as body_module
from . import camera as camera_module
from . import fcurves
from . import footage as footage_module
from . import rig as rig_module
from . import solve as solve_module
from .solve import SolveError


def models_dir():
    """The add-on's own copy of the landmark networks (the zip carries them), else None (the
    native module's default: $KAGAMI_MODELS or the build's models folder)."""
    here = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")
    return here if os.path.isdir(here) else None


def cache_path(context):
    """Where the scene's landmarks file lives: beside the saved .blend (NAME_kagami/), else in
    Blender's temporary folder; one file per footage."""
    settings = context.scene.kagami
    footage = settings.footage_source or settings.footage_path  # a constant-rate copy: its original's name
    stem = os.path.splitext(os.path.basename(bpy.path.abspath(footage).rstrip("/\\")))[0] or "footage"
    if bpy.data.filepath:
        folder = os.path.splitext(bpy.data.filepath)[0] + "_kagami"
    else:
        folder = os.path.join(bpy.app.tempdir or tempfile.gettempdir(), "kagami")
    return os.path.join(folder, f"{stem}.landmarks.json")


def _keyed_poses(rig, action, begin, end):
    frames = fcurves.key_frames(rig, action, (begin, end)) if action is not None else []
    modes = fcurves.remembered_modes(rig)
    return frames, (fcurves.poses_at(rig, action, frames, modes) if frames else [])


def landmark_shot(context, shot_path):
    """The scene as a shot for the landmark pass, and whether its keys may crop: with fewer than
    two keys the rig's current pose stands at both ends of the range (the file format wants two)
    and the pass crops from the detector and the previous frame only."""
    scene = context.scene
    solve_module.footage_path(context)
    if scene.camera is None:
        raise SolveError("No camera: the scene needs a camera looking at the footage (Kagami > Footage)")
    rig = solve_module.find_rig(context)
    begin, end = solve_module.solve_range(context)
    action = solve_module.artist_action(rig)
    frames, poses = _keyed_poses(rig, action, begin, end)
    use_keys = len(frames) >= 2
    if not use_keys:
        pose = rig_module.get_pose(rig)
        frames, poses = [begin, max(end, begin + 1)], [pose, pose]
    try:
        shot = shot_io.build_shot(
            footage=shot_io.footage_path_for(shot_path, solve_module.footage_path(context)),
            first_frame=scene.kagami.footage_first_frame,
            frames=(begin, max(end, begin + 1)),
            fps=scene.render.fps / scene.render.fps_base,
            camera=camera_module.read_camera(scene.camera, scene),
            body=body_module.body_from_rig(rig),
            keyframes=[{"frame": f, **p} for f, p in zip(frames, poses)],
            footage_fields=footage_module.shot_footage_fields(scene, shot_path),
        )
    except (ValueError, shot_io.FormatError) as exc:
        raise SolveError(f"The shot is not valid: {exc}") from None
    return shot, use_keys


class LandmarkRun:
    """One landmark pass (or none, when the scene's file is fresh), in a thread of its own."""

    def __init__(self, context, force=False):
        self.kn = native.require("landmarks", "landmarks_staleness", "pose_from_landmarks")
        self.path = cache_path(context)
        self.folder = tempfile.mkdtemp(prefix="kagami-landmarks-")
        self.shot_path = os.path.join(self.folder, "shot.json")
        try:
            self.shot, use_keys = landmark_shot(context, self.shot_path)
            shot_io.write_json(self.shot_path, self.shot)
        except Exception:
            self.close()
            raise
        self.state = {"state": "running", "fraction": 0.0, "message": "landmarks: starting"}
        self._cancel = False
        if not force and self.fresh():
            self.state = {"state": "done", "fraction": 1.0, "message": "landmarks: up to date"}
            self.thread = None
            return
        os.makedirs(os.path.dirname(self.path), exist_ok=True)
        self.thread = threading.Thread(target=self._run, args=(use_keys,), daemon=True)
        self.thread.start()

    def fresh(self):
        if not os.path.isfile(self.path):
            return False
        try:
            return not self.kn.landmarks_staleness(self.path, self.shot_path, models_dir=models_dir())
        except ValueError:
            return False  # not a valid landmarks file: made again

    def _progress(self, p):
        self.state = {"state": "running", "fraction": p.get("fraction", 0.0), "message": p.get("message", "")}
        return not self._cancel

    def _run(self, use_keys):
        try:
            self.kn.landmarks(
                self.shot_path, self.path, models_dir=models_dir(), progress=self._progress, use_keys=use_keys
            )
            self.state = {"state": "done", "fraction": 1.0, "message": "landmarks: done"}
        except Exception as exc:  # reported by the operator; nothing was written
            cancelled = self._cancel or type(exc).__name__ == "SolveCancelled"
            self.state = {"state": "cancelled" if cancelled else "failed", "fraction": 0.0, "message": str(exc)}

    def cancel(self):
        self._cancel = True

    def wait(self):
        if self.thread is not None:
            self.thread.join()

    def close(self):
        shutil.rmtree(self.folder, ignore_errors=True)


def fit_frame(context, rig, landmarks_path, frame):
    """Auto Pose at one frame: (pose, result dict). The prior is what the artist's keys give at
    that frame when there are keys on both sides of it."""
    kn = native.require("pose_from_landmarks")
    scene = context.scene
    action = solve_module.artist_action(rig)
    prior = None
    if action is not None:
        keyed = fcurves.key_frames(rig, action)
        if any(k < frame for k in keyed) and any(k > frame for k in keyed):
            prior = fcurves.pose_at(rig, action, frame, fcurves.remembered_modes(rig))
    try:
        result = kn.pose_from_landmarks(
            landmarks_path, frame, body_module.body_from_rig(rig), camera_module.read_camera(scene.camera, scene), prior
        )
    except ValueError as exc:
        raise SolveError(str(exc)) from None
    return result["pose"], result


def insert_key(rig, pose, frame):
    """Poses the rig as `pose` and keys every Kagami bone's rotation (and the root's location) at
    `frame` on the rig's action."""
    rig_module.set_pose(rig, pose)
    body = rig_module.body_of(rig)
    root = body["links"][0]["name"]
    for link in body["links"]:
        pb = rig.pose.bones[link["name"]]
        channel = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(
            pb.rotation_mode, "rotation_euler"
        )
        pb.keyframe_insert(channel, frame=frame, group=link["name"])
        if link["name"] == root:
            pb.keyframe_insert("location", frame=frame, group=link["name"])
