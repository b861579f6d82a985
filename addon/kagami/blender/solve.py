# Solve glue: gathers the shot from the scene (footage, camera, fitted body, the artist's keys),
# runs the native SolveJob, and applies its motion as a new action in one undoable step.
import json
import os
import shutil
import tempfile

import bpy

from .. import native
from ..core import shot_io
from . import body as body_module
from . import camera as camera_module
from . import compat, fcurves
from . import floor as floor_module
from . import footage as footage_module


class SolveError(RuntimeError):
    """A reason the solve cannot start or finish, worded for the status bar."""


def find_rig(context):
    """The Kagami rig the artist works on: the scene's chosen rig, else the active object."""
    settings = context.scene.kagami
    obj = settings.rig or context.active_object
    if obj is None:
        raise SolveError("No body rig: create one with Kagami > Body > Create Body")
    if not body_module.is_kagami_rig(obj):
        raise SolveError(f"'{obj.name}' is not a rig from Kagami: create one with Kagami > Body > Create Body")
    return obj


def rig_again(pointer, name):
    """The rig a job started on, found again once it ends: by its data (the artist may have
    renamed it meanwhile), else by its name (an undo gives it new data); None once deleted."""
    for obj in bpy.data.objects:
        if obj.as_pointer() == pointer and body_module.is_kagami_rig(obj):
            return obj
    obj = bpy.data.objects.get(name)
    return obj if body_module.is_kagami_rig(obj) else None


def placement_problem(rig):
    """Why the rig's object transform cannot carry a solve (None when it can): the solver's body
    is in metres, so a scale (its own or a parent's) would stretch it, and the keys are read
    through the rig's world matrix at one frame, so a parent that moves would be frozen there."""
    scale = rig.matrix_world.to_scale()
    if max(abs(s - 1.0) for s in scale) > 1e-4:
        shown = " x ".join(f"{s:.3g}" for s in scale)
        return (
            f"'{rig.name}' is scaled ({shown}, with its parents): set its scale to 1 "
            "(the body's size comes from its links, Kagami > Body)"
        )
    parent = rig.parent
    while parent is not None:
        ad = parent.animation_data
        if (ad is not None and (ad.action is not None or len(ad.drivers) or len(ad.nla_tracks))) or len(
            parent.constraints
        ):
            return (
                f"'{rig.name}' is parented to '{parent.name}', which moves: clear the parent "
                "(Object > Parent > Clear and Keep Transformation) to solve the rig's own motion"
            )
        parent = parent.parent
    return None


def artist_action(rig):
    """The artist's keyed action: the assigned one, or the remembered one when the solved action
    is showing."""
    remembered = rig.get("kagami_artist_action")
    ad = rig.animation_data
    current = ad.action if ad else None
    if current is not None and current.get("kagami_solved_from") is None:
        return current
    if remembered and remembered in bpy.data.actions:
        return bpy.data.actions[remembered]
    return None


def solve_range(context):
    scene = context.scene
    settings = scene.kagami
    if settings.use_sub_range:
        begin, end = settings.solve_start, settings.solve_end
    else:
        begin, end = scene.frame_start, scene.frame_end
    if begin > end:
        raise SolveError(f"The solve range [{begin}, {end}] is empty")
    return begin, end


def solve_range_now(context):
    """The solve range as the scene now has it, None when it is empty."""
    try:
        return solve_range(context)
    except SolveError:
        return None


def footage_path(context):
    settings = context.scene.kagami
    if not settings.footage_path:
        raise SolveError("No footage: import a movie or an image sequence first (Kagami > Footage)")
    path = bpy.path.abspath(settings.footage_path)
    probe = path if "%" not in path else os.path.dirname(path)
    if not os.path.exists(probe):
        raise SolveError(f"The footage {path} does not exist any more: import it again")
    return path


# The silhouette weight the Clean Plate option sets (docs/solver.md).
CLEAN_PLATE_SILHOUETTE = 2e-6
# The landmark weight the Body Landmarks option sets; the term's other settings keep their
# defaults, its best measured variant (docs/benchmarks.md, Body landmarks).
BODY_LANDMARKS = 3e-4


