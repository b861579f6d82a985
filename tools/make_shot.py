# Ground-truth footage: retargets a BVH onto the skinned, clothed MakeHuman body, renders it with
# Cycles on the CPU and writes footage.mp4, shot.json (kagami-shot/1) and truth.json (kagami-motion/1).
"""Make a ground-truth shot from a BVH file. Run inside headless Blender, with the folder holding
the kagami package (build/addon, where the build stages it with its native module) on PYTHONPATH:

    PYTHONPATH=build/addon blender -b --factory-startup -noaudio --python tools/make_shot.py -- \\
        --bvh ../shared/data/bvh/cmu_131_01.bvh --out /tmp/walk --frames 560 916 --step 4

Frame mapping: BVH frames are the MOTION rows counted from 0; footage frame f (numbered from
first_frame = 1) shows BVH frame  A + (f − 1)·step,  for A the first of --frames. The footage's
fps is the BVH's rate divided by the step (120 Hz, step 4 -> 30 fps).
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time

import bpy
import numpy as np
from mathutils import Vector

from kagami import native
from kagami.blender import camera as camera_glue
from kagami.blender import compat
from kagami.blender import composite
from kagami.blender import materials
from kagami.blender import rig as rig_glue
from kagami.blender.mesh import skinned_mesh
from kagami.core import bvh as bvh_io
from kagami.core import dress as dress_core
from kagami.core import makehuman
from kagami.core import pose_math, retarget

TRUTH_TOLERANCE_M = 1e-4  # posed rig vs contract FK
HAIRS = list(dress_core.HAIRS)  # --hair: <assets>/hair/<name>.mhclo (CC0)
GARMENTS = {k: stem for k, (stem, _) in dress_core.GARMENTS.items()}  # --clothes: <assets>/clothes (CC0)


class ShotOptionError(ValueError):
    pass


def parse_args(argv):
    p = argparse.ArgumentParser(
        prog="make_shot.py",
        description="Render ground-truth footage of a BVH motion on a clothed body "
        "(writes DIR/footage.mp4, DIR/shot.json, DIR/truth.json).",
    )
    p.add_argument("--bvh", required=True, help="BVH file (CMU skeleton)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument(
        "--frames",
        type=int,
        nargs=2,
        metavar=("A", "B"),
        help="BVH frame range, 0-based inclusive (default: the whole file)",
    )
    p.add_argument("--step", type=int, default=4, help="BVH frames per footage frame (default 4)")
    p.add_argument(
        "--key-every", type=int, default=10, help="a keyframe every K footage frames, first and last included"
    )
    p.add_argument(
        "--key-noise-deg",
        type=float,
        default=0.0,
        help="rotate every keyed rotation by this angle about a random axis (artist's imperfect keys)",
    )
    p.add_argument("--key-noise-mm", type=float, default=0.0, help="random offset of the keyed root position (mm)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--focal-px", type=float, default=None, help="focal length in pixels (default 1.15 × width)")
    p.add_argument("--samples", type=int, default=16, help="Cycles samples per pixel")
    p.add_argument("--seed", type=int, default=1, help="seed of clothes, noise, occluder and Cycles")
    p.add_argument(
        "--camera-distance", type=float, default=None, help="m from the motion's centre (default: fit the motion)"
    )
    p.add_argument("--camera-height", type=float, default=1.4, help="camera height above the floor (m)")
    p.add_argument(
        "--camera-azimuth",
        type=float,
        default=30.0,
        help="degrees about Z; 0 = in front of the body's rest facing (-Y), 90 = its left side",
    )
    p.add_argument(
        "--occluder",
        choices=["none", "pole", "person"],
        default="none",
        help="something crossing in front of the camera during the clip",
    )
    p.add_argument("--light-change", action="store_true", help="the key light dims and warms mid-clip")
    p.add_argument("--key-energy", type=float, default=2.6, help="the key sun's strength (W/m²)")
    p.add_argument("--key-elevation", type=float, default=40.0, help="the key sun's elevation (degrees)")
    p.add_argument(
        "--key-azimuth", type=float, default=35.0, help="the key sun's azimuth (degrees) from the camera's azimuth"
    )
    p.add_argument("--fill-energy", type=float, default=300.0, help="the fill area light's power (W; 0: no fill)")
    p.add_argument("--sky", type=float, default=0.6, help="the grey sky's strength")
    p.add_argument(
        "--arm-raises",
        action="store_true",
        help="add to the BVH's motion a left arm raised out to the side and the right arm "
        "forwards and up, in turn (1.7 s), and a trunk bending to and fro (2.3 s)",
    )
    p.add_argument(
        "--background",
        choices=["plate", "clutter", "none"],
        default="plate",
        help="plate: floor and wall; clutter: plus random objects; none: transparent (alpha)",
    )
    p.add_argument("--body-mesh", choices=["makehuman"], default="makehuman")
    p.add_argument(
        "--hair",
        choices=HAIRS + ["paint"],
        default="short02",
        help="MakeHuman hair-card mesh fitted to the head, or paint: hair painted on the scalp only",
    )
    p.add_argument(
        "--clothes",
        choices=sorted(GARMENTS) + ["paint"],
        default="casual",
        help="MakeHuman garment fitted to the body (procedural textures), or paint: "
        "clothes as textured regions of the skin only",
    )
    p.add_argument("--assets", default=None, help="MakeHuman asset folder (default ../shared/assets/makehuman)")
    p.add_argument("--mass", type=float, default=70.0, help="body mass (kg) for the link masses")
    p.add_argument("--keep-frames", action="store_true", help="keep the rendered PNG frames in DIR/frames")
    p.add_argument("--png-only", action="store_true", help="no video: the shot's footage is DIR/frames/%%04d.png")
    p.add_argument("--blend", default=None, help="also save the scene to this .blend")
    a = p.parse_args(argv)
    if not os.path.isfile(a.bvh):
        raise ShotOptionError(f"--bvh: no such file: {a.bvh}")
    if a.step < 1:
        raise ShotOptionError(f"--step must be >= 1, got {a.step}")
    if a.key_every < 1:
        raise ShotOptionError(f"--key-every must be >= 1, got {a.key_every}")
    if not (16 <= a.width <= 4096 and 16 <= a.height <= 4096):
        raise ShotOptionError(f"--width/--height must be 16..4096, got {a.width}x{a.height}")
    if a.samples < 1:
        raise ShotOptionError(f"--samples must be >= 1, got {a.samples}")
    if a.key_noise_deg < 0 or a.key_noise_mm < 0:
        raise ShotOptionError("--key-noise-deg/--key-noise-mm must be >= 0")
    if a.camera_distance is not None and a.camera_distance <= 0.3:
        raise ShotOptionError(f"--camera-distance must be > 0.3 m, got {a.camera_distance}")
    return a


def footage_to_bvh_frame(f, first_bvh_frame, step, first_frame=1):
    """The documented mapping: footage frame f shows BVH frame A + (f − first_frame)·step."""
    return first_bvh_frame + (f - first_frame) * step


# --------------------------------------------------------------------------------- scene
def reset_scene(args):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    composite.use_cycles_cpu(scene, args.samples)
    cy = scene.cycles
    cy.seed = args.seed
    cy.use_adaptive_sampling = False
    cy.diffuse_bounces = 2
    cy.glossy_bounces = 1
    cy.transmission_bounces = 1
    cy.transparent_max_bounces = 2
    scene.render.film_transparent = args.background == "none"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGBA" if args.background == "none" else "RGB"
    scene.render.use_motion_blur = False
    composite.grey_sky(scene, args.sky, name="kagami_world")
    return scene


def build_body_mesh(mh, rig, scene):
    return skinned_mesh("kagami_person", mh.vertices, mh.faces, mh.face_uvs, mh.weights, rig, scene.collection)


def build_hair(hair, rig, scene, seed):
    """Hair cards fitted to the head (skinned like the body), with a strand material."""
    obj = skinned_mesh(
        "kagami_hair_" + hair.name,
        hair.vertices,
        hair.faces,
        hair.face_uvs,
        hair.weights,
        rig,
        scene.collection,
        subdivide=False,
    )
    v = hair.vertices
    obj.data.materials.append(materials.hair_card_material(seed, tuple(float(x) for x in (v.max(0) - v.min(0)))))
    return obj


def build_garment(garment, rig, scene, seed):
    """The fitted MakeHuman garment, skinned like the body; its upper piece takes the shirt
    material, the lower the trousers (the garments are two connected pieces: top and bottom)."""
    obj = skinned_mesh(
        "kagami_" + garment.name,
        garment.vertices,
        garment.faces,
        garment.face_uvs,
        garment.weights,
        rig,
        scene.collection,
    )
    v = garment.vertices
    mats = materials.clothing_materials(seed, tuple(float(x) for x in (v.max(0) - v.min(0))))
    obj.data.materials.append(mats["shirt"])
    obj.data.materials.append(mats["trousers"])
    index = dress_core.lower_piece(v, garment.faces)
    obj.data.polygons.foreach_set("material_index", index)
    obj.data.update()
    return obj


def assign_clothes(obj, mh, seed):
    """Face regions -> shirt / trousers / shoes / skin / hair, from each face's dominant link."""
    verts = mh.vertices
    size = tuple(float(x) for x in (verts.max(0) - verts.min(0)))
    mats = materials.clothing_materials(seed, size)
    order = ["skin", "shirt", "trousers", "shoes", "hair"]
    for name in order:
        obj.data.materials.append(mats[name])
    body = mh.body
    _, joints, tips = pose_math.world_frames(body, pose_math.identity_pose(body, body["rest_root_position"]))
    names = retarget.LINKS_17
    j = {n: joints[i] for i, n in enumerate(names)}
    t = {n: tips[i] for i, n in enumerate(names)}
    waist_z = j["spine"][2] - 0.03
    head_len = np.linalg.norm(t["head"] - j["head"])
    dominant = np.argmax(mh.weights, axis=1)
    index = []
    for face in mh.faces:
        pts = verts[face]
        c = pts.mean(axis=0)
        link = names[np.bincount(dominant[face]).argmax()]
        if link == "head":
            hair = c[2] > j["head"][2] + 0.62 * head_len or (
                c[1] > j["head"][1] + 0.02 and c[2] > j["head"][2] + 0.12 * head_len
            )
            region = "hair" if hair else "skin"
        elif link in ("neck", "hand_l", "hand_r", "forearm_l", "forearm_r"):
            region = "skin"
        elif link.startswith("upperarm"):
            axis = t[link] - j[link]
            s = float((c - j[link]) @ axis / (axis @ axis))
            region = "shirt" if s < 0.65 else "skin"
        elif link in ("chest", "spine", "pelvis"):
            region = "shirt" if c[2] > waist_z else "trousers"
        elif link.startswith("foot"):
            region = "shoes"
        elif link.startswith("shin"):
            side = link[-1]
            region = "shoes" if c[2] < j["foot_" + side][2] + 0.035 else "trousers"
        else:
            region = "trousers"
        index.append(order.index(region))
    obj.data.polygons.foreach_set("material_index", index)
    obj.data.update()
    return mats


