# kagami.core.atomic_write: a file appears complete or not at all, and what a killed writer left
# beside it is removed by the next write (a living writer's temporary is kept).
import os
import subprocess
import sys

from kagami.core import atomic_write


def test_a_write_replaces_the_file_and_leaves_nothing_else(tmp_path):
    target = tmp_path / "report.json"
    with atomic_write.writing(str(target)) as f:
        f.write("first")
    with atomic_write.writing(str(target)) as f:
        f.write("second")
    assert target.read_text() == "second"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]


def test_a_failed_write_keeps_the_previous_file(tmp_path):
    target = tmp_path / "report.json"
    target.write_text("before")
    try:
        with atomic_write.writing(str(target)) as f:
            f.write("half")
            raise RuntimeError("stopped")
    except RuntimeError:
        pass
    assert target.read_text() == "before"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]


def test_a_killed_writers_temporary_is_removed_by_the_next_write(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)  # that process has exited
    stale = tmp_path / f"composite.part-{pid}.mp4"
    living = tmp_path / f"composite.part-{os.getppid()}.mp4"
    other = tmp_path / f"masks.part-{pid}.npz"
    for p in (stale, living, other):
        p.write_bytes(b"half")
    with atomic_write.beside(str(tmp_path / "composite.mp4")) as tmp:
        with open(tmp, "wb") as f:
            f.write(b"whole")
    assert not stale.exists() and living.exists() and other.exists()
    assert (tmp_path / "composite.mp4").read_bytes() == b"whole"
