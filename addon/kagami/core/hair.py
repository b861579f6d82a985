# Hair cards without Blender: how big a texture unit is on the cards (so strands have the same
# width in metres on every hairstyle) and the hair colour asked for.
import numpy as np


def uv_metres(vertices, faces, face_uvs):
    """Median length in metres of one UV unit along the cards (both directions pooled): the
    MakeHuman hair atlases map 0.45-1.2 m of card onto one unit. `faces` are vertex-index lists,
    `face_uvs` a UV [u,v] per face corner."""
    v = np.asarray(vertices, float)
    scales = []
    for face, uvs in zip(faces, face_uvs):
        if len(face) < 3:
            continue
        p = v[list(face[:3])]
        t = np.asarray(uvs[:3], float)
        dp = np.array([p[1] - p[0], p[2] - p[0]])
        dt = np.array([t[1] - t[0], t[2] - t[0]])
        if abs(np.linalg.det(dt)) < 1e-12:
            continue
        jac = np.linalg.solve(dt, dp)  # rows: dP/du, dP/dv
        scales.extend(np.linalg.norm(jac, axis=1))
    if not scales:
        raise ValueError("the hair cards have no UV-mapped faces")
    return float(np.median(scales))


def parse_colour(text, what="colour"):
    """ "R,G,B" with each in 0-1 -> a tuple, or ValueError naming what is wrong."""
    try:
        c = tuple(float(x) for x in text.split(","))
    except ValueError:
        c = ()
    if len(c) != 3 or not all(0.0 <= x <= 1.0 for x in c):
        raise ValueError(f"{what} {text!r}: expected R,G,B with each in 0-1, e.g. 0.25,0.15,0.08")
    return c
