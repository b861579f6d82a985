# The add-on under fault, in a real headless Blender on the tiny sample: each situation (files gone,
# the rig deleted, renamed or its range changed mid-Solve and mid-Dress, undo and redo, a reopened
# file, bad keys, odd selections and placements, unreadable or unwritable files) is answered by one
# status-bar message of the expected level and words, never a traceback, and the artist's keyed
# action stays bit-for-bit as it was. The suite prints the table of situations and messages.
#   blender -b --factory-startup -noaudio --python test_faults.py        (the suite)
#   ... --python test_faults.py -- --reopen BLEND RESULT                 (the new process it starts)
import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import harness  # noqa: E402

SAMPLE = os.path.join(harness.SOURCE_DIR, "samples", "tiny")
SHOT = os.path.join(SAMPLE, "shot.json")
TRUTH = os.path.join(SAMPLE, "truth.json")
OUT = os.path.join(harness.BUILD_DIR, "test_faults")
REPORT = re.compile(r"^(Error|Warning|Info): (.*)$", re.M)
TABLE = []  # (situation, level, message) in the order tried


def _captured(call):
    """(the call's result or the RuntimeError an ERROR report raises, everything written to the
    process's stdout and stderr meanwhile): Blender prints each report there."""
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile() as tmp:
        saved = os.dup(1), os.dup(2)
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            try:
                result = call()
            except RuntimeError as exc:
                result = exc
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
        tmp.seek(0)
        return result, tmp.read().decode("utf-8", "replace")


def _artist_keys():
    """Every key of every action the artist made (all but the solver's), exactly."""
    from kagami.blender import fcurves

    return {a.name: fcurves.snapshot(a) for a in bpy.data.actions if a.get("kagami_solved_from") is None}


def _plain_composite():
    """The composite without the erase, shadows and grain: in Blender 5.0+ asking for them adds a
    warning of their own (their nodes are missing there), not a report of the situation."""
    settings = bpy.context.scene.kagami
    settings.composite_erase = settings.composite_shadows = False
    settings.composite_grain = 0.0


def situation(name, call, level, expected, result=None):
    """Run `call` (an operator) in `name`'s situation: one report of `level` ("Error", "Warning",
    "Info") containing `expected`, the operator's `result` (ERROR: it raised), no traceback, and
    the artist's keys as they were. Returns the message."""
    before = repr(_artist_keys())  # repr: exact, and a NaN key equals itself
    started = time.monotonic()
    got, text = _captured(call)
    seconds = time.monotonic() - started
    assert "Traceback" not in text, f"{name}: a traceback\n{text}"
    reports = [(lvl, msg) for lvl, msg in REPORT.findall(text) if not msg.startswith("Tip: ")]
    assert len(reports) == 1, f"{name}: expected one report, got {reports}\n{text}"
    lvl, msg = reports[0]
    assert lvl == level and expected in msg, f"{name}: expected {level} '{expected}', got {lvl} '{msg}'"
    if level == "Error":
        assert isinstance(got, RuntimeError) and str(got) == f"Error: {msg}\n", f"{name}: {got!r}"
    else:
        assert got == (result or {"FINISHED"}), f"{name}: returned {got}"
    assert repr(_artist_keys()) == before, f"{name}: the artist's keys changed"
    TABLE.append((name, lvl.upper(), msg))
    print(f"FAULT | {name} | {lvl.upper()} | {msg} | {seconds:.2f} s", flush=True)
    return msg


@contextlib.contextmanager
def midway(idname, action):
    """Do `action()` once while the operator `idname` runs, between two of its steps (where the
    modal operator returns to Blender between timer ticks); yields the list that says it ran."""
    from kagami.operators import modal

    done = []

    def hook(name, fraction):
        if name == idname and not done:
            done.append(fraction)
            action()

    modal.step_hooks.append(hook)
    try:
        yield done
    finally:
        modal.step_hooks.remove(hook)


