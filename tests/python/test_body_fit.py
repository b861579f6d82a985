# The body's dimensions as changes of a contract body (core/body_fit.py) and their measure on
# BlazePose's world landmarks, on a body and landmark frames made here with known dimensions.
import numpy as np
import pytest

from kagami.core import body_fit as bf


def _body():
    def link(name, parent, offset, tip):
        return {"name": name, "parent": parent, "offset": offset, "tip": tip, "mass": 1.0, "radius": 0.05}

    links = [
        link("pelvis", None, [0, 0, 0], [0, 0, 0.1]),
        link("spine", "pelvis", [0, 0, 0.1], [0, 0, 0.2]),
        link("chest", "spine", [0, 0, 0.2], [0, 0, 0.2]),
        link("neck", "chest", [0, 0, 0.2], [0, 0, 0.1]),
    ]
    for side, x in (("_l", 1), ("_r", -1)):
        links += [
            link("upperarm" + side, "chest", [0.2 * x, 0, 0.2], [0, 0, -0.3]),
            link("forearm" + side, "upperarm" + side, [0, 0, -0.3], [0, 0, -0.25]),
            link("thigh" + side, "pelvis", [0.09 * x, 0, 0], [0, 0, -0.45]),
            link("shin" + side, "thigh" + side, [0, 0, -0.45], [0, 0, -0.43]),
            link("foot" + side, "shin" + side, [0, 0, -0.43], [0, -0.12, -0.05]),
        ]
    return {"links": links}


def test_a_link_length_moves_the_children_on_its_tip():
    body = bf.with_link_length(_body(), "thigh_l", 0.5)
    links = {l["name"]: l for l in body["links"]}
    assert links["thigh_l"]["tip"] == [0, 0, -0.5]
    assert links["shin_l"]["offset"] == [0, 0, -0.5]
    assert links["thigh_r"]["tip"] == [0, 0, -0.45], "the other side stays"
    with pytest.raises(bf.BodyFitError, match="positive"):
        bf.with_link_length(_body(), "thigh_l", -1)
    with pytest.raises(bf.BodyFitError, match="no link"):
        bf.with_link_length(_body(), "tail", 0.3)


def test_a_width_moves_both_sides_by_half():
    body = _body()
    assert bf.width(body, "shoulders") == pytest.approx(0.4)
    wider = bf.with_width(body, "shoulders", 0.3)
    links = {l["name"]: l for l in wider["links"]}
    assert links["upperarm_l"]["offset"] == pytest.approx([0.15, 0, 0.2])
    assert links["upperarm_r"]["offset"] == pytest.approx([-0.15, 0, 0.2])
    assert bf.width(wider, "hips") == pytest.approx(0.18)
    no_arms = {"links": [l for l in body["links"] if not l["name"].startswith(("upperarm_r", "forearm_r"))]}
    assert bf.width_pair(no_arms, "shoulders") is None
    with pytest.raises(bf.BodyFitError, match="no shoulders pair"):
        bf.width(no_arms, "shoulders")


def test_the_trunk_scales_to_the_asked_length():
    body = _body()
    assert bf.trunk_length(body) == pytest.approx(0.5)
    longer = bf.with_trunk_length(body, 0.55)
    assert bf.trunk_length(longer) == pytest.approx(0.55, abs=1e-4)
    assert bf.width(longer, "shoulders") == pytest.approx(0.4), "the shoulders keep their width"


def _frames(body, count=20, noise=0.0, hidden=()):
    """Landmark frames of `body` standing in its rest pose (world landmarks at its joints)."""
    rng = np.random.default_rng(1)
    joints = {}
    for link in body["links"]:
        parent = link.get("parent")
        joints[link["name"]] = np.zeros(3) if parent is None else joints[parent] + np.asarray(link["offset"], float)
    tips = {l["name"]: joints[l["name"]] + np.asarray(l["tip"], float) for l in body["links"]}
    at = {11: joints["upperarm_l"], 12: joints["upperarm_r"], 13: joints["forearm_l"], 14: joints["forearm_r"]}
    at.update({15: tips["forearm_l"], 16: tips["forearm_r"], 23: joints["thigh_l"], 24: joints["thigh_r"]})
    at.update({25: joints["shin_l"], 26: joints["shin_r"], 27: joints["foot_l"], 28: joints["foot_r"]})
    at.update({31: tips["foot_l"], 32: tips["foot_r"]})
    frames = []
    for i in range(count):
        world = np.zeros((33, 3))
        points = np.zeros((33, 5))
        points[:, 3] = 1.0
        for k, p in at.items():
            world[k] = p + rng.normal(0, noise, 3)
        for k in hidden:
            points[k, 3] = 0.1
            world[k] = 5.0  # a hidden landmark's guess: not to be used
        frames.append({"frame": i + 1, "score": 0.99, "world": world.tolist(), "points": points.tolist()})
    frames.append({"frame": count + 1, "score": 0.0, "source": "none"})
    return frames


def test_measure_and_fit_recover_a_body():
    truth = bf.with_width(
        bf.with_link_length(bf.with_link_length(_body(), "upperarm_l", 0.27), "upperarm_r", 0.27), "hips", 0.2
    )
    measured = bf.measure(_frames(truth, noise=0.005, hidden=(14,)))
    assert measured["upperarm"][0] == pytest.approx(0.27, abs=0.005)
    assert measured["upperarm"][1] == 20, "the right elbow is hidden: the left side's 20 frames only"
    assert measured["hips"][0] == pytest.approx(0.2, abs=0.005)
    fitted, changes = bf.fit(_body(), measured)
    got, want = bf.dimensions(fitted), bf.dimensions(truth)
    for key in want:
        assert got[key] == pytest.approx(want[key], abs=0.006), key
    assert {c[0] for c in changes} == set(want)
    assert bf.measure(_frames(truth), first=100) == {}
    with pytest.raises(bf.BodyFitError, match="no dimension could be fitted"):
        bf.fit(_body(), {})
