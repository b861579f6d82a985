# The "Kagami" tab of the 3D View sidebar, one panel per step: footage, body, keys and solve, files.
import bpy

from .. import native
from ..blender import body as body_module
from ..blender import compat
from ..blender import solve as solve_module


class KagamiPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Kagami"


def _rig(context):
    obj = context.scene.kagami.rig or context.active_object
    return obj if body_module.is_kagami_rig(obj) else None


class KAGAMI_PT_footage(KagamiPanel, bpy.types.Panel):
    bl_idname = "KAGAMI_PT_footage"
    bl_label = "1. Footage and Camera"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kagami
        if not native.available():
            box = layout.box()
            box.alert = True
            box.label(text="Native module missing: solving is off", icon="ERROR")
        layout.prop(settings, "footage_first_frame")
        layout.operator("kagami.import_footage", icon="FILE_MOVIE")
        if settings.footage_path:
            if settings.footage_conform_rate > 0 and settings.footage_source:
                layout.label(text=bpy.path.basename(settings.footage_source), icon="CHECKMARK")
                layout.label(text=f"Variable rate: a {settings.footage_conform_rate:g} fps copy", icon="INFO")
            else:
                layout.label(text=bpy.path.basename(settings.footage_path), icon="CHECKMARK")
        cam = context.scene.camera
        if cam is not None and cam.type == "CAMERA":
            col = layout.column(align=True)
            col.prop(cam.data, "lens")
            col.prop(cam.data, "sensor_width")
            layout.operator("kagami.set_camera_intrinsics", icon="CAMERA_DATA")
        else:
            layout.label(text="No scene camera", icon="INFO")
        from ..operators import footage as footage_operator

        row = layout.row(align=True)
        if footage_operator.running:
            row.label(text="Finding the camera… (Esc to cancel)", icon="SORTTIME")
        else:
            row.operator("kagami.camera_from_person", icon="OUTLINER_OB_CAMERA")
            row.prop(settings, "camera_keep_focal", text="Keep Focal")
        row = layout.row(align=True)
        row.operator("kagami.camera_from_lines", icon="GREASEPENCIL")
        row.operator("kagami.camera_from_shot", text="From Shot", icon="IMPORT")
        from ..blender import floor as floor_module

        floor = floor_module.find_floor(context.scene)
        row = layout.row(align=True)
        row.operator("kagami.show_floor", icon="MESH_GRID")
        if floor is not None:
            row.prop(floor, "location", index=2, text="Floor Z")


class KAGAMI_PT_body(KagamiPanel, bpy.types.Panel):
    bl_idname = "KAGAMI_PT_body"
    bl_label = "2. Body"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kagami
        col = layout.column(align=True)
        col.prop(settings, "body_height")
        col.prop(settings, "body_mass")
        row = layout.row(align=True)
        row.operator("kagami.create_body", icon="ARMATURE_DATA")
        row.operator("kagami.body_from_shot", text="From Shot", icon="IMPORT")
        layout.prop(settings, "rig")
        rig = _rig(context)
        if rig is None:
            return
        bone = rig.data.bones.active
        if bone is not None:
            box = layout.box()
            box.label(text=f"Link: {bone.name}", icon="BONE_DATA")
            box.label(text=f"Length {body_module.bone_length(rig, bone.name):.3f} m")
            box.operator("kagami.set_link_length", icon="DRIVER_DISTANCE").bone = bone.name
            col = box.column(align=True)
            col.prop(bone, "kagami_radius")
            col.prop(bone, "kagami_radius_tip")
        row = layout.row(align=True)
        row.operator("kagami.update_overlay", icon="MESH_CYLINDER")
        row.operator("kagami.remove_overlay", icon="HIDE_ON")
        layout.operator("kagami.store_body", icon="FILE_TICK")


class KAGAMI_PT_body_dimensions(KagamiPanel, bpy.types.Panel):
    bl_idname = "KAGAMI_PT_body_dimensions"
    bl_label = "Dimensions"
    bl_parent_id = "KAGAMI_PT_body"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return _rig(context) is not None

    def draw(self, context):
        from ..core import body_fit

        layout = self.layout
        rig = _rig(context)
        layout.operator("kagami.fit_body_to_landmarks", icon="OUTLINER_OB_ARMATURE")
        try:
            body = body_module.body_from_rig(rig)
        except ValueError as exc:
            layout.label(text=str(exc), icon="ERROR")
            return
        col = layout.column(align=True)
        for which in body_fit.WIDTHS:
            if body_fit.width_pair(body, which) is None:
                continue
            row = col.row(align=True)
            row.label(text=f"{which.capitalize()} width")
            row.label(text=f"{body_fit.width(body, which):.3f} m")
            op = row.operator("kagami.set_body_width", text="", icon="DRIVER_DISTANCE")
            op.which = which
        col = layout.column(align=True)
        for link in body["links"]:
            row = col.row(align=True)
            row.label(text=link["name"])
            row.label(text=f"{body_fit.link_length(body, link['name']):.3f} m")
            row.operator("kagami.set_link_length", text="", icon="DRIVER_DISTANCE").bone = link["name"]


