# File operators: export the scene as a kagami-shot/1 file (for batch solving with kagami-solve),
# import a kagami-motion/1 file as the solved action, export an action as a motion file.
import os

import bpy
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from .. import native
from ..blender import fcurves
from ..blender import solve as solve_module
from ..blender.solve import SolveError
from ..core import shot_io


class KAGAMI_OT_export_shot(bpy.types.Operator, ExportHelper):
    """Write the footage, camera, fitted body and keyed poses as a kagami-shot/1 file, for
    kagami-solve SHOT -o MOTION"""

    bl_idname = "kagami.export_shot"
    bl_label = "Export Shot"
    bl_options = {"REGISTER"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        path = bpy.path.abspath(self.filepath)
        try:
            shot, rig, _ = solve_module.build_shot(context, path)
            shot_io.write_json(path, shot)
            if native.available() and hasattr(native.require(), "load_shot"):
                try:  # the solver's own check, so kagami-solve will take the file
                    native.require("load_shot").load_shot(path)
                except ValueError as exc:
                    raise SolveError(f"The shot was written to {path} but the solver rejects it: {exc}") from None
        except SolveError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except OSError as exc:
            self.report({"ERROR"}, f"Cannot write {path}: {exc.strerror}")
            return {"CANCELLED"}
        self.report(
            {"INFO"},
            f"Shot written to {path}: {len(shot['keyframes'])} keyframes, frames {shot['frames'][0]}-{shot['frames'][1]}",
        )
        return {"FINISHED"}


class KAGAMI_OT_import_motion(bpy.types.Operator, ImportHelper):
    """Bring a kagami-motion/1 file (e.g. from kagami-solve) onto the rig as its solved action"""

    bl_idname = "kagami.import_motion"
    bl_label = "Import Motion"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        try:
            rig = solve_module.find_rig(context)
            motion = shot_io.read_motion(bpy.path.abspath(self.filepath))
            artist = solve_module.artist_action(rig)
            frames = (motion["frames"][0]["frame"], motion["frames"][-1]["frame"])
            action = solve_module.apply_motion(context, rig, motion, artist.name if artist else None, frames)
        except (SolveError, shot_io.FormatError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Motion {os.path.basename(self.filepath)} on '{rig.name}' as '{action.name}'")
        return {"FINISHED"}


class KAGAMI_OT_export_motion(bpy.types.Operator, ExportHelper):
    """Write the rig's keyed or solved action, sampled at every frame of the scene, as a
    kagami-motion/1 file (for kagami-eval and other tools)"""

    bl_idname = "kagami.export_motion"
    bl_label = "Export Motion"
    bl_options = {"REGISTER"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})
    which: EnumProperty(
        name="Action",
        description="Which of the rig's actions to write",
        items=(
            ("SHOWN", "Shown", "The action the rig plays now"),
            ("KEYS", "Keys", "The artist's keyed action"),
            ("SOLVED", "Solved", "The solver's motion"),
        ),
        default="SHOWN",
    )

    def execute(self, context):
        scene = context.scene
        try:
            rig = solve_module.find_rig(context)
            if self.which == "KEYS":
                action = solve_module.artist_action(rig)
            elif self.which == "SOLVED":
                action = bpy.data.actions.get(rig.get("kagami_solved_action", ""))
            else:
                action = rig.animation_data.action if rig.animation_data else None
            if action is None:
                raise SolveError(f"'{rig.name}' has no such action to export")
            begin, end = solve_module.solve_range(context)
            modes = fcurves.remembered_modes(rig)
            motion = fcurves.action_motion(
                rig, action, range(begin, end + 1), scene.render.fps / scene.render.fps_base, modes
            )
            shot_io.write_json(bpy.path.abspath(self.filepath), motion)
        except (SolveError, fcurves.KeyValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except OSError as exc:
            self.report({"ERROR"}, f"Cannot write {self.filepath}: {exc.strerror}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Action '{action.name}' written to {self.filepath}")
        return {"FINISHED"}


classes = (KAGAMI_OT_export_shot, KAGAMI_OT_import_motion, KAGAMI_OT_export_motion)
