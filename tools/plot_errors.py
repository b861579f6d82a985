#!/usr/bin/env python3
"""Per-frame MPJPE of motion files against the truth, as an SVG line plot (standard library only).

    python3 tools/plot_errors.py --shot SHOT --truth TRUTH --out PLOT.svg LABEL=MOTION [LABEL=MOTION ...]

Joints are read from each kagami-motion/1 file's "joints"; keyframes (from the shot) are marked
as ticks; the title is --title (default: the shot's folder).
"""
import argparse
import json
import math
import os
import sys

COLOURS = ["#888888", "#d95f02", "#1b9e77", "#7570b3", "#e7298a"]


def joints_by_frame(path):
    with open(path) as f:
        doc = json.load(f)
    out = {}
    for fr in doc["frames"]:
        if "joints" not in fr:
            sys.exit(f"{path}: frame {fr.get('frame')}: no joints (write it with kagami-solve)")
        out[fr["frame"]] = fr["joints"]
    return out


def mpjpe(a, b):
    names = [n for n in a if n in b]
    return 1000.0 * sum(math.dist(a[n], b[n]) for n in names) / len(names)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--shot", required=True)
    ap.add_argument("--truth", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--title")
    ap.add_argument("motions", nargs="+", help="LABEL=MOTION.json")
    args = ap.parse_args()
    with open(args.shot) as f:
        shot = json.load(f)
    keys = sorted(k["frame"] for k in shot["keyframes"])
    truth = joints_by_frame(args.truth)
    series = []
    for item in args.motions:
        label, _, path = item.partition("=")
        if not path:
            sys.exit(f"plot_errors: '{item}': expected LABEL=MOTION.json")
        m = joints_by_frame(path)
        pts = [(f, mpjpe(m[f], truth[f])) for f in sorted(m) if f in truth]
        series.append((label, pts))
    frames = [f for _, pts in series for f, _ in pts]
    f0, f1 = min(frames), max(frames)
    top = max(e for _, pts in series for _, e in pts)
    step = 10 if top <= 80 else 25 if top <= 200 else 50
    top = step * math.ceil(top / step)
    W, H, L, R, T, B = 760, 300, 56, 200, 34, 40
    x = lambda f: L + (f - f0) / max(1, f1 - f0) * (W - L - R)
    y = lambda e: H - B - e / top * (H - T - B)
    svg = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
        f'font-family="sans-serif" font-size="12">',
        f'<rect width="{W}" height="{H}" fill="white"/>',
        f'<text x="{L}" y="20" font-size="14">{args.title or os.path.basename(os.path.dirname(os.path.abspath(args.shot)))}'
        f" — MPJPE per frame (mm)</text>",
    ]
    for e in range(0, top + 1, step):
        svg.append(f'<line x1="{L}" x2="{W - R}" y1="{y(e):.1f}" y2="{y(e):.1f}" stroke="#e5e5e5"/>')
        svg.append(f'<text x="{L - 6}" y="{y(e) + 4:.1f}" text-anchor="end">{e}</text>')
    for k in keys:
        svg.append(
            f'<line x1="{x(k):.1f}" x2="{x(k):.1f}" y1="{T}" y2="{H - B}" stroke="#bbbbbb" ' 'stroke-dasharray="3,3"/>'
        )
        svg.append(f'<text x="{x(k):.1f}" y="{H - B + 16}" text-anchor="middle">{k}</text>')
    svg.append(f'<text x="{(L + W - R) / 2:.0f}" y="{H - 6}" text-anchor="middle">' "frame (dashed: keyframes)</text>")
    for i, (label, pts) in enumerate(series):
        c = COLOURS[i % len(COLOURS)]
        path = " ".join(f"{x(f):.1f},{y(e):.1f}" for f, e in pts)
        svg.append(f'<polyline points="{path}" fill="none" stroke="{c}" stroke-width="2"/>')
        between = [e for f, e in pts if f not in keys]  # kagami-eval's frames: not the keys
        mean = sum(between) / max(1, len(between))
        ly = T + 10 + 20 * i
        svg.append(f'<line x1="{W - R + 12}" x2="{W - R + 32}" y1="{ly}" y2="{ly}" stroke="{c}" ' 'stroke-width="2"/>')
        svg.append(f'<text x="{W - R + 38}" y="{ly + 4}">{label} ({mean:.1f})</text>')
    svg.append("</svg>")
    with open(args.out, "w") as f:
        f.write("\n".join(svg) + "\n")


if __name__ == "__main__":
    main()