def add_lights(scene, target, args, frames):
    key_data = bpy.data.lights.new("kagami_key", "SUN")
    key_data.energy = args.key_energy
    key_data.angle = math.radians(8.0)
    key = bpy.data.objects.new("kagami_key", key_data)
    key.rotation_euler = (
        math.radians(90 - args.key_elevation),
        0.0,
        math.radians(args.key_azimuth + args.camera_azimuth),
    )
    scene.collection.objects.link(key)
    if args.fill_energy > 0:
        fill_data = bpy.data.lights.new("kagami_fill", "AREA")
        fill_data.energy = args.fill_energy
        fill_data.size = 3.0
        fill = bpy.data.objects.new("kagami_fill", fill_data)
        az = math.radians(args.camera_azimuth - 70)
        fill.location = Vector((target[0] + 4 * math.sin(az), target[1] - 4 * math.cos(az), 2.5))
        direction = Vector(target) - fill.location
        fill.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
        scene.collection.objects.link(fill)
    if args.light_change:
        # A cloud passes: the key dims to a quarter and warms between 30 % and 70 % of the clip.
        f0, f1 = frames[0], frames[-1]
        span = max(1, f1 - f0)
        for frac, energy, colour in (
            (0.0, args.key_energy, (1, 1, 1)),
            (0.3, args.key_energy, (1, 1, 1)),
            (0.45, 0.27 * args.key_energy, (1, 0.8, 0.6)),
            (0.6, 0.27 * args.key_energy, (1, 0.8, 0.6)),
            (0.75, args.key_energy, (1, 1, 1)),
            (1.0, args.key_energy, (1, 1, 1)),
        ):
            f = f0 + frac * span
            key_data.energy = energy
            key_data.color = colour
            key_data.keyframe_insert("energy", frame=f)
            key_data.keyframe_insert("color", frame=f)
    return key


