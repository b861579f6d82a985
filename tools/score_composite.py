# The composite benchmark's measure (DESIGN.md "Composite"): kagami-composite's dressing of a
# motion scored against the same dressing on the true motion, in headless Blender.
"""Dress a shot's person in a motion and in the true motion, and compare the two frame by frame:
garment-mask IoU, and the share of the body parts truly in front of the garment that the
composite leaves showing the footage. Takes every kagami-composite option (-o also writes the
composite video) and needs the folder holding the kagami package on PYTHONPATH:

    PYTHONPATH=build/addon blender -b --factory-startup -noaudio --python tools/score_composite.py -- \\
        SHOT MOTION --truth TRUTH [--also OTHER_MOTION ...] [--report report.json] [-o composite.mp4]

--also scores more motions the same way (e.g. the keyframe spline, kagami-solve --interpolate-only).
"""
import os
import tempfile
import time

import bpy
import numpy as np

from kagami.blender import composite
from kagami.cli import composite as cli


def _as_masks(a, b):
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    if a.shape != b.shape:
        raise ValueError(f"masks of different sizes: {a.shape} and {b.shape}")
    return a, b


def mask_iou(a, b):
    """Intersection over union of two boolean masks (1.0 when both are empty)."""
    a, b = _as_masks(a, b)
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def occlusion_kept(true_body_front, garment):
    """Share of the pixels where the true body is in front (its parts the garment must not cover)
    that the composite's garment leaves showing the footage (1.0 when there are none)."""
    front, g = _as_masks(true_body_front, garment)
    n = np.count_nonzero(front)
    return 1.0 if n == 0 else np.count_nonzero(front & ~g) / n


def parse_args(argv):
    p = cli.make_parser()
    p.prog = "score_composite.py"
    p.add_argument("--truth", required=True, help="true motion: compare the dressing on it with the motion's")
    p.add_argument(
        "--also", nargs="+", default=[], metavar="MOTION", help="more motions to dress and compare (no video)"
    )
    return cli.check_args(p.parse_args(argv))


def render_body_masks(scene, objs, folder):
    """Per frame the body's own silhouette (B) in one plain material, garment and hair hidden:
    B and not the composite's garment is all of the body that shows."""
    skin = objs["skin"]
    clothes = [o for role, o in objs.items() if role in ("garment", "hair")]
    plain = bpy.data.materials.new("kagami mask")
    held = list(skin.data.materials)
    whole = []
    for o in clothes:
        o.hide_render = True
    try:
        for i in range(len(held)):
            skin.data.materials[i] = plain
        for f in range(scene.frame_start, scene.frame_end + 1):
            scene.frame_set(f)
            whole.append(composite.render_mask(scene, os.path.join(folder, f"b{f:05d}.png")))
    finally:
        for i, m in enumerate(held):
            skin.data.materials[i] = m
        for o in clothes:
            o.hide_render = False
        bpy.data.materials.remove(plain)
    return np.array(whole)


def compare(visible, true_visible, true_silhouette, true_body):
    """DESIGN.md's composite measures of a dressing's garment masks against the truth's."""
    front = true_silhouette & ~true_visible  # the body truly in front of the garment
    shows = true_body & ~true_visible  # all of the body that truly shows
    ious = [mask_iou(a, b) for a, b in zip(visible, true_visible)]
    return {
        "garment_iou_mean": float(np.mean(ious)),
        "garment_iou_min": float(np.min(ious)),
        "garment_iou_per_frame": [round(x, 4) for x in ious],
        "occluding_body_pixels": int(np.count_nonzero(front)),
        "occluding_body_kept": float(occlusion_kept(front, visible)),
        "visible_body_pixels": int(np.count_nonzero(shows)),
        "visible_body_kept": float(occlusion_kept(shows, visible)),
    }


def _say(motion, r):
    print(
        f"kagami-composite: {os.path.basename(motion)}: garment-mask IoU against the truth's dressing "
        f"{r['garment_iou_mean']:.3f} (lowest frame {r['garment_iou_min']:.3f}); body parts in front of "
        f"the garment left showing {100 * r['occluding_body_kept']:.1f} % of {r['occluding_body_pixels']} px "
        f"(all of the body that shows: {100 * r['visible_body_kept']:.1f} %)",
        flush=True,
    )


def run(args):
    t_start = time.time()
    scene, objs, report = cli.prepare(args)
    if args.output:
        cli.render_video(scene, args.output)
    with tempfile.TemporaryDirectory(prefix="kagami-masks-") as tmp:
        visible, silhouette = cli.render_masks(scene, objs, tmp)
        if args.masks:
            cli.save_masks(args.masks, scene, visible, silhouette)
        true_objs = cli.dress_motion(args, args.truth, "truth")
        t_visible, t_silhouette = cli.render_masks(scene, true_objs, tmp)
        t_body = render_body_masks(scene, true_objs, tmp)
        report.update(compare(visible, t_visible, t_silhouette, t_body))
        _say(args.motion, report)
        report["also"] = {}
        for other in args.also:
            objs = cli.dress_motion(args, other, os.path.basename(other))
            o_visible, _ = cli.render_masks(scene, objs, tmp)
            report["also"][os.path.abspath(other)] = r = compare(o_visible, t_visible, t_silhouette, t_body)
            _say(other, r)
    return cli.write_report(args, report, t_start)


if __name__ == "__main__":
    cli.main(parse=parse_args, execute=run)
