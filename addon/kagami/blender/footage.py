# Footage import: a movie or an image sequence becomes the scene camera's background, and the
# scene's frame range, frame rate and resolution follow the footage. The footage is decoded once
# first (in a thread, with progress and cancel), so that Blender's frame numbers are the solver's:
# variable-rate video is replaced by a constant-rate copy (an image sequence) both read alike.
import os
import re
import threading

import bpy

from .. import native
from ..core import footage_timing
from ..core import pose_math
from . import camera as camera_module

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


def sequence_start(pattern, lowest, first_frame):
    """The number of the sequence's image 0 as the solver finds it: the file numbered first_frame
    when it exists (Blender writes frame 1 as 0001.png), else the lowest-numbered."""
    return first_frame if os.path.isfile(pattern % first_frame) else lowest


def ensure_camera(scene):
    """The scene camera, or a new one (a plausible 50 mm view from the front) when there is none."""
    if scene.camera is not None:
        return scene.camera, False
    render = scene.render
    width, height = render.resolution_x, render.resolution_y
    camera = pose_math.make_camera(width, height, fx=width * 50.0 / 36.0, eye=(0.0, -6.0, 1.0), target=(0.0, 0.0, 1.0))
    return camera_module.create_camera(camera, scene=scene), True


class FootagePrep:
    """What an import learns before it touches the scene, found in a thread of its own: the
    footage decoded once (its images' count and times) and, for variable-rate video, its
    constant-rate copy written (or an earlier copy of it found current).

    state: {"state": "running"|"done"|"failed"|"cancelled", "fraction", "message"}."""

    def __init__(self, context, filepath, rate=0.0, image_format="jpg"):
        path = bpy.path.abspath(filepath)
        if not os.path.isfile(path):
            raise ValueError(f"No such file: {path}")
        if image_format not in footage_timing.IMAGE_FORMATS:
            raise ValueError(f"The constant-rate copy's images are jpg or png, not {image_format}")
        self.path = path
        self.first_frame = context.scene.kagami.footage_first_frame
        self.is_movie = os.path.splitext(path)[1].lower() in MOVIE_EXTENSIONS
        self.sequence = None if self.is_movie else sequence_pattern(path)
        if self.sequence is not None:
            pattern, lowest = self.sequence
            if lowest > 9 and not os.path.isfile(pattern % self.first_frame):
                raise ValueError(
                    f"The sequence {os.path.basename(pattern)} starts at {lowest}: set First Frame to {lowest} "
                    "(the solver takes the image numbered First Frame as the footage's first)"
                )
        self.rate, self.image_format = float(rate), image_format
        self.blend_path = bpy.data.filepath
        self.timing = None  # the native footage_timing dict (None: the native module is missing)
        self.copy = None  # for variable-rate video: {"folder", "pattern", "rate", "frames", "reused"}
        self.note = ""  # a warning for the report, when the footage could not be checked
        self._cancel = False
        self.thread = None
        try:
            self.kn = native.require("footage_timing", "conform_footage")
        except native.NativeMissing as exc:
            self.kn = None
            self.note = f"Frame timing not checked (variable-rate video is not conformed): {exc}"
        self.state = {"state": "running", "fraction": 0.0, "message": "reading the footage's frames"}
        if self.kn is None or (not self.is_movie and self.sequence is None):
            self.state = {"state": "done", "fraction": 1.0, "message": "done"}  # Blender alone judges it
            return
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def probe_path(self):
        """The footage as the solver reads it: the movie, or the sequence's pattern."""
        return self.sequence[0] if self.sequence is not None else self.path

    def _progress(self, start, share):
        def report(p):
            self.state = {
                "state": "running",
                "fraction": start + share * float(p.get("fraction", 0.0)),
                "message": p.get("message", ""),
            }
            return not self._cancel

        return report

    def _run(self):
        try:
            probe_share = 0.4 if self.is_movie else 1.0
            self.timing = self.kn.footage_timing(
                self.probe_path(), self.first_frame, progress=self._progress(0.0, probe_share)
            )
            if self.is_movie and self.timing["variable_rate"]:
                self.copy = self._conform(probe_share)
            self.state = {"state": "done", "fraction": 1.0, "message": "done"}
        except Exception as exc:  # reported by the operator; nothing was written
            cancelled = self._cancel or type(exc).__name__ == "SolveCancelled"
            self.state = {"state": "cancelled" if cancelled else "failed", "fraction": 0.0, "message": str(exc)}

    def _conform(self, start):
        rate = self.rate if self.rate > 0 else self.kn.conform_rate(self.timing["mean_fps"])
        folder = footage_timing.copy_folder(self.path, rate, self.blend_path)
        if folder is None:
            raise ValueError(
                f"{os.path.basename(self.path)} is variable-rate video and its folder is not writable: "
                "save the .blend first (the constant-rate copy then goes beside it)"
            )
        record = footage_timing.current_copy(folder, self.path, rate, self.first_frame, self.image_format)
        if record is not None:
            return {**record, "reused": True}
        copy = self.kn.conform_footage(
            self.path,
            folder,
            timing=self.timing,
            rate=rate,
            image_format=self.image_format,
            first_number=self.first_frame,
            progress=self._progress(start, 1.0 - start),
        )
        return {**copy, "reused": False}

    def cancel(self):
        self._cancel = True

    def wait(self):
        if self.thread is not None:
            self.thread.join()


