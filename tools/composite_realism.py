# The realism figure (a benchmark tool, not in the add-on zip): on a clip made by make_shot.py,
# Kagami's composite of a solved motion, with and without the realism steps, against the perfect
# composite (the clip's own set and lights, the same garment on the true motion).
"""Score kagami-composite against the perfect composite of a make_shot.py clip. Run in headless
Blender with the staged add-on on PYTHONPATH:

    bash tools/run_in_blender.sh build tools/composite_realism.py --clip DIR --motion SOLVED \\
        [--samples 8] [--garment casual2] [--hair none] [--out DIR] [--image docs/img/x.jpg]
        [--blender BLENDER]

DIR holds make_shot.py's shot.json, truth.json, footage and the scene saved with --blend
DIR/scene.blend. Per frame, over the person's box: PSNR and SSIM of each composite against the
perfect one, and the share of the person's own pixels the perfect composite replaces that the
composite still shows, and how much of that is the person's real shadow.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import bpy
import numpy as np

from kagami import native
from kagami.blender import compat, dress, realism
from kagami.core import shot_io

NONE = ["--no-erase", "--no-shadows", "--shutter", "0", "--grain", "0"]
VARIANTS = {
    "before": NONE,
    "erase": ["--no-shadows", "--shutter", "0", "--grain", "0"],
    "after": ["--shutter", "0"],  # make_shot renders without motion blur: the footage's shutter is 0
    "no grain": ["--shutter", "0", "--grain", "0"],  # after without the grain: what the grain costs here
}
# --costs: each addition alone, for its render time per frame.
COSTS = {
    "none": NONE,
    "erase": ["--no-shadows", "--shutter", "0", "--grain", "0"],
    "shadows": ["--no-erase", "--shutter", "0", "--grain", "0"],
    "motion blur 0.5": ["--no-erase", "--no-shadows", "--grain", "0"],
    "grain": ["--no-erase", "--no-shadows", "--shutter", "0"],
}


def parse_args(argv):
    p = argparse.ArgumentParser(prog="composite_realism.py", description=__doc__.splitlines()[0])
    p.add_argument("--clip", required=True, help="make_shot.py output folder (with scene.blend)")
    p.add_argument("--motion", required=True, help="the solved motion to composite")
    p.add_argument("--samples", type=int, default=8)
    p.add_argument("--garment", default="casual2")
    p.add_argument("--hair", default="none")
    p.add_argument("--out", default="/tmp/composite_realism")
    p.add_argument("--build", default=os.path.join(os.path.dirname(os.path.dirname(__file__)), "build"))
    p.add_argument("--image", help="write footage | before | after | perfect of the middle frame here (JPEG)")
    p.add_argument(
        "--blender",
        help="the Blender (or blender_tests/bpy_runner.py wrapper) to run the composites in, as the tool itself "
        "is run (BLENDER for tools/run_in_blender.sh); default build/kagami-composite's",
    )
    p.add_argument("--costs", type=int, default=0, metavar="N", help="only time each addition alone on N frames")
    return p.parse_args(argv)


def read_png(path):
    img = bpy.data.images.load(path, check_existing=False)
    w, h = img.size
    px = np.empty(w * h * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)[::-1]


def render_frames(scene, folder, frames, transparent):
    os.makedirs(folder, exist_ok=True)
    scene.render.film_transparent = transparent
    compat.set_file_format(scene.render.image_settings, "PNG")
    scene.render.image_settings.color_mode = "RGBA"
    out, t0 = [], time.time()
    for f in frames:
        scene.frame_set(f)
        scene.render.filepath = os.path.join(folder, f"{f:04d}.png")
        bpy.ops.render.render(write_still=True)
        out.append(read_png(scene.render.filepath))
    return out, (time.time() - t0) / len(frames)


def perfect_composite(args, shot, frames):
    """The clip's scene with its person hidden: its background alone (B), and the same dressing
    Kagami makes on the true motion (the rig's own keys) with the body a holdout, over the footage
    where the holdout is (the person's kept parts). Returns (B, perfect, kept, seconds/frame)."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(args.clip, "scene.blend"))
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frames[0], frames[-1]
    rig = bpy.data.objects["kagami_rig"]
    for obj in [o for o in scene.objects if o.parent is rig]:
        obj.hide_render = True
    background, _ = render_frames(scene, os.path.join(args.out, "background"), frames, False)
    dress.dress(
        bpy.context,
        rig,
        garment=None if args.garment == "none" else args.garment,
        hair=None if args.hair == "none" else args.hair,
        seed=3,
    )
    dress.bake(bpy.context, rig)
    dressed, seconds = render_frames(scene, os.path.join(args.out, "perfect"), frames, True)
    return background, dressed, seconds


def kagami_composites(args, frames, variants=VARIANTS):
    out = {}
    for name, flags in variants.items():
        folder = os.path.join(args.out, name)
        report = os.path.join(args.out, f"{name}.json")
        if args.blender:
            cli = os.path.join(args.build, "addon", "kagami", "cli", "composite.py")
            cmd = [args.blender, "--background", "--factory-startup", "-noaudio", "--python-exit-code", "1"]
            cmd += ["--python", cli, "--", os.path.join(args.clip, "shot.json"), args.motion]
        else:
            cmd = [os.path.join(args.build, "kagami-composite"), os.path.join(args.clip, "shot.json"), args.motion]
        cmd += ["-o", folder, "--samples", str(args.samples), "--garment", args.garment, "--hair", args.hair]
        cmd += ["--frames", str(frames[0]), str(frames[-1]), "--report", report] + flags
        t0 = time.time()
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"kagami-composite ({name}) failed: {run.stderr[-2000:]}")
        seconds = time.time() - t0
        rendered = [line for line in run.stdout.splitlines() if "s per frame" in line]
        per_frame = float(rendered[-1].split("(")[-1].split(" s per frame")[0]) if rendered else float("nan")
        with open(report, encoding="utf-8") as f:
            realism = json.load(f)["realism"]
        images = [read_png(os.path.join(folder, f"{f:04d}.png"))[..., :3] for f in frames]
        out[name] = {"images": images, "seconds": seconds, "render_per_frame": per_frame, "realism": realism}
    return out


def _blur(a, sigma=1.5):
    r = int(3 * sigma)
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    a = np.apply_along_axis(lambda v: np.convolve(v, k, mode="same"), 0, a)
    return np.apply_along_axis(lambda v: np.convolve(v, k, mode="same"), 1, a)


def ssim(x, y):
    """Mean SSIM of two grey images in 0-1 (Gaussian window, sigma 1.5)."""
    c1, c2 = 0.01**2, 0.03**2
    mx, my = _blur(x), _blur(y)
    vx, vy, cxy = _blur(x * x) - mx * mx, _blur(y * y) - my * my, _blur(x * y) - mx * my
    return float(np.mean(((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))))


def psnr(x, y):
    mse = float(np.mean((x - y) ** 2))
    return 10 * np.log10(1.0 / max(mse, 1e-10))


def _opened(mask):
    """`mask` without its isolated pixels: eroded, then dilated, by one pixel (3 x 3; outside the
    image counts as outside the mask)."""
    outside = np.pad(~mask, 1, constant_values=True)
    return realism.dilate(~realism.dilate(outside, 1)[1:-1, 1:-1], 1)


def score(footage, background, perfect, composites):
    rows = []
    for i, (f, b, p) in enumerate(zip(footage, background, perfect)):
        # The person (and their shadow), not the single pixels where the footage's and the
        # background render's noise alone differ by as much.
        person = _opened(np.abs(f - b[..., :3]).max(axis=2) > 0.06)
        truth = p[..., :3] * p[..., 3:] + f * (1 - p[..., 3:])
        replaced = person & (np.abs(truth - f).max(axis=2) > 0.1)  # the perfect composite changes it
        # Of those, the person's real shadow: the footage the true background darkened alike in
        # every channel, by 3-92 % (each channel's ratio within 15 % of their mean; dark or
        # coloured clothes over the floor are not). The perfect composite has the hidden
        # person's shadow too, with the garment's and another noise draw.
        ratio = f / np.maximum(b[..., :3], 1e-3)
        mean_ratio = ratio.mean(axis=2)
        even = (ratio.max(axis=2) - ratio.min(axis=2)) < 0.15 * mean_ratio
        shadow = replaced & even & (mean_ratio > 0.08) & (mean_ratio < 0.97)
        box = person | (p[..., 3] < 0.5)
        ys, xs = np.nonzero(box)
        y0, y1, x0, x1 = max(0, ys.min() - 8), ys.max() + 9, max(0, xs.min() - 8), xs.max() + 9
        row = {}
        for name, c in composites.items():
            k = c["images"][i]
            grey = lambda a: a[y0:y1, x0:x1] @ np.array([0.2126, 0.7152, 0.0722])  # noqa: E731
            still = replaced & (np.abs(k - f).max(axis=2) < 0.04)
            row[name] = {
                "psnr": psnr(k[y0:y1, x0:x1], truth[y0:y1, x0:x1]),
                "ssim": ssim(grey(k), grey(truth)),
                "left_visible": float(still.sum() / max(1, replaced.sum())),
                "left_visible_shadow": float((still & shadow).sum() / max(1, replaced.sum())),
            }
        rows.append(row)
    return rows, truth


def main():
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    args = parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    shot = json.load(open(os.path.join(args.clip, "shot.json"), encoding="utf-8"))
    shot_io.validate_shot(shot)
    frames = list(range(shot["frames"][0], shot["frames"][1] + 1))
    if args.costs:
        runs = kagami_composites(args, frames[: args.costs], COSTS)
        for name, run in runs.items():
            extra = run["render_per_frame"] - runs["none"]["render_per_frame"]
            print(
                f"{name:>16}: {run['render_per_frame']:.2f} s per frame ({extra:+.2f}), {run['seconds']:.0f} s in all"
            )
        return
    composites = kagami_composites(args, frames)
    background, perfect, perfect_seconds = perfect_composite(args, shot, frames)
    kn = native.require("footage_images")
    footage = [
        np.asarray(im[::-1][::-1], dtype=np.float32) / 255.0
        for im in kn.footage_images(
            os.path.join(args.clip, shot["footage"]), shot["first_frame"], frames[0], frames[-1]
        )
    ]
    rows, _ = score(footage, background, perfect, composites)
    print(f"{'frame':>5} | " + " | ".join(f"{n} PSNR  SSIM  left" for n in composites))
    for f, row in zip(frames, rows):
        print(
            f"{f:>5} | "
            + " | ".join(f"{r['psnr']:6.2f} {r['ssim']:.3f} {100 * r['left_visible']:4.1f}%" for r in row.values())
        )
    mean = {
        n: {k: float(np.mean([r[n][k] for r in rows])) for k in ("psnr", "ssim", "left_visible", "left_visible_shadow")}
        for n in composites
    }
    print(
        " mean | "
        + " | ".join(f"{m['psnr']:6.2f} {m['ssim']:.3f} {100 * m['left_visible']:4.1f}%" for m in mean.values())
    )
    print(
        "of it the real shadow | "
        + " | ".join(
            f"{100 * m['left_visible_shadow']:4.1f}% of {100 * m['left_visible']:4.1f}%" for m in mean.values()
        )
    )
    for n, c in composites.items():
        print(f"{n}: kagami-composite {c['seconds']:.0f} s in all, render {c['render_per_frame']:.2f} s per frame")
    print(f"perfect composite render {perfect_seconds:.2f} s per frame")
    result = {
        "frames": frames,
        "per_frame": rows,
        "mean": mean,
        "seconds": {n: c["seconds"] for n, c in composites.items()},
        "render_per_frame": {n: c["render_per_frame"] for n, c in composites.items()},
        "realism": composites["after"]["realism"],
    }
    with open(os.path.join(args.out, "realism.json"), "w", encoding="utf-8") as fh:
        json.dump(result, fh, indent=1)
    if args.image:
        mid = frames[len(frames) // 2]
        inputs = [
            os.path.join(args.out, "footage_mid.png"),
            os.path.join(args.out, "before", f"{mid:04d}.png"),
            os.path.join(args.out, "after", f"{mid:04d}.png"),
            os.path.join(args.out, "truth_mid.png"),
        ]
        i = frames.index(mid)
        for path, arr in ((inputs[0], footage[i]), (inputs[3], None)):
            p = perfect[i]
            data = arr if arr is not None else p[..., :3] * p[..., 3:] + footage[i] * (1 - p[..., 3:])
            img = bpy.data.images.new("x", data.shape[1], data.shape[0])
            rgba = np.ones(data.shape[:2] + (4,), np.float32)
            rgba[..., :3] = data
            img.pixels.foreach_set(rgba[::-1].ravel())
            img.filepath_raw, img.file_format = path, "PNG"
            img.save()
            bpy.data.images.remove(img)
        cmd = ["ffmpeg", "-y", "-loglevel", "error"]
        for path in inputs:
            cmd += ["-i", path]
        cmd += ["-filter_complex", "[0][1][2][3]hstack=4", "-q:v", "4", args.image]  # footage before after perfect
        subprocess.run(cmd, check=True)


if __name__ == "__main__":
    main()
