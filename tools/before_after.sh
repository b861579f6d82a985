#!/usr/bin/env bash
# The composite's realism steps in one picture: a frame of the footage, the composite as a plain
# Alpha Over (no erase, shadows, blur or grain) and kagami-composite's default, side by side.
#   bash tools/before_after.sh BUILD SHOT MOTION FRAME OUT.jpg [kagami-composite options...]
# e.g. bash tools/before_after.sh build samples/walk/shot.json out/walk/solved.json 40 \
#        docs/img/composite_before_after.jpg --garment suit --hair short02
set -euo pipefail
[ $# -ge 5 ] || { sed -n 2,6p "$0" >&2; exit 2; }
build="$1" shot="$2" motion="$3" frame="$4" out="$5"
shift 5
work="$(mktemp -d "${TMPDIR:-/tmp}/kagami-before-after.XXXXXX")"
trap 'rm -rf "$work"' EXIT
[ -f "$shot" ] || { echo "before_after: no shot file $shot" >&2; exit 1; }
[ -f "$motion" ] || { echo "before_after: no motion file $motion" >&2; exit 1; }
common=(--frames "$frame" "$frame" "$@")
"$build/kagami-composite" "$shot" "$motion" -o "$work/before" "${common[@]}" \
  --no-erase --no-shadows --shutter 0 --grain 0 >"$work/before.log" 2>&1 ||
  { tail -5 "$work/before.log" >&2; exit 1; }
"$build/kagami-composite" "$shot" "$motion" -o "$work/after" "${common[@]}" >"$work/after.log" 2>&1 ||
  { tail -5 "$work/after.log" >&2; exit 1; }
# The footage's image of frame FRAME: FRAME - first_frame images in (the shot contract).
footage="$(dirname "$shot")/$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["footage"])' "$shot")"
index="$(python3 -c 'import json,sys; s=json.load(open(sys.argv[1])); print(int(sys.argv[2]) - s.get("first_frame", 1))' "$shot" "$frame")"
ffmpeg -v error -y -i "$footage" -vf "select=eq(n\\,$index)" -frames:v 1 "$work/footage.png"
name="$(printf '%04d.png' "$frame")"
ffmpeg -v error -y -i "$work/footage.png" -i "$work/before/$name" -i "$work/after/$name" \
  -filter_complex "[0:v][1:v][2:v]hstack=inputs=3" -q:v 3 "$out"
echo "before_after: $out (footage | before | after, frame $frame)"
