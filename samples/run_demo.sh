#!/usr/bin/env bash
# The main job on the bundled sample: solve the walk shot, score it against its truth beside the
# keyframe-interpolation baseline, then dress the solved person in a suit and hair cards (Blender
# cloth) and composite them over the footage, scoring how well the clothes stay on the person.
# Called by `bash .ci/kagami demo` after the build; the argument is the build folder.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$here/build}"
shot="$here/samples/walk/shot.json"
truth="$here/samples/walk/truth.json"
out="$here/out/walk"
mkdir -p "$out"

[ -f "$shot" ] || { echo "kagami demo: the sample shot $shot is missing" >&2; exit 1; }

echo "== 1/5 baseline: the artist's keyframes interpolated (kagami-solve --interpolate-only)"
"$build/kagami-solve" "$shot" -o "$out/baseline.json" --interpolate-only
echo "== 2/5 solve: joint torques + robust photometric error (kagami-solve)"
time "$build/kagami-solve" "$shot" -o "$out/solved.json"
echo "== 3/5 score against the rendered truth (kagami-eval; MPJPE over non-keyframe frames)"
"$build/kagami-eval" --shot "$shot" --truth "$truth" "$out/baseline.json" "$out/solved.json" \
  | tee "$out/score.txt"
echo "== 4/5 video of the solved body over the footage (kagami-overlay)"
"$build/kagami-overlay" "$shot" "$out/solved.json" --truth "$truth" -o "$out/overlay.mp4"
echo "== 5/5 dress the solved person (suit, short hair; Blender cloth) and composite over the footage"
echo "   (as kagami-composite; then the same dressing on the true motion and on the baseline, compared:"
echo "   tools/score_composite.py)"
time bash "$here/tools/run_in_blender.sh" "$build" "$here/tools/score_composite.py" \
  "$shot" "$out/solved.json" -o "$out/composite.mp4" \
  --garment suit --hair short02 --truth "$truth" --also "$out/baseline.json" \
  --report "$out/composite.json" 2>&1 | grep --line-buffered "^kagami-composite"
cat <<EOM

Done. Results in $out:
  composite.mp4   the footage with the solved person dressed in a suit and short hair
  composite.json  garment-mask IoU of that dressing against the same dressing on the true motion
                  (and the baseline's), and the share of the body parts in front of the garment
                  left showing the footage
  solved.json     the solved motion (kagami-motion/1), baseline.json the keyframe spline
  score.txt       MPJPE / 2-D error / jitter of both against the truth
  overlay.mp4     the solved body (cylinders) over the footage, true joints as white dots
EOM
