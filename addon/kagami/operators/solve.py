# The Solve operator (modal: the native solver runs in its own thread, Blender stays responsive,
# progress bar and Esc) and the switch between the artist's keys and the solved motion.
import time

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty

from .. import native
from ..core import keys
from ..blender import solve as solve_module
from ..blender.solve import SolveError
from . import modal

POLL_SECONDS = 0.1
running = 0  # modal solves in progress (the panel shows it; GUI tests wait on it)
last_outcome = ""  # how the last solve ended: "applied", "cancelled", "failed" (GUI tests read it)


class KAGAMI_OT_solve(bpy.types.Operator):
    """Solve the person's motion for every frame from the footage and the keyed poses; the result
    is a new action on the rig (the keyed action is kept). Esc cancels"""

    bl_idname = "kagami.solve"
    bl_label = "Solve Motion"
    bl_options = {"REGISTER", "UNDO"}

    interpolate_only: BoolProperty(
        name="Interpolate Only",
        description="Only interpolate the keyframes with the solver's spline (no footage fitting)",
        default=False,
    )
    # Scripts and tests run the operator without a window (execute waits for the job); this lets
    # them exercise the same cancel path as Esc at a chosen point of the progress.
    cancel_at_fraction: FloatProperty(options={"HIDDEN", "SKIP_SAVE"}, default=-1.0)

    _run = None
    _timer = None

    # -- shared by the modal and the blocking path ----------------------------------------------
    def _start(self, context):
        try:
            return solve_module.SolveRun(context, interpolate_only=self.interpolate_only)
        except (native.NativeMissing, SolveError) as exc:
            self.report({"ERROR"}, str(exc))
            return None

    def _finish(self, context, run):
        """Apply a finished job's motion in one step; returns the operator's result."""
        run.close()
        state = run.state
        self._outcome({"cancelled": "cancelled", "failed": "failed"}.get(state["state"], "failed"))
        if state["state"] == "cancelled":
            self.report({"WARNING"}, "Solve cancelled; the scene is unchanged")
            return {"CANCELLED"}
        if state["state"] == "failed":
            self.report({"ERROR"}, f"The solve failed: {state.get('message') or 'no reason given'}")
            return {"CANCELLED"}
        # The artist may have renamed or deleted the rig while the job ran.
        rig = solve_module.rig_again(run.rig_pointer, run.rig_name)
        if rig is None or state["state"] == "rig deleted":
            self.report({"ERROR"}, f"The rig '{run.rig_name}' was deleted during the solve; the scene is unchanged")
            return {"CANCELLED"}
        try:
            motion = run.result()
            action = solve_module.apply_motion(context, rig, motion, run.artist_action_name, run.frame_range)
        except SolveError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._outcome("applied")
        seconds = motion.get("report", {}).get("seconds")
        took = f" in {seconds:.1f} s" if isinstance(seconds, (int, float)) else ""
        begin, end = run.frame_range
        done = f"Solved frames {begin}-{end}{took}: action '{action.name}' (keys kept in '{run.artist_action_name}')"
        now = solve_module.solve_range_now(context)
        if now != run.frame_range:
            shown = f"{now[0]}-{now[1]}" if now else "empty"
            self.report({"WARNING"}, f"{done}; the solve range changed to {shown} during the solve: Solve again for it")
        else:
            self.report({"INFO"}, done)
        # Keys posed partly outside the image: the footage says nothing of those parts there.
        for note in keys.out_of_frame_notes(run.shot):
            self.report({"WARNING"}, note[0].upper() + note[1:])
        # Where the footage could not reach a link (in view between two keys, hidden at both):
        # a key there would help (docs/user-guide.md "Solve").
        for note in solve_module.unseen_notes(motion):
            self.report({"INFO"}, f"Tip: {note}")
        return {"FINISHED"}

    def _step(self, context):
        """One look at the job (a timer tick of the modal path, a poll of the blocking one): None
        while it runs, else the operator's result once its motion is applied."""
        run = self._run
        state = run.poll()
        if state["state"] == "running":
            if solve_module.rig_again(run.rig_pointer, run.rig_name) is not None:
                return None
            run.cancel()  # the rig is gone: its motion has nowhere to go
            while run.poll()["state"] == "running":
                time.sleep(0.01)
            run.state["state"] = "rig deleted"
        return self._finish(context, run)

    @staticmethod
    def _outcome(outcome):
        global last_outcome
        last_outcome = outcome

    # -- blocking path (scripts, background mode) -----------------------------------------------
    def execute(self, context):
        self._run = self._start(context)
        if self._run is None:
            return {"CANCELLED"}
        while True:
            result = self._step(context)
            if result is not None:
                return result
            fraction = self._run.state.get("fraction", 0.0)
            if 0.0 <= self.cancel_at_fraction <= fraction:
                self._run.cancel()
                self.cancel_at_fraction = -1.0
            modal.run_step_hooks("kagami.solve", fraction)
            time.sleep(0.02)

    # -- modal path (the artist's click) --------------------------------------------------------
    def invoke(self, context, event):
        if context.window is None:
            return self.execute(context)
        run = self._start(context)
        if run is None:
            return {"CANCELLED"}
        global running
        running += 1
        self._run = run
        modal.begin(self, context, POLL_SECONDS)
        self._status(context, "starting")
        return {"RUNNING_MODAL"}

    def _status(self, context, text):
        modal.status(context, f"solve: {text}" if text else None, header=True)

    def _cleanup(self, context):
        global running
        running = max(0, running - 1)
        modal.end(self, context)
        self._status(context, None)

    def modal(self, context, event):
        run = self._run
        if event.type == "ESC" and event.value == "PRESS":
            run.cancel()
            while run.poll()["state"] == "running":  # the job stops between iterations
                time.sleep(0.01)
            run.close()
            self._cleanup(context)
            self._outcome("cancelled")
            self.report({"WARNING"}, "Solve cancelled; the scene is unchanged")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        result = self._step(context)
        if result is None:
            state = run.state
            fraction = float(state.get("fraction", 0.0))
            context.window_manager.progress_update(int(round(100 * fraction)))
            message = state.get("message") or "solving"
            self._status(context, f"{100 * fraction:.0f}% {message}")
            if context.screen is not None:
                for area in context.screen.areas:
                    if area.type == "VIEW_3D":
                        area.tag_redraw()
            return {"RUNNING_MODAL"}
        self._cleanup(context)
        return result

    def cancel(self, context):  # Blender closing the window mid-solve
        if self._run is not None:
            self._run.cancel()
            self._run.close()
        self._cleanup(context)


class KAGAMI_OT_show_action(bpy.types.Operator):
    """Switch the rig between the artist's keyed action and the solved motion"""

    bl_idname = "kagami.show_action"
    bl_label = "Show Keys / Solved"
    bl_options = {"REGISTER", "UNDO"}

    which: EnumProperty(
        name="Show",
        description="Which action the rig plays",
        items=(
            ("KEYS", "Keys", "The artist's keyed action"),
            ("SOLVED", "Solved", "The solver's motion"),
        ),
        default="SOLVED",
    )

    def execute(self, context):
        try:
            rig = solve_module.find_rig(context)
            action = solve_module.show_action(rig, self.which)
        except SolveError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"'{rig.name}' plays '{action.name}'")
        return {"FINISHED"}


classes = (KAGAMI_OT_solve, KAGAMI_OT_show_action)
