# Blender glue shared by the add-on and the ground-truth tool: rig and camera objects.
