# kagami-composite: a shot and a motion in, the dressed composite out, in headless Blender, through
# the add-on's own operators (footage, camera, body, motion, dress and bake, composite).
"""Dress the person of a shot in a motion and composite over the footage. Run in headless Blender
with the folder holding the kagami package on PYTHONPATH (build/kagami-composite does both):

    PYTHONPATH=build/addon blender -b --factory-startup -noaudio --python build/addon/kagami/cli/composite.py -- \\
        SHOT MOTION -o out/composite.mp4 [--garment suit] [--hair short02] [--hair-colour R,G,B]
        [--samples 32] [--masks masks.npz] [--report report.json] [--frames A B]
        [--light-direction X,Y,Z] [--light-strength W] [--light-colour R,G,B] [--ambient R,G,B]
        [--shutter 0.5] [--grain 1] [--no-erase] [--no-shadows] [--no-denoise]
"""
import argparse
import json
import os
import sys
import tempfile
import time

import bpy
import numpy as np

import kagami
from kagami.blender import compat, composite, dress, lighting
from kagami.blender import realism as realism_module
from kagami.blender import solve as solve_glue
from kagami.core import dress as dress_core
from kagami.core import atomic_write, shot_io


class CompositeOptionError(ValueError):
    pass


def _colour(text):
    try:
        c = tuple(float(x) for x in text.split(","))
    except ValueError:
        c = ()
    if len(c) != 3 or not all(0.0 <= x <= 1.0 for x in c):
        raise argparse.ArgumentTypeError(f"{text!r}: expected R,G,B with each in 0-1, e.g. 0.4,0.1,0.1")
    return c


def _direction(text):
    try:
        d = np.array([float(x) for x in text.split(",")])
    except ValueError:
        d = np.zeros(0)
    if d.shape != (3,) or not np.linalg.norm(d) > 1e-9:
        raise argparse.ArgumentTypeError(f"{text!r}: expected X,Y,Z towards the light (world axes), e.g. -0.3,-0.5,0.8")
    return tuple(d / np.linalg.norm(d))


def _ambient(text):
    try:
        c = tuple(float(x) for x in text.split(","))
    except ValueError:
        c = ()
    if len(c) != 3 or not all(0.0 <= x <= 100.0 for x in c):
        raise argparse.ArgumentTypeError(f"{text!r}: expected R,G,B radiance, each 0-100, e.g. 0.3,0.32,0.36")
    return c


