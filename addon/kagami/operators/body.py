# Body operators: create the 17-link rig from height and mass (or a shot's body), fit link lengths
# and radii, keep the fitted dimensions as the shot's body, show the solver's cylinders.
import json
import os

import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from .. import native
from ..blender import body as body_module
from ..blender import overlay
from ..blender import rig as rig_module
from ..blender import solve as solve_module
from ..blender.solve import SolveError, find_rig
from ..core import body_fit, shot_io
from ..properties import BODY_HEIGHT_RANGE, BODY_MASS_RANGE
from .autopose import _LandmarkOperator


def _new_rig(context, body, name):
    if context.object is not None and context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    rig = rig_module.create_rig(body, name=name)
    body_module.init_bone_radii(rig, body)
    overlay.build(context, rig)
    for obj in context.view_layer.objects:
        obj.select_set(False)
    rig.select_set(True)
    context.view_layer.objects.active = rig
    context.scene.kagami.rig = rig
    return rig


def _rig_or_report(operator, context):
    """The Kagami rig the operator works on, or None once the reason there is none is reported."""
    try:
        return find_rig(context)
    except SolveError as exc:
        operator.report({"ERROR"}, str(exc))
        return None


class KAGAMI_OT_create_body(bpy.types.Operator):
    """Create the 17-link Kagami body rig from the person's height and mass, with the solver's
    cylinder overlay"""

    bl_idname = "kagami.create_body"
    bl_label = "Create Body"
    bl_options = {"REGISTER", "UNDO"}

    height: FloatProperty(name="Height", description="Standing height of the person", **BODY_HEIGHT_RANGE)
    mass: FloatProperty(name="Mass", description="Body mass in kilograms", **BODY_MASS_RANGE)

    def invoke(self, context, event):
        self.height = context.scene.kagami.body_height
        self.mass = context.scene.kagami.body_mass
        return self.execute(context)

    def execute(self, context):
        try:
            kn = native.require("default_body")
            body = kn.default_body(height=self.height, mass=self.mass)
        except native.NativeMissing as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except (ValueError, RuntimeError) as exc:
            self.report({"ERROR"}, f"Cannot make a body of {self.height:.2f} m, {self.mass:.0f} kg: {exc}")
            return {"CANCELLED"}
        rig = _new_rig(context, body, "KagamiBody")
        self.report(
            {"INFO"}, f"Body rig '{rig.name}': {len(body['links'])} links, {self.height:.2f} m, {self.mass:.0f} kg"
        )
        return {"FINISHED"}


class KAGAMI_OT_body_from_shot(bpy.types.Operator):
    """Create the Kagami body rig with the body (link lengths, radii, masses) of a kagami-shot/1 file"""

    bl_idname = "kagami.body_from_shot"
    bl_label = "Body from Shot File"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Shot File", description="A kagami-shot/1 JSON file", subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        name = os.path.basename(self.filepath) or "shot file"
        try:
            with open(bpy.path.abspath(self.filepath), encoding="utf-8") as f:
                shot = json.load(f)
            if not isinstance(shot, dict):
                raise ValueError("not a kagami-shot/1 file (expected a JSON object)")
            shot_io.check_format(shot, shot_io.SHOT_FORMAT)
            body = shot.get("body")
            if not isinstance(body, dict) or not body.get("links"):
                raise ValueError("body: missing or without links")
            if native.available():
                native.require("validate_body").validate_body(body)
        except native.NativeMissing:
            pass  # the solver validates the body again; the rig itself needs no native code
        except OSError as exc:
            self.report({"ERROR"}, f"{name}: cannot read: {exc.strerror}")
            return {"CANCELLED"}
        except ValueError as exc:
            self.report({"ERROR"}, f"{name}: {exc}")
            return {"CANCELLED"}
        rig = _new_rig(context, body, "KagamiBody")
        self.report({"INFO"}, f"Body rig '{rig.name}' from {name}: {len(body['links'])} links")
        return {"FINISHED"}


