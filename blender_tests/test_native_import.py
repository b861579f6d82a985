# The native module imports inside Blender's Python, both from the installed add-on and directly.
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402


def test_import_from_installed_addon():
    harness.install_addon()
    harness.enable_addon()
    from kagami import kagami_native

    assert kagami_native.version().startswith("0.")


def test_import_from_staged_build():
    sys.path.insert(0, os.path.join(harness.BUILD_DIR, "addon", "kagami"))
    import kagami_native

    assert kagami_native.version().startswith("0.")


harness.run(globals())
