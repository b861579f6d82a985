# Contract camera <-> Blender camera object: the render of the Blender camera matches the contract's
# pinhole u = fx·Xc/Zc + cx exactly (pixel (0,0) the centre of the top-left pixel).
import bpy
from mathutils import Matrix

from ..core import pose_math


def _apply_intrinsics(cam, render, params):
    """Lens, sensor, shift and pixel aspect from blender_camera_params: fx, fy, cx, cy."""
    cam.sensor_fit = params["sensor_fit"]
    cam.sensor_width = params["sensor_width"]
    cam.lens = params["lens"]
    cam.shift_x = params["shift_x"]
    cam.shift_y = params["shift_y"]
    render.pixel_aspect_x = params["pixel_aspect_x"]
    render.pixel_aspect_y = params["pixel_aspect_y"]


def apply_camera(cam_obj, camera, scene=None):
    """Set an existing camera object (and the scene's render size) from a contract camera."""
    scene = scene or bpy.context.scene
    if cam_obj.type != "CAMERA":
        raise ValueError(f"{cam_obj.name} is not a camera object")
    params = pose_math.blender_camera_params(camera)
    cam = cam_obj.data
    cam.type = "PERSP"
    cam.lens_unit = "MILLIMETERS"
    if cam_obj.parent is not None:
        cam_obj.parent = None
    cam_obj.matrix_world = Matrix(params["matrix_world"].tolist())
    render = scene.render
    render.resolution_x = params["resolution_x"]
    render.resolution_y = params["resolution_y"]
    render.resolution_percentage = 100
    _apply_intrinsics(cam, render, params)
    return cam_obj


def set_intrinsics(cam_obj, fx, cx=None, cy=None, sensor_width=36.0, scene=None):
    """Give a perspective camera the focal length fx = fy and principal point (cx, cy) in pixels
    of the scene's render size (None: the image centre), on a sensor of `sensor_width` mm; its
    placement stays. Returns the contract camera it now renders."""
    scene = scene or bpy.context.scene
    camera = read_camera(cam_obj, scene)
    camera["fx"] = camera["fy"] = fx
    camera["cx"] = (camera["width"] - 1) / 2.0 if cx is None else cx
    camera["cy"] = (camera["height"] - 1) / 2.0 if cy is None else cy
    params = pose_math.blender_camera_params(camera, sensor_width=sensor_width)
    _apply_intrinsics(cam_obj.data, scene.render, params)
    return camera


def create_camera(camera, name="KagamiCamera", collection=None, scene=None, make_active=True):
    """New camera object matching a contract camera; becomes the scene camera by default."""
    scene = scene or bpy.context.scene
    data = bpy.data.cameras.new(name)
    data.clip_start = 0.05
    data.clip_end = 200.0
    obj = bpy.data.objects.new(name, data)
    (collection or scene.collection).objects.link(obj)
    apply_camera(obj, camera, scene)
    if make_active:
        scene.camera = obj
    return obj


def read_camera(cam_obj, scene=None):
    """Contract camera dict from a Blender camera object and the scene's render resolution."""
    scene = scene or bpy.context.scene
    if cam_obj.type != "CAMERA" or cam_obj.data.type != "PERSP":
        raise ValueError(f"{cam_obj.name} is not a perspective camera")
    render = scene.render
    scale = render.resolution_percentage / 100.0
    cam = cam_obj.data
    return pose_math.contract_camera_from_blender(
        matrix_world=[list(r) for r in cam_obj.matrix_world],
        lens=cam.lens,
        sensor_width=cam.sensor_width,
        sensor_height=cam.sensor_height,
        sensor_fit=cam.sensor_fit,
        shift_x=cam.shift_x,
        shift_y=cam.shift_y,
        width=int(round(render.resolution_x * scale)),
        height=int(round(render.resolution_y * scale)),
        pixel_aspect_x=render.pixel_aspect_x,
        pixel_aspect_y=render.pixel_aspect_y,
    )
