# Shows that the add-on zip is self-contained: its native module, unpacked from the zip, loads and
# solves samples/walk/shot.json inside the bpy module's Python (Blender 4.2's, from PyPI) while
# this machine's copies of every library the zip carries (Debian's OpenCV, Ceres, SuiteSparse,
# glog, BLAS/LAPACK, FFmpeg, ...) are hidden: in a private mount namespace (unshare -m) each is
# covered by an empty file. Checks
#   - ldd of the module resolves everything to the zip's kagami/lib but glibc and the C++ runtime;
#   - the libraries the process maps while importing and solving come from the zip, except those
#     glibc / C++ runtime ones and the ones Blender itself had loaded already (shared by soname);
#   - the solve gives the sample's 75 frames.
#   python3 self_contained.py ZIP VENV_PYTHON      (as root: needs unshare and mount)
import ctypes
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import zipfile

SOURCE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHOT = os.path.join(SOURCE, "samples", "walk", "shot.json")
ALLOWED = re.compile(
    r"^(linux-vdso|ld-linux-x86-64|libc|libm|libdl|libpthread|librt|libresolv|libutil|libmvec|"
    r"libstdc\+\+|libgcc_s)\.so"
)
MS_BIND = 4096
MAPPED = re.compile(r"\s(/\S+\.so[.\d]*)$")


def mapped_libraries():
    with open("/proc/self/maps") as f:
        return {m.group(1) for m in (MAPPED.search(line.strip()) for line in f) if m}


def host_libraries(python):
    """The system libraries the bpy module's process maps on its own (before Kagami loads)."""
    code = (
        "import bpy, json, re; r = re.compile(r'\\s(/\\S+\\.so[.\\d]*)$');"
        "print(json.dumps(sorted({m.group(1) for m in (r.search(l.strip()) for l in open('/proc/self/maps')) if m})))"
    )
    out = subprocess.run([python, "-c", code], capture_output=True, text=True, check=True).stdout
    return {os.path.realpath(p) for p in json.loads(out.strip().splitlines()[-1])}


def system_copy(soname):
    for folder in ("/usr/lib/x86_64-linux-gnu", "/lib/x86_64-linux-gnu", "/usr/lib", "/usr/local/lib"):
        path = os.path.join(folder, soname)
        if os.path.exists(path):
            return os.path.realpath(path)
    return None


def outside(zip_path, python):
    work = tempfile.mkdtemp(prefix="kagami-self-contained-")
    with zipfile.ZipFile(zip_path) as z:
        z.extractall(work)
    package = os.path.join(work, "kagami")
    lib = os.path.join(package, "lib")
    host = host_libraries(python)
    hide, shared = [], []
    for soname in sorted(os.listdir(lib)):
        real = system_copy(soname) if soname.startswith("lib") else None
        if real is None:
            continue
        (shared if real in host else hide).append(real)
    hide = sorted(set(hide))
    with open(os.path.join(work, "hide.json"), "w") as f:
        json.dump(hide, f)
    print(
        f"self-contained: {len(os.listdir(lib)) - 1} libraries in the zip; hiding this machine's copies of "
        f"{len(hide)}; {len(shared)} the bpy process loads itself: {', '.join(os.path.basename(s) for s in shared)}",
        flush=True,
    )
    run = subprocess.run(
        ["unshare", "--mount", "--propagation", "private", python, os.path.abspath(__file__), "--inside", work],
        timeout=600,
    )
    return run.returncode


def check_ldd(module, lib):
    out = subprocess.run(["ldd", module], capture_output=True, text=True, check=True).stdout
    bad = []
    for line in out.splitlines():
        m = re.match(r"\s*(\S+) => (.+?) \(", line) or re.match(r"\s*(\S+) => (not found)", line)
        if m and not m.group(2).startswith(lib + "/") and not ALLOWED.match(m.group(1)):
            bad.append(f"{m.group(1)} => {m.group(2)}")
    return bad


def inside(work):
    package = os.path.join(work, "kagami")
    lib = os.path.join(package, "lib")
    with open(os.path.join(work, "hide.json")) as f:
        hide = json.load(f)
    empty = os.path.join(work, "empty")
    open(empty, "w").close()
    libc = ctypes.CDLL(None, use_errno=True)
    for path in hide:  # mount(2) directly: mount(8) itself needs some of these libraries
        if libc.mount(empty.encode(), path.encode(), None, MS_BIND, None) != 0:
            raise OSError(ctypes.get_errno(), f"cannot cover {path}")
    failures = []
    opencv = system_copy("libopencv_core.so.406")
    if opencv and os.path.getsize(opencv) != 0:
        failures.append(f"{opencv} is not hidden")
    module = next(os.path.join(package, n) for n in os.listdir(package) if n.startswith("kagami_native."))
    failures += [f"ldd: {b}" for b in check_ldd(module, lib)]

    import bpy  # noqa: F401  (Blender's own libraries load first, as in Blender)

    before = mapped_libraries()
    sys.path.insert(0, package)
    import kagami_native

    start = time.monotonic()
    motion = kagami_native.solve(SHOT, motion_path=os.path.join(work, "motion.json"))
    seconds = time.monotonic() - start
    if len(motion["frames"]) != 75:
        failures.append(f"the solve gave {len(motion['frames'])} frames, not 75")
    loaded = sorted(
        p for p in mapped_libraries() - before if not p.startswith(work) and not ALLOWED.match(os.path.basename(p))
    )
    failures += [f"loaded from outside the zip: {p}" for p in loaded]
    from_zip = [p for p in mapped_libraries() if p.startswith(lib)]
    print(
        f"self-contained: {len(hide)} libraries hidden; module {os.path.basename(module)} loaded "
        f"{len(from_zip)} libraries from the zip; solved {SHOT} ({len(motion['frames'])} frames) in {seconds:.1f} s",
        flush=True,
    )
    for f in failures:
        print(f"self-contained: FAIL {f}", flush=True)
    print(f"{0 if failures else 1} passed, {1 if failures else 0} failed", flush=True)
    sys.stdout.flush()
    os._exit(1 if failures else 0)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--inside":
        inside(sys.argv[2])
    elif len(sys.argv) == 3:
        sys.exit(outside(sys.argv[1], sys.argv[2]))
    else:
        sys.exit("usage: python3 self_contained.py ZIP VENV_PYTHON")
