# The camera from two groups of marked lines (core/camera_lines.py), on lines projected here by
# cameras of known focal length, pitch and roll.
import numpy as np
import pytest

from kagami.core import camera_lines as cl
from kagami.core import pose_math


def _camera(fx, eye, target, width=640, height=480, roll_deg=0.0):
    cam = pose_math.make_camera(width, height, fx, eye, target)
    if roll_deg:
        c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
        m = np.asarray(cam["world_to_camera"], dtype=float)
        m[:3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ m[:3]
        cam["world_to_camera"] = m.tolist()
    return cam


def _segments(cam, lines):
    out = []
    for a, b in lines:
        uv, z = pose_math.project(cam, np.array([a, b], dtype=float))
        assert (z > 0).all()
        out.append(uv.tolist())
    return out


def _truth(cam):
    m = np.asarray(cam["world_to_camera"], dtype=float)
    axis = m[:3, :3].T @ [0, 0, 1]
    x = m[:3, :3].T @ [1, 0, 0]
    return np.degrees(np.arcsin(axis[2])), np.degrees(np.arcsin(x[2]))


# A floor grid in front of the camera (looking along +Y): lines along Y and along X.
ALONG_Y = [([x, 2.0, 0.0], [x, 8.0, 0.0]) for x in (-1.5, 0.0, 1.5)]
ALONG_X = [([-2.0, y, 0.0], [2.0, y, 0.0]) for y in (3.0, 5.0)]
# Turned 30 degrees so both groups converge in the image.
TURN = np.radians(30)
R = np.array([[np.cos(TURN), -np.sin(TURN), 0], [np.sin(TURN), np.cos(TURN), 0], [0, 0, 1]])
TURNED_A = [((R @ a) + [0, 5, 0], (R @ b) + [0, 5, 0]) for a, b in (([-3, -1, 0], [3, -1, 0]), ([-3, 1, 0], [3, 1, 0]))]
TURNED_B = [((R @ a) + [0, 5, 0], (R @ b) + [0, 5, 0]) for a, b in (([-1, -3, 0], [-1, 3, 0]), ([1, -3, 0], [1, 3, 0]))]


@pytest.mark.parametrize("fx,height,roll", [(500.0, 1.6, 0.0), (1200.0, 2.5, 3.0), (800.0, 1.0, -5.0)])
def test_floor_grid_gives_focal_pitch_and_roll(fx, height, roll):
    cam = _camera(fx, [0.3, 0.0, height], [0.0, 5.0, 0.0], roll_deg=roll)
    got = cl.solve(_segments(cam, TURNED_A), _segments(cam, TURNED_B), 640, 480)
    pitch, true_roll = _truth(cam)
    assert got["fx"] == pytest.approx(fx, rel=1e-6)
    assert got["pitch_deg"] == pytest.approx(pitch, abs=1e-6)
    assert got["roll_deg"] == pytest.approx(true_roll, abs=1e-6)
    assert got["misfit_deg"] < 1e-3
    spread = cl.uncertainty(_segments(cam, TURNED_A), _segments(cam, TURNED_B), 640, 480)
    assert 0 < spread["fx_share"] < 0.2 and spread["pitch_deg"] < 2


def test_world_to_camera_keeps_the_heading_and_recovers_the_camera():
    cam = _camera(700.0, [0.0, 0.0, 1.5], [0.5, 5.0, 0.2], roll_deg=2.0)
    got = cl.solve(_segments(cam, TURNED_A), _segments(cam, TURNED_B), 640, 480)
    m = np.asarray(cam["world_to_camera"], dtype=float)
    axis = m[:3, :3].T @ [0, 0, 1]
    eye = -m[:3, :3].T @ m[:3, 3]
    rebuilt = cl.world_to_camera(got["rotation"], eye, np.degrees(np.arctan2(axis[1], axis[0])))
    assert np.allclose(rebuilt, m, atol=1e-6)


def test_a_vertical_second_group():
    cam = _camera(900.0, [0.0, 0.0, 1.7], [0.0, 5.0, 0.5])
    poles = [([x, 6.0, 0.0], [x, 6.0, 2.5]) for x in (-2.0, 2.0)]
    floor = TURNED_A
    got = cl.solve(_segments(cam, floor), _segments(cam, poles), 640, 480, second="VERTICAL")
    assert got["fx"] == pytest.approx(900.0, rel=1e-6)
    assert got["pitch_deg"] == pytest.approx(_truth(cam)[0], abs=1e-6)


def test_lines_that_cannot_fix_the_camera_are_refused():
    cam = _camera(600.0, [0.0, 0.0, 1.5], [0.0, 5.0, 1.5])  # level: lines across stay parallel
    with pytest.raises(cl.CameraLinesError, match="parallel in the image too"):
        cl.solve(_segments(cam, ALONG_Y), _segments(cam, ALONG_X), 640, 480)
    with pytest.raises(cl.CameraLinesError, match="two lines at least"):
        cl.solve(_segments(cam, ALONG_Y)[:1], _segments(cam, ALONG_X), 640, 480)
    with pytest.raises(cl.CameraLinesError, match="same point"):
        cl.solve([[[1, 1], [1, 1]], [[0, 0], [5, 5]]], _segments(cam, ALONG_X), 640, 480)
    tilted = _camera(600.0, [0.0, 0.0, 1.5], [0.0, 5.0, 0.0])
    same = _segments(tilted, TURNED_A)
    with pytest.raises(cl.CameraLinesError, match="do not look perpendicular"):
        cl.solve(same, [s[::-1] for s in same], 640, 480)