def make_parser():
    p = argparse.ArgumentParser(prog="kagami-composite", description=__doc__.splitlines()[0])
    p.add_argument("shot", help="kagami-shot/1 file (footage, camera, body)")
    p.add_argument("motion", help="kagami-motion/1 file to dress (e.g. from kagami-solve)")
    p.add_argument("-o", "--output", help="composite video (.mp4) or a folder for PNG frames")
    p.add_argument("--garment", default="suit", choices=sorted(dress_core.GARMENTS) + ["none"])
    p.add_argument("--hair", default="short02", choices=sorted(dress_core.HAIRS) + ["none"])
    p.add_argument(
        "--top",
        type=_colour,
        default=dress_core.DEFAULT_TOP,
        metavar="R,G,B",
        help="colour of the garment's upper piece, 0-1 each (default: deep red)",
    )
    p.add_argument(
        "--bottom",
        type=_colour,
        default=dress_core.DEFAULT_BOTTOM,
        metavar="R,G,B",
        help="colour of the garment's lower piece (default: charcoal)",
    )
    p.add_argument(
        "--hair-colour",
        type=_colour,
        metavar="R,G,B",
        help="colour of the hair cards, 0-1 each (default: the one --seed picks)",
    )
    p.add_argument("--seed", type=int, default=3, help="picks the hair cards' colour unless --hair-colour is given")
    p.add_argument("--samples", type=int, default=32, help="Cycles samples of the composite")
    light = p.add_argument_group(
        "light", "the key light (a sun) and ambient are estimated from the footage; these override a part of it"
    )
    light.add_argument("--light-direction", type=_direction, metavar="X,Y,Z", help="towards the key light, world axes")
    light.add_argument("--light-strength", type=float, metavar="W", help="the key light's strength (a sun's, W/m²)")
    light.add_argument("--light-colour", type=_colour, metavar="R,G,B", help="the key light's colour, 0-1 each")
    light.add_argument("--ambient", type=_ambient, metavar="R,G,B", help="the world's radiance all around")
    p.add_argument("--frames", type=int, nargs=2, metavar=("A", "B"), help="sub-range to composite")
    p.add_argument(
        "--shutter",
        type=float,
        default=0.5,
        help="motion blur over this share of a frame (default 0.5, a 180-degree shutter; 0: none)",
    )
    p.add_argument(
        "--grain",
        type=float,
        default=1.0,
        help="the render's noise brought up to this multiple of the footage's (0: no grain)",
    )
    p.add_argument("--no-erase", action="store_true", help="leave the person's own clothes outside the garment")
    p.add_argument("--no-shadows", action="store_true", help="no shadow catcher on the floor")
    p.add_argument(
        "--no-denoise",
        action="store_true",
        help="no OpenImageDenoise on the render (it is on where this Blender has it; Debian's 3.4 has not)",
    )
    p.add_argument("--masks", help="write the per-frame garment masks (.npz)")
    p.add_argument("--report", help="write what was made (JSON)")
    p.add_argument("--assets", help="MakeHuman assets folder (default: the add-on's own)")
    return p


def check_args(a):
    if a.samples < 1:
        raise CompositeOptionError(f"--samples {a.samples}: must be at least 1")
    if a.light_strength is not None and a.light_strength < 0:
        raise CompositeOptionError(f"--light-strength {a.light_strength}: must not be negative")
    if not 0.0 <= a.shutter <= 1.0:
        raise CompositeOptionError(f"--shutter {a.shutter}: must be 0-1 (a share of a frame)")
    if not 0.0 <= a.grain <= 4.0:
        raise CompositeOptionError(f"--grain {a.grain}: must be 0-4 (times the footage's noise)")
    return a


def parse_args(argv):
    a = make_parser().parse_args(argv)
    if not a.output and not a.masks:
        raise CompositeOptionError("nothing to do: give -o or --masks")
    return check_args(a)


def _ok(result, what):
    if result != {"FINISHED"}:
        raise RuntimeError(f"{what} did not finish (see the message above)")


def build_scene(args, shot_path, shot):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    footage = os.path.join(os.path.dirname(os.path.abspath(shot_path)), shot["footage"])
    if "%" in footage:
        footage = footage % int(shot["first_frame"])
    scene.kagami.footage_first_frame = int(shot["first_frame"])
    _ok(bpy.ops.kagami.import_footage(filepath=footage), "import footage")
    _ok(bpy.ops.kagami.camera_from_shot(filepath=shot_path), "camera from shot")
    _ok(bpy.ops.kagami.body_from_shot(filepath=shot_path), "body from shot")
    a, b = args.frames if args.frames else shot["frames"]
    lo, hi = shot["frames"]
    if not (lo <= a <= b <= hi):
        raise CompositeOptionError(f"--frames {a} {b}: outside the shot's range {lo}-{hi}")
    scene.frame_start, scene.frame_end = a, b
    return scene


