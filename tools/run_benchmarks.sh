#!/usr/bin/env bash
# Runs every benchmark and prints its figures: inverse dynamics against MuJoCo (kagami_bench) and
# the motion solver on rendered clips with known truth (kagami-bench-solve). Clips that are not in
# build/clips yet are rendered first with the ground-truth tool (slow: minutes per clip). Then the
# plots, the keyframe spline's ceiling and the composite benchmark (tools/bench_composite.sh).
# Called by `bash .ci/kagami bench`; the argument is the build folder.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$here/build}"
shared="${KAGAMI_SHARED_DIR:-$(dirname "$here")/shared}"
clips="$build/clips"
mkdir -p "$clips"

machine="$(lscpu | sed -n 's/^Model name:[[:space:]]*//p' | head -1), $(nproc) cores"
echo "# machine: $machine; $(date -u +%Y-%m-%d)"

echo "## Inverse dynamics (kagami_bench)"
"$build/kagami_bench" --benchmark_min_time=0.2 2>&1 | tee "$build/bench_dynamics.txt"

# The clips: name | BVH | ground-truth tool options. None is the README sample's motion segment,
# so the solver is measured on motion, cameras and occluders it was not tuned on (walk_passerby
# uses 131_01 too, but frames 100-336, before the samples' 548-844, seen from behind).
clip_specs=(
  "walk2|cmu_131_02.bvh|--frames 400 636 --step 4 --camera-azimuth 20 --seed 11"
  "hop|cmu_131_03.bvh|--frames 420 656 --step 4 --camera-azimuth -40 --camera-height 1.2 --seed 12"
  "walk2_pole|cmu_131_02.bvh|--frames 400 636 --step 4 --camera-azimuth 65 --occluder pole --seed 13"
  "walk_passerby|cmu_131_01.bvh|--frames 100 336 --step 4 --camera-azimuth 120 --camera-height 1.8 --occluder person --clothes suit --seed 21"
  "hop_clutter|cmu_131_03.bvh|--frames 100 336 --step 4 --camera-azimuth 160 --camera-height 1.0 --background clutter --light-change --seed 31"
  "walk_far|cmu_131_02.bvh|--frames 700 936 --step 4 --camera-distance 10 --camera-azimuth 80 --seed 61"
  # A motion none of the captures has: the arms raised in turn, the trunk bending (--arm-raises),
  # on a walk seen three-quarters from the front and on a hop seen from behind, long hair over it.
  "wave|cmu_131_02.bvh|--frames 400 636 --step 4 --arm-raises --camera-azimuth 45 --seed 71"
  "wave_hop|cmu_131_03.bvh|--frames 560 796 --step 4 --arm-raises --camera-azimuth -110 --camera-height 1.6 --clothes casual2 --hair long01 --seed 72"
)
# Other frame rates (step 2: 60 fps, step 8: 15 fps), keyed at the same times as the clips above
# (every 1/3 and 2/3 s).
rate_specs=(
  "walk60|cmu_131_02.bvh|--frames 400 638 --step 2 --camera-azimuth 35 --seed 41|20,40|40"
  "hop15|cmu_131_03.bvh|--frames 700 1172 --step 8 --camera-azimuth -70 --camera-height 1.6 --seed 51|5,10|10"
)
# Other cameras: 1280x720, a wide lens (focal 900 px, 70 degrees across), low (0.8 m) and
# three-quarters from the front, on a walk with the arms raised, suit and ponytail.
# BVH frames 340-576 of 131_01: between walk_passerby's and the samples' (the last 28 overlap
# the samples' first, with other arms, camera and clothes).
camera_specs=(
  "hd_low|cmu_131_01.bvh|--frames 340 576 --step 4 --width 1280 --height 720 --focal-px 900 --camera-height 0.8 --camera-azimuth -25 --arm-raises --clothes suit --hair ponytail01 --seed 91"
  # A camera high above, looking down as a security camera does (3.2 m), on a hop; and
  # one so near (2.2 m) that the head leaves the top of the image, on a walk.
  "high|cmu_131_03.bvh|--frames 300 536 --step 4 --camera-azimuth 30 --camera-height 3.2 --seed 81"
  "close|cmu_131_02.bvh|--frames 550 786 --step 4 --camera-azimuth -60 --camera-distance 2.2 --seed 82"
  # ... a turn towards the camera that ends kneeling (131_01 frames 150-386: walk_passerby's
  # 100-336 and 50 frames after them, another camera), and a hop eight seconds long (240 frames).
  "kneel|cmu_131_01.bvh|--frames 150 386 --step 4 --camera-azimuth 95 --camera-height 1.3 --clothes casual2 --seed 84"
  "long|cmu_131_03.bvh|--frames 100 1056 --step 4 --camera-azimuth -150 --camera-height 1.5 --clothes suit --seed 83"
)
render_clip() {  # NAME BVH OPTIONS: renders build/clips/NAME unless it is there
  local dir="$clips/$1"
  if [ ! -f "$dir/shot.json" ] || [ ! -f "$dir/truth.json" ]; then
    echo "rendering clip $1 ($2 $3)" >&2
    # shellcheck disable=SC2086
    nice -n 10 bash "$here/tools/run_in_blender.sh" "$build" "$here/tools/make_shot.py" \
      --bvh "$shared/data/bvh/$2" --out "$dir" --samples 10 --key-every 10 $3 >&2
  fi
}
clip_dirs=()
for spec in "${clip_specs[@]}"; do
  IFS='|' read -r name bvh options <<<"$spec"
  render_clip "$name" "$bvh" "$options"
  clip_dirs+=("$clips/$name")
done
clip_dirs+=("$here/samples/walk")

