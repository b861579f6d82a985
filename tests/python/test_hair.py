# Hair cards without Blender: the metres one UV unit holds on the cards, and the colour option.
import numpy as np
import pytest

from kagami.core import hair


def test_uv_metres_of_a_known_card():
    # A 0.1 m x 0.3 m card mapped onto 0.2 x 0.5 of the texture: 0.5 and 0.6 m per unit.
    vertices = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.0, -0.3], [0.0, 0.0, -0.3]])
    faces = [[0, 1, 2, 3], [0, 2, 3]]
    uvs = [[[0.0, 0.5], [0.2, 0.5], [0.2, 0.0], [0.0, 0.0]], [[0.0, 0.5], [0.2, 0.0], [0.0, 0.0]]]
    assert hair.uv_metres(vertices, faces, uvs) == pytest.approx(0.55)


def test_uv_metres_without_uvs_is_one_clear_error():
    with pytest.raises(ValueError, match="no UV-mapped faces"):
        hair.uv_metres(np.zeros((3, 3)), [[0, 1, 2]], [[[0.0, 0.0]] * 3])


def test_makehuman_hair_cards_hold_half_a_metre_to_a_metre_per_unit(makehuman_body, asset_dir):
    import os

    from kagami.core import makehuman

    for style in ("short02", "bob02", "long01", "ponytail01"):
        g = makehuman.load_garment(os.path.join(asset_dir, "hair", style + ".mhclo"), makehuman_body)
        assert 0.3 < hair.uv_metres(g.vertices, g.faces, g.face_uvs) < 1.5, style


def test_parse_colour():
    assert hair.parse_colour("0.3,0.2,0.1") == (0.3, 0.2, 0.1)
    with pytest.raises(ValueError, match="R,G,B"):
        hair.parse_colour("0.3,2,0.1", "--hair-colour")