def _keyed_scene(frames=None, footage=None):
    """The tiny sample's footage (or a copy of it at `footage`), camera and rig, its keys keyed;
    the scene's range `frames` when given. Returns the rig."""
    from kagami.blender import landmarks as landmarks_module

    with open(SHOT, encoding="utf-8") as f:
        shot = json.load(f)
    harness.empty_scene()
    scene = bpy.context.scene
    scene.kagami.footage_first_frame = shot["first_frame"]
    source = os.path.join(SAMPLE, shot["footage"])
    if footage is not None:
        shutil.copyfile(source, footage)
        source = footage
    assert bpy.ops.kagami.import_footage(filepath=source) == {"FINISHED"}
    assert bpy.ops.kagami.camera_from_shot(filepath=SHOT) == {"FINISHED"}
    assert bpy.ops.kagami.body_from_shot(filepath=SHOT) == {"FINISHED"}
    rig = bpy.context.active_object
    for key in shot["keyframes"]:
        landmarks_module.insert_key(rig, key, key["frame"])
    if frames is not None:
        scene.frame_start, scene.frame_end = frames
    return rig


def _properties(obj):
    """The object's Kagami properties as plain JSON values."""
    out = {}
    for key in obj.keys():
        if key.startswith("kagami_"):
            value = obj[key]
            out[key] = (
                value.to_dict()
                if hasattr(value, "to_dict")
                else value.to_list()
                if hasattr(value, "to_list")
                else value
            )
    return json.loads(json.dumps(out))


def _solve(**options):
    return lambda: bpy.ops.kagami.solve(interpolate_only=True, **options)


def _solved_actions():
    return sorted(a.name for a in bpy.data.actions if a.get("kagami_solved_from") is not None)


def _dressings():
    return sorted(c.name for c in bpy.data.collections if c.name.startswith("Kagami Dressing"))


def _hair_only(frames=(1, 3)):
    scene = bpy.context.scene
    scene.kagami.dress_garment, scene.kagami.dress_hair = "NONE", "short02"
    scene.frame_start, scene.frame_end = frames


STARTED = time.monotonic()


def test_1_what_is_selected():
    harness.empty_scene()
    situation("nothing selected: Dress Person", lambda: bpy.ops.kagami.dress(), "Error", "No body rig: create one")
    situation(
        "nothing selected: Export Motion",
        lambda: bpy.ops.kagami.export_motion(filepath=os.path.join(OUT, "none.json")),
        "Error",
        "No body rig",
    )
    bpy.ops.mesh.primitive_cube_add()
    situation(
        "a mesh selected: Dress Person", lambda: bpy.ops.kagami.dress(), "Error", "'Cube' is not a rig from Kagami"
    )
    arm = bpy.data.objects.new("SomeoneElsesRig", bpy.data.armatures.new("SomeoneElsesRig"))
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    situation(
        "a non-Kagami armature selected: Set Up Composite",
        lambda: bpy.ops.kagami.setup_composite(),
        "Error",
        "'SomeoneElsesRig' is not a rig from Kagami",
    )
    assert bpy.ops.kagami.import_footage(filepath=os.path.join(SAMPLE, "footage.mp4")) == {"FINISHED"}
    bpy.context.view_layer.objects.active = arm
    situation("a non-Kagami armature selected: Solve", _solve(), "Error", "'SomeoneElsesRig' is not a rig from Kagami")