def add_background(scene, kind, center, camera_eye, seed):
    if kind == "none":
        return []
    rng = np.random.default_rng(seed + 101)
    objs = []
    bpy.ops.mesh.primitive_plane_add(size=30.0, location=(center[0], center[1], 0.0))
    floor = bpy.context.object
    floor.name = "kagami_floor"
    floor.data.materials.append(materials.plain_material("kagami_floor", (0.45, 0.42, 0.38, 1), "tiles", 1.5, seed))
    objs.append(floor)
    # Back wall: behind the motion as seen from the camera.
    view = np.asarray(center) - np.asarray(camera_eye)
    view[2] = 0.0
    view /= np.linalg.norm(view)
    wall_pos = np.asarray(center) + view * 3.5
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(wall_pos[0], wall_pos[1], 2.0))
    wall = bpy.context.object
    wall.name = "kagami_wall"
    wall.scale = (16.0, 4.0, 1.0)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)  # texture in metres
    wall.data.materials.append(materials.plain_material("kagami_wall", (0.6, 0.35, 0.25, 1), "bricks", 2.0, seed))
    # The plane's normal (+Z) must face the camera: track -view.
    wall.rotation_euler = Vector((-view).tolist()).to_track_quat("Z", "Y").to_euler()
    objs.append(wall)
    if kind == "clutter":
        side = np.cross(view, [0.0, 0.0, 1.0])
        for i in range(26):
            depth = rng.uniform(1.6, 3.3)
            lateral = rng.uniform(-4.5, 4.5)
            if abs(lateral) < 0.5 and depth < 2.2:
                lateral += 1.2 * np.sign(lateral or 1.0)
            p = np.asarray(center) + view * depth + side * lateral
            s = rng.uniform(0.15, 0.6)
            shape = rng.choice(["cube", "cylinder", "sphere"])
            loc = (p[0], p[1], s)
            if shape == "cube":
                bpy.ops.mesh.primitive_cube_add(size=2 * s, location=loc, rotation=(0, 0, rng.uniform(0, 3)))
            elif shape == "cylinder":
                bpy.ops.mesh.primitive_cylinder_add(radius=s * 0.6, depth=2 * s, location=loc)
            else:
                bpy.ops.mesh.primitive_uv_sphere_add(radius=s, location=loc)
            o = bpy.context.object
            o.name = f"kagami_clutter_{i}"
            colour = tuple(rng.uniform(0.1, 0.9, 3)) + (1.0,)
            pattern = rng.choice(["checker", "noise", "bricks", None])
            o.data.materials.append(materials.plain_material(o.name, colour, pattern, rng.uniform(2, 8), seed + i))
            objs.append(o)
    return objs


