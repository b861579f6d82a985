# Footage timing without Blender: where the constant-rate copy of variable-rate video goes,
# whether an earlier copy still fits its original, and the words an import reports.
import json
import os

CONFORM_METHOD = "nearest_timestamp"  # frame n shows the image nearest n / rate (docs/formats.md)
RECORD_NAME = "conformed.json"
IMAGE_FORMATS = ("jpg", "png")


def rate_text(rate):
    """30 -> "30", 29.97 -> "29.97" (as the native conform_folder names folders)."""
    return f"{rate:.4g}"


def copy_folder(footage, rate, blend_path=""):
    """The folder a constant-rate copy of `footage` at `rate` goes to: beside the footage
    (<name>_kagami_<rate>fps), or beside the saved .blend (<blend>_kagami/) when the footage's
    folder is not writable; None when neither is possible."""
    footage = os.path.abspath(footage)
    name = f"{os.path.splitext(os.path.basename(footage))[0]}_kagami_{rate_text(rate)}fps"
    here = os.path.dirname(footage)
    if os.access(here, os.W_OK):
        return os.path.join(here, name)
    if blend_path:
        beside_blend = os.path.splitext(os.path.abspath(blend_path))[0] + "_kagami"
        parent = beside_blend if os.path.isdir(beside_blend) else os.path.dirname(beside_blend)
        if os.access(parent, os.W_OK):
            return os.path.join(beside_blend, name)
    return None


def current_copy(folder, source, rate, first_number, image_format):
    """The record of an earlier copy in `folder` when it is complete and still made from `source`
    as it is now (size and modification time), at `rate`, numbered from `first_number`, in
    `image_format`; else None (the copy is made again)."""
    try:
        with open(os.path.join(folder, RECORD_NAME), encoding="utf-8") as f:
            record = json.load(f)
        st = os.stat(source)
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict):
        return None
    wanted = {
        "format": "kagami-conformed/1",
        "source": os.path.abspath(source),
        "source_bytes": st.st_size,
        "source_mtime_ns": st.st_mtime_ns,
        "first_number": first_number,
        "image_format": image_format,
        "method": CONFORM_METHOD,
    }
    if any(record.get(k) != v for k, v in wanted.items()) or abs(float(record.get("rate", 0)) - rate) > 1e-9:
        return None
    frames = record.get("frames")
    if not isinstance(frames, int) or frames < 1:
        return None
    last = os.path.join(folder, f"frame_{first_number + frames - 1:05d}.{image_format}")
    if not os.path.isfile(last):
        return None
    record["pattern"] = os.path.join(folder, f"frame_%05d.{image_format}")
    record["folder"] = folder
    return record


def conformed_field(rate, frames):
    """The shot's optional `conformed` object (docs/formats.md)."""
    return {"rate": float(rate), "frames": int(frames), "method": CONFORM_METHOD}


def variable_rate_words(timing):
    """Why the footage counts as variable-rate, with its mean rate: for the import's message."""
    mean = timing.get("mean_fps", 0.0)
    reason = timing.get("variable_reason", "")
    return f"{mean:.1f} fps on average; {reason}" if reason else f"{mean:.1f} fps on average"


def count_mismatch_words(clip_frames, decoded, first_frame):
    """The one-line warning when Blender's clip and the solver's decoding count differently."""
    last = first_frame + min(clip_frames, decoded) - 1
    return (
        f"Blender's clip shows {clip_frames} frames but the footage decodes to {decoded} images: "
        f"the scene's range is {first_frame}-{last}, the frames both read"
    )