def dress_motion(args, motion_path, label):
    """Put a motion on the rig, dress it and bake the cloth; returns the dressing's objects."""
    context = bpy.context
    scene = context.scene
    try:
        motion = shot_io.read_motion(motion_path)
    except OSError as e:
        raise CompositeOptionError(f"{motion_path}: cannot read the motion: {e.strerror}")
    _ok(bpy.ops.kagami.import_motion(filepath=os.path.abspath(motion_path)), f"import motion {motion_path}")
    rig = solve_glue.find_rig(context)
    have = {f["frame"] for f in motion["frames"]}
    missing = [f for f in range(scene.frame_start, scene.frame_end + 1) if f not in have]
    if missing:
        raise CompositeOptionError(f"{motion_path}: no pose for frame {missing[0]} of the range")
    t0 = time.time()
    objs = dress.dress(
        context,
        rig,
        garment=None if args.garment == "none" else args.garment,
        hair=None if args.hair == "none" else args.hair,
        seed=args.seed,
        assets=args.assets,
        top_colour=args.top,
        bottom_colour=args.bottom,
        hair_colour=args.hair_colour,
    )
    n = scene.frame_end - scene.frame_start + 1
    last = [0.0]

    def progress(frac):
        if frac - last[0] >= 0.1 or frac >= 1.0:
            last[0] = frac
            print(f"kagami-composite: {label}: cloth {int(round(frac * n))}/{n} frames", flush=True)

    dress.bake(context, rig, progress=progress)
    print(f"kagami-composite: {label}: dressed and simulated in {time.time() - t0:.1f} s", flush=True)
    return objs


def render_masks(scene, objs, folder):
    """Per frame: the garment as the composite shows it (V) and its whole silhouette with the
    body taken away (S); S and not V is where the body is in front of it."""
    skin = objs["skin"]
    visible, silhouette = [], []
    for f in range(scene.frame_start, scene.frame_end + 1):
        scene.frame_set(f)
        visible.append(composite.render_mask(scene, os.path.join(folder, f"v{f:05d}.png")))
        skin.hide_render = True
        try:
            silhouette.append(composite.render_mask(scene, os.path.join(folder, f"s{f:05d}.png")))
        finally:
            skin.hide_render = False
    return np.array(visible), np.array(silhouette)


def render_video(scene, output):
    """Render the composite to a movie (written beside it, renamed once complete) or to a folder
    of PNG frames (each rendered into a folder beside it and moved in once complete)."""
    r = scene.render
    container = composite.MOVIE_CONTAINERS.get(os.path.splitext(output)[1].lower())
    output = os.path.abspath(output)
    if container is not None:
        os.makedirs(os.path.dirname(output) or ".", exist_ok=True)
        with atomic_write.beside(output) as tmp:
            composite.movie_output(r, tmp, container)
            _render_animation(scene, output)
    else:
        os.makedirs(output, exist_ok=True)
        compat.set_file_format(r.image_settings, "PNG")
        r.image_settings.color_mode = "RGB"
        with tempfile.TemporaryDirectory(prefix=".kagami-frames-", dir=output) as tmp:
            r.filepath = os.path.join(tmp, "")
            _render_animation(scene, output)
            for name in sorted(os.listdir(tmp)):
                atomic_write.commit(os.path.join(tmp, name), os.path.join(output, name))


def _render_animation(scene, output):
    scene.render.use_file_extension = True
    t0 = time.time()
    n = scene.frame_end - scene.frame_start + 1
    print(f"kagami-composite: rendering {n} frames ({scene.cycles.samples} samples) to {output}", flush=True)
    bpy.ops.render.render(animation=True)
    print(
        f"kagami-composite: rendered in {time.time() - t0:.1f} s ({(time.time() - t0) / n:.2f} s per frame)", flush=True
    )


def read_shot(path):
    try:
        with open(path, encoding="utf-8") as f:
            shot = json.load(f)
    except OSError as e:
        raise CompositeOptionError(f"{path}: cannot read the shot: {e.strerror}")
    except json.JSONDecodeError as e:
        raise CompositeOptionError(f"{path}: not JSON ({e.msg}, line {e.lineno})")
    if not isinstance(shot, dict):
        raise CompositeOptionError(f"{path}: not a kagami-shot/1 file (expected a JSON object)")
    try:
        shot_io.validate_shot(shot)
    except shot_io.FormatError as e:
        raise CompositeOptionError(f"{path}: {e}")
    return shot


