# The shot and motion files (core.shot_io): validation messages name the field, Catmull-Rom
# tracks, quaternions kept on one hemisphere, Hermite segments as Blender Bezier keys, and the
# bundled samples read back as valid files.
import copy
import json
import os

import numpy as np
import pytest

from kagami.core import pose_math as pm
from kagami.core import shot_io

from conftest import SOURCE_DIR

SAMPLES = os.path.join(SOURCE_DIR, "samples")


def hermite(p0, m0, p1, m1, s, h):
    """The cubic Hermite segment from p0 to p1 over a knot spacing h, at s in [0, 1]."""
    return (
        (2 * s**3 - 3 * s**2 + 1) * p0
        + (s**3 - 2 * s**2 + s) * h * m0
        + (-2 * s**3 + 3 * s**2) * p1
        + (s**3 - s**2) * h * m1
    )


def bezier(p0, c0, c1, p1, s):
    return (1 - s) ** 3 * p0 + 3 * (1 - s) ** 2 * s * c0 + 3 * (1 - s) * s**2 * c1 + s**3 * p1


def test_catmull_rom_tangents_are_central_differences():
    frames = [1, 3, 4, 8]
    values = [[0.0, 1.0], [2.0, 1.0], [5.0, 0.0], [5.0, 4.0]]
    track = shot_io.catmull_rom_track(frames, values)
    m = np.array(track["tangent_out"])
    assert np.allclose(m[1], [(5 - 0) / 3, (0 - 1) / 3])
    assert np.allclose(m[2], [(5 - 2) / 5, (4 - 1) / 5])
    assert np.allclose(m[0], [1.0, 0.0]) and np.allclose(m[-1], [0.0, 1.0])  # one-sided at the ends
    assert track["tangent_in"] == track["tangent_out"] and track["knots"] == [1.0, 3.0, 4.0, 8.0]


def test_catmull_rom_reproduces_a_straight_line_exactly():
    frames = np.array([0.0, 2.0, 5.0, 6.0])
    values = np.stack([3 * frames + 1, -frames], axis=1)
    track = shot_io.catmull_rom_track(frames, values)
    for k in range(3):
        h = frames[k + 1] - frames[k]
        p0, p1 = values[k], values[k + 1]
        m0, m1 = np.array(track["tangent_out"][k]), np.array(track["tangent_in"][k + 1])
        for s in (0.25, 0.5, 0.75):
            assert np.allclose(hermite(p0, m0, p1, m1, s, h), np.array([3, -1]) * (frames[k] + s * h) + [1, 0])


def test_aligned_quaternions_stay_on_one_hemisphere_frame_to_frame():
    qs = [pm.quat_from_axis_angle([0, 0, 1], a) for a in np.linspace(0, 5.5, 12)]  # past a full half-turn
    flipped = [q if k % 3 else -q for k, q in enumerate(qs)]
    out = shot_io.aligned_quaternions(flipped)
    assert all(np.dot(a, b) > 0 for a, b in zip(out, out[1:]))
    for q, o in zip(qs, out):
        assert pm.quat_angle_between(q, o) < 1e-12  # the same rotations
    assert np.allclose(out[0], flipped[0])


def test_bezier_keys_at_a_third_are_the_hermite_segment():
    knots, values = [0.0, 4.0, 10.0], [1.0, -2.0, 3.0]
    t_in, t_out = [0.5, -1.0, 2.0], [0.3, 0.4, 1.0]
    keys = shot_io.hermite_to_bezier(knots, values, t_in, t_out)
    for k in range(2):
        (a, _, right), (b, left, _) = keys[k], keys[k + 1]
        h = knots[k + 1] - knots[k]
        for s in (0.2, 0.5, 0.9):
            point = bezier(np.array(a), np.array(right), np.array(left), np.array(b), s)
            assert point[0] == pytest.approx(knots[k] + s * h)  # time linear in the parameter
            assert point[1] == pytest.approx(hermite(values[k], t_out[k], values[k + 1], t_in[k + 1], s, h))


