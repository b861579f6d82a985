# Shared inputs of the plain-Python tests: the motion capture and MakeHuman assets beside the
# project (../shared), found as the Blender tests find them.
import os

import pytest

SOURCE_DIR = os.environ.get("KAGAMI_SOURCE_DIR", os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
SHARED_DIR = os.environ.get("KAGAMI_SHARED_DIR", os.path.join(os.path.dirname(SOURCE_DIR), "shared"))
BVH_DIR = os.path.join(SHARED_DIR, "data", "bvh")
ASSET_DIR = os.path.join(SHARED_DIR, "assets", "makehuman")


@pytest.fixture(scope="module")
def walk_bvh():
    from kagami.core import bvh

    return bvh.read_bvh(os.path.join(BVH_DIR, "cmu_131_01.bvh"))


@pytest.fixture(scope="module")
def makehuman_body(walk_bvh):
    from kagami.core import makehuman, retarget

    return makehuman.load_makehuman(ASSET_DIR, leg_length=retarget.bvh_leg_length(walk_bvh))


@pytest.fixture(scope="module")
def asset_dir():
    return ASSET_DIR
