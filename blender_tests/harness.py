# Shared harness for tests that run inside a real headless Blender (Debian's blender, or the bpy
# module through bpy_runner.py): installs the add-on from the build's zip into a private folder,
# enables it as a user would, runs test_* functions.
import importlib
import importlib.abc
import importlib.util
import os
import shutil
import sys
import tempfile
import traceback

import addon_utils
import bpy

SOURCE_DIR = os.environ.get("KAGAMI_SOURCE_DIR", os.path.dirname(os.path.dirname(__file__)))
BUILD_DIR = os.environ.get("KAGAMI_BUILD_DIR", os.path.join(SOURCE_DIR, "build"))
ADDON_ZIP = os.environ.get("KAGAMI_ADDON_ZIP") or os.path.join(BUILD_DIR, "kagami-addon.zip")
SHARED_DIR = os.environ.get("KAGAMI_SHARED_DIR", os.path.join(os.path.dirname(SOURCE_DIR), "shared"))


# Blender 4.2+ installs the zip as an extension (its blender_manifest.toml), whose package is
# bl_ext.<repository>.kagami; 3.4-4.1 as a legacy add-on named kagami. ADDON_MODULE is the name
# Blender enables; tests import the add-on's modules as kagami.* either way (see _KagamiAlias).
AS_EXTENSION = bpy.app.version >= (4, 2, 0)
TEST_REPOSITORY = "kagami_tests"
ADDON_MODULE = f"bl_ext.{TEST_REPOSITORY}.kagami" if AS_EXTENSION else "kagami"
INSTALLED = {}


def _user_scripts_folder(scripts):
    """Point Blender's user scripts at `scripts`; returns the addon_install target naming it
    (3.6 replaced the one script_directory by a list of named script_directories)."""
    filepaths = bpy.context.preferences.filepaths
    if hasattr(filepaths, "script_directory"):
        filepaths.script_directory = scripts
        return "PREFS"
    entry = filepaths.script_directories.new()
    entry.directory = scripts
    return entry.name


def install_addon():
    """Install the zip into a throw-away folder, as an artist installs it from disk, and return
    the folder holding the installed package."""
    if not os.path.isfile(ADDON_ZIP):
        raise RuntimeError(f"add-on zip not found: {ADDON_ZIP} (build the 'addon_zip' target)")
    scripts = tempfile.mkdtemp(prefix="kagami-user-scripts-")
    if AS_EXTENSION:
        repos = bpy.context.preferences.extensions.repos
        if TEST_REPOSITORY not in [r.module for r in repos]:
            repos.new(name=TEST_REPOSITORY, module=TEST_REPOSITORY, custom_directory=scripts, source="USER")
        repo = next(r for r in repos if r.module == TEST_REPOSITORY)
        repo.use_custom_directory, repo.custom_directory = True, scripts
        result = bpy.ops.extensions.package_install_files(
            filepath=ADDON_ZIP, repo=TEST_REPOSITORY, enable_on_install=False
        )
        installed = os.path.join(scripts, "kagami")
    else:
        addons = os.path.join(scripts, "addons")
        os.makedirs(addons)
        target = _user_scripts_folder(scripts)
        if addons not in addon_utils.paths():
            sys.path.insert(0, addons)
        result = bpy.ops.preferences.addon_install(filepath=ADDON_ZIP, target=target)
        installed = os.path.join(addons, "kagami")
    if result != {"FINISHED"} or not os.path.isfile(os.path.join(installed, "__init__.py")):
        raise RuntimeError(f"installing {ADDON_ZIP} returned {result}, nothing at {installed}")
    INSTALLED["package"] = installed
    return installed


def remove_installed():
    """Remove the throw-away folder the zip was installed into (a few hundred MB per run; the
    loaded module needs no file of it any more)."""
    package = INSTALLED.pop("package", None)
    if package is not None:
        folder = os.path.dirname(package) if AS_EXTENSION else os.path.dirname(os.path.dirname(package))
        if os.path.basename(folder).startswith("kagami-user-scripts-"):
            shutil.rmtree(folder, ignore_errors=True)


def enable_addon():
    bpy.ops.preferences.addon_enable(module=ADDON_MODULE)
    if ADDON_MODULE not in bpy.context.preferences.addons:
        raise RuntimeError(f"the add-on {ADDON_MODULE} did not enable")


def disable_addon():
    bpy.ops.preferences.addon_disable(module=ADDON_MODULE)


def enabled():
    return ADDON_MODULE in bpy.context.preferences.addons


def forget_addon_modules():
    """Drop the add-on's modules (and their kagami.* aliases) so the next enable imports afresh."""
    for name in [
        m for m in sys.modules if m.split(".")[0] == "kagami" or m == ADDON_MODULE or m.startswith(ADDON_MODULE + ".")
    ]:
        del sys.modules[name]


class _KagamiAlias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """`import kagami.x` gives the installed add-on's own module ADDON_MODULE.x (one copy)."""

    def find_spec(self, fullname, path, target=None):
        # Only once the zip is installed: a suite without it imports the build's staged package.
        if ADDON_MODULE == "kagami" or "package" not in INSTALLED or fullname.split(".")[0] != "kagami":
            return None
        top = sys.modules.get("kagami")
        if top is not None and top.__name__ != ADDON_MODULE:  # a test's own kagami package
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        return importlib.import_module(ADDON_MODULE + spec.name[len("kagami") :])

    def exec_module(self, module):
        pass


sys.meta_path.insert(0, _KagamiAlias())


def blender_command():
    """The command that starts another headless Blender like this one: Blender's binary, or
    bpy_runner.py under this Python when this is the bpy module (whose binary_path is empty)."""
    if bpy.app.binary_path:
        return [bpy.app.binary_path]
    return [sys.executable, os.path.join(os.path.dirname(os.path.abspath(__file__)), "bpy_runner.py")]


def empty_scene():
    bpy.ops.wm.read_homefile(use_empty=True)


def error_message(call):
    """The error an operator reports (bpy.ops raises its ERROR report as RuntimeError)."""
    try:
        result = call()
    except RuntimeError as exc:
        return str(exc)
    raise AssertionError(f"expected an error report, got {result}")


def scene_from_shot(shot_path):
    """An empty scene with a shot's footage, camera and body brought in through the add-on's
    operators, as an artist does; returns (shot, rig)."""
    import json

    with open(shot_path, encoding="utf-8") as f:
        shot = json.load(f)
    empty_scene()
    bpy.context.scene.kagami.footage_first_frame = shot["first_frame"]
    footage = os.path.join(os.path.dirname(shot_path), shot["footage"])
    assert bpy.ops.kagami.import_footage(filepath=footage) == {"FINISHED"}
    assert bpy.ops.kagami.camera_from_shot(filepath=shot_path) == {"FINISHED"}
    assert bpy.ops.kagami.body_from_shot(filepath=shot_path) == {"FINISHED"}
    return shot, bpy.context.active_object


def run(namespace):
    """Run every test_* function of the calling module; exit non-zero if any failed."""
    tests = [(n, f) for n, f in sorted(namespace.items()) if n.startswith("test_") and callable(f)]
    failed = 0
    for name, fn in tests:
        try:
            fn()
            print(f"PASS {name}", flush=True)
        except Exception:  # a failing test is reported, the others still run
            failed += 1
            print(f"FAIL {name}", flush=True)
            traceback.print_exc()
    print(f"{len(tests) - failed} passed, {failed} failed", flush=True)
    remove_installed()
    if failed or not tests:
        sys.exit(1)