def _load_clip(path):
    before = list(bpy.data.movieclips)
    clip = bpy.data.movieclips.load(path, check_existing=True)
    if clip in before:
        clip.filepath = clip.filepath  # reloads an earlier import's clip: its files may be new
    return clip


def import_footage(context, prep):
    """Load the prepared footage as a movie clip, make it the camera background, fit the scene
    to it. Returns a dict: clip, stored (the footage path the shot uses), count, created_camera,
    conformed (prep.copy or None), timing (or None), warnings (one line each)."""
    scene = context.scene
    first_frame = prep.first_frame
    copy, timing, warnings = prep.copy, prep.timing, [prep.note] if prep.note else []
    if copy is not None:
        clip = _load_clip(copy["pattern"] % first_frame)
        stored = copy["pattern"]
    elif prep.sequence is not None:
        pattern, lowest = prep.sequence
        clip = _load_clip(pattern % sequence_start(pattern, lowest, first_frame))
        stored = pattern
    else:
        clip = _load_clip(prep.path)
        stored = prep.path
    width, height = clip.size
    if clip.frame_duration <= 0 or width <= 0 or height <= 0:
        bpy.data.movieclips.remove(clip)
        raise ValueError(f"Blender cannot read {os.path.basename(prep.path)} as a movie or image sequence")
    decoded = timing["decoded_count"] if timing is not None else clip.frame_duration
    if copy is not None:
        decoded = copy["frames"]
    count = min(clip.frame_duration, decoded)
    if clip.frame_duration != decoded:
        warnings.append(footage_timing.count_mismatch_words(clip.frame_duration, decoded, first_frame))
    clip.frame_start = first_frame
    scene.frame_start = first_frame
    scene.frame_end = first_frame + count - 1
    scene.frame_current = first_frame
    scene.kagami.solve_start, scene.kagami.solve_end = scene.frame_start, scene.frame_end
    fps = copy["rate"] if copy is not None else (clip.fps if clip.source == "MOVIE" else 0)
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
    settings = scene.kagami
    settings.footage_path = stored
    settings.footage_clip = clip
    settings.footage_frames = decoded if timing is not None else 0
    settings.footage_source = prep.path if copy is not None else ""
    settings.footage_conform_rate = copy["rate"] if copy is not None else 0.0
    return {
        "clip": clip,
        "stored": stored,
        "count": count,
        "created_camera": created,
        "conformed": copy,
        "timing": timing,
        "warnings": warnings,
    }


def shot_footage_fields(scene, shot_path):
    """The shot's optional footage fields (docs/formats.md) for the scene's footage: the image
    count its frame numbers were made for, and for a constant-rate copy its original and how the
    copy was made."""
    from ..core import shot_io

    settings = scene.kagami
    fields = {}
    frames = settings.footage_frames
    clip = settings.footage_clip
    if frames <= 0 and clip is not None and clip.get("kagami_footage"):
        frames = clip.frame_duration  # imported before the count was probed: Blender's numbering
    if frames > 0:
        fields["footage_frames"] = int(frames)
    if settings.footage_conform_rate > 0 and settings.footage_source:
        fields["footage_source"] = shot_io.footage_path_for(shot_path, bpy.path.abspath(settings.footage_source))
        fields["conformed"] = footage_timing.conformed_field(settings.footage_conform_rate, settings.footage_frames)
    return fields
