# Menus that make every Kagami operator reachable from F3 (menu search) and from File > Import /
# Export; appended in register(), removed in unregister().
import bpy


class KAGAMI_MT_main(bpy.types.Menu):
    """Kagami's steps: footage and camera, body rig, solve, shot and motion files"""

    bl_idname = "KAGAMI_MT_main"
    bl_label = "Kagami"

    def draw(self, context):
        layout = self.layout
        layout.operator("kagami.import_footage", icon="FILE_MOVIE")
        layout.operator("kagami.set_camera_intrinsics", icon="CAMERA_DATA")
        layout.operator("kagami.camera_from_shot", icon="IMPORT")
        layout.operator("kagami.camera_from_person", icon="OUTLINER_OB_CAMERA")
        layout.operator("kagami.camera_from_lines", icon="GREASEPENCIL")
        layout.operator("kagami.show_floor", icon="MESH_GRID")
        layout.separator()
        layout.operator("kagami.create_body", icon="ARMATURE_DATA")
        layout.operator("kagami.body_from_shot", icon="IMPORT")
        layout.operator("kagami.set_link_length", icon="DRIVER_DISTANCE")
        layout.operator("kagami.set_body_width", icon="DRIVER_DISTANCE")
        layout.operator("kagami.fit_body_to_landmarks", icon="OUTLINER_OB_ARMATURE")
        layout.operator("kagami.store_body", icon="FILE_TICK")
        layout.operator("kagami.update_overlay", icon="MESH_CYLINDER")
        layout.operator("kagami.remove_overlay", icon="HIDE_ON")
        layout.separator()
        layout.operator("kagami.pose_from_landmarks", icon="ARMATURE_DATA")
        layout.operator("kagami.auto_keys", icon="KEYINGSET")
        layout.operator("kagami.solve", icon="PLAY")
        layout.operator("kagami.show_action", text="Show Keys").which = "KEYS"
        layout.operator("kagami.show_action", text="Show Solved").which = "SOLVED"
        layout.separator()
        layout.operator("kagami.dress", icon="MATCLOTH")
        layout.operator("kagami.undress", icon="X")
        layout.operator("kagami.setup_composite", icon="NODE_COMPOSITING")
        layout.separator()
        layout.operator("kagami.export_shot", icon="EXPORT")
        layout.operator("kagami.import_motion", icon="IMPORT")
        layout.operator("kagami.export_motion", icon="EXPORT")


def draw_main_menu(self, context):
    self.layout.separator()
    self.layout.menu(KAGAMI_MT_main.bl_idname)


def draw_import(self, context):
    self.layout.operator("kagami.import_footage", text="Kagami Footage (movie / image sequence)")
    self.layout.operator("kagami.import_motion", text="Kagami Motion (.json)")


def draw_export(self, context):
    self.layout.operator("kagami.export_shot", text="Kagami Shot (.json)")
    self.layout.operator("kagami.export_motion", text="Kagami Motion (.json)")


MENU_HOOKS = (
    ("VIEW3D_MT_object", draw_main_menu),
    ("VIEW3D_MT_pose", draw_main_menu),
    ("TOPBAR_MT_file_import", draw_import),
    ("TOPBAR_MT_file_export", draw_export),
)


def register_menus():
    for menu, draw in MENU_HOOKS:
        getattr(bpy.types, menu).append(draw)


def unregister_menus():
    for menu, draw in MENU_HOOKS:
        getattr(bpy.types, menu).remove(draw)


classes = (KAGAMI_MT_main,)
