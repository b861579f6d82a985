# Dressing and composite operators: Dress Person (modal: the cloth is simulated frame by frame with
# the progress bar; Esc drops the new dressing and keeps the earlier one), Undress, Set Up Composite.
import time

import bpy
from bpy.props import FloatProperty

from ..blender import composite as composite_module
from ..blender import realism
from ..blender import dress as dress_module
from ..blender import solve as solve_module
from ..blender.solve import SolveError
from ..core.dress import DressError
from . import modal

running = 0  # modal simulations in progress (the panel shows it)


def _request(context):
    settings = context.scene.kagami
    return {
        "garment": None if settings.dress_garment == "NONE" else settings.dress_garment,
        "hair": None if settings.dress_hair == "NONE" else settings.dress_hair,
        "top_colour": tuple(settings.dress_top_colour),
        "bottom_colour": tuple(settings.dress_bottom_colour),
        "seed": settings.dress_seed,
    }


class KAGAMI_OT_dress(bpy.types.Operator):
    """Dress the body rig with the chosen garment and hair (cloth simulated over the scene's frame
    range, colliding with a smooth body of the rig's dimensions). Esc cancels and keeps the earlier
    dressing"""

    bl_idname = "kagami.dress"
    bl_label = "Dress Person"
    bl_options = {"REGISTER", "UNDO"}

    # Scripts and tests run the operator without a window; this exercises Esc's path at a point.
    cancel_at_fraction: FloatProperty(options={"HIDDEN", "SKIP_SAVE"}, default=-1.0)

    _sim = None
    _timer = None
    _rig = None

    def _start(self, context):
        try:
            rig = solve_module.find_rig(context)
            request = _request(context)
            if request["garment"] is None and request["hair"] is None:
                raise DressError("Choose a garment or a hairstyle to dress the person in")
            dress_module.dress(context, rig, **request)
            return rig, dress_module.Simulation(context, rig)
        except (SolveError, DressError, FileNotFoundError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return None, None

    def _done(self, context, rig, sim, started):
        sim.finish()
        objs = dress_module.commit(rig)
        names = ", ".join(sorted(o.name for role, o in objs.items() if role in ("garment", "hair")))
        self.report(
            {"INFO"},
            f"Dressed '{rig.name}' ({names}): {len(sim.frames)} frames simulated " f"in {time.time() - started:.1f} s",
        )
        return {"FINISHED"}

    def _cancelled(self, rig, sim):
        sim.stop()
        dress_module.discard(rig)
        self.report({"WARNING"}, "Dressing cancelled; the scene is unchanged")
        return {"CANCELLED"}

    def _failed(self, rig, sim, exc):
        """A simulation that breaks must not leave half a dressing."""
        sim.stop()
        dress_module.discard(rig)
        self.report({"ERROR"}, f"The cloth simulation failed: {exc}")
        return {"CANCELLED"}

    def execute(self, context):
        started = time.time()
        rig, sim = self._start(context)
        if sim is None:
            return {"CANCELLED"}
        try:
            while sim.step():
                if 0.0 <= self.cancel_at_fraction <= sim.fraction:
                    return self._cancelled(rig, sim)
        except Exception as exc:
            return self._failed(rig, sim, exc)
        return self._done(context, rig, sim, started)

    def invoke(self, context, event):
        if context.window is None:
            return self.execute(context)
        self._started = time.time()
        self._rig, self._sim = self._start(context)
        if self._sim is None:
            return {"CANCELLED"}
        global running
        running += 1
        modal.begin(self, context, 0.01)  # a frame of cloth per tick
        return {"RUNNING_MODAL"}

    def _cleanup(self, context):
        global running
        running = max(0, running - 1)
        modal.end(self, context)
        modal.status(context, None)

    def modal(self, context, event):
        if event.type == "ESC" and event.value == "PRESS":
            self._cleanup(context)
            return self._cancelled(self._rig, self._sim)
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        sim = self._sim
        try:
            more = sim.step()
        except Exception as exc:
            self._cleanup(context)
            return self._failed(self._rig, sim, exc)
        context.window_manager.progress_update(int(round(100 * sim.fraction)))
        modal.status(context, f"dress: simulating cloth, frame {sim.done}/{len(sim.frames)}")
        if more:
            return {"RUNNING_MODAL"}
        self._cleanup(context)
        return self._done(context, self._rig, sim, self._started)

    def cancel(self, context):  # Blender closing the window mid-simulation
        if self._sim is not None:
            self._sim.stop()
            dress_module.discard(self._rig)
        self._cleanup(context)


class KAGAMI_OT_undress(bpy.types.Operator):
    """Remove the rig's garment, hair and smooth body (the rig and its actions stay)"""

    bl_idname = "kagami.undress"
    bl_label = "Undress"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            rig = solve_module.find_rig(context)
        except SolveError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if not dress_module.undress(rig):
            self.report({"WARNING"}, f"'{rig.name}' is not dressed")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Removed the dressing of '{rig.name}'")
        return {"FINISHED"}


class KAGAMI_OT_setup_composite(bpy.types.Operator):
    """Set up Cycles and the compositor so that rendering the animation lays the dressing over the
    footage, with the person's own body parts in front of the garment left showing"""

    bl_idname = "kagami.setup_composite"
    bl_label = "Set Up Composite"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            rig = solve_module.find_rig(context)
            if not dress_module.dressing_objects(rig):
                raise DressError(f"'{rig.name}' is not dressed yet: Dress Person first")
            settings = context.scene.kagami
            composite_module.setup(
                context,
                samples=settings.composite_samples,
                erase=settings.composite_erase,
                shadows=settings.composite_shadows,
                shutter=settings.composite_shutter,
                grain=settings.composite_grain,
            )
        except (SolveError, DressError, composite_module.CompositeError, realism.RealismError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for warning in realism.last_report(context.scene)["warnings"]:
            self.report({"WARNING"}, warning)
        self.report(
            {"INFO"},
            "Composite ready: Render > Render Animation (Ctrl F12) writes it to " f"{context.scene.render.filepath}",
        )
        return {"FINISHED"}


classes = (KAGAMI_OT_dress, KAGAMI_OT_undress, KAGAMI_OT_setup_composite)
