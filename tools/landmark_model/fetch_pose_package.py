"""Fetches MediaPipe's BlazePose models from the npm package @mediapipe/pose, once.

Writes OUT/pose_landmark_{lite,full,heavy}.tflite and OUT/pose_detection.tflite (the detector is
the one file packed in pose_solution_packed_assets.data, an Emscripten file-packager blob whose
file table is in pose_solution_packed_assets_loader.js). The tarball is kept in OUT and in a cache
(~/.cache/kagami, keyed by its sha256), so a second build fetches nothing. Any failure is one line
on stderr and exit status 1.
"""

import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile

PACKAGE = "@mediapipe/pose"
VERSION = "0.5.1675469404"
SHA256 = "8bb349a7b3a3ba699df23be804ddd3b3eab810b50b15406894be257859388a84"
TARBALL = f"mediapipe-pose-{VERSION}.tgz"
LANDMARK_MODELS = ("pose_landmark_lite", "pose_landmark_full", "pose_landmark_heavy")
PACKED_DATA = "package/pose_solution_packed_assets.data"
PACKED_LOADER = "package/pose_solution_packed_assets_loader.js"
DETECTOR_IN_PACK = "pose_detection.tflite"


class FetchError(Exception):
    pass


def sha256_of(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def cache_dir():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "kagami")


def npm_reason(proc):
    """npm's first error line that says what went wrong (it prints several, then a log path)."""
    for line in proc.stderr.splitlines():
        m = re.match(r"npm (?:ERR!|error) (.*)", line.strip())
        if m and not re.match(r"(code |errno |syscall |A complete log)", m.group(1)):
            return m.group(1).strip()
    return f"exit status {proc.returncode}"


def npm_pack(dest_dir):
    """Runs `npm pack` in a fresh folder and returns the tarball's path there."""
    npm = shutil.which("npm")
    if npm is None:
        raise FetchError("npm not found (Debian packages nodejs and npm; `bash .ci/kagami` installs them)")
    work = tempfile.mkdtemp(prefix="kagami-npm-", dir=dest_dir)
    proc = subprocess.run([npm, "pack", f"{PACKAGE}@{VERSION}"], cwd=work, capture_output=True, text=True)
    path = os.path.join(work, TARBALL)
    if proc.returncode != 0 or not os.path.exists(path):
        shutil.rmtree(work, ignore_errors=True)
        raise FetchError(f"`npm pack {PACKAGE}@{VERSION}` failed: {npm_reason(proc)}")
    return path


def obtain_tarball(out_dir):
    """The verified tarball in out_dir: kept from a former build, copied from the cache, or
    fetched with npm (then stored in the cache)."""
    kept = os.path.join(out_dir, TARBALL)
    if os.path.exists(kept) and sha256_of(kept) == SHA256:
        return kept
    cached = os.path.join(cache_dir(), "npm", f"{SHA256}.tgz")
    if os.path.exists(cached) and sha256_of(cached) == SHA256:
        shutil.copyfile(cached, kept + ".part")
        os.replace(kept + ".part", kept)
        return kept
    fetched = npm_pack(out_dir)
    digest = sha256_of(fetched)
    if digest != SHA256:
        shutil.rmtree(os.path.dirname(fetched), ignore_errors=True)
        raise FetchError(f"{PACKAGE}@{VERSION} from npm has sha256 {digest}, expected {SHA256}")
    os.replace(fetched, kept)
    shutil.rmtree(os.path.dirname(fetched), ignore_errors=True)
    try:
        os.makedirs(os.path.dirname(cached), exist_ok=True)
        shutil.copyfile(kept, cached + ".part")
        os.replace(cached + ".part", cached)
    except OSError:
        pass  # the cache only saves a later fetch; the build tree keeps its own copy
    return kept


def packed_file_range(loader_js, name, blob_size):
    """(start, end) of `name` in the packed .data blob, from the loader's file table: the JSON
    argument of its loadPackage({...}) call."""
    match = re.search(r"loadPackage\((\{.*?\})\)", loader_js, re.S)
    if not match:
        raise FetchError(f"{PACKED_LOADER}: no loadPackage({{...}}) file table")
    table = json.loads(match.group(1))
    if table.get("remote_package_size") != blob_size:
        raise FetchError(
            f"{PACKED_LOADER}: package size {table.get('remote_package_size')} "
            f"but the .data file has {blob_size} bytes"
        )
    entries = [f for f in table.get("files", []) if f["filename"].endswith("/" + name)]
    if len(entries) != 1:
        raise FetchError(f"{PACKED_LOADER}: {len(entries)} entries named {name}, expected 1")
    start, end = entries[0]["start"], entries[0]["end"]
    if not 0 <= start < end <= blob_size:
        raise FetchError(f"{PACKED_LOADER}: {name} spans {start}..{end}, outside the {blob_size}-byte blob")
    return start, end


def write_atomically(path, data):
    with open(path + ".part", "wb") as f:
        f.write(data)
    os.replace(path + ".part", path)


def check_tflite(name, data):
    if data[4:8] != b"TFL3":
        raise FetchError(f"{name} from {PACKAGE}@{VERSION} is not a TensorFlow Lite model")


def extract(tarball, out_dir):
    with tarfile.open(tarball, "r:gz") as tar:

        def member(name):
            try:
                return tar.extractfile(name).read()
            except KeyError:
                raise FetchError(f"{TARBALL} has no {name}") from None

        for model in LANDMARK_MODELS:
            data = member(f"package/{model}.tflite")
            check_tflite(model, data)
            write_atomically(os.path.join(out_dir, model + ".tflite"), data)
        blob = member(PACKED_DATA)
        start, end = packed_file_range(member(PACKED_LOADER).decode("utf-8"), DETECTOR_IN_PACK, len(blob))
        check_tflite(DETECTOR_IN_PACK, blob[start:end])
        write_atomically(os.path.join(out_dir, DETECTOR_IN_PACK), blob[start:end])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="folder for the tarball and the .tflite files")
    args = parser.parse_args()
    try:
        os.makedirs(args.out, exist_ok=True)
        extract(obtain_tarball(args.out), args.out)
    except (FetchError, OSError, tarfile.TarError) as e:
        print(f"kagami: landmark models: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
