# Runs the blender_tests/ suites in each Blender version Kagami supports and writes the table of
# version x suite (pass/fail, tests, seconds) that docs/blender-versions.md shows:
#   - Debian 12's Blender 3.4 (`blender`): taken from the ctest run of `bash .ci/kagami test`
#     (build/ctest-results.xml) when that is newer than the add-on zip, else run here;
#   - blender.org's 4.2 LTS, 4.5 LTS and 5.0 as the `bpy` module from PyPI, each pip-installed
#     (pinned by sha256, versions/bpy-X.txt) into a virtual environment of Debian's python3.11
#     under ~/.cache/kagami, the suites run through bpy_runner.py.
# The add-on is installed from build/kagami-addon.zip in each, as an artist installs it.
#   /usr/bin/python3 blender_tests/versions.py [--build DIR] [--only VERSION ...]
import argparse
import glob
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.dirname(HERE)
CACHE = os.path.join(os.path.expanduser("~"), ".cache", "kagami")
SYSTEM = "3.4"  # Debian 12's blender package
BPY_VERSIONS = ("4.2.23", "4.5.18", "5.0.1", "5.3.1")


def find_python(version):
    """An interpreter of Python `version` that runs: on PATH, else one of pyenv's."""
    candidates = [shutil.which(f"python{version}")]
    candidates += sorted(glob.glob(os.path.expanduser(f"~/.pyenv/versions/{version}*/bin/python{version}")))
    for c in filter(None, candidates):
        if subprocess.run([c, "-c", "pass"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0:
            return c
    return None


# Debian 12's python3.11 for 4.2-5.0; 5.1+ run Python 3.13, which Debian 12 lacks: a python3.13 of
# this machine (its image has pyenv's), else those versions are reported as not run.
PYTHONS = {"3.11": "/usr/bin/python3.11", "3.13": find_python("3.13")}
# The bpy module opens no window: the suite that drives Blender's UI under Xvfb runs in 3.4 only.
NOT_IN_BPY = {
    "test_addon_gui": "n/a: the bpy module has no window",
    "test_footage_gui": "n/a: the bpy module has no window",
}
# By default (CI) every suite runs in 3.4 and in the newest bpy version this machine can run;
# the others run the artist's workflow (install, keys, Solve, cancel, files, the module), not
# the dressing and ground-truth renders, which take most of the time. --all runs every suite.
WORKFLOW = (
    "test_addon_install",
    "test_addon_animation",
    "test_addon_workflow",
    "test_native_import",
    "test_solver_python",
)
SUMMARY = re.compile(r"^(\d+) passed, (\d+) failed$", re.M)


ONLY_SUITES = []  # --suite: run these alone (while fixing one)


def suites():
    found = sorted(f[:-3] for f in os.listdir(HERE) if f.startswith("test_") and f.endswith(".py"))
    return [s for s in found if not ONLY_SUITES or s in ONLY_SUITES]


def pins_python(pins):
    """The Python a pins file names on its "# python X.Y" line, and its interpreter (or None)."""
    with open(pins, encoding="utf-8") as f:
        wanted = re.search(r"^# python (\d+\.\d+)$", f.read(), re.M).group(1)
    return wanted, PYTHONS.get(wanted)


def venv_python(version):
    """The venv's python with bpy==version, made (or remade when its pins change) from the pins;
    None when this machine has no interpreter of the Python that bpy version is built for."""
    pins = os.path.join(HERE, "versions", f"bpy-{version}.txt")
    _, base = pins_python(pins)
    if base is None:
        return None
    with open(pins, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    venv = os.path.join(CACHE, "venv", f"bpy-{version}")
    stamp = os.path.join(venv, "kagami-pins.sha256")
    python = os.path.join(venv, "bin", "python")
    if os.path.isfile(stamp) and open(stamp).read().strip() == digest:
        return python
    print(f"versions: installing bpy {version} into {venv}", flush=True)
    subprocess.run(["rm", "-rf", venv], check=True)
    subprocess.run([base, "-m", "venv", venv], check=True)
    subprocess.run(
        [
            python,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--require-hashes",
            "--cache-dir",
            os.path.join(CACHE, "pip"),
            "-r",
            pins,
        ],
        check=True,
    )
    with open(stamp, "w") as f:
        f.write(digest + "\n")
    return python


def run_suite(command, suite, env, log):
    start = time.monotonic()
    proc = subprocess.run(
        command
        + [
            "--background",
            "--factory-startup",
            "-noaudio",
            "--python-exit-code",
            "1",
            "--python",
            os.path.join(HERE, suite + ".py"),
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=1800,
    )
    seconds = time.monotonic() - start
    log.write(f"===== {suite} (exit {proc.returncode}, {seconds:.0f} s)\n{proc.stdout}\n")
    log.flush()
    found = SUMMARY.findall(proc.stdout)
    passed, failed = (int(found[-1][0]), int(found[-1][1])) if found else (0, 0)
    ok = proc.returncode == 0 and found and failed == 0
    if not ok:  # what failed, where CI shows it (the whole run is in the log)
        tail = proc.stdout.splitlines()[-60:]
        print(f"versions: ----- the end of {suite}'s output (exit {proc.returncode}):", flush=True)
        print("\n".join("    " + line for line in tail), flush=True)
    return {"ok": bool(ok), "passed": passed, "failed": failed, "seconds": seconds}


def from_ctest(build, zip_path):
    """3.4's results from the last `ctest --output-junit` run, if it tested this zip."""
    path = os.path.join(build, "ctest-results.xml")
    if not os.path.isfile(path) or os.path.getmtime(path) < os.path.getmtime(zip_path):
        return None
    results = {}
    for case in ET.parse(path).getroot().iter("testcase"):
        name = case.get("name", "")
        if name.startswith("blender."):
            ok = case.get("status") == "run" and case.find("failure") is None
            out = case.findtext("system-out") or ""
            found = SUMMARY.findall(out)
            passed, failed = (int(found[-1][0]), int(found[-1][1])) if found else (None, None)
            results[name[len("blender.") :]] = {
                "ok": ok,
                "passed": passed,
                "failed": failed,
                "seconds": float(case.get("time", 0)),
            }
    return results or None


def abi_build(build, python):
    """A build folder inside `build` for another Python's zip (kagami-addon-pyXY-...): the module,
    the zip and the CLI tools the suites run, with pybind11 from PyPI (pinned; Debian 12's 2.10
    predates Python 3.13); the native core compiles as in `build` (ccache serves it again).
    The zip is copied into `build` too. Returns the folder."""
    tag = "py" + python.replace(".", "")
    folder = os.path.join(build, f"abi-{tag}")
    pybind11 = os.path.join(CACHE, "pybind11-2.13.6")
    if not os.path.isdir(os.path.join(pybind11, "pybind11")):
        subprocess.run(
            [
                PYTHONS[python],
                "-m",
                "pip",
                "install",
                "-q",
                "--no-deps",
                "--require-hashes",
                "--cache-dir",
                os.path.join(CACHE, "pip"),
                "--target",
                pybind11,
                "-r",
                os.path.join(HERE, "versions", "pybind11.txt"),
            ],
            check=True,
        )
    subprocess.run(
        [
            "cmake",
            "-S",
            SOURCE,
            "-B",
            folder,
            "-DCMAKE_BUILD_TYPE=Release",
            f"-DPython_EXECUTABLE={PYTHONS[python]}",
            f"-Dpybind11_DIR={os.path.join(pybind11, 'pybind11', 'share', 'cmake', 'pybind11')}",
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    subprocess.run(
        [
            "cmake",
            "--build",
            folder,
            "-j",
            str(os.cpu_count() or 2),
            "--target",
            "addon_zip",
            "kagami-solve",
            "kagami-eval",
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    name = f"kagami-addon-{tag}-linux-x86_64.zip"
    shutil.copyfile(os.path.join(folder, name), os.path.join(build, name))
    return folder


def run_version(version, build, zip_path, log, full=True):
    if version != SYSTEM:
        python = pins_python(os.path.join(HERE, "versions", f"bpy-{version}.txt"))[0]
        if python != "3.11" and PYTHONS.get(python):
            build = abi_build(build, python)
            zip_path = os.path.join(build, "kagami-addon.zip")
    env = dict(os.environ, KAGAMI_SOURCE_DIR=SOURCE, KAGAMI_BUILD_DIR=build, KAGAMI_ADDON_ZIP=zip_path)
    if version == SYSTEM:
        cached = from_ctest(build, zip_path)
        if cached is not None:
            log.write(
                f"##### Blender {SYSTEM}: results of the ctest run ({os.path.join(build, 'ctest-results.xml')})\n"
            )
            return cached
        command = ["blender"]
    else:
        python = venv_python(version)
        if python is None:
            log.write(
                f"##### Blender {version}: not run, no python{pins_python(os.path.join(HERE, 'versions', f'bpy-{version}.txt'))[0]}\n"
            )
            print(f"versions: Blender {version}: not run (this machine has no Python for it)", flush=True)
            return {}
        command = [python, os.path.join(HERE, "bpy_runner.py")]
    log.write(f"##### Blender {version}: {' '.join(command)}\n")
    results = {}
    for suite in suites():
        if version != SYSTEM and suite in NOT_IN_BPY or not full and suite not in WORKFLOW:
            continue
        results[suite] = run_suite(command, suite, env, log)
        r = results[suite]
        print(
            f"versions: Blender {version} {suite}: {'pass' if r['ok'] else 'FAIL'} "
            f"({r['passed']} passed, {r['failed']} failed, {r['seconds']:.0f} s)",
            flush=True,
        )
    return results


def self_contained(zip_path, log):
    """self_contained.py in the first bpy version's Python: the zip's module with this machine's
    copies of its libraries hidden."""
    python = venv_python(BPY_VERSIONS[0])
    abi_zip = zip_path.replace("kagami-addon.zip", "kagami-addon-py311-linux-x86_64.zip")
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, os.path.join(HERE, "self_contained.py"), abi_zip, python],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=900,
    )
    seconds = time.monotonic() - start
    log.write(f"===== self_contained.py (exit {proc.returncode}, {seconds:.0f} s)\n{proc.stdout}\n")
    notes = [
        line[len("self-contained: ") :] for line in proc.stdout.splitlines() if line.startswith("self-contained: ")
    ]
    print("\n".join(f"versions: {n}" for n in notes), flush=True)
    return {
        "ok": proc.returncode == 0,
        "passed": int(proc.returncode == 0),
        "failed": int(proc.returncode != 0),
        "seconds": seconds,
        "notes": notes,
    }


def cell(version, suite, results):
    r = results[version].get(suite)
    if r is None:
        return NOT_IN_BPY.get(suite, "not run") if version != SYSTEM else "not run"
    count = "" if r["passed"] is None else f" {r['passed']}/{r['passed'] + r['failed']}"  # ctest kept no output
    return f"{'pass' if r['ok'] else '**FAIL**'}{count}, {r['seconds']:.0f} s"


def table(versions, results):
    head = "| suite | " + " | ".join(f"Blender {v}" for v in versions) + " |"
    rows = [head, "|" + " --- |" * (len(versions) + 1)]
    for suite in suites():
        rows.append(f"| {suite} | " + " | ".join(cell(v, suite, results) for v in versions) + " |")
    totals = [f"{sum(r['seconds'] for r in results[v].values()):.0f} s" for v in versions]
    if any("self_contained" in results[v] for v in versions):
        rows.append(
            "| self_contained (zip's module, this machine's copies of its libraries hidden) | "
            + " | ".join(cell(v, "self_contained", results) if "self_contained" in results[v] else "" for v in versions)
            + " |"
        )
    rows.append("| total time | " + " | ".join(totals) + " |")
    return "\n".join(rows) + "\n"


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--build", default=os.path.join(SOURCE, "build"))
    p.add_argument("--only", nargs="*", help="versions to run (default: all)")
    p.add_argument("--suite", nargs="*", default=[], help="suites to run (default: all)")
    p.add_argument(
        "--all",
        action="store_true",
        help="every suite in every version (default: every suite "
        "in 3.4 and the newest, the workflow suites in the others)",
    )
    args = p.parse_args()
    ONLY_SUITES.extend(args.suite)
    build = os.path.abspath(args.build)
    zip_path = os.path.join(build, "kagami-addon.zip")
    if not os.path.isfile(zip_path):
        sys.exit(f"versions: {zip_path} not found: build first (bash .ci/kagami test)")
    versions = [v for v in (SYSTEM,) + BPY_VERSIONS if not args.only or v in args.only]
    # Results accumulate in blender-versions.json (in the build folder, so CI's is fresh): a run
    # of some versions or suites updates theirs; the table shows each version x suite's latest.
    store = os.path.join(build, "blender-versions.json")
    results = {}
    if os.path.isfile(store):
        with open(store) as f:
            results = json.load(f)
        # A suite that no longer runs in the bpy module keeps no stored result there.
        for version, suites_run in results.items():
            if version != SYSTEM:
                for suite in NOT_IN_BPY:
                    suites_run.pop(suite, None)
    with open(os.path.join(build, "blender-versions.log"), "a") as log:
        log.write(f"\n######## {time.strftime('%Y-%m-%d %H:%M:%S')} versions {' '.join(versions)}\n")
        runnable = [
            v for v in BPY_VERSIONS if PYTHONS.get(pins_python(os.path.join(HERE, "versions", f"bpy-{v}.txt"))[0])
        ]
        for version in versions:
            full = args.all or bool(ONLY_SUITES) or version in (SYSTEM, runnable[-1])
            ran = run_version(version, build, zip_path, log, full)
            if version == BPY_VERSIONS[0] and not ONLY_SUITES:
                ran["self_contained"] = self_contained(zip_path, log)
            results[version] = {**results.get(version, {}), **ran}
            with open(store + ".part", "w") as f:
                json.dump(results, f, indent=1)
            os.replace(store + ".part", store)
    shown = [v for v in (SYSTEM,) + BPY_VERSIONS if v in results]
    text = table(shown, results)
    with open(os.path.join(build, "blender-versions.md"), "w") as f:
        f.write(text)
    print(text, flush=True)
    ran = [r for v in versions for r in results[v].values()]
    failed = sum(1 for r in ran if not r["ok"])
    print(f"{len(ran) - failed} passed, {failed} failed", flush=True)  # suites of the versions run
    sys.exit(1 if failed or not ran else 0)


if __name__ == "__main__":
    main()
