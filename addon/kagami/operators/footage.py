# Footage and camera operators: import a movie/image sequence as the camera background (modal
# while the footage is decoded and, when variable-rate, copied at a constant rate); set the
# camera from known intrinsics, from a shot file, or from the person walking in the footage.
import json
import os

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from .. import native
from ..blender import camera as camera_module
from ..blender import camera_person
from ..blender import floor as floor_module
from ..blender import footage as footage_module
from ..blender.solve import SolveError
from ..core import footage_timing
from . import modal

POLL_SECONDS = 0.1
running = 0  # modal imports in progress (GUI tests wait on it)
last_outcome = ""  # how the last import ended: "imported", "cancelled", "failed" (GUI tests read it)


class KAGAMI_OT_import_footage(bpy.types.Operator, ImportHelper):
    """Import a movie or one image of a numbered sequence as the camera background; the scene's
    frame range, frame rate and resolution follow the footage. Variable-rate video (phones) is
    replaced by a constant-rate copy, an image sequence beside it, so that Blender and the solver
    show the same image at every frame. Esc cancels"""

    bl_idname = "kagami.import_footage"
    bl_label = "Import Footage"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(
        default="*.mp4;*.mov;*.avi;*.mkv;*.webm;*.m4v;*.mpg;*.mpeg;*.ogv;*.png;*.jpg;*.jpeg;*.tif;*.tiff;*.exr",
        options={"HIDDEN"},
    )
    conform_rate: IntProperty(
        name="Rate of Copy",
        description="Frame rate of the constant-rate copy made of variable-rate video "
        "(0: its mean rate rounded to 24, 25, 30, 50 or 60 fps, else to a whole rate)",
        default=0,
        min=0,
        max=240,
    )
    conform_format: EnumProperty(
        name="Copy Images",
        description="Image format of the constant-rate copy made of variable-rate video",
        items=(
            ("jpg", "JPEG", "JPEG at quality 95: about a tenth of PNG's size"),
            ("png", "PNG", "Lossless: the decoded images exactly, several times larger"),
        ),
        default="jpg",
    )
    # Tests with a window run the modal path without the file browser.
    modal_run: BoolProperty(options={"HIDDEN", "SKIP_SAVE"}, default=False)

    _prep = None
    _timer = None

    def execute(self, context):
        try:
            prep = footage_module.FootagePrep(
                context, self.filepath, rate=self.conform_rate, image_format=self.conform_format
            )
        except (ValueError, RuntimeError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        # Picked in the file browser (or a test's modal run): the slow part runs while Blender
        # stays responsive, with the progress bar and Esc.
        if prep.thread is not None and context.window is not None and (self.options.is_invoke or self.modal_run):
            global running
            running += 1
            self._prep = prep
            modal.begin(self, context, POLL_SECONDS)
            self._status(context, "reading the footage's frames")
            return {"RUNNING_MODAL"}
        prep.wait()
        return self._finish(context, prep)

    def _status(self, context, text):
        modal.status(context, f"footage: {text}" if text else None)

    def _cleanup(self, context):
        global running
        running = max(0, running - 1)
        modal.end(self, context)
        self._status(context, None)

    def modal(self, context, event):
        prep = self._prep
        if event.type == "ESC" and event.value == "PRESS":
            prep.cancel()
            prep.wait()  # the native pass stops between images; a partial copy is removed
            self._cleanup(context)
            self._outcome("cancelled")
            self.report({"WARNING"}, "Footage import cancelled; the scene is unchanged")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        state = prep.state
        if state["state"] == "running":
            fraction = float(state.get("fraction", 0.0))
            context.window_manager.progress_update(int(round(100 * fraction)))
            self._status(context, f"{100 * fraction:.0f}% {state.get('message', '')}")
            return {"RUNNING_MODAL"}
        self._cleanup(context)
        return self._finish(context, prep)

    def cancel(self, context):  # Blender closing the window mid-import
        if self._prep is not None:
            self._prep.cancel()
            self._prep.wait()
        self._cleanup(context)

    @staticmethod
    def _outcome(outcome):
        global last_outcome
        last_outcome = outcome

    def _finish(self, context, prep):
        state = prep.state
        if state["state"] == "cancelled":
            self._outcome("cancelled")
            self.report({"WARNING"}, "Footage import cancelled; the scene is unchanged")
            return {"CANCELLED"}
        if state["state"] == "failed":
            self._outcome("failed")
            self.report({"ERROR"}, state.get("message") or "The footage cannot be read")
            return {"CANCELLED"}
        try:
            result = footage_module.import_footage(context, prep)
        except (ValueError, RuntimeError) as exc:
            self._outcome("failed")
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._outcome("imported")
        scene = context.scene
        fps = scene.render.fps / scene.render.fps_base
        note = " (new camera: set its focal length and place it over the footage)" if result["created_camera"] else ""
        size = f"{scene.render.resolution_x}x{scene.render.resolution_y}"
        copy = result["conformed"]
        if copy is not None:
            made = "found from an earlier import" if copy.get("reused") else "written"
            self.report(
                {"INFO"},
                f"Footage {os.path.basename(prep.path)} is variable-rate "
                f"({footage_timing.variable_rate_words(result['timing'])}): a constant-rate copy at {fps:g} fps, "
                f"{result['count']} frames {scene.frame_start}-{scene.frame_end}, {made} in {copy['folder']}, "
                f"{size}{note}",
            )
        else:
            self.report(
                {"INFO"},
                f"Footage {os.path.basename(result['stored'])}: {result['count']} frames "
                f"{scene.frame_start}-{scene.frame_end}, {fps:g} fps, {size}{note}",
            )
        for warning in result["warnings"]:
            self.report({"WARNING"}, warning)
        return {"FINISHED"}


class KAGAMI_OT_set_camera_intrinsics(bpy.types.Operator):
    """Set the scene camera's focal length and principal point from known values in pixels
    (e.g. from a calibration); its position stays as it is"""

    bl_idname = "kagami.set_camera_intrinsics"
    bl_label = "Set Camera Intrinsics"
    bl_options = {"REGISTER", "UNDO"}

    focal_px: FloatProperty(
        name="Focal Length (px)", description="Focal length in pixels (fx = fy)", default=800.0, min=1.0
    )
    cx: FloatProperty(
        name="Centre X (px)", description="Principal point x in pixels; negative: the image centre", default=-1.0
    )
    cy: FloatProperty(
        name="Centre Y (px)", description="Principal point y in pixels; negative: the image centre", default=-1.0
    )
    sensor_width: FloatProperty(
        name="Sensor Width (mm)", description="Sensor width the focal length in mm refers to", default=36.0, min=1.0
    )

    def invoke(self, context, event):
        cam = context.scene.camera
        if cam is not None and cam.type == "CAMERA":
            try:
                current = camera_module.read_camera(cam, context.scene)
                self.focal_px = current["fx"]
                self.cx, self.cy = current["cx"], current["cy"]
                self.sensor_width = cam.data.sensor_width
            except ValueError:
                pass
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        scene = context.scene
        if scene.camera is None or scene.camera.type != "CAMERA":
            self.report({"ERROR"}, "No camera: import footage first (it creates one) or add a camera")
            return {"CANCELLED"}
        try:
            camera_module.set_intrinsics(
                scene.camera,
                self.focal_px,
                cx=self.cx if self.cx >= 0 else None,
                cy=self.cy if self.cy >= 0 else None,
                sensor_width=self.sensor_width,
                scene=scene,
            )
            data = scene.camera.data
        except ValueError as exc:
            self.report({"ERROR"}, f"Camera: {exc}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Camera focal length {data.lens:.2f} mm on a {data.sensor_width:g} mm sensor")
        return {"FINISHED"}


class KAGAMI_OT_camera_from_shot(bpy.types.Operator, ImportHelper):
    """Set the scene camera (intrinsics and placement) from the camera of a kagami-shot/1 file"""

    bl_idname = "kagami.camera_from_shot"
    bl_label = "Camera from Shot File"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        from ..core import shot_io

        try:
            with open(bpy.path.abspath(self.filepath), encoding="utf-8") as f:
                shot = json.load(f)
            if not isinstance(shot, dict):
                raise ValueError("not a kagami-shot/1 file (expected a JSON object)")
            shot_io.check_format(shot, shot_io.SHOT_FORMAT)
            shot_io.validate_camera(shot.get("camera"))
            scene = context.scene
            if scene.camera is None:
                camera_module.create_camera(shot["camera"], scene=scene)
            else:
                camera_module.apply_camera(scene.camera, shot["camera"], scene)
        except (OSError, ValueError) as exc:
            self.report({"ERROR"}, f"{os.path.basename(self.filepath)}: {exc}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Camera set from {os.path.basename(self.filepath)}")
        return {"FINISHED"}


running = 0  # Camera from Person runs in progress (the panel shows it)


class KAGAMI_OT_camera_from_person(bpy.types.Operator):
    """Find the scene camera's focal length, pitch, roll and height above the floor from the
    person walking in the footage (their standing height is the rig's, else Body > Height), and
    place the camera. Esc cancels"""

    bl_idname = "kagami.camera_from_person"
    bl_label = "Camera from Person"
    bl_options = {"REGISTER", "UNDO"}

    _run = None
    _timer = None

    def _start(self, context):
        try:
            self._run = camera_person.CameraRun(context, keep_focal=context.scene.kagami.camera_keep_focal)
        except (native.NativeMissing, SolveError) as exc:
            self.report({"ERROR"}, str(exc))
            return False
        return True

    def _finish(self, context):
        run, self._run = self._run, None
        state = run.state
        if state["state"] == "cancelled":
            self.report({"WARNING"}, "Cancelled; the camera is unchanged")
            return {"CANCELLED"}
        if state["state"] != "done":
            message = state.get("message") or "no reason given"
            if "give the focal length" in message:
                message += " (set the camera's focal length and turn on Keep Focal Length)"
            self.report({"ERROR"}, f"Camera from Person: {message}")
            return {"CANCELLED"}
        try:
            camera_person.apply(context, run.result)
        except ValueError as exc:
            self.report({"ERROR"}, f"Camera from Person: {exc}")
            return {"CANCELLED"}
        self.report({"INFO"}, camera_person.summary(run.result, run.height_from))
        return {"FINISHED"}

    def execute(self, context):
        if not self._start(context):
            return {"CANCELLED"}
        self._run.wait()
        return self._finish(context)

    def invoke(self, context, event):
        if context.window is None:
            return self.execute(context)
        if not self._start(context):
            return {"CANCELLED"}
        global running
        running += 1
        modal.begin(self, context, 0.1)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._run.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        state = self._run.state
        context.window_manager.progress_update(int(100 * state.get("fraction", 0.0)))
        modal.status(context, f"camera: {state.get('message', '')}")
        if state["state"] == "running":
            return {"RUNNING_MODAL"}
        self._stop(context)
        return self._finish(context)

    def cancel(self, context):
        if self._run is not None:
            self._run.cancel()
            self._run.wait()
            self._run = None
        self._stop(context)

    def _stop(self, context):
        global running
        running = max(0, running - 1)
        modal.end(self, context)
        modal.status(context, None)


LINE_GROUPS = (
    ("FLOOR", "Floor", "The second layer's lines lie on the floor too, perpendicular to the first layer's"),
    ("VERTICAL", "Vertical", "The second layer's lines are vertical (poles, door frames, wall corners)"),
)
MAX_FOCAL_SPREAD = 0.25  # lines that fix the focal length worse than this are refused


class KAGAMI_OT_camera_from_lines(bpy.types.Operator):
    """Find the scene camera's focal length, pitch and roll from lines drawn over the footage with
    the Annotate tool looking through the camera: the first layer's lines parallel on the floor,
    the second layer's perpendicular to them (on the floor, or vertical). The camera keeps its
    place and heading"""

    bl_idname = "kagami.camera_from_lines"
    bl_label = "Camera from Floor Lines"
    bl_options = {"REGISTER", "UNDO"}

    second: EnumProperty(name="Second Layer", items=LINE_GROUPS, default="FLOOR")

    def execute(self, context):
        from ..blender import camera_lines as lines_module
        from ..core.camera_lines import CameraLinesError

        scene = context.scene
        try:
            result, spread, groups, camera, names = lines_module.from_scene(scene, self.second)
            if spread["fx_share"] > MAX_FOCAL_SPREAD:
                raise CameraLinesError(
                    f"the lines fix the focal length only to ±{100 * min(spread['fx_share'], 9.99):.0f} % (a pixel's "
                    "error on their ends): draw longer lines, more of them, spread over the view"
                )
            lines_module.apply(scene, result, camera)
        except (CameraLinesError, ValueError) as exc:
            self.report({"ERROR"}, f"Camera from Floor Lines: {exc}")
            return {"CANCELLED"}
        self.report({"INFO"}, lines_module.summary(result, spread, groups, names))
        return {"FINISHED"}


class KAGAMI_OT_show_floor(bpy.types.Operator):
    """Show the shot's floor over the footage: a horizontal grid at the floor's height (made at
    z = 0, where Camera from Person puts the floor) to move up or down onto the footage's floor;
    the solve holds the feet on it"""

    bl_idname = "kagami.show_floor"
    bl_label = "Show Floor"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        floor, created = floor_module.ensure_floor(context)
        floor.hide_set(False)
        for obj in context.selected_objects:
            obj.select_set(False)
        floor.select_set(True)
        context.view_layer.objects.active = floor
        where = f"at z = {floor.matrix_world.translation.z:.3f} m"
        if created:
            self.report({"INFO"}, f"Floor '{floor.name}' {where}: move it (G Z) onto the footage's floor")
        else:
            self.report({"INFO"}, f"Floor '{floor.name}' {where} selected")
        return {"FINISHED"}


classes = (
    KAGAMI_OT_import_footage,
    KAGAMI_OT_set_camera_intrinsics,
    KAGAMI_OT_camera_from_shot,
    KAGAMI_OT_camera_from_person,
    KAGAMI_OT_camera_from_lines,
    KAGAMI_OT_show_floor,
)
