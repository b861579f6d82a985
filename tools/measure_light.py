# Measures the light estimate (addon/kagami/blender/lighting.py) on a clip rendered by
# tools/make_shot.py, whose truth file records its key sun and sky: the direction's error in
# degrees, the strength, colour and ambient against the truth. Run in headless Blender:
#   bash tools/run_in_blender.sh build tools/measure_light.py SHOT TRUTH [--motion MOTION]
#        [--frames N] [--report out.json]
# MOTION is what the body is posed with (default: the truth's own motion).
import argparse
import json
import math
import os
import sys
import time
from types import SimpleNamespace

import bpy
import numpy as np

import kagami
from kagami.blender import dress, lighting
from kagami.blender import solve as solve_glue
from kagami.cli import composite as cli
from kagami.core import atomic_write
from kagami.core import lighting as lighting_core


def parse_args(argv):
    p = argparse.ArgumentParser(prog="measure_light", description="light estimate against a rendered clip's truth")
    p.add_argument("shot")
    p.add_argument("truth", help="make_shot.py's truth.json (its report has key_light and ambient)")
    p.add_argument("--motion", help="the motion to pose the body with (default: the truth)")
    p.add_argument("--frames", type=int, default=lighting.ESTIMATE_FRAMES, help="frames read over the range")
    p.add_argument("--report", help="write the numbers (JSON)")
    return p.parse_args(argv)


def main(argv):
    args = parse_args(argv)
    with open(args.truth, encoding="utf-8") as f:
        truth = json.load(f)["report"]
    if "key_light" not in truth:
        raise SystemExit(
            f"measure_light: {args.truth}: no key_light in its report (render it with the current make_shot.py)"
        )
    shot = cli.read_shot(args.shot)
    kagami.register()
    scene = cli.build_scene(SimpleNamespace(frames=None), args.shot, shot)
    motion = os.path.abspath(args.motion or args.truth)
    assert bpy.ops.kagami.import_motion(filepath=motion) == {"FINISHED"}
    rig = solve_glue.find_rig(bpy.context)
    dress.dress(bpy.context, rig, garment=None, hair=None, simulate=False)
    dress.commit(rig)
    t0 = time.time()
    frames = lighting.estimate_frames(scene, args.frames)
    est = lighting.estimate(bpy.context, frames=frames)
    seconds = time.time() - t0
    key, amb = truth["key_light"], truth["ambient"]
    sky = np.array(amb["sky_colour"]) * amb["sky_strength"]
    est_colour = np.array(est["key_colour"])
    result = {
        "direction_error_deg": lighting_core.angle_between(est["direction"], key["towards"]),
        "strength": est["key_strength"],
        "strength_truth": key["energy"],
        "colour": est["key_colour"],
        "colour_truth": key["colour"],
        "colour_error": float(np.abs(est_colour - np.array(key["colour"]) / max(key["colour"])).max()),
        "ambient": est["ambient"],
        "ambient_truth_sky": sky.tolist(),
        "fill_energy": amb["fill_energy"],
        "ratio": est["ratio"],
        "pixels": est["pixels"],
        "frames": frames,
        "seconds": seconds,
        "motion": "truth" if not args.motion else os.path.basename(args.motion),
    }
    print(
        f"measure_light: direction off by {result['direction_error_deg']:.1f} deg; strength {est['key_strength']:.2f} "
        f"(truth {key['energy']:.2f}); colour {', '.join(f'{c:.2f}' for c in est['key_colour'])} (truth white, "
        f"largest error {result['colour_error']:.2f}); ambient {', '.join(f'{c:.3f}' for c in est['ambient'])} "
        f"(sky {', '.join(f'{c:.3f}' for c in sky)}, fill {amb['fill_energy']:.0f} W); {est['pixels']} pixels "
        f"of frames {frames}, {seconds:.1f} s",
        flush=True,
    )
    if args.report:
        atomic_write.write_text(args.report, json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else [])