def test_2_the_rig_and_its_keys():
    rig = _keyed_scene()
    del rig["kagami_body"]
    situation("the rig's body property removed: Solve", _solve(), "Error", "'KagamiBody' is not a rig from Kagami")
    rig = _keyed_scene(frames=(30, 40))
    situation(
        "every key outside the scene's range: Solve", _solve(), "Error", "Fewer than two keyframes: 0 keyed pose(s)"
    )
    rig = _keyed_scene()
    artist = rig.animation_data.action
    rig.animation_data.action = bpy.data.actions.new("Empty")
    situation("an empty action on the rig: Solve", _solve(), "Error", "Fewer than two keyframes: 0 keyed pose(s)")
    rig.animation_data.action = artist
    from kagami.blender import compat

    curve = compat.find_fcurve(artist, 'pose.bones["thigh_l"].rotation_quaternion', index=1)
    curve.keyframe_points[1].co[1] = float("nan")
    situation(
        "a NaN key: Solve", _solve(), "Error", "The keys of 'thigh_l' give no number (NaN or infinite) at frame 9"
    )
    situation(
        "a NaN key: Export Motion",
        lambda: bpy.ops.kagami.export_motion(filepath=os.path.join(OUT, "nan.json"), which="KEYS"),
        "Error",
        "The keys of 'thigh_l' give no number (NaN or infinite) at frame 2",
    )
    assert not os.path.exists(os.path.join(OUT, "nan.json"))
    rig = _keyed_scene()
    for i in range(4):
        fc = compat.find_fcurve(rig.animation_data.action, 'pose.bones["shin_r"].rotation_quaternion', index=i)
        fc.keyframe_points[2].co[1] = 0.0
    situation(
        "a zero-length quaternion key: Solve",
        _solve(),
        "Error",
        "The keys of 'shin_r' give a zero-length rotation at frame 17",
    )
    situation(
        "Show Solved before any solve",
        lambda: bpy.ops.kagami.show_action(which="SOLVED"),
        "Error",
        "has no solved motion yet",
    )


def test_3_where_the_rig_is():
    rig = _keyed_scene()
    rig.scale = (1.5, 1.5, 1.5)
    situation("the rig scaled: Solve", _solve(), "Error", "'KagamiBody' is scaled (1.5 x 1.5 x 1.5, with its parents)")
    situation(
        "the rig scaled: Export Shot",
        lambda: bpy.ops.kagami.export_shot(filepath=os.path.join(OUT, "scaled.json")),
        "Error",
        "is scaled",
    )
    rig = _keyed_scene()
    holder = bpy.data.objects.new("Holder", None)
    bpy.context.scene.collection.objects.link(holder)
    holder.location = (0.05, 0.03, 0.0)  # the person stays in the image
    rig.parent = holder
    bpy.context.view_layer.update()
    root = rig.pose.bones[0].name
    artist = rig.animation_data.action
    bpy.context.scene.frame_set(9)
    keyed_head = rig.matrix_world @ rig.pose.bones[root].head
    situation("the rig parented to a still object: Solve", _solve(), "Info", "Solved frames 1-24")
    bpy.context.scene.frame_set(9)
    solved_head = rig.matrix_world @ rig.pose.bones[root].head
    assert rig.animation_data.action != artist
    assert (solved_head - keyed_head).length < 1e-3, (solved_head, keyed_head)
    holder.keyframe_insert("location", frame=1)
    situation("the rig parented to a moving object: Solve", _solve(), "Error", "is parented to 'Holder', which moves")


def test_4_two_scenes_each_with_a_rig():
    from kagami.blender import fcurves

    first = _keyed_scene()
    first_keys = fcurves.snapshot(first.animation_data.action)
    scene_a = bpy.context.scene
    scene_b = bpy.data.scenes.new("Second Shot")
    bpy.context.window.scene = scene_b
    with open(SHOT, encoding="utf-8") as f:
        shot = json.load(f)
    from kagami.blender import landmarks as landmarks_module

    assert bpy.ops.kagami.import_footage(filepath=os.path.join(SAMPLE, shot["footage"])) == {"FINISHED"}
    assert bpy.ops.kagami.camera_from_shot(filepath=SHOT) == {"FINISHED"}
    assert bpy.ops.kagami.body_from_shot(filepath=SHOT) == {"FINISHED"}
    second = bpy.context.active_object
    for key in shot["keyframes"][:2]:
        landmarks_module.insert_key(second, key, key["frame"])
    assert second != first and scene_b.kagami.rig == second and scene_a.kagami.rig == first
    situation("two scenes, each its rig: Solve in the second", _solve(), "Info", f"action '{second.name}.solved'")
    assert first.animation_data.action.get("kagami_solved_from") is None, "the first scene's rig changed"
    assert fcurves.snapshot(first.animation_data.action) == first_keys
    assert "kagami_solved_action" not in first and _solved_actions() == [f"{second.name}.solved"]
    bpy.context.window.scene = scene_a


