# Auto Pose: keys proposed from the body landmarks (Pose from Landmarks at the current frame, Auto
# Keys every N frames). Modal while the landmark pass runs (progress bar, Esc); the keys go in at
# the end, in one undo step, so a cancel leaves the action as it was.
import bpy
from bpy.props import BoolProperty, IntProperty

from .. import native
from ..blender import fcurves
from ..blender import landmarks as landmarks_module
from ..blender import solve as solve_module
from ..blender.solve import SolveError
from . import modal

POLL_SECONDS = 0.1


class _LandmarkOperator:
    """Runs (or reuses) the scene's landmark pass, then calls self._apply(context)."""

    bl_options = {"REGISTER", "UNDO"}
    _run = None
    _timer = None

    def _begin(self, context):
        try:
            self._rig = solve_module.find_rig(context)
            self._rig_pointer = self._rig.as_pointer()
            self._frames = self._target_frames(context)
            self._run = landmarks_module.LandmarkRun(context)
        except (native.NativeMissing, SolveError) as exc:
            self.report({"ERROR"}, str(exc))
            return False
        return True

    def _end(self, context):
        run, self._run = self._run, None
        run.close()
        state = run.state["state"]
        if state == "cancelled":
            self.report({"WARNING"}, "Cancelled; the keys are unchanged")
            return {"CANCELLED"}
        if state != "done":
            self.report({"ERROR"}, f"The landmark pass failed: {run.state.get('message') or 'no reason given'}")
            return {"CANCELLED"}
        rig = solve_module.rig_again(self._rig_pointer, self._rig_name)  # renamed meanwhile, or deleted
        if rig is None:
            self.report({"ERROR"}, f"The rig '{self._rig_name}' was deleted while the landmarks were found")
            return {"CANCELLED"}
        self._rig_name = rig.name
        return self._apply(context, run.path)

    def invoke(self, context, event):
        if not self._begin(context):
            return {"CANCELLED"}
        self._rig_name = self._rig.name
        if self._run.thread is None:
            return self._end(context)
        modal.begin(self, context, POLL_SECONDS)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        if not self._begin(context):
            return {"CANCELLED"}
        self._rig_name = self._rig.name
        self._run.wait()
        return self._end(context)

    def modal(self, context, event):
        if event.type == "ESC":
            self._run.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        state = self._run.state
        context.window_manager.progress_update(int(100 * state.get("fraction", 0.0)))
        modal.status(context, f"Auto Pose: {state.get('message', '')}")
        if state["state"] == "running":
            return {"RUNNING_MODAL"}
        modal.end(self, context)
        modal.status(context, None)
        return self._end(context)

    def cancel(self, context):
        if self._run is not None:
            self._run.cancel()
            self._run.wait()
            self._run.close()
            self._run = None
        modal.end(self, context)

    def _fit_and_key(self, context, path, frames):
        """Fits each frame, then keys them all; frames that cannot be fitted are reported."""
        rig = bpy.data.objects[self._rig_name]
        fitted, skipped = [], []
        for frame in frames:
            try:
                pose, result = landmarks_module.fit_frame(context, rig, path, frame)
            except SolveError as exc:
                skipped.append(str(exc))
                continue
            fitted.append((frame, pose, result))
        current = context.scene.frame_current
        for frame, pose, _ in fitted:
            landmarks_module.insert_key(rig, pose, frame)
        context.scene.frame_set(current)
        return fitted, skipped


class KAGAMI_OT_pose_from_landmarks(_LandmarkOperator, bpy.types.Operator):
    """Propose a pose at the current frame from the body landmarks (found once for the footage)
    and key it on the rig, for you to correct. Esc cancels"""

    bl_idname = "kagami.pose_from_landmarks"
    bl_label = "Pose from Landmarks"

    def _target_frames(self, context):
        return [context.scene.frame_current]

    def _apply(self, context, path):
        fitted, skipped = self._fit_and_key(context, path, self._frames)
        if not fitted:
            self.report({"ERROR"}, skipped[0] if skipped else "No pose could be fitted")
            return {"CANCELLED"}
        frame, _, result = fitted[0]
        msg = f"Keyed frame {frame} from {result['landmarks_used']} landmarks ({result['rms_px']:.1f} px RMS)"
        self.report({"INFO"}, msg + "".join(f"; {n}" for n in result["notes"]))
        return {"FINISHED"}


class KAGAMI_OT_auto_keys(_LandmarkOperator, bpy.types.Operator):
    """Key a pose every N frames of the solve range from the body landmarks, keeping the keys you
    already set (unless Replace is on). Esc cancels"""

    bl_idname = "kagami.auto_keys"
    bl_label = "Auto Keys"

    every: IntProperty(name="Every", description="Frames between proposed keys", default=20, min=1, max=1000)
    replace: BoolProperty(
        name="Replace Existing", description="Also re-key frames that already have a key", default=False
    )

    def _target_frames(self, context):
        begin, end = solve_module.solve_range(context)
        frames = list(range(begin, end + 1, self.every))
        if frames[-1] != end:
            frames.append(end)
        if not self.replace:
            action = solve_module.artist_action(self._rig)
            keyed = set(fcurves.key_frames(self._rig, action, (begin, end))) if action else set()
            frames = [f for f in frames if f not in keyed]
        if not frames:
            raise SolveError("Every frame Auto Keys would key already has a key (turn on Replace Existing)")
        return frames

    def _apply(self, context, path):
        fitted, skipped = self._fit_and_key(context, path, self._frames)
        if not fitted:
            self.report({"ERROR"}, skipped[0] if skipped else "No pose could be fitted")
            return {"CANCELLED"}
        msg = f"Auto Keys: keyed {len(fitted)} frame(s)"
        if skipped:
            msg += f"; {len(skipped)} left for you to key ({skipped[0]})"
        self.report({"WARNING" if skipped else "INFO"}, msg)
        return {"FINISHED"}


classes = (KAGAMI_OT_pose_from_landmarks, KAGAMI_OT_auto_keys)
