# The add-on installs from the build's zip, enables, disables leaving Blender clean, enables
# again, and still enables (with clear messages) when its native module cannot load.
import glob
import os
import sys

import addon_utils
import bpy

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

PANELS = ("KAGAMI_PT_footage", "KAGAMI_PT_body", "KAGAMI_PT_solve", "KAGAMI_PT_dress", "KAGAMI_PT_files")
OPERATORS = (
    "import_footage",
    "set_camera_intrinsics",
    "camera_from_shot",
    "create_body",
    "body_from_shot",
    "set_link_length",
    "store_body",
    "update_overlay",
    "remove_overlay",
    "solve",
    "show_action",
    "export_shot",
    "import_motion",
    "export_motion",
    "dress",
    "undress",
    "setup_composite",
    "estimate_light",
)
STATE = {}


def _kagami_types():
    return sorted(n for n in dir(bpy.types) if n.startswith(("KAGAMI_", "KagamiScene")))


def _menu_hooks():
    """Names of the draw functions appended to the menus F3 searches and File > Import/Export."""
    names = []
    for menu in ("VIEW3D_MT_object", "VIEW3D_MT_pose", "TOPBAR_MT_file_import", "TOPBAR_MT_file_export"):
        draw_funcs = (
            getattr(bpy.types, menu).draw._draw_funcs if hasattr(getattr(bpy.types, menu).draw, "_draw_funcs") else []
        )
        names += [
            f"{menu}:{f.__module__}.{f.__name__}" for f in draw_funcs if f.__module__.startswith(harness.ADDON_MODULE)
        ]
    return names


def _assert_enabled():
    assert harness.enabled()
    assert len(_menu_hooks()) == 4, _menu_hooks()
    assert hasattr(bpy.types, "KAGAMI_MT_main")
    for name in PANELS:
        panel = getattr(bpy.types, name)
        assert panel.bl_space_type == "VIEW_3D" and panel.bl_region_type == "UI" and panel.bl_category == "Kagami"
    for op in OPERATORS:
        rna = getattr(bpy.ops.kagami, op).get_rna_type()
        assert rna.description, f"kagami.{op} has no tooltip"
        for prop in rna.properties:
            if prop.identifier not in ("rna_type",) and not prop.is_hidden:
                assert prop.description, f"kagami.{op}.{prop.identifier} has no tooltip"
    assert hasattr(bpy.types.Scene, "kagami") and hasattr(bpy.types.Bone, "kagami_radius")
    for prop in bpy.types.Scene.bl_rna.properties["kagami"].fixed_type.properties:
        if prop.identifier != "rna_type":
            assert prop.description, f"scene.kagami.{prop.identifier} has no tooltip"


def _assert_clean(before):
    assert not harness.enabled()
    assert _kagami_types() == before, f"left over after disable: {set(_kagami_types()) - set(before)}"
    assert not hasattr(bpy.types.Scene, "kagami"), "Scene.kagami left over"
    assert not hasattr(bpy.types.Bone, "kagami_radius"), "Bone.kagami_radius left over"
    assert _menu_hooks() == [], f"menu entries left over: {_menu_hooks()}"
    assert not hasattr(bpy.ops.kagami, "solve") or "solve" not in dir(bpy.ops.kagami)


def test_1_install_enable_disable_enable():
    harness.empty_scene()
    before = _kagami_types()
    STATE["package"] = harness.install_addon()
    harness.enable_addon()
    _assert_enabled()
    assert bpy.ops.kagami.create_body() == {"FINISHED"}
    harness.disable_addon()
    _assert_clean(before)
    harness.enable_addon()
    _assert_enabled()
    harness.empty_scene()
    assert bpy.ops.kagami.create_body() == {"FINISHED"}
    rig = bpy.context.active_object
    assert rig.type == "ARMATURE" and len(rig.data.bones) == 17
    harness.disable_addon()
    _assert_clean(before)


def test_2_enables_without_native_module():
    addon_dir = STATE["package"]
    libraries = glob.glob(os.path.join(addon_dir, "kagami_native*.so"))
    assert libraries, f"no native module in the installed add-on {addon_dir}"
    for lib in libraries:
        os.rename(lib, lib + ".hidden")
    harness.forget_addon_modules()
    try:
        harness.empty_scene()
        harness.enable_addon()
        _assert_enabled()
        message = harness.error_message(lambda: bpy.ops.kagami.create_body())
        assert "Kagami's native module is missing or failed to load:" in message, message
        assert "Traceback" not in message
        harness.disable_addon()
    finally:
        for lib in libraries:
            os.rename(lib + ".hidden", lib)
        harness.forget_addon_modules()
    addon_utils.modules_refresh()


harness.run(globals())
