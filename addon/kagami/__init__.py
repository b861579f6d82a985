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

# Blender's modules load on register(), so that `import kagami` works in any Python: the bpy-free
# kagami.core is then usable by scripts and tests with the package's parent folder on PYTHONPATH.


def _classes():
    from . import operators, panels, properties

    return properties.classes + operators.classes + panels.classes


def register():
    import bpy

    from .blender import compat

    problem = compat.version_problem()
    if compat.too_old():  # older versions fail in the add-on's imports, far from the reason
        raise RuntimeError(problem)
    if problem:
        print(f"Kagami: {problem}")
    from . import native, panels, properties

    for cls in _classes():
        bpy.utils.register_class(cls)
    properties.register_properties()
    panels.register_menus()
    if not native.available():
        print(f"Kagami: {native.load_error()} (operators that need the solver will say so)")


def unregister():
    import bpy

    from .blender import compat

    if compat.too_old():
        return
    from . import native, panels, properties

    panels.unregister_menus()
    properties.unregister_properties()
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
    native.reset()
