# Renders the dressing's hair cards on a created body's head, as the earlier banded cards
# (before) and as the strand material (after), for docs/dressing.md. Run in headless Blender:
#   bash tools/run_in_blender.sh build tools/render_hair.py -o docs/img/hair_before_after.jpg
#        [--hair short02 long01] [--size 220] [--samples 24] [--colour 0.22,0.13,0.07]
# Rows: the cards before, after in the seed's colour, and (with --colour) after in that colour.
import argparse
import math
import os
import sys
import tempfile

import bpy
import numpy as np
from mathutils import Vector

import kagami
from kagami.blender import composite, dress, images, materials
from kagami.core import hair as hair_core


def parse_args(argv):
    p = argparse.ArgumentParser(prog="render_hair", description="hair cards before/after, on the head")
    p.add_argument("-o", "--output", required=True, help="the picture (.jpg or .png): before on top, after below")
    p.add_argument("--hair", nargs="+", default=["short02", "long01"], help="hairstyles, one column each")
    p.add_argument("--size", type=int, default=220, help="pixels per view (square)")
    p.add_argument("--samples", type=int, default=24)
    p.add_argument("--seed", type=int, default=3, help="the hair colour seed of the cards before")
    p.add_argument("--colour", default=None, help="R,G,B of a third row of cards after")
    return p.parse_args(argv)


def head_scene(samples, size):
    bpy.ops.wm.read_homefile(use_empty=True)
    kagami.register()
    assert bpy.ops.kagami.create_body(height=1.75, mass=70.0) == {"FINISHED"}
    rig = bpy.context.active_object
    scene = bpy.context.scene
    composite.use_cycles_cpu(scene, samples)
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    composite.grey_sky(scene, 0.5)
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(40), 0.0, math.radians(30))
    scene.collection.objects.link(sun)
    return scene, rig


def place_camera(scene, head, azimuth):
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.lens = 85
    a = math.radians(azimuth)
    cam.location = head + Vector((1.3 * math.sin(a), -1.3 * math.cos(a), 0.05))
    cam.rotation_euler = (head - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(cam)
    scene.camera = cam


def _cards(obj):
    mesh = obj.data
    v = np.array([obj.matrix_world @ p.co for p in mesh.vertices])
    uv = mesh.uv_layers["UVMap"].data
    faces = [list(p.vertices) for p in mesh.polygons]
    face_uvs = [[tuple(uv[i].uv) for i in p.loop_indices] for p in mesh.polygons]
    return v, faces, face_uvs


def render(scene, path):
    scene.render.filepath = path
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    bpy.ops.render.render(write_still=True)
    return images.load_pixels(path)[:, :, :3]


def save(rows, path):
    pic = np.concatenate([np.concatenate(r, axis=1) for r in rows], axis=0)
    h, w, _ = pic.shape
    img = bpy.data.images.new("hair", w, h)
    rgba = np.concatenate([pic, np.ones((h, w, 1), np.float32)], axis=2)[::-1]
    img.pixels.foreach_set(rgba.ravel())
    img.filepath_raw = path
    img.file_format = "JPEG" if path.lower().endswith((".jpg", ".jpeg")) else "PNG"
    bpy.context.scene.render.image_settings.quality = 88
    img.save()


def main(argv):
    args = parse_args(argv)
    scene, rig = head_scene(args.samples, args.size)
    colour = hair_core.parse_colour(args.colour, "--colour") if args.colour else None
    before, after, coloured = [], [], []
    with tempfile.TemporaryDirectory(prefix="kagami-hair-") as tmp:
        for k, style in enumerate(args.hair):
            objs = dress.dress(bpy.context, rig, garment=None, hair=style, seed=args.seed, simulate=False)
            objs["skin"].data.materials[0] = materials.plain_material("head", (0.62, 0.45, 0.36, 1.0))
            hair = objs["hair"]
            head = sum((Vector(c) for c in hair.bound_box), Vector()) / 8.0
            head = hair.matrix_world @ head - Vector((0.0, 0.0, 0.02))
            place_camera(scene, head, 35.0 if k % 2 == 0 else 150.0)
            after.append(render(scene, os.path.join(tmp, f"after{k}.png")))
            if colour is not None:
                hair.data.materials[0] = materials.hair_material(colour, hair_core.uv_metres(*_cards(hair)))
                coloured.append(render(scene, os.path.join(tmp, f"colour{k}.png")))
            v = np.array([hair.matrix_world @ p.co for p in hair.data.vertices])
            hair.data.materials[0] = materials.hair_card_material(args.seed, tuple(np.ptp(v, axis=0)))
            keep = scene.cycles.transparent_max_bounces
            scene.cycles.transparent_max_bounces = 8  # Blender's default, as the composite had it
            before.append(render(scene, os.path.join(tmp, f"before{k}.png")))
            scene.cycles.transparent_max_bounces = keep
            print(f"render_hair: {style} done", flush=True)
    save([before, after] + ([coloured] if coloured else []), os.path.abspath(args.output))
    print(f"render_hair: wrote {args.output}")


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else [])
