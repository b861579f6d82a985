# Drives Blender with a window (under Xvfb) through the artist's workflow on a sample shot: the
# real modal Solve with its timer, Esc to cancel, Undo; optionally saves a screenshot per step.
# Run: xvfb-run -a -s "-screen 0 1600x1000x24" blender --factory-startup -noaudio
#      --enable-event-simulate --python gui_walkthrough.py -- --out DIR [--screenshots] [--sample DIR]
import argparse
import json
import os
import shutil
import subprocess
import sys
import time
import traceback

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import harness  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
parser = argparse.ArgumentParser()
parser.add_argument("--out", required=True)
parser.add_argument("--screenshots", action="store_true")
parser.add_argument("--sample", default=None)
parser.add_argument("--timeout", type=float, default=900.0)
parser.add_argument("--result", default=None, help="where the checks go (default OUT/gui_result.json)")
ARGS = parser.parse_args(argv)
SAMPLE = ARGS.sample or next(
    d
    for d in (os.path.join(harness.SOURCE_DIR, "samples", n) for n in ("walk", "tiny"))
    if os.path.isfile(os.path.join(d, "shot.json"))
)
SHOT = os.path.join(SAMPLE, "shot.json")
os.makedirs(ARGS.out, exist_ok=True)
RESULT = {"sample": SAMPLE, "checks": {}, "screenshots": [], "error": None}
bpy.context.preferences.view.show_splash = False
STARTED = time.time()


def _finish():
    with open(ARGS.result or os.path.join(ARGS.out, "gui_result.json"), "w") as f:
        json.dump(RESULT, f, indent=1)
    bpy.ops.wm.quit_blender()


def _window():
    win = bpy.context.window_manager.windows[0]
    area = max((a for a in win.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    return win, area, region


def _override(**extra):
    win, area, region = _window()
    return bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region, **extra)


def _shot_json():
    with open(SHOT, encoding="utf-8") as f:
        return json.load(f)


def _screenshot(name):
    if not ARGS.screenshots:
        return
    path = os.path.join(ARGS.out, name + ".png")
    win = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(window=win, screen=win.screen):
        bpy.ops.screen.screenshot(filepath=path)
    # PNG screenshots of a 1600x1000 window weigh over 1 MB each: keep a JPEG when ffmpeg is here
    jpeg = os.path.join(ARGS.out, name + ".jpg")
    if (
        shutil.which("ffmpeg")
        and subprocess.run(["ffmpeg", "-y", "-loglevel", "error", "-i", path, "-q:v", "3", jpeg]).returncode == 0
    ):
        os.remove(path)
        path = jpeg
    RESULT["screenshots"].append(path)


def _redraw():
    win = bpy.context.window_manager.windows[0]
    for area in win.screen.areas:
        area.tag_redraw()


def _rig():
    return bpy.data.objects["KagamiBody"]


def _state():
    from kagami.blender import fcurves

    rig = _rig()
    return json.dumps(
        [
            {a.name: fcurves.snapshot(a) for a in bpy.data.actions},
            rig.animation_data.action.name,
            {pb.name: pb.rotation_mode for pb in rig.pose.bones},
            sorted(rig.keys()),
        ],
        default=str,
    )


# ----------------------------------------------------------------------------------- the steps
def step_setup():
    harness.install_addon()
    harness.enable_addon()
    bpy.ops.wm.read_homefile(use_empty=True)
    return 0.5


def step_footage():
    shot = _shot_json()
    scene = bpy.context.scene
    scene.kagami.footage_first_frame = shot["first_frame"]
    with _override():
        assert bpy.ops.kagami.import_footage(filepath=os.path.join(SAMPLE, shot["footage"])) == {"FINISHED"}
        assert bpy.ops.kagami.camera_from_shot(filepath=SHOT) == {"FINISHED"}
    win, area, region = _window()
    space = area.spaces.active
    space.region_3d.view_perspective = "CAMERA"
    space.show_region_ui = False
    space.overlay.show_floor = False
    space.overlay.show_axis_x = space.overlay.show_axis_y = False
    with _override():
        bpy.ops.view3d.view_center_camera()
    _redraw()
    return 0.5


def step_timeline():
    win = bpy.context.window_manager.windows[0]
    for area in win.screen.areas:
        if area.type == "DOPESHEET_EDITOR":
            region = next(r for r in area.regions if r.type == "WINDOW")
            with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
                bpy.ops.action.view_all()
    return 0.5


def panel_shot(panel, name, where=(0.80, 0.55)):
    """Three steps: the pointer moves to `where` (fractions of the 3D view), the Kagami panel
    opens there as a popover (its sidebar tab cannot be chosen from Python in Blender 3.4),
    the screenshot is taken; then the pointer leaves and the popover closes."""

    def move():
        win, area, _ = _window()
        x, y = area.x + int(area.width * where[0]), area.y + int(area.height * where[1])
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        return 0.3

    def open_panel():
        if ARGS.screenshots:
            with _override():
                bpy.ops.wm.call_panel(name=panel, keep_open=False)
        return 0.4

    def shoot():
        _screenshot(name)
        win, area, _ = _window()
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=area.x + 20, y=area.y + 20)
        return 0.3

    move.__name__, open_panel.__name__, shoot.__name__ = (f"{name}_{n}" for n in ("move", "panel", "shot"))
    return [move, open_panel, shoot]