def test_5_files():
    rig = _keyed_scene()
    folder = os.path.join(OUT, "read-only")
    os.makedirs(folder, exist_ok=True)
    for name in os.listdir(folder):
        os.remove(os.path.join(folder, name))
    # Root writes into a folder whatever its mode; an immutable one (chattr +i) it cannot.
    locked = subprocess.run(["chattr", "+i", folder], capture_output=True).returncode == 0
    target = folder if locked else "/sys"
    try:
        situation(
            "a read-only output folder: Export Motion",
            lambda: bpy.ops.kagami.export_motion(filepath=os.path.join(target, "motion.json"), which="KEYS"),
            "Error",
            f"Cannot write {os.path.join(target, 'motion.json')}",
        )
        situation(
            "a read-only output folder: Export Shot",
            lambda: bpy.ops.kagami.export_shot(filepath=os.path.join(target, "shot.json")),
            "Error",
            "Cannot write",
        )
    finally:
        if locked:
            subprocess.run(["chattr", "-i", folder], check=True)
    assert not os.listdir(folder), os.listdir(folder)
    corrupt = os.path.join(OUT, "corrupt_motion.json")
    with open(TRUTH, encoding="utf-8") as f:
        text = f.read()
    with open(corrupt, "w", encoding="utf-8") as f:
        f.write(text[: len(text) // 2])
    situation(
        "a corrupt motion file: Import Motion",
        lambda: bpy.ops.kagami.import_motion(filepath=corrupt),
        "Error",
        "corrupt_motion.json: not JSON",
    )
    motion = json.loads(text)
    newer = os.path.join(OUT, "motion_v2.json")
    with open(newer, "w", encoding="utf-8") as f:
        json.dump(dict(motion, format="kagami-motion/2"), f)
    situation(
        "a motion file of a newer format: Import Motion",
        lambda: bpy.ops.kagami.import_motion(filepath=newer),
        "Error",
        "motion_v2.json: format: kagami-motion/2 is newer than this Kagami reads (kagami-motion/1)",
    )
    with open(SHOT, encoding="utf-8") as f:
        shot = json.load(f)
    shot_v2 = os.path.join(OUT, "shot_v2.json")
    with open(shot_v2, "w", encoding="utf-8") as f:
        json.dump(dict(shot, format="kagami-shot/2", footage=os.path.join(SAMPLE, shot["footage"])), f)
    for op, label in (
        (bpy.ops.kagami.body_from_shot, "Body from Shot"),
        (bpy.ops.kagami.camera_from_shot, "Camera from Shot"),
    ):
        situation(
            f"a kagami-shot/2 file: {label}",
            lambda: op(filepath=shot_v2),
            "Error",
            "shot_v2.json: format: kagami-shot/2 is newer than this Kagami reads (kagami-shot/1): update Kagami",
        )
    assert rig.name in bpy.data.objects and len([o for o in bpy.data.objects if o.type == "ARMATURE"]) == 1


def test_6_the_rig_changes_mid_solve():
    rig = _keyed_scene(frames=(1, 9))
    with midway("kagami.solve", lambda: bpy.data.objects.remove(rig)) as done:
        situation(
            "the rig deleted mid-Solve",
            lambda: bpy.ops.kagami.solve(),
            "Error",
            "The rig 'KagamiBody' was deleted during the solve",
        )
    assert done and _solved_actions() == [], _solved_actions()
    rig = _keyed_scene(frames=(1, 9))

    def rename():
        rig.name = "Renamed"

    with midway("kagami.solve", rename) as done:
        situation("the rig renamed mid-Solve", lambda: bpy.ops.kagami.solve(), "Info", "Solved frames 1-9")
    assert (
        done
        and _solved_actions() == ["Renamed.solved"]
        and bpy.data.objects["Renamed"].animation_data.action.name == "Renamed.solved"
    )
    _keyed_scene(frames=(1, 9))

    def shorten():
        bpy.context.scene.frame_end = 5

    with midway("kagami.solve", shorten) as done:
        situation(
            "the frame range changed mid-Solve",
            lambda: bpy.ops.kagami.solve(),
            "Warning",
            "Solved frames 1-9 in ",
        )
    assert done and "the solve range changed to 1-5 during the solve" in TABLE[-1][2]


def test_7_undo_and_redo_after_solve():
    _keyed_scene()
    bpy.ops.ed.undo_push(message="Keyed poses")

    def state():
        from kagami.blender import fcurves

        rig = bpy.data.objects["KagamiBody"]
        return (
            {a.name: (fcurves.snapshot(a), a.use_fake_user) for a in bpy.data.actions},
            rig.animation_data.action.name,
            sorted(rig.keys()),
        )

    before = state()
    situation(
        "Solve with undo",
        lambda: bpy.ops.kagami.solve("EXEC_DEFAULT", True, interpolate_only=True),
        "Info",
        "Solved frames 1-24",
    )
    after = state()
    assert after != before
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert state() == before, "undo did not give back the keyed scene"
    situation(
        "undo right after Solve: Show Solved",
        lambda: bpy.ops.kagami.show_action(which="SOLVED"),
        "Error",
        "'KagamiBody' has no solved motion yet",
    )
    assert bpy.ops.ed.redo() == {"FINISHED"}
    assert state() == after, "redo did not give back the solve"
    situation(
        "redo right after undoing Solve: Show Keys",
        lambda: bpy.ops.kagami.show_action(which="KEYS"),
        "Info",
        "'KagamiBody' plays 'KagamiBodyAction'",
    )


def test_8_dress_under_fault():
    from kagami.blender import dress as dress_module

    footage = os.path.join(OUT, "footage_copy.mp4")
    rig = _keyed_scene(footage=footage)
    assert bpy.ops.kagami.solve(interpolate_only=True) == {"FINISHED"}
    _hair_only()
    bpy.ops.ed.undo_push(message="Solved")
    situation(
        "Dress Person with undo", lambda: bpy.ops.kagami.dress("EXEC_DEFAULT", True), "Info", "Dressed 'KagamiBody'"
    )
    assert _dressings() == ["Kagami Dressing (KagamiBody)"]
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert _dressings() == [], _dressings()
    situation(
        "undo right after Dress: Undress",
        lambda: bpy.ops.kagami.undress(),
        "Warning",
        "'KagamiBody' is not dressed",
        {"CANCELLED"},
    )
    assert bpy.ops.ed.redo() == {"FINISHED"}
    assert _dressings() == ["Kagami Dressing (KagamiBody)"]
    rig = bpy.data.objects["KagamiBody"]
    situation(
        "redo right after undoing Dress: Set Up Composite",
        lambda: (_plain_composite(), bpy.ops.kagami.setup_composite())[1],
        "Info",
        "Composite ready",
    )
    situation("Dress Person on a dressed rig", lambda: bpy.ops.kagami.dress(), "Info", "Dressed 'KagamiBody'")
    assert _dressings() == ["Kagami Dressing (KagamiBody)"], _dressings()
    moved = os.path.join(OUT, "footage_moved.mp4")
    os.replace(footage, moved)
    situation(
        "the footage moved after import: Set Up Composite",
        lambda: bpy.ops.kagami.setup_composite(),
        "Error",
        f"The footage {footage} does not exist any more: import it again",
    )
    os.remove(moved)
    situation("the footage deleted after import: Solve", _solve(), "Error", "does not exist any more: import it again")

    def shorten():
        bpy.context.scene.frame_end = 2

    with midway("kagami.dress", shorten) as done:
        situation(
            "the frame range changed mid-Dress",
            lambda: bpy.ops.kagami.dress(),
            "Warning",
            "the scene's range changed to 1-2 during the simulation",
        )
    assert done and "frames 1-3" in TABLE[-1][2]
    assert dress_module.stale(rig, bpy.context.scene) == "The cloth covers frames 1-3, the scene 1-2: Dress again"
    bpy.context.scene.frame_end = 3

    def rename():
        rig.name = "Renamed"

    with midway("kagami.dress", rename) as done:
        situation("the rig renamed mid-Dress", lambda: bpy.ops.kagami.dress(), "Info", "Dressed 'Renamed'")
    assert done and _dressings() == ["Kagami Dressing (Renamed)"], _dressings()
    with midway("kagami.dress", lambda: bpy.data.objects.remove(rig)) as done:
        situation(
            "the rig deleted mid-Dress",
            lambda: bpy.ops.kagami.dress(),
            "Error",
            "The rig 'Renamed' was deleted during dressing; nothing was dressed",
        )
    assert done and "Kagami Dressing (Renamed) (simulating)" not in _dressings(), _dressings()


def test_9_saved_closed_and_reopened_in_a_new_blender():
    from kagami.blender import fcurves

    rig = _keyed_scene()
    assert bpy.ops.kagami.solve(interpolate_only=True) == {"FINISHED"}
    blend = os.path.join(OUT, "solved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    expected = {
        "actions": {a.name: fcurves.snapshot(a) for a in bpy.data.actions},
        "plays": rig.animation_data.action.name,
        "properties": _properties(rig),
    }
    result = os.path.join(OUT, "reopened.json")
    if os.path.exists(result):
        os.remove(result)
    run = subprocess.run(
        harness.blender_command()
        + ["--background", "--factory-startup", "-noaudio", "--python-exit-code", "1"]
        + ["--python", os.path.abspath(__file__), "--", "--reopen", blend, result],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0 and os.path.isfile(result), run.stdout[-3000:] + run.stderr[-3000:]
    with open(result, encoding="utf-8") as f:
        reopened = json.load(f)
    assert reopened["actions"] == json.loads(json.dumps(expected["actions"])), "the actions changed on reopening"
    assert reopened["plays"] == expected["plays"] and reopened["properties"] == expected["properties"]
    level, message = reopened["report"]
    assert (
        "Traceback" not in reopened["output"] and level == "Info" and "'KagamiBody' plays 'KagamiBodyAction'" in message
    )
    TABLE.append(("a solved scene saved, reopened in a new Blender: Show Keys", level.upper(), message))
    print(
        f"FAULT | a solved scene saved, reopened in a new Blender: Show Keys | {level.upper()} | {message}", flush=True
    )


def test_zz_blender_still_solves_and_the_table():
    _keyed_scene()
    situation("after every fault above: Solve", _solve(), "Info", "Solved frames 1-24")
    print("| situation | report |\n| --- | --- |", flush=True)
    for name, level, message in TABLE:
        print(f"| {name} | {level}: {message} |", flush=True)
    print(f"{len(TABLE)} situations, {time.monotonic() - STARTED:.1f} s from the first", flush=True)
    assert len(TABLE) >= 25, len(TABLE)


def reopen(blend, result):
    """In the new process: open the saved file, read back the actions and the rig, Show Keys."""
    from kagami.blender import fcurves

    bpy.ops.wm.open_mainfile(filepath=blend)
    rig = bpy.data.objects["KagamiBody"]
    doc = {
        "actions": {a.name: fcurves.snapshot(a) for a in bpy.data.actions},
        "plays": rig.animation_data.action.name,
        "properties": _properties(rig),
    }
    bpy.context.view_layer.objects.active = rig
    got, text = _captured(lambda: bpy.ops.kagami.show_action(which="KEYS"))
    doc["report"] = REPORT.findall(text)[0] if REPORT.findall(text) else ["", ""]
    doc["output"] = text
    with open(result, "w", encoding="utf-8") as f:
        json.dump(doc, f)


harness.install_addon()
harness.enable_addon()
os.makedirs(OUT, exist_ok=True)
ARGS = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
if ARGS[:1] == ["--reopen"]:
    try:
        reopen(ARGS[1], ARGS[2])
    finally:
        harness.remove_installed()
else:
    harness.run(globals())