def add_occluder(scene, kind, camera_eye, target, frames, seed):
    """A pole or a passer-by crossing the view between the camera and the person."""
    if kind == "none":
        return None
    rng = np.random.default_rng(seed + 7)
    eye = np.asarray(camera_eye)
    tgt = np.asarray(target)
    view = tgt - eye
    view[2] = 0.0
    dist = np.linalg.norm(view)
    view /= dist
    side = np.cross(view, [0.0, 0.0, 1.0])
    depth = dist * (0.45 if kind == "pole" else 0.7)
    half = depth * 0.6  # about the half-width of the view at that depth
    base = eye + view * depth
    base[2] = 0.0
    if kind == "pole":
        bpy.ops.mesh.primitive_cylinder_add(radius=0.05, depth=3.0, location=(0, 0, 1.5))
        occ = bpy.context.object
        occ.data.materials.append(materials.plain_material("kagami_pole", (0.7, 0.7, 0.72, 1), "noise", 30.0, seed))
    else:
        parts = []
        mat_body = materials.plain_material(
            "kagami_passerby", tuple(rng.uniform(0.1, 0.8, 3)) + (1,), "checker", 12.0, seed
        )
        mat_legs = materials.plain_material(
            "kagami_passerby_legs", tuple(rng.uniform(0.05, 0.4, 3)) + (1,), "noise", 20.0, seed
        )
        mat_skin = materials.plain_material("kagami_passerby_skin", (0.7, 0.5, 0.4, 1), "noise", 30.0, seed)
        # A stylised pedestrian, 1.75 m: flattened torso, arms, legs, neck and head.
        for loc, radius, length, scale_y, mat in (
            ((0, 0, 1.21), 0.17, 0.56, 0.6, mat_body),
            ((0.22, 0, 1.16), 0.045, 0.62, 1.0, mat_body),
            ((-0.22, 0, 1.16), 0.045, 0.62, 1.0, mat_body),
            ((0.09, 0, 0.47), 0.07, 0.94, 1.0, mat_legs),
            ((-0.09, 0, 0.47), 0.07, 0.94, 1.0, mat_legs),
            ((0, 0, 1.53), 0.05, 0.12, 1.0, mat_skin),
        ):
            bpy.ops.mesh.primitive_cylinder_add(radius=radius, depth=length, location=loc)
            part = bpy.context.object
            part.scale = (1.0, scale_y, 1.0)
            part.data.materials.append(mat)
            parts.append(part)
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.11, location=(0, 0, 1.66))
        parts.append(bpy.context.object)
        parts[-1].scale = (0.85, 1.0, 1.1)
        parts[-1].data.materials.append(mat_skin)
        occ = bpy.data.objects.new("kagami_passerby", None)
        scene.collection.objects.link(occ)
        for part in parts:
            part.parent = occ
    occ.name = "kagami_occluder_" + kind
    # Cross from one side to the other over the middle 60 % of the clip.
    f0, f1 = frames[0], frames[-1]
    span = max(1, f1 - f0)
    direction = 1.0 if rng.random() < 0.5 else -1.0
    occ.rotation_euler = (0.0, 0.0, math.atan2(side[1], side[0]) - math.pi / 2)
    for frac in (0.0, 0.2, 0.8, 1.0):
        s = direction * (-1.0 + 2.0 * min(1.0, max(0.0, (frac - 0.2) / 0.6))) * half
        p = base + side * s
        occ.location = (p[0], p[1], 0.0)
        occ.keyframe_insert("location", frame=f0 + frac * span)
    for fc in compat.fcurves(occ.animation_data.action):
        for kp in fc.keyframe_points:
            kp.interpolation = "LINEAR"
    return occ