def step_floor():
    """For the screenshots only: the floor shown over the footage (the sample's floor is z = 0)."""
    if ARGS.screenshots:
        with _override():
            assert bpy.ops.kagami.show_floor() == {"FINISHED"}
        _redraw()
    return 0.5


def step_floor_remove():
    """The walkthrough's solve runs without a floor, as the GUI test's does."""
    from kagami.blender import floor as floor_module

    floor = floor_module.find_floor(bpy.context.scene)
    if floor is not None:
        bpy.data.objects.remove(floor)
    _redraw()
    return 0.3


def step_body():
    from kagami.blender import rig as rig_module

    shot = _shot_json()
    with _override():
        assert bpy.ops.kagami.body_from_shot(filepath=SHOT) == {"FINISHED"}
    rig = _rig()
    bpy.context.scene.frame_set(shot["keyframes"][0]["frame"])
    rig_module.set_pose(rig, shot["keyframes"][0])
    rig.data.bones.active = rig.data.bones["thigh_l"]
    with _override():
        bpy.ops.object.mode_set(mode="POSE")
    _redraw()
    return 1.0


def step_keys():
    from kagami.blender import rig as rig_module

    shot = _shot_json()
    rig = _rig()
    rig.pose.bones["thigh_l"].rotation_mode = "XYZ"  # an artist's choice; the solve reads it
    for key in shot["keyframes"]:
        bpy.context.scene.frame_set(key["frame"])
        rig_module.set_pose(rig, key)
        for pb in rig.pose.bones:
            pb.bone.select = True
            channel = (
                "rotation_euler"
                if pb.rotation_mode not in ("QUATERNION", "AXIS_ANGLE")
                else ("rotation_quaternion" if pb.rotation_mode == "QUATERNION" else "rotation_axis_angle")
            )
            pb.keyframe_insert(channel, frame=key["frame"])
            if pb.parent is None:
                pb.keyframe_insert("location", frame=key["frame"])
    bpy.context.scene.frame_set(shot["keyframes"][1]["frame"])
    with _override():
        bpy.ops.ed.undo_push(message="Keyed poses")
    RESULT["artist_action"] = rig.animation_data.action.name
    RESULT["state_before_solve"] = _state()
    _redraw()
    return 1.0


def step_solve_start():
    with _override():
        result = bpy.ops.kagami.solve("INVOKE_DEFAULT")
    assert result == {"RUNNING_MODAL"}, result
    RESULT["checks"]["solve_modal_started"] = True
    RESULT["solve_started"] = time.time()
    RESULT["_shot_taken"] = False
    return 0.2


