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


def register():
    pass


def unregister():
    pass
