# Runs a Blender script inside the `bpy` module (Blender as a Python module, the wheels from
# PyPI), taking the command line of a headless Blender:
#   python bpy_runner.py [--background|-b] [--factory-startup] [-noaudio] [--python-exit-code N]
#                        --python SCRIPT [-- ARGS...]
# The module has no command line of its own: this sets what the script sees as in Blender
# (sys.argv with "--", a factory-fresh empty session, user files in a private folder), runs it,
# and exits with the script's status, or N when it raised.
import os
import sys
import tempfile
import traceback


def parse(argv):
    script, exit_code, rest = None, 0, []
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--":
            rest = argv[i + 1 :]
            break
        if arg == "--python":
            script, i = argv[i + 1], i + 1
        elif arg == "--python-exit-code":
            exit_code, i = int(argv[i + 1]), i + 1
        elif arg not in ("--background", "-b", "--factory-startup", "-noaudio"):
            raise SystemExit(f"bpy_runner: unsupported argument {arg!r} (the bpy module runs headless scripts only)")
        i += 1
    if script is None:
        raise SystemExit("bpy_runner: no --python SCRIPT given")
    return script, exit_code, rest


def main():
    script, error_code, rest = parse(sys.argv[1:])
    # Blender reads and writes preferences, extensions and caches here instead of ~/.config.
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="kagami-bpy-user-"))
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    # What `blender -b --python SCRIPT -- ARGS` shows a script: Blender first, ARGS after "--".
    sys.argv = [sys.executable, "--background", "--python", script, "--"] + rest
    sys.path.insert(0, os.path.dirname(os.path.abspath(script)))
    status = 0
    try:
        with open(script, encoding="utf-8") as f:
            code = compile(f.read(), script, "exec")
        exec(code, {"__name__": "__main__", "__file__": script})
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
    except BaseException:
        traceback.print_exc()
        status = error_code
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)  # the module's own teardown at interpreter exit is not needed (and slow)


if __name__ == "__main__":
    main()