class KAGAMI_OT_set_link_length(bpy.types.Operator):
    """Change the length of the active bone's link; children attached at its tip move with it"""

    bl_idname = "kagami.set_link_length"
    bl_label = "Set Link Length"
    bl_options = {"REGISTER", "UNDO"}

    bone: StringProperty(name="Bone", description="The link's bone (empty: the active bone)")
    length: FloatProperty(
        name="Length", description="New length of the link", default=0.4, min=0.005, max=2.0, unit="LENGTH"
    )

    def _bone_name(self, context, rig):
        if self.bone:
            return self.bone
        active = rig.data.bones.active
        return active.name if active is not None else ""

    def invoke(self, context, event):
        rig = _rig_or_report(self, context)
        if rig is None:
            return {"CANCELLED"}
        name = self._bone_name(context, rig)
        if name in rig.data.bones:
            self.length = body_module.bone_length(rig, name)
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        rig = _rig_or_report(self, context)
        if rig is None:
            return {"CANCELLED"}
        name = self._bone_name(context, rig)
        if name not in rig.data.bones:
            self.report({"ERROR"}, f"Select a bone of '{rig.name}' first (no bone {name!r})")
            return {"CANCELLED"}
        try:
            body_module.set_link_length(context, rig, name, self.length)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        overlay.build(context, rig)
        self.report({"INFO"}, f"{name}: length {self.length:.3f} m (Store Body keeps it for the solve)")
        return {"FINISHED"}


WIDTH_ITEMS = (
    ("shoulders", "Shoulders", "Distance between the shoulder joints (upperarm_l and upperarm_r)"),
    ("hips", "Hips", "Distance between the hip joints (thigh_l and thigh_r)"),
)


class KAGAMI_OT_set_body_width(bpy.types.Operator):
    """Set the distance between the shoulder joints or the hip joints; each side moves by half
    the change, the arms or legs with it"""

    bl_idname = "kagami.set_body_width"
    bl_label = "Set Width"
    bl_options = {"REGISTER", "UNDO"}

    which: EnumProperty(name="Width", items=WIDTH_ITEMS, default="shoulders")
    width: FloatProperty(
        name="Width", description="New distance between the two joints", default=0.3, min=0.02, max=1.5, unit="LENGTH"
    )

    def invoke(self, context, event):
        rig = _rig_or_report(self, context)
        if rig is None:
            return {"CANCELLED"}
        try:
            self.width = body_fit.width(body_module.body_from_rig(rig), self.which)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        rig = _rig_or_report(self, context)
        if rig is None:
            return {"CANCELLED"}
        try:
            body_module.set_width(context, rig, self.which, self.width)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        overlay.build(context, rig)
        self.report(
            {"INFO"}, f"{self.which.capitalize()}: {self.width:.3f} m apart (Store Body keeps it for the solve)"
        )
        return {"FINISHED"}


FIT_ITEMS = (
    ("SHOULDERS", "Shoulders", "The shoulder joints' distance"),
    ("HIPS", "Hips", "The hip joints' distance"),
    ("ARMS", "Arms", "Upper arm and forearm lengths"),
    ("LEGS", "Legs", "Thigh and shin lengths"),
    ("FEET", "Feet", "Ankle to toe"),
    ("TRUNK", "Trunk", "Hips' centre to shoulders' centre (pelvis, spine and chest scaled together)"),
)
FIT_DIMENSIONS = {
    "SHOULDERS": ("shoulders",),
    "HIPS": ("hips",),
    "ARMS": ("upperarm", "forearm"),
    "LEGS": ("thigh", "shin"),
    "FEET": ("foot",),
    "TRUNK": ("trunk",),
}


