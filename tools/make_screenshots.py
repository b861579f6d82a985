# Captures the user guide's screenshots (docs/images/*.png) from Blender itself, with a window:
#   xvfb-run -a -s "-screen 0 1600x1000x24" blender --factory-startup -noaudio \
#       --enable-event-simulate --python tools/make_screenshots.py
# (KAGAMI_BUILD_DIR names the build whose kagami-addon.zip is installed; default ./build)
import os
import runpy
import sys

SOURCE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.argv = [
    sys.argv[0],
    "--",
    "--out",
    os.path.join(SOURCE_DIR, "docs", "images"),
    "--screenshots",
    "--result",
    os.path.join(os.environ.get("TMPDIR", "/tmp"), "kagami_screenshots_result.json"),
]
runpy.run_path(os.path.join(SOURCE_DIR, "blender_tests", "gui_walkthrough.py"), run_name="__main__")
