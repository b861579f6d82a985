# Kagami: puts virtual clothes and hair on a person in video; Blender add-on entry point.
bl_info = {
    "name": "Kagami",
    "author": "Kagami developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "3D View > Sidebar > Kagami",
    "description": "Solve a person's 3D motion from footage, dress it with cloth and hair, composite",
    "category": "Animation",
}

import bpy  # noqa: E402

from .blender import compat  # noqa: E402

if not compat.too_old():  # older versions fail in these imports, far from the reason
    from . import native, operators, panels, properties  # noqa: E402

    classes = properties.classes + operators.classes + panels.classes


def register():
    problem = compat.version_problem()
    if compat.too_old():
        raise RuntimeError(problem)
    if problem:
        print(f"Kagami: {problem}")
    for cls in classes:
        bpy.utils.register_class(cls)
    properties.register_properties()
    panels.register_menus()
    if not native.available():
        print(f"Kagami: {native.load_error()} (operators that need the solver will say so)")


def unregister():
    if compat.too_old():
        return
    panels.unregister_menus()
    properties.unregister_properties()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
    native.reset()