# --------------------------------------------------------------------------------- camera
def fit_camera(args, points, target):
    """Contract camera at the requested height/azimuth that sees all `points` (joints and tips of
    every frame) inside the image with a margin; the distance is searched unless given."""
    w, h = args.width, args.height
    fx = args.focal_px or 1.15 * w
    az = math.radians(args.camera_azimuth)
    direction = np.array([math.sin(az), -math.cos(az), 0.0])

    def camera_at(d):
        eye = np.asarray(target) + direction * d
        eye[2] = args.camera_height
        return pose_math.make_camera(w, h, fx, eye, target)

    def fits(cam, margin):
        uv, z = pose_math.project(cam, points)
        return bool(
            np.all(z > 0.3)
            and np.all(uv[:, 0] > margin * w)
            and np.all(uv[:, 0] < (1 - margin) * w)
            and np.all(uv[:, 1] > margin * h)
            and np.all(uv[:, 1] < (1 - margin) * h)
        )

    if args.camera_distance is not None:
        return camera_at(args.camera_distance)
    lo, hi = 1.0, 60.0
    if not fits(camera_at(hi), 0.06):
        raise ShotOptionError("cannot fit the motion in view; give --camera-distance")
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if fits(camera_at(mid), 0.06):
            hi = mid
        else:
            lo = mid
    return camera_at(hi)


