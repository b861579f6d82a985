# The native module imports inside Blender's Python, from the installed add-on and from the build,
# and its body functions answer with the core's results and messages.
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402


def native():
    sys.path.insert(0, os.path.join(harness.BUILD_DIR, "addon", "kagami"))
    import kagami_native

    return kagami_native


def test_import_from_installed_addon():
    harness.install_addon()
    harness.enable_addon()
    from kagami import kagami_native

    assert kagami_native.version().startswith("0.")


def test_default_body_has_the_17_links_and_a_plausible_mass():
    body = native().default_body(1.80, 80.0)
    names = [link["name"] for link in body["links"]]
    assert len(names) == 17, names
    for name in ("pelvis", "head", "hand_l", "foot_r", "forearm_r", "shin_l"):
        assert name in names, name
    total = sum(link["mass"] for link in body["links"])
    assert abs(total - 80.0) < 0.5, total


def test_validate_body_names_the_link_and_field():
    body = native().default_body(1.75, 70.0)
    body["links"][5]["radius"] = -0.1
    body["links"][5].pop("radii", None)
    try:
        native().validate_body(body)
    except ValueError as e:
        message = str(e)
        assert body["links"][5]["name"] in message and "radius" in message, message
    else:
        raise AssertionError("a negative radius was accepted")


def test_forward_kinematics_follows_the_contract():
    body = native().default_body(1.75, 70.0)
    pose = {"root_position": [1.0, 2.0, 0.9], "root_rotation": [1, 0, 0, 0], "rotations": {}}
    fk = native().forward_kinematics(body, pose)
    root = body["links"][0]["name"]
    assert tuple(fk["joints"][root]) == (1.0, 2.0, 0.9)
    head = next(link for link in body["links"] if link["name"] == "head")
    tip = fk["tips"]["head"]
    assert tip[2] > 0.9 and abs(tip[2] - fk["joints"]["head"][2] - head["tip"][2]) < 1e-12


harness.run(globals())
