# Dressing and composite operators: Dress Person (modal: the cloth is simulated frame by frame with
# the progress bar; Esc drops the new dressing and keeps the earlier one), Undress, Set Up Composite.
import time

import bpy
from bpy.props import FloatProperty

from ..blender import compat
from ..blender import composite as composite_module
from ..blender import realism
from ..blender import dress as dress_module
from ..blender import lighting as lighting_module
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
        "hair_colour": tuple(settings.dress_hair_colour) if settings.dress_hair_own_colour else None,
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
    _rig_name = ""
    _rig_pointer = 0
    _pending = ""  # the new dressing's collection, by the name it was made under
    _earlier = ""  # the rig's dressing before this one, by its name then
    _frames = (0, 0)

    def _start(self, context):
        try:
            rig = solve_module.find_rig(context)
            request = _request(context)
            if request["garment"] is None and request["hair"] is None:
                raise DressError("Choose a garment or a hairstyle to dress the person in")
            dress_module.dress(context, rig, **request)
        except (SolveError, DressError, FileNotFoundError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return None
        self._rig_name, self._rig_pointer = rig.name, rig.as_pointer()
        self._pending = dress_module.collection_name(rig, pending=True)
        self._earlier = dress_module.collection_name(rig)
        self._frames = (context.scene.frame_start, context.scene.frame_end)
        return dress_module.Simulation(context, rig)

    def _drop_pending(self):
        coll = bpy.data.collections.get(self._pending)
        if coll is not None:
            dress_module.remove_collection(coll)

    def _step(self, context):
        """One frame of cloth (a timer tick of the modal path): None while frames are left, else
        the operator's result. The artist may rename or delete the rig between two frames."""
        rig = solve_module.rig_again(self._rig_pointer, self._rig_name)
        if rig is None:
            self._sim.stop()
            self._drop_pending()
            self.report({"ERROR"}, f"The rig '{self._rig_name}' was deleted during dressing; nothing was dressed")
            return {"CANCELLED"}
        try:
            if self._sim.step():
                return None
        except Exception as exc:  # a simulation that breaks must not leave half a dressing
            self._sim.stop()
            self._drop_pending()
            self.report({"ERROR"}, f"The cloth simulation failed: {exc}")
            return {"CANCELLED"}
        return self._done(context, rig)

    def _done(self, context, rig):
        sim = self._sim
        sim.finish()
        if rig.name != self._rig_name:  # renamed while the cloth ran: its dressings follow
            for pending, name in ((True, self._pending), (False, self._earlier)):
                coll = bpy.data.collections.get(name)
                if coll is not None:
                    coll.name = dress_module.collection_name(rig, pending=pending)
        objs = dress_module.commit(rig)
        names = ", ".join(sorted(o.name for role, o in objs.items() if role in ("garment", "hair")))
        done = (
            f"Dressed '{rig.name}' ({names}): {len(sim.frames)} frames simulated "
            f"in {time.time() - self._started:.1f} s"
        )
        scene = context.scene
        if (scene.frame_start, scene.frame_end) != self._frames:
            # The cloth covers the range it was simulated over; the panel then says it is stale.
            simulated = f"{self._frames[0]}-{self._frames[1]}"
            bpy.data.collections[dress_module.collection_name(rig)]["kagami_motion"]["frames"] = simulated
            self.report(
                {"WARNING"},
                f"{done}, frames {simulated}; the scene's range changed to {scene.frame_start}-{scene.frame_end} "
                "during the simulation: Dress again for it",
            )
        else:
            self.report({"INFO"}, done)
        return {"FINISHED"}

    def _cancelled(self):
        self._sim.stop()
        self._drop_pending()
        self.report({"WARNING"}, "Dressing cancelled; the scene is unchanged")
        return {"CANCELLED"}

    def execute(self, context):
        self._started = time.time()
        self._sim = self._start(context)
        if self._sim is None:
            return {"CANCELLED"}
        while True:
            result = self._step(context)
            if result is not None:
                return result
            if 0.0 <= self.cancel_at_fraction <= self._sim.fraction:
                return self._cancelled()
            modal.run_step_hooks("kagami.dress", self._sim.fraction)

    def invoke(self, context, event):
        if context.window is None:
            return self.execute(context)
        self._started = time.time()
        self._sim = self._start(context)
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
            return self._cancelled()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        result = self._step(context)
        if result is not None:
            self._cleanup(context)
            return result
        sim = self._sim
        context.window_manager.progress_update(int(round(100 * sim.fraction)))
        modal.status(context, f"dress: simulating cloth, frame {sim.done}/{len(sim.frames)}")
        return {"RUNNING_MODAL"}

    def cancel(self, context):  # Blender closing the window mid-simulation
        if self._sim is not None:
            self._sim.stop()
            self._drop_pending()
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
            solve_module.footage_path(context)  # the footage still where it was imported from
            settings = context.scene.kagami
            composite_module.setup(
                context,
                samples=settings.composite_samples,
                erase=settings.composite_erase,
                shadows=settings.composite_shadows,
                shutter=settings.composite_shutter,
                grain=settings.composite_grain,
                denoise=settings.composite_denoise,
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


class KAGAMI_OT_estimate_light(bpy.types.Operator):
    """Estimate the key light's direction, strength and colour and the ambient from the footage
    (the person's shading on the dressed body at a few frames) and set the light to them (Manual,
    to adjust from there)"""

    bl_idname = "kagami.estimate_light"
    bl_label = "Estimate Light"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            est = lighting_module.estimate(context, progress=lambda f: wm.progress_update(int(100 * f)))
        except (SolveError, lighting_module.LightEstimateError, RuntimeError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        scene = context.scene
        lighting_module.store(scene, est)
        scene.kagami.light_source = "MANUAL"
        lighting_module.apply(scene, key_light=compat.compositing(scene))
        d = est["direction"]
        self.report(
            {"INFO"},
            f"Key light towards ({d[0]:.2f}, {d[1]:.2f}, {d[2]:.2f}), strength {est['key_strength']:.2f}, "
            f"{est['ratio']:.1f}x the ambient ({est['pixels']} pixels of frames {est['frames']})",
        )
        return {"FINISHED"}


classes = (KAGAMI_OT_dress, KAGAMI_OT_undress, KAGAMI_OT_setup_composite, KAGAMI_OT_estimate_light)
