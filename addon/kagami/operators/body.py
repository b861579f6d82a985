# Body operators: create the 17-link rig from height and mass (or a shot's body), fit link lengths
# and radii, keep the fitted dimensions as the shot's body, show the solver's cylinders.
import json
import os

import bpy
from bpy.props import FloatProperty, StringProperty

from .. import native
from ..blender import body as body_module
from ..blender import overlay
from ..blender import rig as rig_module
from ..blender.solve import SolveError, find_rig
from ..core import shot_io
from ..properties import BODY_HEIGHT_RANGE, BODY_MASS_RANGE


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
        body_module.set_link_length(context, rig, name, self.length)
        overlay.build(context, rig)
        self.report({"INFO"}, f"{name}: length {self.length:.3f} m (Store Body keeps it for the solve)")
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
    KAGAMI_OT_store_body,
    KAGAMI_OT_update_overlay,
    KAGAMI_OT_remove_overlay,
)
