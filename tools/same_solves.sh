#!/usr/bin/env bash
# Checks that two builds of kagami-solve write the same motions: each shot is solved by both, in
# the default mode, in paper mode and with --interpolate-only, and the motion files must agree
# to the last digit (every field but the report's wall-clock times). Prints one row per solve
# with both binaries' wall times, taken in the same run, alternating which goes first; with
# MESSAGES=1 also the settings' error messages of both builds, key by key.
#
#   [MESSAGES=1] tools/same_solves.sh BEFORE_BIN_DIR AFTER_BIN_DIR SHOT [SHOT ...]
#
# Exit status 0 when every motion agrees, 1 when one differs, 2 on a usage error.
set -euo pipefail

if [ $# -lt 3 ]; then
  echo "usage: $0 BEFORE_BIN_DIR AFTER_BIN_DIR SHOT [SHOT ...]" >&2
  exit 2
fi
before=$1
after=$2
shift 2
for dir in "$before" "$after"; do
  if [ ! -x "$dir/kagami-solve" ]; then
    echo "$0: $dir/kagami-solve is not an executable" >&2
    exit 2
  fi
done

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# The motion without the report's wall-clock times (keys "seconds" and "*_seconds"), as text
# with every number written back exactly as it was parsed.
strip_times() {
  /usr/bin/python3 - "$1" <<'EOF'
import json, sys

def drop(value):
    if isinstance(value, dict):
        return {k: drop(v) for k, v in value.items() if k != "seconds" and not k.endswith("_seconds")}
    if isinstance(value, list):
        return [drop(v) for v in value]
    return value

with open(sys.argv[1]) as f:
    motion = json.load(f)
motion["report"] = drop(motion.get("report", {}))
print(json.dumps(motion, sort_keys=True))
EOF
}

# Wall time of one solve, seconds.
timed_solve() {
  local bin=$1 shot=$2 out=$3
  shift 3
  local t0 t1
  t0=$(date +%s.%N)
  "$bin/kagami-solve" "$shot" -o "$out" --quiet "$@"
  t1=$(date +%s.%N)
  echo "$t0 $t1" | awk '{printf "%.2f", $2 - $1}'
}

status=0
run=0
printf '%-40s %-17s %9s %9s  %s\n' shot mode before_s after_s motion
for shot in "$@"; do
  for mode in default paper interpolate; do
    case $mode in
      default) args=() ;;
      paper) args=(--mode paper) ;;
      interpolate) args=(--interpolate-only) ;;
    esac
    a="$work/before.json"
    b="$work/after.json"
    # Alternate the order so that a warm cache or a busy neighbour favours neither build.
    if [ $((run % 2)) -eq 0 ]; then
      ta=$(timed_solve "$before" "$shot" "$a" "${args[@]}")
      tb=$(timed_solve "$after" "$shot" "$b" "${args[@]}")
    else
      tb=$(timed_solve "$after" "$shot" "$b" "${args[@]}")
      ta=$(timed_solve "$before" "$shot" "$a" "${args[@]}")
    fi
    run=$((run + 1))
    if [ "$run" -eq 1 ]; then cp "$b" "$work/settings.json"; fi
    if [ "$(strip_times "$a")" = "$(strip_times "$b")" ]; then
      verdict=identical
    else
      verdict=DIFFERENT
      status=1
    fi
    printf '%-40s %-17s %9s %9s  %s\n' "$shot" "$mode" "$ta" "$tb" "$verdict"
  done
done
# The settings' messages (with MESSAGES=1; about a second per key and value): every key of the
# first shot's default report with values of each wrong kind, through --set, must give both
# builds the same exit status and the same stderr.
if [ "${MESSAGES:-0}" != 1 ]; then exit $status; fi
keys=$(/usr/bin/python3 -c 'import json,sys; print(" ".join(sorted(json.load(open(sys.argv[1]))["report"]["settings"])))' "$work/settings.json")
checked=0
differ=0
for key in $keys unknown_key; do
  for value in '"x"' -1 0 1.5 true '[1,2]'; do
    a_rc=0
    b_rc=0
    "$before/kagami-solve" "$1" -o "$work/a.json" --quiet --interpolate-only \
      --set "$key=$value" 2>"$work/a.err" >/dev/null || a_rc=$?
    "$after/kagami-solve" "$1" -o "$work/b.json" --quiet --interpolate-only \
      --set "$key=$value" 2>"$work/b.err" >/dev/null || b_rc=$?
    checked=$((checked + 1))
    if [ "$a_rc" != "$b_rc" ] || ! cmp -s "$work/a.err" "$work/b.err"; then
      differ=$((differ + 1))
      status=1
      echo "settings message differs: --set $key=$value" >&2
    fi
  done
done
echo "settings messages: $checked --set values, $differ different"
exit $status
