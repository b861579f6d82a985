# Smooth meshes driven by a Kagami body rig: a vertex group per link and an Armature modifier, as
# the ground-truth person and the dressing's body, garments and hair cards all use.
import bpy
import numpy as np

from ..core import retarget


def weighted_group(obj, name, weights, decimals):
    """A vertex group `name` on obj holding weights [n] rounded to `decimals` (one add() per
    distinct value, as Blender takes them; zero weights stay out of the group)."""
    vg = obj.vertex_groups.new(name=name)
    q = np.round(weights, decimals)
    for w in np.unique(q[q > 0]):
        vg.add(np.where(q == w)[0].tolist(), float(w), "REPLACE")
    return vg


def skinned_mesh(name, vertices, faces, face_uvs, weights, rig, collection, subdivide=True):
    """A smooth mesh skinned to the rig: vertices [n,3] in the rig's rest space, faces as lists of
    vertex indices, a UV per face corner, weights [n,17] over retarget.LINKS_17 (a vertex group
    per link), parented to the rig with an Armature modifier (and a render-only Subsurf level when
    `subdivide`). Linked into `collection`."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(np.asarray(vertices).tolist(), [], faces)
    mesh.update()
    uv = mesh.uv_layers.new(name="UVMap")
    for poly, corners in zip(mesh.polygons, face_uvs):
        for li, c in zip(poly.loop_indices, corners):
            uv.data[li].uv = c
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    obj = bpy.data.objects.new(name, mesh)
    collection.objects.link(obj)
    for li, link in enumerate(retarget.LINKS_17):
        weighted_group(obj, link, weights[:, li], decimals=3)
    obj.parent = rig
    mod = obj.modifiers.new("Armature", "ARMATURE")
    mod.object = rig
    mod.use_vertex_groups = True
    if subdivide:
        sub = obj.modifiers.new("Subsurf", "SUBSURF")
        sub.levels = 0
        sub.render_levels = 1
    return obj
