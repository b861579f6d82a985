# The landmark pass from Python (inside Blender's Python): landmarks() reports progress and
# writes its file whole; a progress callback returning False or raising cancels it and nothing
# is written; the file reads back and says whether it fits a shot; missing models are one error.
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

TINY = os.path.join(harness.SOURCE_DIR, "samples", "tiny", "shot.json")
WALK = os.path.join(harness.SOURCE_DIR, "samples", "walk", "shot.json")


def native():
    sys.path.insert(0, os.path.join(harness.BUILD_DIR, "addon", "kagami"))
    import kagami_native

    return kagami_native


def test_landmarks_runs_with_progress_and_writes_a_fresh_file():
    folder = tempfile.mkdtemp(prefix="kagami-pytest-")
    path = os.path.join(folder, "landmarks.json")
    seen = []
    doc = native().landmarks(TINY, path, model="lite", progress=lambda p: seen.append(p))
    assert doc["format"] == "kagami-landmarks/1", doc["format"]
    assert len(doc["frames"]) == 24 and doc["range"] == [1, 24]
    assert all(len(f["points"]) == 33 for f in doc["frames"])
    assert seen[0]["stage"] == "models", seen[0]
    fractions = [p["fraction"] for p in seen if p["stage"] == "landmarks"]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0, fractions
    read = native().read_landmarks(path)
    assert read["frames"][5]["points"][11] == doc["frames"][5]["points"][11]
    assert native().landmarks_staleness(path, TINY, model="lite") == []
    stale = native().landmarks_staleness(path, WALK, model="lite")
    assert any("covers frames [1, 24], the shot's range is [1, 75]" in s for s in stale), stale
    assert os.listdir(folder) == ["landmarks.json"], os.listdir(folder)


def test_progress_returning_false_cancels_and_writes_nothing():
    folder = tempfile.mkdtemp(prefix="kagami-pytest-")
    path = os.path.join(folder, "landmarks.json")
    calls = []

    def progress(p):
        calls.append(p)
        return p["stage"] != "landmarks"

    try:
        native().landmarks(TINY, path, model="lite", progress=progress, threads=1)
    except native().SolveCancelled:
        pass
    else:
        raise AssertionError("a progress callback returning False did not cancel")
    assert calls[-1]["done"] < 24, calls[-1]
    assert not os.listdir(folder), os.listdir(folder)


def test_progress_raising_cancels_with_its_exception():
    folder = tempfile.mkdtemp(prefix="kagami-pytest-")
    path = os.path.join(folder, "landmarks.json")

    def progress(p):
        if p["stage"] == "landmarks":
            raise KeyError("stop here")

    try:
        native().landmarks(TINY, path, model="lite", progress=progress, threads=1)
    except KeyError as e:
        assert "stop here" in str(e), str(e)
    else:
        raise AssertionError("the callback's exception was lost")
    assert not os.listdir(folder), os.listdir(folder)


def test_missing_models_are_one_error_naming_the_build_step():
    folder = tempfile.mkdtemp(prefix="kagami-pytest-")
    try:
        native().landmarks(TINY, models_dir=folder)
    except native().LandmarksError as e:
        assert isinstance(e, ValueError)
        assert "pose_landmark_full.onnx' is missing" in str(e), str(e)
        assert "landmark_models" in str(e), str(e)
    else:
        raise AssertionError("missing models were not reported")


harness.run(globals())