class KAGAMI_PT_solve(KagamiPanel, bpy.types.Panel):
    bl_idname = "KAGAMI_PT_solve"
    bl_label = "3. Keys and Solve"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kagami
        rig = _rig(context)
        layout.label(text="Key poses in Pose Mode (I)", icon="KEYFRAME")
        row = layout.row(align=True)
        row.operator("kagami.pose_from_landmarks", icon="ARMATURE_DATA")
        row.operator("kagami.auto_keys", icon="KEYINGSET")
        row = layout.row(align=True)
        row.prop(settings, "use_sub_range")
        sub = row.row(align=True)
        sub.enabled = settings.use_sub_range
        sub.prop(settings, "solve_start")
        sub.prop(settings, "solve_end")
        layout.prop(settings, "solve_mode", expand=True)
        row = layout.row()
        row.enabled = settings.solve_mode == "default"
        row.prop(settings, "solve_clean_plate")
        row.prop(settings, "solve_second_pass")
        row = layout.row()
        row.enabled = settings.solve_mode == "default"
        row.prop(settings, "solve_landmarks")
        from ..operators import solve as solve_operator

        if solve_operator.running:
            layout.label(text="Solving… (Esc to cancel)", icon="SORTTIME")
        else:
            layout.operator("kagami.solve", icon="PLAY")
        if rig is None:
            return
        showing = solve_module.showing(rig)
        row = layout.row(align=True)
        op = row.operator("kagami.show_action", text="Show Keys", depress=showing == "KEYS")
        op.which = "KEYS"
        op = row.operator("kagami.show_action", text="Show Solved", depress=showing == "SOLVED")
        op.which = "SOLVED"
        if "kagami_solve_error" in rig:
            layout.prop(rig, '["kagami_solve_error"]', text="Solve Error")


class KAGAMI_PT_dress(KagamiPanel, bpy.types.Panel):
    bl_idname = "KAGAMI_PT_dress"
    bl_label = "4. Dress and Composite"

    def draw(self, context):
        from ..blender import dress as dress_module
        from ..blender import realism
        from ..operators import dress as dress_operator

        layout = self.layout
        settings = context.scene.kagami
        rig = _rig(context)
        col = layout.column(align=True)
        col.prop(settings, "dress_garment")
        row = col.row(align=True)
        row.enabled = settings.dress_garment != "NONE"
        row.prop(settings, "dress_top_colour")
        row.prop(settings, "dress_bottom_colour")
        col.prop(settings, "dress_hair")
        row = col.row(align=True)
        row.enabled = settings.dress_hair != "NONE"
        row.prop(settings, "dress_hair_own_colour", text="")
        if settings.dress_hair_own_colour:
            row.prop(settings, "dress_hair_colour", text="Hair Colour")
        else:
            row.prop(settings, "dress_seed")
        if dress_operator.running:
            layout.label(text="Simulating cloth… (Esc to cancel)", icon="SORTTIME")
        else:
            row = layout.row(align=True)
            row.operator("kagami.dress", icon="MATCLOTH")
            row.operator("kagami.undress", text="", icon="X")
        dressed = rig is not None and dress_module.dressing_objects(rig)
        if dressed:
            worn = bpy.data.collections[dress_module.collection_name(rig)].get("kagami_dressing", {})
            layout.label(text="Wearing: " + (", ".join(str(v) for v in worn.values()) or "—"), icon="CHECKMARK")
            why = dress_module.stale(rig, context.scene)
            if why:
                box = layout.box()
                box.alert = True
                box.label(text=why, icon="ERROR")
        box = layout.box()
        row = box.row(align=True)
        row.prop(settings, "light_source", expand=True)
        row.operator("kagami.estimate_light", text="", icon="LIGHT_SUN")
        col = box.column(align=True)
        col.enabled = settings.light_source == "MANUAL"
        col.prop(settings, "light_direction", text="")
        col.prop(settings, "light_strength")
        col.prop(settings, "light_colour")
        col.prop(settings, "light_ambient")
        col = layout.column(align=True)
        col.prop(settings, "composite_samples")
        sub = col.row(align=True)
        sub.enabled = compat.has_denoiser()  # greyed out where this Blender's Cycles has no denoiser
        sub.prop(settings, "composite_denoise")
        col.prop(settings, "composite_shutter")
        col.prop(settings, "composite_grain")
        row = col.row(align=True)
        row.prop(settings, "composite_erase", toggle=True)
        row.prop(settings, "composite_shadows", toggle=True)
        layout.operator("kagami.setup_composite", icon="NODE_COMPOSITING")
        for warning in realism.last_report(context.scene).get("warnings", []):
            layout.label(text=warning, icon="ERROR")
        if dressed and compat.compositing(context.scene):
            layout.label(text="Render Animation (Ctrl F12) writes the composite", icon="RENDER_ANIMATION")


class KAGAMI_PT_files(KagamiPanel, bpy.types.Panel):
    bl_idname = "KAGAMI_PT_files"
    bl_label = "5. Shot and Motion Files"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.operator("kagami.export_shot", icon="EXPORT")
        layout.operator("kagami.import_motion", icon="IMPORT")
        layout.operator("kagami.export_motion", icon="EXPORT")


classes = (
    KAGAMI_PT_footage,
    KAGAMI_PT_body,
    KAGAMI_PT_body_dimensions,
    KAGAMI_PT_solve,
    KAGAMI_PT_dress,
    KAGAMI_PT_files,
)
