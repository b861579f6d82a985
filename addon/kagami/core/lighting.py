# The footage's light without Blender: a key light's direction and strength and the ambient level
# fitted to the person's pixels against the solved body's surface normals, by least squares of a
# Lambertian model, I = albedo * (ambient * (1 + sky * n.z) + key * max(0, n.l)), one albedo per
# body part.
import math

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 luminance of linear RGB
SEARCH_PIXELS = 3000  # pixels the direction search weighs (a random sample of them)
ASSUMED_ALBEDO = 0.4  # the person's mean albedo: sets the light's absolute level (the fit gives albedo x light)


class LightingError(ValueError):
    """Why the light cannot be estimated, in one line."""


def srgb_to_linear(c):
    """sRGB-encoded values in 0-1 -> linear light."""
    c = np.asarray(c, float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def fibonacci_directions(count):
    """`count` unit vectors spread evenly over the sphere [count,3]."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    r = np.sqrt(1.0 - z * z)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _cone(axis, half_angle, count):
    """`count` unit vectors within `half_angle` (rad) of `axis`, the axis itself first."""
    i = np.arange(count) + 0.5
    z = 1.0 - (1.0 - math.cos(half_angle)) * i / count  # even over the cap's area
    r = np.sqrt(1.0 - z * z)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    z = axis / np.linalg.norm(axis)
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.vstack([z, d @ np.stack([x, y, z])])


SKY = np.linspace(-0.4, 0.8, 13)  # ambient light as 1 + sky * n.z: the skies tried


def _group_fit(shade, y, onehot, up, sky=SKY):
    """Per ambient gradient `sky` [G], candidate direction (columns of `shade` [n,k] =
    max(0, n.l)) and group, the least squares a * (1 + sky * up) + b * shade of `y` [n] (`up`:
    the normals' z; the ambient light brighter from the sky than from the ground, one gradient for
    the whole person). A group whose best b is negative is fitted without the key (b = 0: a part
    seen only in shade cannot reject a direction; one whose best a is negative, with a = 0).
    Returns the residual, a and b, each [G,g,k]."""
    sky = np.asarray(sky, float)[:, None, None]
    n1 = onehot.sum(axis=0)[None, :, None]
    sz, szz = (onehot.T @ up)[None, :, None], (onehot.T @ (up * up))[None, :, None]
    sy, szy, yy = (
        (onehot.T @ y)[None, :, None],
        (onehot.T @ (up * y))[None, :, None],
        (onehot.T @ (y * y))[None, :, None],
    )
    s1 = (onehot.T @ shade)[None]  # [1,g,k]
    s2 = (onehot.T @ (shade * shade))[None]
    szs = (onehot.T @ (shade * up[:, None]))[None]
    ssy = (onehot.T @ (shade * y[:, None]))[None]
    uu = n1 + 2 * sky * sz + sky * sky * szz  # sums over the group of u*u, u*s, u*y with u = 1 + sky*up
    us = s1 + sky * szs
    uy = sy + sky * szy
    det = uu * s2 - us * us
    ok = det > 1e-9 * np.maximum(uu * s2, 1e-30)
    det = np.where(ok, det, 1.0)
    a = np.where(ok, (s2 * uy - us * ssy) / det, 0.0)
    b = np.where(ok, (uu * ssy - us * uy) / det, 0.0)
    residual = yy - a * uy - b * ssy
    flat = ~ok | (b < 0)
    a_flat = uy / np.maximum(uu, 1e-30)
    a = np.where(flat, a_flat, a)
    b = np.where(flat, 0.0, b)
    residual = np.where(flat, yy - a_flat * uy, residual)
    dark = ~flat & (a < 0)  # no ambient at all: the key alone
    b_dark = ssy / np.maximum(s2, 1e-30)
    a = np.where(dark, 0.0, a)
    b = np.where(dark, b_dark, b)
    residual = np.where(dark, yy - b_dark * ssy, residual)
    return np.maximum(residual, 0.0), a, b


def _best_direction(normals, y, onehot, candidates, noise):
    """The candidate and sky whose fit leaves the least residual, each group's counted against
    its own `noise` (variance per pixel)."""
    residual = _group_fit(np.maximum(normals @ candidates.T, 0.0), y, onehot, normals[:, 2])[0]
    total = (residual / noise[None, :, None]).sum(axis=1)  # [G,k]
    g, k = np.unravel_index(int(np.argmin(total)), total.shape)
    return candidates[k], g


def _group_noise(residual, onehot):
    """Each group's variance per pixel at its own best direction and sky: a printed shirt or hair
    over the scalp cannot fit a smooth shading anywhere, and counts for less than a plain part."""
    best = residual.min(axis=(0, 2))
    floor = 1e-6 + 1e-3 * best.mean()
    return np.maximum(best, floor) / np.maximum(onehot.sum(axis=0), 1)


def _merge_small_groups(groups, count, least=30):
    """Groups numbered 0.. with those of fewer than `least` pixels together as one (a few pixels
    of a part pull their own albedo anywhere)."""
    if groups is None:
        return np.zeros(count, int)
    _, inverse, sizes = np.unique(np.asarray(groups), return_inverse=True, return_counts=True)
    small = sizes[inverse] < least
    inverse = np.where(small, -1, inverse)
    return np.unique(inverse, return_inverse=True)[1]


def fit_light(normals, colours, groups=None, background=None, trim=2.5, assumed_albedo=ASSUMED_ALBEDO):
    """Fit the key light and ambient to the person's pixels.

    normals: [n,3] unit world surface normals of the body at the pixels; colours: [n,3] linear RGB
    of the footage there; groups: [n] int body part per pixel (each its own albedo; None: one);
    background: [m,3] linear RGB of footage pixels off the person (reported as its mean radiance,
    for the world the dressing shows in reflections; None: not reported). Returns a dict: direction (unit, world, towards the
    light), key_strength (irradiance, W/m² as a Blender sun's strength), key_colour (max 1),
    ambient (world radiance RGB, as a Blender world's colour x strength), ratio (key / ambient
    irradiance), rms (residual over the luminance), pixels (kept after trimming).
    """
    normals = np.asarray(normals, float)
    colours = np.asarray(colours, float)
    if normals.ndim != 2 or normals.shape[1] != 3 or colours.shape != normals.shape:
        raise LightingError(f"normals {normals.shape} and colours {colours.shape} must both be [n,3]")
    if len(normals) < 50:
        raise LightingError(f"only {len(normals)} pixels of the person: too few to estimate the light")
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    groups = _merge_small_groups(groups, len(normals))
    keep = np.ones(len(normals), bool)
    y = colours @ LUMA
    rng = np.random.default_rng(0)
    for _ in range(3):  # fit, drop what the model cannot explain (cast shadows, prints), fit again
        search = np.flatnonzero(keep)
        if len(search) > SEARCH_PIXELS:  # the direction from a sample, the rest once it is found
            search = np.sort(rng.choice(search, SEARCH_PIXELS, replace=False))
        onehot = np.eye(groups.max() + 1)[groups[search]]
        n, yk = normals[search], y[search]
        grid = fibonacci_directions(1000)
        residual = _group_fit(np.maximum(n @ grid.T, 0.0), yk, onehot, n[:, 2])[0]
        noise = _group_noise(residual, onehot)
        best, sky = _best_direction(n, yk, onehot, grid, noise)
        for half, count in ((math.radians(8), 300), (math.radians(1.5), 200)):
            best, sky = _best_direction(n, yk, onehot, _cone(best, half, count), noise)
        shade_all = np.maximum(normals @ best, 0.0)
        onehot = np.eye(groups.max() + 1)[groups[keep]]
        _, a, b = _group_fit(shade_all[keep, None], y[keep], onehot, normals[keep, 2], [SKY[sky]])
        fitted = a[0, groups, 0] * (1 + SKY[sky] * normals[:, 2]) + b[0, groups, 0] * shade_all
        err = y - fitted
        sigma = 1.4826 * np.median(np.abs(err[keep] - np.median(err[keep]))) + 1e-9
        new_keep = np.abs(err) <= trim * sigma
        if new_keep.sum() < 50 or np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return _light_from_fit(
        normals[keep], colours[keep], groups[keep], best, SKY[sky], background, assumed_albedo, err[keep]
    )


def _light_from_fit(normals, colours, groups, direction, sky, background, assumed_albedo, err):
    """With the direction fixed: per channel the key-to-ambient ratio (albedo cancels), the
    levels from the assumed albedo."""
    shade = np.maximum(normals @ direction, 0.0)[:, None]
    onehot = np.eye(groups.max() + 1)[groups]
    a_rgb, b_rgb = np.zeros(3), np.zeros(3)
    weight = onehot.sum(axis=0)
    mean_up = (onehot.T @ normals[:, 2]) / np.maximum(weight, 1)
    for c in range(3):
        _, a, b = _group_fit(shade, colours[:, c], onehot, normals[:, 2], [sky])
        a_rgb[c] = max(float(weight @ (a[0, :, 0] * (1 + sky * mean_up))), 1e-9)  # at each part's mean normal
        b_rgb[c] = max(float(weight @ b[0, :, 0]), 0.0)
    # The person's mean albedo taken as grey (and `assumed_albedo`): a_rgb / (pixels x albedo) is
    # the ambient radiance, pi x b_rgb / (pixels x albedo) the key's irradiance. (The background's
    # colour as the ambient's gave a key light tinted like the wall behind the person.)
    ambient = a_rgb / len(normals) / assumed_albedo
    key_rgb = math.pi * b_rgb / len(normals) / assumed_albedo
    key_strength = float(key_rgb.max())
    return {
        "direction": [float(x) for x in direction],
        "key_strength": key_strength,
        "key_colour": [float(x) for x in (key_rgb / key_strength if key_strength > 0 else np.ones(3))],
        "ambient": [float(x) for x in ambient],
        "ratio": float((b_rgb @ LUMA) / (a_rgb @ LUMA)),  # key irradiance / ambient irradiance
        "rms": float(np.sqrt(np.mean(err**2))),
        "pixels": int(len(normals)),
        "sky": float(sky),  # the ambient's gradient: 1 + sky * n.z
        "background": [float(x) for x in background.mean(axis=0)]
        if background is not None and len(background)
        else None,
    }


def angle_between(a, b):
    """Angle in degrees between two directions."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(max(-1.0, min(1.0, float(c)))))