def step_solve_wait():
    from kagami.operators import solve as solve_operator

    if solve_operator.running:
        if time.time() - RESULT["solve_started"] > 1.5 and not RESULT["_shot_taken"]:
            _screenshot("04-solving")
            RESULT["_shot_taken"] = True
        return ("again", 0.2)
    rig = _rig()
    RESULT["solve_seconds"] = time.time() - RESULT["solve_started"]
    RESULT["checks"]["modal_solve_applied"] = (
        rig.animation_data.action.name == "KagamiBody.solved" and solve_operator.last_outcome == "applied"
    )
    RESULT["checks"]["keys_unchanged_after_modal_solve"] = (
        json.loads(_state())[0][RESULT["artist_action"]]
        == json.loads(RESULT["state_before_solve"])[0][RESULT["artist_action"]]
    )
    shot = _shot_json()
    mid = (shot["frames"][0] + shot["frames"][1]) // 2
    bpy.context.scene.frame_set(mid)
    _redraw()
    return 1.0


def step_graph():
    win, area, region = _window()
    rig = _rig()
    for pb in rig.pose.bones:
        pb.bone.select = pb.name == "thigh_r"
    area.type = "GRAPH_EDITOR"
    _redraw()
    return 0.5


def step_graph_view():
    win = bpy.context.window_manager.windows[0]
    area = next(a for a in win.screen.areas if a.type == "GRAPH_EDITOR")
    region = next(r for r in area.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        bpy.ops.graph.view_all()
    _redraw()
    return 1.0


def step_graph_shot():
    _screenshot("06-graph-editor")
    win = bpy.context.window_manager.windows[0]
    area = next(a for a in win.screen.areas if a.type == "GRAPH_EDITOR")
    area.type = "VIEW_3D"
    return 0.5


DRESS_FRAMES = 30  # the walkthrough dresses the first second of the sample (a short test)


def _dressing():
    from kagami.blender import dress

    return dress.dressing_objects(_rig()), dress.dressing_objects(_rig(), pending=True)


def step_dress_cancel_start():
    scene = bpy.context.scene
    RESULT["frame_range"] = [scene.frame_start, scene.frame_end]
    scene.frame_end = min(scene.frame_end, scene.frame_start + DRESS_FRAMES - 1)
    RESULT["data_before_dress"] = [len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.collections)]
    with _override():
        result = bpy.ops.kagami.dress("INVOKE_DEFAULT")
    assert result == {"RUNNING_MODAL"}, result
    RESULT["checks"]["dress_modal_started"] = True
    return 1.5


def step_dress_cancel_press():
    win, _, _ = _window()
    win.event_simulate(type="ESC", value="PRESS")
    win.event_simulate(type="ESC", value="RELEASE")
    return 1.0


def step_dress_cancel_check():
    from kagami.operators import dress as dress_operator

    done, pending = _dressing()
    RESULT["checks"]["esc_stopped_the_dressing"] = dress_operator.running == 0 and not done and not pending
    RESULT["checks"]["nothing_left_after_dress_esc"] = RESULT["data_before_dress"] == [
        len(bpy.data.objects),
        len(bpy.data.meshes),
        len(bpy.data.collections),
    ]
    return 0.5


def step_dress_start():
    with _override():
        result = bpy.ops.kagami.dress("INVOKE_DEFAULT")
    assert result == {"RUNNING_MODAL"}, result
    RESULT["dress_started"] = time.time()
    RESULT["_shot_taken"] = False
    return 0.2


