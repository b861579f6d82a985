#!/usr/bin/env bash
# Fuzzes the readers of the files Kagami's tools take (shot, motion, body, landmarks JSON) with libFuzzer,
# under AddressSanitizer and UndefinedBehaviorSanitizer, from seeds made of the samples.
#   bash tools/fuzz.sh [SECONDS | -runs=N] [TARGET ...]   (default: 60 s each; targets shot motion body landmarks)
# Builds build-fuzz with clang (KAGAMI_FUZZ=ON); the corpus grows in build-fuzz/corpus/TARGET
# (KAGAMI_FUZZ_FRESH=1: a fresh one from the seeds each run),
# a crash, hang, leak or stray exception is written to build-fuzz/findings/ and ends the run
# with a non-zero status. Prints one line per target: executions, seconds, corpus size, findings.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${KAGAMI_FUZZ_BUILD:-$here/build-fuzz}"
budget="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(shot motion body landmarks)
case "$budget" in
  -runs=*) limit=("$budget") ;;
  *[!0-9]*|"") echo "usage: bash tools/fuzz.sh [SECONDS | -runs=N] [shot|motion|body|landmarks ...]" >&2; exit 2 ;;
  *) limit=("-max_total_time=$budget") ;;
esac

cmake -S "$here" -B "$build" -DKAGAMI_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" -j "$(nproc 2>/dev/null || echo 2)" --target \
  "${targets[@]/#/fuzz_}" >/dev/null

# Seeds from the samples: their shots (footage pointed at the fuzz targets' image sequences of
# the same size), their truths cut to a few frames, their bodies.
seeds="$build/seeds"
rm -rf "$seeds" && mkdir -p "$seeds"/{shot,motion,body,landmarks}
/usr/bin/python3 - "$here/samples" "$seeds" "$here/native/tests/data/tiny_landmarks.json" <<'PY'
import json, os, sys
samples, seeds, landmarks_file = sys.argv[1:]
# The tiny sample's landmarks cut to three frames: one with a person, one without, one more.
with open(landmarks_file) as f:
    landmarks = json.load(f)
landmarks["frames"] = landmarks["frames"][:3]
landmarks["frames"][1] = {"frame": landmarks["frames"][1]["frame"], "score": 0, "source": "none"}
landmarks["range"] = [landmarks["frames"][0]["frame"], landmarks["frames"][-1]["frame"]]
with open(os.path.join(seeds, "landmarks", "tiny.json"), "w") as f:
    json.dump(landmarks, f, separators=(",", ":"))
for name in sorted(os.listdir(samples)):
    shot_file = os.path.join(samples, name, "shot.json")
    if not os.path.exists(shot_file):
        continue
    with open(shot_file) as f:
        shot = json.load(f)
    cam = shot["camera"]
    shot["footage"] = f"seq{cam['width']}x{cam['height']}/%04d.pgm"
    # Compact: the fuzzer's speed goes with the inputs' length.
    with open(os.path.join(seeds, "shot", name + ".json"), "w") as f:
        json.dump(shot, f, separators=(",", ":"))
    with open(os.path.join(seeds, "body", name + ".json"), "w") as f:
        json.dump(shot["body"], f, separators=(",", ":"))
    truth_file = os.path.join(samples, name, "truth.json")
    if os.path.exists(truth_file) and name == "tiny":
        with open(truth_file) as f:
            truth = json.load(f)
        truth["frames"] = truth["frames"][:2]
        with open(os.path.join(seeds, "motion", name + ".json"), "w") as f:
            json.dump(truth, f, separators=(",", ":"))
PY

status=0
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t" findings="$build/findings"
  # KAGAMI_FUZZ_FRESH=1 (CI): start from the seeds alone, not replaying a grown corpus first.
  if [ "${KAGAMI_FUZZ_FRESH:-0}" = 1 ]; then corpus="$build/corpus-fresh/$t"; rm -rf "$corpus"; fi
  mkdir -p "$corpus" "$findings"
  regressions=()
  [ -d "$here/native/tests/data/fuzz/$t" ] && regressions=("$here/native/tests/data/fuzz/$t")
  log="$build/fuzz_$t.log"
  set +e
  KAGAMI_FUZZ_TMP="${TMPDIR:-/tmp}" ASAN_OPTIONS=detect_leaks=1:halt_on_error=1 \
    "$build/fuzz_$t" "${limit[@]}" -max_len=32768 -timeout=10 -rss_limit_mb=4096 \
    -dict="$here/native/fuzz/json.dict" -artifact_prefix="$findings/$t-" -print_final_stats=1 \
    "$corpus" "$seeds/$t" "${regressions[@]}" >"$log" 2>&1
  rc=$?
  set -e
  runs="$(sed -n 's/^Done \([0-9]*\) runs in \([0-9]*\) second.*/\1 \2/p' "$log" | tail -1)"
  [ -z "$runs" ] && runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1) ?"
  found="$(ls "$findings" | grep -c "^$t-" || true)"
  printf 'fuzz %-6s %s executions in %s s, corpus %d inputs, exit %d, findings in build-fuzz/findings: %d\n' \
    "$t" ${runs} "$(ls "$corpus" | wc -l)" "$rc" "$found"
  if [ "$rc" -ne 0 ]; then
    status=1
    grep -m3 -E "ERROR|SUMMARY|terminate|what\(\)" "$log" >&2 || true
  fi
done
exit $status