# --------------------------------------------------------------------------------- masses
def native_masses(body, mass):
    """Per-link masses from kagami_native.default_body(height, mass) by link name, or None."""
    try:
        kagami_native = native.require("default_body")
        _, joints, tips = pose_math.world_frames(body, pose_math.identity_pose(body, body["rest_root_position"]))
        height = float(max(tips[:, 2].max(), joints[:, 2].max()))
        ref = kagami_native.default_body(height, mass)
    except (native.NativeMissing, ValueError) as e:
        print(f"make_shot: link masses omitted ({e})", flush=True)
        return None
    masses = {l["name"]: l.get("mass") for l in ref["links"]}
    if any(masses.get(n) is None for n in retarget.LINKS_17):
        print("make_shot: link masses omitted (native default body lacks some links)", flush=True)
        return None
    return masses


def contract_body(body, masses):
    links = []
    for link in body["links"]:
        out = {k: link[k] for k in ("name", "parent", "offset", "tip", "radii")}
        if masses:
            out["mass"] = round(float(masses[link["name"]]), 4)
        links.append(out)
    return {"links": links}


# --------------------------------------------------------------------------------- keys
def noisy_key(pose, frame, deg, mm, rng):
    def perturb(q):
        if deg <= 0:
            return [float(x) for x in q]
        axis = rng.normal(size=3)
        n = pose_math.quat_from_axis_angle(axis, math.radians(deg))
        return pose_math.quat_normalize(pose_math.quat_mul(n, q)).tolist()

    root = np.asarray(pose["root_position"], dtype=float)
    if mm > 0:
        d = rng.normal(size=3)
        root = root + d / np.linalg.norm(d) * mm * 1e-3
    return {
        "frame": frame,
        "root_position": root.tolist(),
        "root_rotation": perturb(pose["root_rotation"]),
        "rotations": {n: perturb(q) for n, q in pose["rotations"].items()},
    }


def key_frames(first, last, every):
    ks = list(range(first, last + 1, every))
    if ks[-1] != last:
        ks.append(last)
    return ks


def add_arm_raises(bvh):
    """Adds arm raises and a trunk bend to a CMU-skeleton BVH's motion, in place: a motion none of
    the shared captures has (their arms hang or swing), from the same performer's steps.

    In BVH frame k (t = k x frame time): the left shoulder's Z rotation + 100 deg x a(t) (the arm
    out to the side, up to about horizontal) and its X rotation - 30 deg x b(t), the right
    shoulder's X rotation - 75 deg x b(t) (the arm forwards and up), the lower back's X rotation +
    12 deg x sin(2 pi t / 2.3 s); a and b rise from 0 to 1 and back every 1.7 s, b 2 rad later."""
    t = np.arange(bvh.frame_count) * bvh.frame_time
    a = 0.5 - 0.5 * np.cos(2 * np.pi * t / 1.7)
    b = 0.5 - 0.5 * np.cos(2 * np.pi * t / 1.7 + 2.0)
    offsets = [
        ("LeftShoulder", "Zrotation", 100 * a),
        ("LeftShoulder", "Xrotation", -30 * b),
        ("RightShoulder", "Xrotation", -75 * b),
        ("lowerback", "Xrotation", 12 * np.sin(2 * np.pi * t / 2.3)),
    ]
    for name, channel, degrees in offsets:
        joint = bvh.joint(name)
        if channel not in joint.channels:
            raise bvh_io.BvhError(f"{bvh.path}: joint {name!r} has no {channel} channel (--arm-raises)")
        bvh.motion[:, joint.channel_index + joint.channels.index(channel)] += degrees


