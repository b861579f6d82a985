#!/usr/bin/env bash
# The main job on the bundled sample: solve the walk shot, score it against its truth beside the
# keyframe-interpolation baseline, and write a video of the solved body over the footage.
# Called by `bash .ci/kagami demo` after the build; the argument is the build folder.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$here/build}"
shot="$here/samples/walk/shot.json"
truth="$here/samples/walk/truth.json"
out="$here/out/walk"
mkdir -p "$out"

[ -f "$shot" ] || { echo "kagami demo: the sample shot $shot is missing" >&2; exit 1; }

echo "== 1/4 baseline: the artist's keyframes interpolated (kagami-solve --interpolate-only)"
"$build/kagami-solve" "$shot" -o "$out/baseline.json" --interpolate-only
echo "== 2/4 solve: joint torques + robust photometric error (kagami-solve)"
time "$build/kagami-solve" "$shot" -o "$out/solved.json"
echo "== 3/4 score against the rendered truth (kagami-eval; MPJPE over non-keyframe frames)"
"$build/kagami-eval" --shot "$shot" --truth "$truth" "$out/baseline.json" "$out/solved.json" \
  | tee "$out/score.txt"
echo "== 4/4 video of the solved body over the footage (kagami-overlay)"
"$build/kagami-overlay" "$shot" "$out/solved.json" --truth "$truth" -o "$out/overlay.mp4"
cat <<EOM

Done. Results in $out:
  solved.json    the solved motion (kagami-motion/1), baseline.json the keyframe spline
  score.txt      MPJPE / 2-D error / jitter of both against the truth
  overlay.mp4    the solved body (cylinders) over the footage, true joints as white dots
Dressing with cloth and hair and the occlusion-aware composite are not built yet: until they
land, the demo's video is the solved body drawn over the footage.
EOM
