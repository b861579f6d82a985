# Loads the native core (kagami_native) once; the add-on still enables without it, and every
# operator that needs it reports one clear message instead of a traceback.
import importlib

_module = None
_error = None
_tried = False


class NativeMissing(RuntimeError):
    """The native module could not be imported; the message is ready for the status bar."""


def _load():
    global _module, _error, _tried
    if _tried:
        return
    _tried = True
    try:
        _module = importlib.import_module(__package__ + ".kagami_native")
    except Exception as exc:  # ImportError, or an OSError from a missing shared library
        _error = _other_python(exc) or f"{type(exc).__name__}: {exc}"


def _other_python(exc):
    """When the package holds the module only for other Pythons: which zip this Blender needs."""
    import glob
    import os
    import re
    import sys

    if not isinstance(exc, ModuleNotFoundError):
        return None
    here = os.path.dirname(os.path.abspath(__file__))
    tags = [
        re.search(r"\.cpython-(\d)(\d+)-", os.path.basename(p))
        for p in glob.glob(os.path.join(here, "kagami_native.*.so"))
    ]
    built = sorted({f"Python {m.group(1)}.{m.group(2)}" for m in tags if m})
    major, minor = sys.version_info[:2]
    if not built or f"Python {major}.{minor}" in built:
        return None
    return (
        f"this zip's native module is built for {', '.join(built)}, this Blender runs Python {major}.{minor}: "
        f"install kagami-addon-py{major}{minor}-linux-x86_64.zip"
    )


def available():
    _load()
    return _module is not None


def load_error():
    _load()
    return _error


def require(*names):
    """The module, after checking it has every name in `names` (parts land one by one)."""
    _load()
    if _module is None:
        raise NativeMissing(f"Kagami's native module is missing or failed to load: {_error}")
    missing = [n for n in names if not hasattr(_module, n)]
    if missing:
        raise NativeMissing(
            "Kagami's native module is missing or failed to load: " f"this build has no {', '.join(missing)}"
        )
    return _module


def reset():
    """Forget the import attempt (used on unregister so re-enabling retries)."""
    global _module, _error, _tried
    _module, _error, _tried = None, None, False