echo "## Motion solver (kagami-bench-solve)"
work="$build/bench_work"
"$build/kagami-bench-solve" "${clip_dirs[@]}" --work "$work" 2>"$build/bench_solver.log" |
  tee "$build/bench_solver.md"

echo "## Other frame rates (kagami-bench-solve)"
for spec in "${rate_specs[@]}"; do
  IFS='|' read -r name bvh options keys occluder_keys <<<"$spec"
  render_clip "$name" "$bvh" "$options"
  "$build/kagami-bench-solve" "$clips/$name" --keys "$keys" --occluder-keys "$occluder_keys" \
    --work "$work" 2>>"$build/bench_solver.log" | tee -a "$build/bench_solver.md"
done

echo "## Other cameras (kagami-bench-solve)"
for spec in "${camera_specs[@]}"; do
  IFS='|' read -r name bvh options <<<"$spec"
  render_clip "$name" "$bvh" "$options"
  "$build/kagami-bench-solve" "$clips/$name" --work "$work" 2>>"$build/bench_solver.log" |
    tee -a "$build/bench_solver.md"
done

# Camera from the person (docs/camera.md): the samples, a walk seen from a camera 2.6 m up and one
# coming towards a camera 2.4 m up, with the person alone and with the focal length given; the
# landmarks are kept in WORK.
person_camera_specs=(
  "walk_high|cmu_131_01.bvh|--frames 540 800 --step 4 --camera-height 2.6 --camera-azimuth 25 --seed 5"
  # The whole walk with its start and stop, coming diagonally towards a wide lens 2.4 m up: the
  # person's image height nearly doubles (made to favour the estimate).
  "approach|cmu_131_01.bvh|--frames 500 860 --step 4 --camera-azimuth 35 --camera-height 2.4 --camera-distance 3.6 --focal-px 560 --samples 8 --seed 7"
)
person_camera_dirs=("$here/samples/walk" "$here/samples/hard" "$here/samples/tiny")
for spec in "${person_camera_specs[@]}"; do
  IFS='|' read -r name bvh options <<<"$spec"
  render_clip "$name" "$bvh" "$options"
  person_camera_dirs+=("$clips/$name")
done
echo "## Camera from the person (kagami-camera-bench)"
for focal in "" --known-focal; do
  # shellcheck disable=SC2086
  "$build/kagami-camera-bench" "${person_camera_dirs[@]}" --work "$build/bench_camera" $focal --out-cameras \
    2>>"$build/bench_camera.log" | tee -a "$build/bench_camera.md"
  # Each clip solved with the camera just found (placed where the true one stands) and the true one.
  python3 "$here/tools/camera_solve_bench.py" --build "$build" --cameras "$build/bench_camera" \
    "${person_camera_dirs[@]}" | tee -a "$build/bench_camera.md"
done

echo "## Body landmarks (kagami-landmarks-bench) and Auto Pose (tools/autopose_bench.py)"
"$build/kagami-landmarks-bench" "${clip_dirs[@]}" 2>>"$build/bench_landmarks.log" | tee "$build/bench_landmarks.md"
PYTHONPATH="$build/addon" python3 "$here/tools/autopose_bench.py" --build "$build" --every 2 --auto-keys 20 \
  "$here/samples/walk" "$here/samples/tiny" "$here/samples/hard" "$clips/hop" "$clips/walk2" |
  tee "$build/bench_autopose.md"
# Pose from Landmarks between keys 20 and 40 frames apart (the truth's poses as keys).
for rekey in 20 40; do
  PYTHONPATH="$build/addon" python3 "$here/tools/autopose_bench.py" --build "$build" --every 2 --rekey "$rekey" \
    "$here/samples/walk" "$here/samples/tiny" "$here/samples/hard" | tee -a "$build/bench_autopose.md"
done

# The plots in docs/benchmarks.md: MPJPE per frame of each method, keys every 20.
for clip in walk2 hop walk2_pole walk_passerby hop_clutter walk_far wave wave_hop hd_low high close kneel long; do
  d="$work/$clip/k20"
  [ -f "$d/default.json" ] || continue
  python3 "$here/tools/plot_errors.py" --shot "$d/shot.json" --truth "$clips/$clip/truth.json" \
    --title "$clip, keys every 20" --out "$here/docs/img/bench_${clip}_k20.svg" \
    "interpolate-only=$d/interpolate.json" "paper mode=$d/paper.json" "default=$d/default.json"
done

# The paper mode's ceiling (docs/solver.md "Modes"): the keyframe spline with its tangents fitted
# to the truth, on the shots above (the at-a-glance table's "best tangents").
echo "## Best keyframe tangents (tools/spline_ceiling.py)"
if python3 -c "import numpy" 2>/dev/null; then
  pairs=()
  for d in "$work"/*/k*/; do
    clip="$(basename "$(dirname "$d")")"
    case "$(basename "$d")" in *occluder) continue ;; esac
    truth="$clips/$clip/truth.json"
    [ "$clip" = walk ] && truth="$here/samples/walk/truth.json"
    [ -f "$truth" ] && pairs+=("${d%/}/shot.json" "$truth")
  done
  PYTHONPATH="$build/addon" /usr/bin/python3 "$here/tools/spline_ceiling.py" "${pairs[@]}" |
    tee "$build/bench_ceiling.md"
else
  echo "skipped: this python3 has no numpy (Debian: python3-numpy)" >&2
fi

# How well the clothes stay on the person: the same dressing on the true, solved and keyframe-
# spline motions of each clip's keys-every-20 shot (slow: about 4 minutes a clip).
echo "## Composite (tools/bench_composite.sh)"
bash "$here/tools/bench_composite.sh" "$build" 2>>"$build/bench_composite.log" | tee "$build/bench_composite.md"
