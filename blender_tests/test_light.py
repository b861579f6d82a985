# The composite's light estimated from the footage, in a real Blender: a dressed body rendered
# under a sun of known direction and strength and a grey world is the footage; Estimate Light
# must find the sun within a few degrees and its strength and the ambient within the albedo's
# share, Set Up Composite must light the dressing with the estimate, and a scene it cannot read
# is one message.
import math
import os
import sys
import tempfile

import bpy
import numpy as np
from mathutils import Vector

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

OUT = os.path.join(harness.BUILD_DIR, "test_light")
TOWARDS = Vector((0.55, -0.62, 0.56)).normalized()  # the sun, from the camera's right and above
SUN, AMBIENT, ALBEDO = 4.0, 0.25, 0.4


def _lambertian(albedo):
    """A matte grey exactly as the estimate models it (the Principled BSDF adds a specular sheen)."""
    from kagami.blender import compat

    mat = bpy.data.materials.new("matte grey")
    nt = compat.use_nodes(mat)
    nt.nodes.clear()
    diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (albedo, albedo, albedo, 1.0)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(diffuse.outputs["BSDF"], out.inputs["Surface"])
    return mat


def _footage_scene():
    """A dressed created body, lit by the known sun and world, rendered into two PNG frames and
    imported as the footage; the sun is removed again (the composite must find it)."""
    from kagami.blender import compat, dress

    harness.empty_scene()
    assert bpy.ops.kagami.create_body(height=1.75, mass=70.0) == {"FINISHED"}
    rig = bpy.context.active_object
    scene = bpy.context.scene
    dress.dress(bpy.context, rig, garment=None, hair=None, simulate=False)
    skin = dress.commit(rig)["skin"]
    holdout = skin.data.materials[0]
    skin.data.materials[0] = _lambertian(ALBEDO)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location = (0.8, -4.2, 1.0)
    cam.rotation_euler = (Vector((0.0, 0.0, 0.95)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = bpy.data.objects.new("truth sun", bpy.data.lights.new("truth sun", "SUN"))
    sun.data.energy = SUN
    sun.data.angle = math.radians(2.0)
    sun.rotation_euler = TOWARDS.to_track_quat("Z", "Y").to_euler()
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("truth world")
    bg = compat.use_nodes(world).nodes["Background"]
    bg.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    bg.inputs["Strength"].default_value = AMBIENT
    scene.world = world
    r = scene.render
    r.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.use_denoising, scene.cycles.device = 8, False, "CPU"
    scene.view_settings.view_transform = "Standard"
    r.resolution_x, r.resolution_y, r.resolution_percentage = 160, 120, 100
    r.image_settings.file_format = "PNG"
    frames = os.path.join(tempfile.mkdtemp(prefix="light-", dir=OUT), "")
    for f in (1, 2):
        scene.frame_set(f)
        r.filepath = os.path.join(frames, f"{f:04d}.png")
        bpy.ops.render.render(write_still=True)
    skin.data.materials[0] = holdout
    bpy.data.objects.remove(sun)
    assert bpy.ops.kagami.import_footage(filepath=os.path.join(frames, "0001.png")) == {"FINISHED"}
    scene.frame_start, scene.frame_end = 1, 2
    return scene


DIRECTION_BOUND = 7.0  # degrees


def test_1_estimate_light_finds_the_sun():
    scene = _footage_scene()
    assert bpy.ops.kagami.estimate_light() == {"FINISHED"}
    s = scene.kagami
    error = math.degrees(Vector(s.light_direction).normalized().angle(TOWARDS))
    print(
        f"estimate: direction off by {error:.2f} deg, strength {s.light_strength:.2f} (truth {SUN}), "
        f"ambient {tuple(round(x, 3) for x in s.light_ambient)} (truth {AMBIENT})"
    )
    # 3.84° in Debian's 3.4, 5.31° in the 5.3.1 bpy module (Cycles differs slightly between them).
    assert error < DIRECTION_BOUND, (tuple(s.light_direction), error)
    assert s.light_source == "MANUAL"  # set to the estimate, to adjust from there
    assert abs(s.light_strength / SUN - 1.0) < 0.25, s.light_strength
    assert all(abs(a / AMBIENT - 1.0) < 0.35 for a in s.light_ambient), tuple(s.light_ambient)
    assert max(s.light_colour) == 1.0 and min(s.light_colour) > 0.9, tuple(s.light_colour)  # a white sun

    # Set Up Composite, light Estimated: the dressing's sun and world are the estimate.
    s.light_source = "ESTIMATED"
    s.light_direction = (0.0, 0.0, 1.0)
    assert bpy.ops.kagami.setup_composite() == {"FINISHED"}
    key = scene.objects["Kagami Key Light"]
    towards = key.matrix_world.to_3x3() @ Vector((0.0, 0.0, 1.0))
    assert math.degrees(towards.angle(TOWARDS)) < DIRECTION_BOUND, tuple(towards)
    assert abs(key.data.energy - s.light_strength) < 1e-6
    assert scene["kagami_light"]["source"] == "estimated"
    # The artist's value wins in Manual, and the key light follows the panel at once.
    s.light_source = "MANUAL"
    s.light_strength = 1.5
    assert key.data.energy == 1.5
    s.light_direction = (0.0, -1.0, 0.0)
    bpy.context.view_layer.update()
    towards = key.matrix_world.to_3x3() @ Vector((0.0, 0.0, 1.0))
    assert math.degrees(towards.angle(Vector((0.0, -1.0, 0.0)))) < 0.1, tuple(towards)


def test_2_without_dressing_or_footage_one_message():
    harness.empty_scene()
    assert "rig" in harness.error_message(lambda: bpy.ops.kagami.estimate_light()).lower()
    assert bpy.ops.kagami.create_body(height=1.75, mass=70.0) == {"FINISHED"}
    message = harness.error_message(lambda: bpy.ops.kagami.estimate_light())
    assert "footage" in message.lower() or "dressed" in message.lower(), message


harness.install_addon()
harness.enable_addon()
os.makedirs(OUT, exist_ok=True)
tempfile.tempdir = OUT
harness.run(globals())
