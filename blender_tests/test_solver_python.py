# The solver from Python (inside Blender's Python): SolveJob runs in a native thread and polls,
# cancel() stops it within a second and leaves no motion file, solve() reports progress and
# writes its motion file whole.
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

TINY = os.path.join(harness.SOURCE_DIR, "samples", "tiny", "shot.json")


def native():
    sys.path.insert(0, os.path.join(harness.BUILD_DIR, "addon", "kagami"))
    import kagami_native

    return kagami_native


def test_load_shot_gives_the_validated_shot_and_its_settings():
    shot = native().load_shot(TINY)
    assert shot["frames"] == [1, 24], shot["frames"]
    assert [k["frame"] for k in shot["keyframes"]] == [1, 9, 17, 24]
    assert shot["solver_settings"]["mode"] == "default"
    assert os.path.isabs(shot["footage"])


def test_load_shot_raises_value_error_naming_the_field():
    folder = tempfile.mkdtemp(prefix="kagami-pytest-")
    with open(TINY) as f:
        shot = json.load(f)
    shot["footage"] = os.path.join(os.path.dirname(TINY), shot["footage"])
    shot["solver"] = {"sweeps": 0}
    path = os.path.join(folder, "shot.json")
    with open(path, "w") as f:
        json.dump(shot, f)
    try:
        native().load_shot(path)
    except ValueError as e:
        assert "solver.sweeps" in str(e) and path in str(e), str(e)
    else:
        raise AssertionError("a bad solver setting was accepted")


def test_cancel_stops_the_job_within_a_second_and_writes_nothing():
    folder = tempfile.mkdtemp(prefix="kagami-pytest-")
    motion_path = os.path.join(folder, "motion.json")
    # Enough work that the solve is still running when cancelled.
    job = native().SolveJob(TINY, settings={"sweeps": 3, "max_iterations": 50}, motion_path=motion_path)
    job.start()
    deadline = time.time() + 30
    while job.poll()["state"] == "running" and job.poll()["level"] < 1:
        assert time.time() < deadline, job.poll()
        time.sleep(0.02)
    state = job.poll()
    assert state["state"] == "running", state
    start = time.time()
    job.cancel()
    took = time.time() - start
    assert took < 1.0, took
    assert job.poll()["state"] == "cancelled", job.poll()
    try:
        job.result()
    except native().SolveCancelled:
        pass
    else:
        raise AssertionError("result() of a cancelled job did not raise")
    assert not os.listdir(folder), os.listdir(folder)


def test_job_runs_to_the_end_with_progress():
    folder = tempfile.mkdtemp(prefix="kagami-pytest-")
    motion_path = os.path.join(folder, "motion.json")
    job = native().SolveJob(TINY, settings={"sweeps": 1, "max_iterations": 2}, motion_path=motion_path)
    job.start()
    fractions = []
    while job.poll()["state"] == "running":
        fractions.append(job.poll()["fraction"])
        time.sleep(0.05)
    assert job.poll()["state"] == "done", job.poll()
    motion = job.result()
    assert motion["format"] == "kagami-motion/1"
    assert len(motion["frames"]) == 24
    assert "spline" in motion and "report" in motion
    with open(motion_path) as f:
        assert json.load(f)["frames"][0]["frame"] == 1
    assert fractions == sorted(fractions), fractions
    # the links no point track reaches between two keys (the add-on shows the messages)
    unseen = motion["report"]["unseen_at_keys"]
    assert isinstance(unseen, list)
    assert all(isinstance(u["message"], str) and u["keys"][0] < u["frame"] < u["keys"][1] for u in unseen), unseen


def test_blocking_solve_reports_progress_and_cancels_from_the_callback():
    kn = native()
    seen = []
    start = [None]

    def cancel():
        if len(seen) >= 3 and start[0] is None:
            start[0] = time.time()
        return start[0] is not None

    folder = tempfile.mkdtemp(prefix="kagami-pytest-")
    motion_path = os.path.join(folder, "motion.json")
    try:
        kn.solve(TINY, motion_path=motion_path, progress=seen.append, cancel=cancel)
    except kn.SolveCancelled:
        pass
    else:
        raise AssertionError("solve() did not stop when cancel() said so")
    assert time.time() - start[0] < 1.0
    assert seen and {"stage", "level", "iteration", "cost", "fraction"} <= set(seen[-1])
    assert not os.path.exists(motion_path)
    motion = kn.solve(TINY, motion_path=motion_path, interpolate_only=True)
    assert len(motion["frames"]) == 24 and os.path.exists(motion_path)


harness.run(globals())
