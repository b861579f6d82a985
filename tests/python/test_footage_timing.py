# The add-on's side of footage timing without Blender (core.footage_timing, shot_io's footage
# fields) on a real variable-rate clip made by ffmpeg and copied by the native module: where a
# copy goes, when an earlier copy is still current, and the shot's optional footage fields.
import os
import subprocess

import pytest

from kagami.core import footage_timing, shot_io

kn = pytest.importorskip("kagami.kagami_native")


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """48 images kept from a 60 fps test pattern at steps of 2 and 3 source frames (24 fps mean)."""
    path = str(tmp_path_factory.mktemp("timing") / "clip.mp4")
    command = ["ffmpeg", "-nostdin", "-loglevel", "error", "-y", "-f", "lavfi"]
    command += ["-i", "testsrc2=size=96x64:rate=60:duration=2", "-vf", "select='not(mod(n,5))+eq(mod(n,5),2)'"]
    command += ["-fps_mode", "vfr", "-c:v", "libx264", "-pix_fmt", "yuv420p", path]
    subprocess.run(command, check=True, timeout=60)
    return path


def test_copy_folder_is_named_as_the_native_module_names_it(clip):
    for rate in (30.0, 29.97, 24.0):
        assert footage_timing.copy_folder(clip, rate) == kn.conform_folder(clip, rate)
    assert os.path.basename(footage_timing.copy_folder(clip, 29.97)) == "clip_kagami_29.97fps"


def test_an_earlier_copy_is_current_until_its_original_changes(clip):
    timing = kn.footage_timing(clip)
    assert timing["variable_rate"] and timing["decoded_count"] == 48, timing
    rate = kn.conform_rate(timing["mean_fps"])
    assert rate == 24.0
    folder = footage_timing.copy_folder(clip, rate)
    copy = kn.conform_footage(clip, folder, timing=timing, rate=rate, first_number=1)
    record = footage_timing.current_copy(folder, clip, rate, 1, "jpg")
    assert record is not None and record["frames"] == copy["frames"] and record["pattern"] == copy["pattern"]
    assert footage_timing.current_copy(folder, clip, 25.0, 1, "jpg") is None  # another rate
    assert footage_timing.current_copy(folder, clip, rate, 101, "jpg") is None  # another First Frame
    assert footage_timing.current_copy(folder, clip, rate, 1, "png") is None  # another format
    st = os.stat(clip)
    os.utime(clip, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    assert footage_timing.current_copy(folder, clip, rate, 1, "jpg") is None  # the movie changed
    os.utime(clip, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert footage_timing.current_copy(folder, clip, rate, 1, "jpg") is not None
    os.remove(copy["pattern"] % copy["frames"])
    assert footage_timing.current_copy(folder, clip, rate, 1, "jpg") is None  # an image is missing


def test_words_of_the_import():
    timing = {"mean_fps": 29.83, "variable_reason": "steps between images of 16.7-50.0 ms"}
    assert footage_timing.variable_rate_words(timing) == "29.8 fps on average; steps between images of 16.7-50.0 ms"
    assert footage_timing.count_mismatch_words(25, 24, 1) == (
        "Blender's clip shows 25 frames but the footage decodes to 24 images: "
        "the scene's range is 1-24, the frames both read"
    )


def _shot(**fields):
    shot = {"format": shot_io.SHOT_FORMAT, "footage": "f.mp4", "first_frame": 1, "frames": [1, 20], "fps": 30.0}
    shot.update(fields)
    return shot


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"footage_frames": 0}, "footage_frames: expected a positive integer"),
        ({"footage_frames": 10}, "frames: [1, 20] runs past the footage's 10 images"),
        ({"footage_source": ""}, "footage_source: expected a file name"),
        ({"conformed": {"rate": 0, "frames": 20, "method": "nearest_timestamp"}}, "conformed.rate"),
        ({"conformed": {"rate": 30, "frames": 0, "method": "nearest_timestamp"}}, "conformed.frames"),
        ({"conformed": [30]}, "conformed: expected an object"),
    ],
)
def test_footage_fields_are_checked(fields, message):
    with pytest.raises(shot_io.FormatError, match=message.replace("[", r"\[").replace("]", r"\]")):
        shot_io.validate_footage_fields(_shot(**fields))


def test_good_footage_fields_pass():
    shot_io.validate_footage_fields(
        _shot(footage_frames=20, footage_source="clip.mp4", conformed=footage_timing.conformed_field(30, 20))
    )