def step_dress_wait():
    from kagami.operators import dress as dress_operator

    if dress_operator.running:
        if time.time() - RESULT["dress_started"] > 2.0 and not RESULT["_shot_taken"]:
            _screenshot("07-dressing")
            RESULT["_shot_taken"] = True
        return ("again", 0.2)
    RESULT["dress_seconds"] = time.time() - RESULT["dress_started"]
    done, pending = _dressing()
    from kagami.blender import dress

    RESULT["checks"]["modal_dress_applied"] = (
        set(done) == {"skin", "collision", "garment", "hair"}
        and not pending
        and all(m.point_cache.is_baked for _, m in dress.cloth_modifiers(_rig()))
    )
    scene = bpy.context.scene
    scene.frame_set(scene.frame_start + DRESS_FRAMES // 2)
    _redraw()
    return 1.0


def step_dress_undo():
    with _override():
        bpy.ops.ed.undo()
    return 0.5


def step_dress_undo_check():
    done, pending = _dressing()
    RESULT["checks"]["undo_takes_the_dressing_back"] = (
        not done
        and not pending
        and RESULT["data_before_dress"] == [len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.collections)]
    )
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = RESULT["frame_range"]
    return 0.5


def step_cancel_start():
    RESULT["state_before_cancel"] = _state()
    with _override():
        result = bpy.ops.kagami.solve("INVOKE_DEFAULT")
    assert result == {"RUNNING_MODAL"}, result
    return 0.5


def step_cancel_press():
    win, _, _ = _window()
    win.event_simulate(type="ESC", value="PRESS")
    win.event_simulate(type="ESC", value="RELEASE")
    return 1.0


def step_cancel_check():
    from kagami.operators import solve as solve_operator

    RESULT["checks"]["esc_stopped_the_solve"] = (
        solve_operator.running == 0 and solve_operator.last_outcome == "cancelled"
    )
    RESULT["checks"]["scene_unchanged_after_esc"] = _state() == RESULT["state_before_cancel"]
    return 0.5


def step_undo():
    with _override():
        bpy.ops.ed.undo()
    return 0.5


def step_undo_check():
    rig = _rig()
    RESULT["checks"]["undo_restores_the_keys"] = (
        rig.animation_data.action.name == RESULT["artist_action"] and "KagamiBody.solved" not in bpy.data.actions
    )
    RESULT["checks"]["undo_state_equals_before_solve"] = _state() == RESULT["state_before_solve"]
    return None


STEPS = [
    step_setup,
    step_footage,
    step_timeline,
    *panel_shot("KAGAMI_PT_footage", "01-footage"),
    step_floor,
    *panel_shot("KAGAMI_PT_footage", "01-floor", where=(0.80, 0.75)),
    step_floor_remove,
    step_body,
    *panel_shot("KAGAMI_PT_body", "02-body"),
    step_keys,
    *panel_shot("KAGAMI_PT_solve", "03-keys"),
    step_solve_start,
    step_solve_wait,
    *panel_shot("KAGAMI_PT_solve", "05-solved"),
    step_graph,
    step_graph_view,
    step_graph_shot,
    step_dress_cancel_start,
    step_dress_cancel_press,
    step_dress_cancel_check,
    step_dress_start,
    step_dress_wait,
    *panel_shot("KAGAMI_PT_dress", "08-dressed"),
    step_dress_undo,
    step_dress_undo_check,
    step_cancel_start,
    step_cancel_press,
    step_cancel_check,
    step_undo,
    step_undo_check,
]


def _tick():
    if time.time() - STARTED > ARGS.timeout:
        RESULT["error"] = f"timed out after {ARGS.timeout:.0f} s at {STEPS[0].__name__ if STEPS else 'end'}"
        _finish()
        return None
    if not STEPS:
        _finish()
        return None
    step = STEPS[0]
    try:
        delay = step()
    except Exception:
        RESULT["error"] = f"{step.__name__}: {traceback.format_exc()}"
        _finish()
        return None
    if isinstance(delay, tuple):  # ("again", seconds): the step is not done yet
        return delay[1]
    STEPS.pop(0)
    RESULT.setdefault("steps_done", []).append(step.__name__)
    return 0.1 if delay is None else delay


bpy.app.timers.register(_tick, first_interval=1.0, persistent=True)  # survives read_homefile
