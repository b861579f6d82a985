# The add-on zip an artist installs holds the add-on alone: no ground-truth tool, no benchmark
# scoring, nothing left in the staging folder by an older build.
import os
import zipfile

import pytest

ZIP = os.environ.get("KAGAMI_ADDON_ZIP", "")


@pytest.mark.skipif(not os.path.isfile(ZIP), reason="run by ctest, which names the built zip")
def test_zip_has_the_addon_and_no_benchmark_tools():
    with zipfile.ZipFile(ZIP) as z:
        names = z.namelist()
        composite_cli = z.read("kagami/cli/composite.py").decode()
    assert "kagami/__init__.py" in names and any(n.startswith("kagami/kagami_native") for n in names)
    assert any(n.startswith("kagami/assets/makehuman/") for n in names)
    assert not [n for n in names if "groundtruth" in n or "make_shot" in n or "__pycache__" in n], names
    assert "--truth" not in composite_cli and "mask_iou" not in composite_cli


def test_the_package_imports_without_blender():
    import kagami

    assert kagami.bl_info["name"] == "Kagami" and callable(kagami.register)
