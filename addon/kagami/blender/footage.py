# Footage import: a movie or an image sequence becomes the scene camera's background, and the
# scene's frame range, frame rate and resolution follow the footage.
import os
import re

import bpy

from . import camera as camera_module
from ..core import pose_math

MOVIE_EXTENSIONS = {".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".ogv"}


def sequence_pattern(filepath):
    """("dir/frame_%04d.png", first number) for one image of a numbered sequence, else None."""
    directory, name = os.path.split(filepath)
    stem, ext = os.path.splitext(name)
    m = re.search(r"(\d+)(?!.*\d)", stem)
    if not m:
        return None
    digits = m.group(1)
    prefix, suffix = stem[: m.start(1)], stem[m.end(1) :]
    pattern_re = re.compile(re.escape(prefix) + r"(\d{%d})" % len(digits) + re.escape(suffix + ext) + "$")
    numbers = sorted(int(mm.group(1)) for f in os.listdir(directory or ".") if (mm := pattern_re.match(f)))
    if len(numbers) < 2:
        return None
    pattern = os.path.join(directory, f"{prefix}%0{len(digits)}d{suffix}{ext}")
    return pattern, numbers[0]


def ensure_camera(scene):
    """The scene camera, or a new one (a plausible 50 mm view from the front) when there is none."""
    if scene.camera is not None:
        return scene.camera, False
    render = scene.render
    width, height = render.resolution_x, render.resolution_y
    camera = pose_math.make_camera(width, height, fx=width * 50.0 / 36.0, eye=(0.0, -6.0, 1.0), target=(0.0, 0.0, 1.0))
    return camera_module.create_camera(camera, scene=scene), True


def import_footage(context, filepath):
    """Load the footage as a movie clip, make it the camera background, fit the scene to it.

    Returns (clip, footage path as the shot stores it, number of images, created_camera)."""
    scene = context.scene
    path = bpy.path.abspath(filepath)
    if not os.path.isfile(path):
        raise ValueError(f"No such file: {path}")
    is_movie = os.path.splitext(path)[1].lower() in MOVIE_EXTENSIONS
    sequence = None if is_movie else sequence_pattern(path)
    if sequence is not None:
        first_file = sequence[0] % sequence[1]
        clip = bpy.data.movieclips.load(first_file, check_existing=True)
    else:
        clip = bpy.data.movieclips.load(path, check_existing=True)
    count = clip.frame_duration
    width, height = clip.size
    if count <= 0 or width <= 0 or height <= 0:
        bpy.data.movieclips.remove(clip)
        raise ValueError(f"Blender cannot read {os.path.basename(path)} as a movie or image sequence")
    first_frame = scene.kagami.footage_first_frame
    clip.frame_start = first_frame
    scene.frame_start = first_frame
    scene.frame_end = first_frame + count - 1
    scene.frame_current = first_frame
    scene.kagami.solve_start, scene.kagami.solve_end = scene.frame_start, scene.frame_end
    fps = clip.fps if clip.source == "MOVIE" else 0
    if fps and fps > 0:
        rounded = max(1, round(fps))
        scene.render.fps = rounded
        scene.render.fps_base = rounded / fps
    scene.render.resolution_x = width
    scene.render.resolution_y = height
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = 1.0
    scene.render.pixel_aspect_y = 1.0
    cam_obj, created = ensure_camera(scene)
    cam = cam_obj.data
    for bg in list(cam.background_images):
        if bg.source == "MOVIE_CLIP" and bg.clip is not None and bg.clip.get("kagami_footage"):
            cam.background_images.remove(bg)
    bg = cam.background_images.new()
    bg.source = "MOVIE_CLIP"
    bg.clip = clip
    bg.alpha = 1.0
    bg.display_depth = "BACK"
    bg.frame_method = "FIT"
    cam.show_background_images = True
    clip["kagami_footage"] = True
    stored = sequence[0] if sequence is not None else path
    scene.kagami.footage_path = stored
    scene.kagami.footage_clip = clip
    return clip, stored, count, created