def solver_block(settings):
    """The shot's "solver" block from the panel's Mode, Clean Plate, Second Pass and Body Landmarks
    options."""
    if settings.solve_mode != "default":
        return {"mode": settings.solve_mode}  # the paper preset has neither option
    block = {}
    if settings.solve_clean_plate:
        block["silhouette"] = CLEAN_PLATE_SILHOUETTE
    if settings.solve_second_pass:
        block["retrack"] = True
    if settings.solve_landmarks:
        block["landmarks"] = BODY_LANDMARKS
    return block


def build_shot(context, shot_path, frame_range=None):
    """The scene as a kagami-shot/1 dict to be written at shot_path; SolveError when incomplete."""
    scene = context.scene
    footage = footage_path(context)
    if scene.camera is None:
        raise SolveError("No camera: the scene needs a camera looking at the footage (Kagami > Footage)")
    rig = find_rig(context)
    problem = placement_problem(rig)
    if problem:
        raise SolveError(problem)
    action = artist_action(rig)
    begin, end = frame_range or solve_range(context)
    frames = fcurves.key_frames(rig, action, (begin, end)) if action is not None else []
    if len(frames) < 2:
        raise SolveError(
            f"Fewer than two keyframes: {len(frames)} keyed pose(s) of '{rig.name}' in frames "
            f"[{begin}, {end}]; key at least two poses in Pose Mode"
        )
    modes = fcurves.remembered_modes(rig)
    try:
        poses = fcurves.poses_at(rig, action, frames, modes)
    except fcurves.KeyValueError as exc:
        raise SolveError(f"{exc} (in '{action.name}')") from None
    keyframes = [{"frame": f, **pose} for f, pose in zip(frames, poses)]
    try:
        camera = camera_module.read_camera(scene.camera, scene)
        body = body_module.body_from_rig(rig)
        fps = scene.render.fps / scene.render.fps_base
        shot = shot_io.build_shot(
            footage=shot_io.footage_path_for(shot_path, footage),
            first_frame=scene.kagami.footage_first_frame,
            frames=(begin, end),
            fps=fps,
            camera=camera,
            body=body,
            keyframes=keyframes,
            solver=solver_block(scene.kagami),
            footage_fields=footage_module.shot_footage_fields(scene, shot_path),
            floor_z=floor_module.floor_height(scene),
        )
    except (ValueError, shot_io.FormatError) as exc:
        raise SolveError(f"The shot is not valid: {exc}") from None
    return shot, rig, action


class SolveRun:
    """One solve: shot written to a private folder, the native job running in its own thread."""

    def __init__(self, context, interpolate_only=False):
        self.folder = tempfile.mkdtemp(prefix="kagami-solve-")
        self.shot_path = os.path.join(self.folder, "shot.json")
        try:
            self.frame_range = solve_range(context)
            self.shot, rig, action = build_shot(context, self.shot_path, self.frame_range)
            kn = native.require("SolveJob")
        except Exception:
            self.close()
            raise
        self.rig_name = rig.name
        self.rig_pointer = rig.as_pointer()
        self.artist_action_name = action.name
        self.interpolate_only = interpolate_only
        shot_io.write_json(self.shot_path, self.shot)
        try:
            # The landmark term (when on) reads the scene's landmarks file while it is fresh.
            from . import landmarks as landmarks_module

            path = landmarks_module.cache_path(context)
            self.job = kn.SolveJob(
                self.shot_path,
                interpolate_only=interpolate_only,
                landmarks_path=path,
                models_dir=landmarks_module.models_dir(),
            )
            self.job.start()
        except (ValueError, RuntimeError) as exc:
            self.close()
            raise SolveError(f"The solver refused the shot: {exc}") from None
        self.state = {"state": "running", "fraction": 0.0, "message": "starting"}

    def poll(self):
        self.state = dict(self.job.poll())
        return self.state

    def close(self):
        """Remove the private folder once the job has ended (the shot file was read at start)."""
        shutil.rmtree(self.folder, ignore_errors=True)

    def cancel(self):
        self.job.cancel()

    def result(self):
        try:
            return self.job.result()
        except (ValueError, RuntimeError) as exc:
            raise SolveError(f"The solve failed: {exc}") from None