# --------------------------------------------------------------------------------- main
def make_shot(args):
    t_start = time.time()
    bvh = bvh_io.read_bvh(args.bvh)
    retarget.check_roles(bvh)
    if args.arm_raises:
        add_arm_raises(bvh)
    a, b = args.frames if args.frames else (0, bvh.frame_count - 1)
    if not (0 <= a <= b < bvh.frame_count):
        raise ShotOptionError(f"--frames {a} {b}: must satisfy 0 <= A <= B < {bvh.frame_count} ({args.bvh})")
    bvh_frames = list(range(a, b + 1, args.step))
    n = len(bvh_frames)
    if n < 2:
        raise ShotOptionError(f"--frames {a} {b} with --step {args.step} gives {n} footage frame; need >= 2")
    fps = bvh.fps / args.step
    if abs(fps - round(fps)) < 1e-3 * fps:  # BVH frame times are rounded (0.008333 s for 120 Hz)
        fps = float(round(fps))
    first_frame = 1
    frames = list(range(first_frame, first_frame + n))
    os.makedirs(args.out, exist_ok=True)

    mh = makehuman.load_makehuman(args.assets, leg_length=retarget.bvh_leg_length(bvh))
    body = mh.body
    garment = None
    if args.clothes != "paint":
        asset_dir = args.assets or makehuman.default_asset_dir()
        garment = makehuman.load_garment(os.path.join(asset_dir, "clothes", GARMENTS[args.clothes] + ".mhclo"), mh)
        mh.without_base_vertices(garment.deleted)  # the skin hidden by the garment
    hair = None
    if args.hair != "paint":
        asset_dir = args.assets or makehuman.default_asset_dir()
        hair = makehuman.load_garment(os.path.join(asset_dir, "hair", args.hair + ".mhclo"), mh)
    poses, info = retarget.retarget(bvh, body, bvh_frames, ground_frames=range(0, bvh.frame_count, 4))
    masses = native_masses(body, args.mass)

    scene = reset_scene(args)
    scene.frame_start, scene.frame_end = frames[0], frames[-1]
    scene.render.fps = max(1, int(round(fps)))
    scene.render.fps_base = scene.render.fps / fps
    rig = rig_glue.create_rig(body, name="kagami_rig")
    person = build_body_mesh(mh, rig, scene)
    assign_clothes(person, mh, args.seed)
    if garment is not None:
        build_garment(garment, rig, scene, args.seed)
    if hair is not None:
        build_hair(hair, rig, scene, args.seed)
    for f, pose in zip(frames, poses):
        rig_glue.set_pose(rig, pose)
        for pb in rig.pose.bones:
            pb.keyframe_insert("rotation_quaternion", frame=f)
            if pb.parent is None:
                pb.keyframe_insert("location", frame=f)

    # Everything the camera must see: joints and tips of every frame.
    pts = []
    for pose in poses:
        _, jo, ti = pose_math.world_frames(body, pose)
        pts.append(jo)
        pts.append(ti)
    pts = np.concatenate(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target = 0.5 * (lo + hi)
    cam = fit_camera(args, pts, target)
    cam_obj = camera_glue.create_camera(cam, name="kagami_camera")
    cam = camera_glue.read_camera(cam_obj)  # what Blender will render, read back
    eye = -np.asarray(cam["world_to_camera"])[:3, :3].T @ np.asarray(cam["world_to_camera"])[:3, 3]
    key = add_lights(scene, target, args, frames)
    key_towards = [float(x) for x in key.rotation_euler.to_matrix().col[2]]
    add_background(scene, args.background, target, eye, args.seed)
    add_occluder(scene, args.occluder, eye, target, frames, args.seed)
    if args.blend:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.blend))

    frames_dir = os.path.join(args.out, "frames")
    os.makedirs(frames_dir, exist_ok=True)
    truth_frames = []
    render_seconds = []
    print(
        f"make_shot: {n} frames of {args.bvh} (BVH {a}..{b} step {args.step}, {fps:g} fps), "
        f"{args.width}x{args.height}, {args.samples} samples",
        flush=True,
    )
    for i, f in enumerate(frames):
        scene.frame_set(f)
        pose = rig_glue.get_pose(rig)
        posed = rig_glue.posed_joints(rig)
        fk = pose_math.forward_kinematics(body, pose)
        err = max(
            float(np.max(np.abs(np.subtract(posed[k][name], fk[k][name]))))
            for k in ("joints", "tips")
            for name in fk["joints"]
        )
        if err > TRUTH_TOLERANCE_M:
            raise RuntimeError(f"frame {f}: posed rig and contract FK differ by {err * 1000:.3f} mm")
        truth_frames.append({"frame": f, **pose, "joints": posed["joints"], "tips": posed["tips"]})
        scene.render.filepath = os.path.join(frames_dir, f"{f:04d}.png")
        t0 = time.time()
        bpy.ops.render.render(write_still=True)
        render_seconds.append(time.time() - t0)
        print(
            f"make_shot: frame {f} ({i + 1}/{n}, BVH {bvh_frames[i]}) rendered in {render_seconds[-1]:.1f} s",
            flush=True,
        )

    footage = encode_footage(args, frames_dir, fps, first_frame)
    keys = key_frames(frames[0], frames[-1], args.key_every)
    rng = np.random.default_rng(args.seed)
    by_frame = {t["frame"]: t for t in truth_frames}
    shot = {
        "format": "kagami-shot/1",
        "footage": footage,
        "first_frame": first_frame,
        "frames": [frames[0], frames[-1]],
        "fps": fps,
        "camera": cam,
        "body": contract_body(body, masses),
        "keyframes": [noisy_key(by_frame[k], k, args.key_noise_deg, args.key_noise_mm, rng) for k in keys],
        "solver": {},
    }
    truth = {
        "format": "kagami-motion/1",
        "fps": fps,
        "frames": truth_frames,
        "report": {
            "generator": "kagami tools/make_shot.py",
            "bvh": os.path.basename(args.bvh),
            "bvh_frames": {
                "first": a,
                "last": bvh_frames[-1],
                "step": args.step,
                "mapping": "bvh_frame = first + (frame - first_frame) * step",
            },
            "options": {k: v for k, v in vars(args).items() if k not in ("out", "blend", "assets")},
            "ground_offset_m": info["ground_offset"],
            "key_light": {"towards": key_towards, "energy": args.key_energy, "colour": [1.0, 1.0, 1.0]},
            "ambient": {"sky_strength": args.sky, "sky_colour": [0.55, 0.6, 0.68], "fill_energy": args.fill_energy},
            "render_seconds_per_frame": float(np.mean(render_seconds)),
            "seconds": time.time() - t_start,
            "blender": bpy.app.version_string,
        },
    }
    write_json(os.path.join(args.out, "shot.json"), shot)
    write_json(os.path.join(args.out, "truth.json"), truth)
    print(
        f"make_shot: wrote {args.out}/shot.json, truth.json, {footage} "
        f"({np.mean(render_seconds):.1f} s per frame, {time.time() - t_start:.0f} s in all)",
        flush=True,
    )
    return shot, truth


def encode_footage(args, frames_dir, fps, first_frame):
    if args.png_only:
        return "frames/%04d.png"
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        print("make_shot: ffmpeg not found; the footage is the PNG sequence", flush=True)
        return "frames/%04d.png"
    out = os.path.join(args.out, "footage.mp4")
    cmd = [
        ffmpeg,
        "-y",
        "-loglevel",
        "error",
        "-framerate",
        f"{fps:g}",
        "-start_number",
        str(first_frame),
        "-i",
        os.path.join(frames_dir, "%04d.png"),
        "-c:v",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        "-crf",
        "20",
        "-preset",
        "slow",
        "-g",
        "30",
        out,
    ]
    subprocess.run(cmd, check=True)
    if not args.keep_frames:
        shutil.rmtree(frames_dir)
    return "footage.mp4"


def write_json(path, data):
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


def main(argv=None):
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    try:
        args = parse_args(argv)
        make_shot(args)
    except (ShotOptionError, bvh_io.BvhError, FileNotFoundError) as e:
        print(f"make_shot: error: {e}", file=sys.stderr, flush=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
