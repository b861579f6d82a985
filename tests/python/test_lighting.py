# The light fit of core/lighting.py on synthetic pixels of a known light: normals over the
# visible half of a body, several body parts of different albedo, noise and cast shadows.
import math

import numpy as np
import pytest

from kagami.core import lighting


def _pixels(light, key, ambient, rng, n=6000, parts=5, shadowed=0.08, noise=0.01, sky=0.0):
    """Normals facing a camera looking along +y (the visible side), one albedo per part (grey on
    average, as the estimate takes the person: each part tinted, and a print on each)."""
    normals = lighting.fibonacci_directions(4 * n)
    normals = normals[normals[:, 1] < -0.05][:n]
    groups = rng.integers(0, parts, len(normals))
    tint = rng.uniform(0.8, 1.2, (parts, 3))
    tint /= tint.mean(axis=0)
    albedo = (rng.uniform(0.1, 0.7, (parts, 1)) * tint)[groups] * rng.uniform(0.9, 1.1, (len(normals), 1))
    light = np.asarray(light) / np.linalg.norm(light)
    shade = np.maximum(normals @ light, 0.0)
    shade[rng.random(len(normals)) < shadowed] = 0.0  # cast shadows: the model does not know them
    sky_light = 1.0 + sky * normals[:, 2:3]  # more light from above than from the ground
    irradiance = math.pi * np.asarray(ambient)[None, :] * sky_light + np.asarray(key)[None, :] * shade[:, None]
    colours = albedo / math.pi * irradiance + rng.normal(0.0, noise, (len(normals), 3))
    return normals, np.clip(colours, 0.0, None), groups


@pytest.mark.parametrize("light", [(0.5, -0.6, 0.62), (-0.7, -0.2, 0.68), (0.1, 0.3, 0.95)])
def test_fit_recovers_a_known_light_with_per_part_albedo(light):
    rng = np.random.default_rng(7)
    key, ambient = np.array([3.0, 2.8, 2.4]), np.array([0.3, 0.32, 0.36])
    normals, colours, groups = _pixels(light, key, ambient, rng)
    est = lighting.fit_light(normals, colours, groups=groups, background=np.tile(ambient, (100, 1)))
    assert lighting.angle_between(est["direction"], light) < 3.0, est
    truth_ratio = (key @ lighting.LUMA) / (math.pi * ambient @ lighting.LUMA)
    assert est["ratio"] == pytest.approx(truth_ratio, rel=0.15), est
    assert np.allclose(est["key_colour"], key / key.max(), atol=0.1), est
    assert np.allclose(est["background"], ambient)


def test_one_albedo_for_all_misses_what_per_part_albedo_finds():
    """Body parts of different albedo: one albedo for all pixels fits the light worse, so the
    per-part model is what recovers it."""
    rng = np.random.default_rng(3)
    light = (0.6, -0.3, 0.74)
    normals, colours, groups = _pixels(light, [3.0] * 3, [0.3] * 3, rng, parts=6, shadowed=0.0, noise=0.0)
    per_part = lighting.angle_between(lighting.fit_light(normals, colours, groups=groups)["direction"], light)
    one = lighting.angle_between(lighting.fit_light(normals, colours)["direction"], light)
    assert per_part < 1.0 and one > 2 * per_part, (per_part, one)


def test_a_sky_brighter_than_the_ground_does_not_tilt_the_sun():
    """Ambient light growing with the normal's z (sky above, dark ground) is its own term: the
    key's elevation stays."""
    rng = np.random.default_rng(5)
    light = np.array((0.8, -0.3, 0.3))
    normals, colours, groups = _pixels(light, [3.0] * 3, [0.3] * 3, rng, shadowed=0.0, sky=0.6)
    est = lighting.fit_light(normals, colours, groups=groups)
    assert lighting.angle_between(est["direction"], light) < 3.0, est


def test_too_few_pixels_is_one_clear_error():
    with pytest.raises(lighting.LightingError, match="too few"):
        lighting.fit_light(np.ones((10, 3)), np.ones((10, 3)))
    with pytest.raises(lighting.LightingError, match=r"\[n,3\]"):
        lighting.fit_light(np.ones((100, 3)), np.ones((100, 2)))
