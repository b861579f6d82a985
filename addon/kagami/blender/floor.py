# The shot's floor as an object the artist sees over the footage and moves: a horizontal grid
# (wire, drawn in front, not rendered) whose height the shot file carries as "floor": {"z": h}.
# The solve holds the feet on it (instead of on the lowest keyed joints); Camera from Person puts
# the floor at z = 0, where the grid starts.
import math

import bpy

FLOOR_TAG = "kagami_floor"
SIZE = 10.0  # m across
CELLS = 10


class FloorError(ValueError):
    pass


def find_floor(scene):
    """The scene's floor object, or None."""
    for obj in scene.objects:
        if obj.get(FLOOR_TAG):
            return obj
    return None


def _grid_mesh(name):
    half, n = SIZE / 2, CELLS
    verts = [(-half + SIZE * i / n, -half + SIZE * j / n, 0.0) for j in range(n + 1) for i in range(n + 1)]
    faces = [
        (j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i)
        for j in range(n)
        for i in range(n)
    ]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    return mesh


def ensure_floor(context, z=0.0):
    """The scene's floor, made at height `z` (metres) when there is none; returns (object, created)."""
    scene = context.scene
    floor = find_floor(scene)
    if floor is not None:
        return floor, False
    floor = bpy.data.objects.new("KagamiFloor", _grid_mesh("KagamiFloor"))
    floor[FLOOR_TAG] = True
    floor.location = (0.0, 0.0, float(z))
    floor.display_type = "WIRE"
    floor.show_in_front = True  # over the camera's footage background
    floor.hide_render = True
    floor.lock_rotation = (True, True, True)  # a horizontal plane: only its height counts
    floor.lock_location = (True, True, False)
    scene.collection.objects.link(floor)
    return floor, True


def floor_height(scene):
    """The floor's height (world z, m) for the shot file, or None without a floor object.
    FloorError when it is tilted (the solve takes a horizontal floor only)."""
    floor = find_floor(scene)
    if floor is None:
        return None
    m = floor.matrix_world
    up = m.to_3x3().col[2].normalized()
    if up.z < math.cos(math.radians(1.0)):
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, up.z))))
        raise FloorError(
            f"the floor '{floor.name}' is tilted by {tilt:.1f}°: the solve takes a horizontal floor "
            "(clear its rotation, Alt R, and move it up or down only)"
        )
    return float(m.translation.z)
