#!/usr/bin/env bash
# Runs a Python script in headless Blender with the build's staged add-on package (BUILD/addon,
# its native module inside) importable as `kagami`: how the tools that are not in the add-on zip
# (make_shot.py, score_composite.py) run. Plain-Python tools take the same PYTHONPATH.
# Usage: bash tools/run_in_blender.sh BUILD SCRIPT [ARG ...]   (BLENDER overrides the executable)
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: bash tools/run_in_blender.sh BUILD SCRIPT [ARG ...]" >&2
  exit 2
fi
build="$1"
script="$2"
shift 2
if [ ! -f "$build/addon/kagami/__init__.py" ]; then
  echo "run_in_blender: $build/addon/kagami: no staged add-on package (build the project first)" >&2
  exit 2
fi
PYTHONPATH="$(cd "$build" && pwd)/addon${PYTHONPATH:+:$PYTHONPATH}"
export PYTHONPATH
exec "${BLENDER:-blender}" --background --factory-startup -noaudio --python-exit-code 1 --python "$script" -- "$@"