def unseen_notes(motion):
    """The solve report's notes on links in view between two keys but hidden at both, which no
    point track reaches there (the solver's `unseen_at_keys`), one message each."""
    entries = motion.get("report", {}).get("unseen_at_keys", [])
    return [e["message"] for e in entries if isinstance(e, dict) and isinstance(e.get("message"), str)]


def apply_motion(context, rig, motion, artist_action_name, frame_range, label="solved"):
    """Put the motion on the rig as a new action, keeping the artist's action for comparison.

    The artist's action gets a fake user (so it survives while unassigned) and its name is kept
    on the rig; bones switch to QUATERNION mode while the solved action shows (their own modes are
    remembered and come back with Show Keys). A previous solved action of the rig is replaced;
    when the new motion covers only part of it (a sub-range solve from the same keys), its keys
    outside the new range are kept."""
    artist = bpy.data.actions.get(artist_action_name) if artist_action_name else None
    name = f"{rig.name}.{label}"
    old = bpy.data.actions.get(name)
    keep_outside = None
    if old is not None and old.get("kagami_solved_from") is not None:
        old.name = name + ".old"
        old_frames = list(old.get("kagami_frames", frame_range))
        same_keys = artist is not None and old["kagami_solved_from"] == artist.name
        if same_keys and (old_frames[0] < frame_range[0] or old_frames[1] > frame_range[1]):
            keep_outside = (old, tuple(frame_range))
            frame_range = (min(old_frames[0], frame_range[0]), max(old_frames[1], frame_range[1]))
    try:
        action = fcurves.write_solved_action(rig, motion, name, keep_outside)
    except (ValueError, KeyError, shot_io.FormatError) as exc:
        if old is not None:
            old.name = name
        raise SolveError(f"The motion does not fit '{rig.name}': {exc}") from None
    if old is not None and old.get("kagami_solved_from") is not None:
        bpy.data.actions.remove(old)
    action["kagami_solved_from"] = artist.name if artist is not None else ""
    action["kagami_frames"] = list(frame_range)
    if artist is not None:
        artist.use_fake_user = True
        rig["kagami_artist_action"] = artist.name
    rig["kagami_solved_action"] = action.name
    if rig.animation_data is None:
        rig.animation_data_create()
    show_action(rig, "SOLVED")
    return action


def show_action(rig, which):
    """Switch the rig between the artist's keys ("KEYS") and the solved motion ("SOLVED")."""
    modes = fcurves.remembered_modes(rig)
    if which == "SOLVED":
        action = bpy.data.actions.get(rig.get("kagami_solved_action", ""))
        if action is None:
            raise SolveError(f"'{rig.name}' has no solved motion yet: click Solve first")
        current = rig.animation_data.action if rig.animation_data else None
        if current is not None and current.get("kagami_solved_from") is None:
            rig["kagami_artist_action"] = current.name
            current.use_fake_user = True
            modes = {pb.name: pb.rotation_mode for pb in rig.pose.bones}
            rig["kagami_artist_rotation_modes"] = json.dumps(modes)
        elif not modes:
            rig["kagami_artist_rotation_modes"] = json.dumps({pb.name: pb.rotation_mode for pb in rig.pose.bones})
        compat.assign_action(rig, action)
        for pb in rig.pose.bones:
            pb.rotation_mode = "QUATERNION"
    else:
        action = bpy.data.actions.get(rig.get("kagami_artist_action", ""))
        if action is None:
            raise SolveError(f"'{rig.name}' has no keyed action to go back to")
        compat.assign_action(rig, action)
        for pb in rig.pose.bones:
            if pb.name in modes:
                pb.rotation_mode = modes[pb.name]
    return action


def showing(rig):
    ad = rig.animation_data
    if ad is None or ad.action is None:
        return "NONE"
    return "SOLVED" if ad.action.get("kagami_solved_from") is not None else "KEYS"