def prepare(args):
    """The scene with the shot, the motion dressed and baked, the composite set up; returns
    (scene, the dressing's objects, the report so far)."""
    shot = read_shot(args.shot)
    kagami.register()
    scene = build_scene(args, args.shot, shot)
    objs = dress_motion(args, args.motion, "motion")
    estimate = override_light(args, scene)
    composite.setup(
        bpy.context,
        samples=args.samples,
        erase=not args.no_erase,
        shadows=not args.no_shadows,
        shutter=args.shutter,
        grain=args.grain,
        denoise=not args.no_denoise,
    )
    light = scene["kagami_light"].to_dict()
    d = light["direction"]
    print(
        f"kagami-composite: light ({light['source']}): towards ({d[0]:.2f}, {d[1]:.2f}, {d[2]:.2f}), "
        f"strength {light['key_strength']:.2f}, ambient {', '.join(f'{x:.3f}' for x in light['ambient'])}"
        + (f" ({light['why']})" if "why" in light else ""),
        flush=True,
    )
    realism = realism_module.last_report(scene)
    for warning in realism["warnings"]:
        print(f"kagami-composite: warning: {warning}", flush=True)
    report = {
        "shot": os.path.abspath(args.shot),
        "motion": os.path.abspath(args.motion),
        "garment": args.garment,
        "hair": args.hair,
        "frames": [scene.frame_start, scene.frame_end],
        "light": light,
        "realism": realism,
    }
    if estimate is not None:
        report["light_estimate"] = estimate
    return scene, objs, report


def override_light(args, scene):
    """With any --light-* / --ambient option the light is Manual: the footage's estimate (when it
    can be made) with the options given in its place. Returns the estimate or None."""
    given = {
        "light_direction": args.light_direction,
        "light_strength": args.light_strength,
        "light_colour": args.light_colour,
        "light_ambient": args.ambient,
    }
    if all(v is None for v in given.values()):
        return None
    estimate = None
    if any(v is None for v in given.values()):
        try:
            estimate = lighting.estimate(bpy.context)
            lighting.store(scene, estimate)
        except lighting.LightEstimateError as e:
            print(f"kagami-composite: light not estimated ({e}): the defaults fill in", flush=True)
    for name, value in given.items():
        if value is not None:
            setattr(scene.kagami, name, value)
    scene.kagami.light_source = "MANUAL"
    return estimate


def save_masks(path, scene, visible, silhouette):
    with atomic_write.writing(path, "wb") as f:
        np.savez_compressed(
            f, visible=visible, silhouette=silhouette, frames=np.arange(scene.frame_start, scene.frame_end + 1)
        )


def write_report(args, report, t_start):
    report["seconds"] = time.time() - t_start
    if args.report:
        atomic_write.write_text(args.report, json.dumps(report, indent=1) + "\n")
    return report


def run(args):
    t_start = time.time()
    scene, objs, report = prepare(args)
    if args.output:
        render_video(scene, args.output)
    if args.masks:
        with tempfile.TemporaryDirectory(prefix="kagami-masks-") as tmp:
            save_masks(args.masks, scene, *render_masks(scene, objs, tmp))
    return write_report(args, report, t_start)


def main(argv=None, parse=parse_args, execute=run):
    """Parse and run, every error one line `kagami-composite: error: ...` and exit code 2;
    `parse` and `execute` let a script that adds options share it."""
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    try:
        execute(parse(argv))
    except (
        CompositeOptionError,
        shot_io.FormatError,
        dress_core.DressError,
        composite.CompositeError,
        realism_module.RealismError,
        FileNotFoundError,
        OSError,
    ) as e:
        print(f"kagami-composite: error: {e}", file=sys.stderr, flush=True)
        sys.exit(2)
    except RuntimeError as e:  # an operator's error report (bpy.ops raises it as RuntimeError)
        text = " ".join(line.strip() for line in str(e).splitlines() if line.strip())
        print(f"kagami-composite: error: {text.removeprefix('Error: ')}", file=sys.stderr, flush=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