class KAGAMI_OT_fit_body_to_landmarks(_LandmarkOperator, bpy.types.Operator):
    """Measure the person's shoulder and hip widths and limb lengths on the body landmarks (the
    network's 3-D estimate, median over the frames around the current one) and give them to the
    rig, as a start to correct. The keys are not touched. Esc cancels"""

    bl_idname = "kagami.fit_body_to_landmarks"
    bl_label = "Fit Body to Landmarks"

    frames_around: IntProperty(
        name="Frames Around",
        description="Measure over this many frames before and after the current one (within the solve range)",
        default=30,
        min=0,
        max=100000,
    )
    dimensions: EnumProperty(
        name="Dimensions",
        description="What to fit",
        items=FIT_ITEMS,
        options={"ENUM_FLAG"},
        default={"SHOULDERS", "HIPS", "ARMS", "LEGS", "FEET", "TRUNK"},
    )

    def _target_frames(self, context):
        if not self.dimensions:
            raise SolveError("Choose at least one dimension to fit")
        begin, end = solve_module.solve_range(context)
        current = min(max(context.scene.frame_current, begin), end)
        return [max(begin, current - self.frames_around), min(end, current + self.frames_around)]

    def _apply(self, context, path):
        rig = bpy.data.objects[self._rig_name]
        try:
            with open(path, encoding="utf-8") as f:
                frames = json.load(f)["frames"]
            measured = body_fit.measure(frames, *self._frames)
            wanted = {d for key in self.dimensions for d in FIT_DIMENSIONS[key]}
            measured = {k: v for k, v in measured.items() if k in wanted}
            body, changes = body_fit.fit(body_module.body_from_rig(rig), measured)
            body_module.apply_body(context, rig, body)
        except (OSError, KeyError, json.JSONDecodeError) as exc:
            self.report({"ERROR"}, f"{path}: the landmarks file cannot be read ({exc})")
            return {"CANCELLED"}
        except ValueError as exc:
            self.report({"ERROR"}, f"Fit Body to Landmarks: {exc}")
            return {"CANCELLED"}
        overlay.build(context, rig)
        first, last = self._frames
        used = max(n for _, n in measured.values())
        largest = max(changes, key=lambda c: abs(c[2] - c[1]))
        self.report(
            {"INFO"},
            f"Body fitted to the landmarks of frames {first}-{last} ({used} measurements at most): "
            f"{len(changes)} dimension(s), the largest change {largest[0]} {largest[1]:.3f} -> {largest[2]:.3f} m "
            "(Store Body keeps it for the solve)",
        )
        return {"FINISHED"}


class KAGAMI_OT_store_body(bpy.types.Operator):
    """Keep the rig's fitted bone lengths and link radii as the shot's body"""

    bl_idname = "kagami.store_body"
    bl_label = "Store Body"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            rig = find_rig(context)
            body = body_module.body_from_rig(rig)
            if native.available():
                native.require("validate_body").validate_body(body)
        except native.NativeMissing:
            pass
        except (SolveError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        body_module.store_body(rig, body)
        overlay.build(context, rig)
        self.report({"INFO"}, f"Body of '{rig.name}' stored ({len(body['links'])} links)")
        return {"FINISHED"}


class KAGAMI_OT_update_overlay(bpy.types.Operator):
    """Show or refresh the cylinders of the solver's body model over the footage"""

    bl_idname = "kagami.update_overlay"
    bl_label = "Show Cylinders"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        rig = _rig_or_report(self, context)
        if rig is None:
            return {"CANCELLED"}
        overlay.build(context, rig)
        return {"FINISHED"}


class KAGAMI_OT_remove_overlay(bpy.types.Operator):
    """Remove the cylinder overlay of the body rig"""

    bl_idname = "kagami.remove_overlay"
    bl_label = "Hide Cylinders"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        rig = _rig_or_report(self, context)
        if rig is None:
            return {"CANCELLED"}
        overlay.remove(rig)
        return {"FINISHED"}


classes = (
    KAGAMI_OT_create_body,
    KAGAMI_OT_body_from_shot,
    KAGAMI_OT_set_link_length,
    KAGAMI_OT_set_body_width,
    KAGAMI_OT_fit_body_to_landmarks,
    KAGAMI_OT_store_body,
    KAGAMI_OT_update_overlay,
    KAGAMI_OT_remove_overlay,
)
