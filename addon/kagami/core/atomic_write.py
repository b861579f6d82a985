# Files written complete or not at all: beside the target under a temporary name, flushed to
# disk, then renamed over it, so a crash or a kill leaves the previous file, if any, as it was.
import contextlib
import os


def temporary_path_beside(path):
    """The temporary name this process writes `path` under: same folder and extension (Blender
    and numpy choose a format by it), e.g. out/composite.mp4 -> out/composite.part-4242.mp4."""
    root, ext = os.path.splitext(path)
    return f"{root}.part-{os.getpid()}{ext}"


def _fsync_path(path, flags=os.O_RDONLY):
    try:
        fd = os.open(path, flags)
    except OSError:
        return  # e.g. a folder that cannot be opened for reading: the rename is still atomic
    try:
        os.fsync(fd)
    except OSError:
        pass  # some filesystems cannot fsync a folder
    finally:
        os.close(fd)


def commit(temporary, path):
    """Flush `temporary` to disk and rename it over `path` (removed if that fails)."""
    try:
        _fsync_path(temporary)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(temporary)
        raise
    _fsync_path(os.path.dirname(os.path.abspath(path)), os.O_RDONLY | os.O_DIRECTORY)
    remove_stale_temporaries(path)


def remove_stale_temporaries(path):
    """Remove what writers of `path` killed before their rename left beside it: files named as
    temporary_path_beside names them whose process is gone (a living writer's file is kept)."""
    folder = os.path.dirname(os.path.abspath(path))
    root, ext = os.path.splitext(os.path.basename(path))
    prefix = root + ".part-"
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        if not (name.startswith(prefix) and name.endswith(ext)):
            continue
        digits = name[len(prefix) : len(name) - len(ext)] if ext else name[len(prefix) :]
        if not digits.isdigit() or len(digits) > 9 or int(digits) == os.getpid():
            continue
        try:
            os.kill(int(digits), 0)
            continue  # its writer is alive
        except ProcessLookupError:
            pass
        except OSError:
            continue  # alive, another user's
        with contextlib.suppress(OSError):
            os.remove(os.path.join(folder, name))


@contextlib.contextmanager
def beside(path):
    """`with beside(path) as tmp:` another writer (a renderer, an encoder) fills tmp; when the
    block ends without an error tmp becomes `path`, otherwise tmp is removed."""
    tmp = temporary_path_beside(path)
    try:
        yield tmp
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise
    commit(tmp, path)


@contextlib.contextmanager
def writing(path, mode="w", encoding="utf-8"):
    """`with writing(path) as f:` like open(path, mode), but the file appears at `path` only
    once the block has completed (mode "w" or "wb")."""
    with beside(path) as tmp:
        with open(tmp, mode, encoding=None if "b" in mode else encoding) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())


def write_text(path, text):
    with writing(path) as f:
        f.write(text)
