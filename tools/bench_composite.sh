#!/usr/bin/env bash
# The composite benchmark (DESIGN.md "Composite"): on each clip's keys-every-20 shot from the
# solver benchmark (build/bench_work), the same dressing (suit, short hair, Blender cloth) on the
# true motion, the default solve and the keyframe spline; garment-mask IoU against the truth's
# dressing and the share of body parts truly in front of the garment left showing the footage.
# Usage: bash tools/bench_composite.sh BUILD [CLIP ...]  (default: the solver benchmark's clips)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$here/build}"
shift || true
work="$build/bench_work"
out="$build/bench_composite"
mkdir -p "$out"
clips=("$@")
[ ${#clips[@]} -gt 0 ] || clips=(walk2 hop walk2_pole walk_passerby hop_clutter walk_far high close kneel walk)
for clip in "${clips[@]}"; do
  d="$work/$clip/k20"
  truth="$build/clips/$clip/truth.json"
  [ "$clip" = walk ] && truth="$here/samples/walk/truth.json"
  if [ ! -f "$d/default.json" ] || [ ! -f "$truth" ]; then
    echo "bench_composite: $clip: no solver benchmark output in $d (run tools/run_benchmarks.sh first)" >&2
    continue
  fi
  echo "bench_composite: $clip" >&2
  bash "$here/tools/run_in_blender.sh" "$build" "$here/tools/score_composite.py" \
    "$d/shot.json" "$d/default.json" --truth "$truth" \
    --also "$d/interpolate.json" --report "$out/$clip.json" 2>&1 | grep --line-buffered "^kagami-composite" >&2
done
machine="$(lscpu | sed -n 's/^Model name:[[:space:]]*//p' | head -1), $(nproc) cores"
/usr/bin/python3 - "$out" "$machine" "${clips[@]}" <<'PY'
import json, os, sys
out, machine, clips = sys.argv[1], sys.argv[2], sys.argv[3:]
print(f"Composite benchmark, {machine}: the same dressing on the truth, the default solve and the keyframe spline.\n")
print("| clip | method | garment IoU (mean) | lowest frame | body in front of the garment left showing | all visible body left showing |")
print("| --- | --- | ---: | ---: | ---: | ---: |")
for clip in clips:
    path = os.path.join(out, clip + ".json")
    if not os.path.isfile(path):
        continue
    r = json.load(open(path))
    rows = [("`--interpolate-only`", v) for v in r.get("also", {}).values()] + [("default", r)]
    for name, v in rows:
        print(f"| {clip} | {name} | {v['garment_iou_mean']:.3f} | {v['garment_iou_min']:.3f} | "
              f"{100 * v['occluding_body_kept']:.1f} % | {100 * v.get('visible_body_kept', float('nan')):.1f} % |")
PY