def test_motion_without_a_spline_gets_catmull_rom_tracks_on_one_hemisphere():
    q = pm.quat_from_axis_angle([1, 0, 0], 0.3)
    frames = [
        {
            "frame": f,
            "root_position": [f, 0, 1],
            "root_rotation": list(q if f != 2 else -q),
            "rotations": {"spine": [1, 0, 0, 0]},
        }
        for f in (1, 2, 3)
    ]
    root_position, rotations, root_rotation = shot_io.motion_tracks({"frames": frames})
    assert np.allclose(root_position["tangent_out"], [[1, 0, 0]] * 3)
    assert np.allclose(root_rotation["value"], [q, q, q])  # frame 2's -q brought back
    assert set(rotations) == {"spine"}


@pytest.mark.parametrize("name", ["tiny", "walk", "hard"])
def test_bundled_samples_are_valid_files(name):
    with open(os.path.join(SAMPLES, name, "shot.json"), encoding="utf-8") as f:
        shot = json.load(f)
    shot_io.validate_shot(shot)
    truth = shot_io.read_motion(os.path.join(SAMPLES, name, "truth.json"))
    assert [f["frame"] for f in truth["frames"]] == list(range(shot["frames"][0], shot["frames"][1] + 1))


def test_shot_errors_name_the_field():
    with open(os.path.join(SAMPLES, "tiny", "shot.json"), encoding="utf-8") as f:
        shot = json.load(f)
    cases = [
        (
            lambda s: s["keyframes"][1].update(frame=s["keyframes"][0]["frame"]),
            r"keyframes\[1\]\.frame: frames must increase",
        ),
        (lambda s: s["keyframes"][0].update(root_rotation=[2, 0, 0, 0]), r"keyframes\[0\]\.root_rotation: not a unit"),
        (lambda s: s["keyframes"][0]["rotations"].update(tail=[1, 0, 0, 0]), r"rotations\.tail: no such link"),
        (lambda s: s["camera"].update(fx=-1.0), r"camera\.fx/fy: must be positive"),
        (lambda s: s["camera"]["world_to_camera"][2].pop(), r"world_to_camera\[2\]: expected 4 numbers"),
        (lambda s: s.update(keyframes=s["keyframes"][:1]), "the solve needs at least two"),
    ]
    for change, message in cases:
        bad = copy.deepcopy(shot)
        change(bad)
        with pytest.raises(shot_io.FormatError, match=message):
            shot_io.validate_shot(bad)


def test_read_motion_names_the_file(tmp_path):
    path = tmp_path / "motion.json"
    path.write_text('{"format": "kagami-motion/1", "fps": 30, "frames": [{"frame": 1}]}')
    with pytest.raises(shot_io.FormatError, match=r"motion\.json: frames\[0\]\.root_position: expected 3 numbers"):
        shot_io.read_motion(str(path))
    path.write_text("{not json")
    with pytest.raises(shot_io.FormatError, match=r"motion\.json: not JSON"):
        shot_io.read_motion(str(path))
    with pytest.raises(shot_io.FormatError, match="missing.json: cannot read"):
        shot_io.read_motion(str(tmp_path / "missing.json"))


def test_a_newer_format_version_is_named_as_newer():
    shot = {"format": "kagami-shot/2"}
    with pytest.raises(
        shot_io.FormatError, match=r"format: kagami-shot/2 is newer than this Kagami reads \(kagami-shot/1\)"
    ):
        shot_io.check_format(shot, shot_io.SHOT_FORMAT)
    with pytest.raises(shot_io.FormatError, match=r"format: expected 'kagami-shot/1', got 'kagami-motion/1'"):
        shot_io.check_format({"format": "kagami-motion/1"}, shot_io.SHOT_FORMAT)
    with pytest.raises(shot_io.FormatError, match=r"expected 'kagami-shot/1', got 'kagami-shot/0'"):
        shot_io.check_format({"format": "kagami-shot/0"}, shot_io.SHOT_FORMAT)
    shot_io.check_format({"format": "kagami-shot/1"}, shot_io.SHOT_FORMAT)
    shot_io.check_format({}, shot_io.SHOT_FORMAT)  # no field: the other fields are checked
    with pytest.raises(shot_io.FormatError, match=r"format: kagami-motion/3 is newer than this Kagami reads"):
        shot_io.validate_motion({"format": "kagami-motion/3", "fps": 30, "frames": []})
