"""Build the extension's zips, one per platform, each with that platform's embreex wheel.

Steps:
1. stage shprt_addon/'s contents and the manifest (tools/stage_extension.py);
2. fetch the embreex wheel (cp311, the version requirements.txt pins) for every
   platform with ``pip download --no-deps --only-binary=:all:``, into a cache
   (build/wheel-cache/<platform>/) that later runs reuse without the network;
   embreex needs only numpy, which Blender bundles, hence --no-deps;
3. copy them into the staged folder's wheels/ and write ``platforms`` and ``wheels``
   into the STAGED manifest only: the repository's manifest names no wheel files, so
   the file names (whose tags pip decides) cannot drift from the files shipped,
   and staging for ``validate`` needs no download;
4. run Blender's builder (blender_ext.py build --split-platforms) into dist/, in two
   groups: the linux-x64 zip from its own staged folder, into which the optional packet
   loop of the bake's rays (shprt_addon/raytrace/native/occlusion_packets.c) is
   compiled with ``cc -O2 -shared -fPIC`` where this machine is Linux x86_64 and has a C
   compiler (else one line says so and the zip goes without it: the bake then uses embreex's
   loop), and the other platforms' zips from a folder without it (Blender's builder splits
   only wheels by platform, so a Linux .so in a shared folder would reach every zip);
5. check every zip: its platform's wheel and no other, __init__.py and the manifest at
   the root, a size no bigger than the wheel plus the source allows, the packet loop's
   library in the linux-x64 zip where it was compiled, and no compiled library in any other.

Usage: python tools/build_extension.py [--output-dir dist] [--platform linux-x64 ...]
Prints one line per zip: name, size, wheel. Exit status 1 on any failure.
"""

import argparse
import glob
import importlib.util
import os
import platform as platform_module
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stage_extension import REPO, stage  # noqa: E402

PYTHON_VERSION = "3.11"          # Blender 4.2 to 5.0 embed CPython 3.11
PYTHON_TAG = "cp311"

#: Blender platform -> pip's --platform. pip takes a macOS tag as "this version or
#: older", so macosx_13_0 accepts embreex's macosx_13_0 wheels and any older ones.
PIP_PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_13_0_arm64",
    "macos-x64": "macosx_13_0_x86_64",
}

#: The platform whose zip carries the compiled packet loop (raytrace/packet_occlusion.py loads it
#: on Linux only); its source and the library's name inside the zip.
NATIVE_PLATFORM = "linux-x64"
NATIVE_SOURCE = os.path.join("raytrace", "native", "occlusion_packets.c")
NATIVE_LIBRARY = "raytrace/native/libshprt_occlusion.so"
COMPILE_FLAGS = ["-O2", "-shared", "-fPIC"]

#: What a zip may hold besides its wheel: the add-on's source (about 0.5 MB today).
MAX_SOURCE_BYTES = 5 * 1024 * 1024


class BuildError(Exception):
    pass


class DownloadError(BuildError):
    """pip could not fetch a wheel (no network, index down): the only failure a test may skip on."""


def pinned_version(package, requirements=os.path.join(REPO, "requirements.txt")):
    """The version requirements.txt pins with ``package==X``: one place for the pin."""
    with open(requirements) as f:
        match = re.search(rf"^{re.escape(package)}==(\S+)", f.read(), re.M | re.I)
    if not match:
        raise BuildError(f"{requirements} does not pin {package}==VERSION")
    return match.group(1)


def wheel_platforms(filename):
    """Blender platforms a wheel file name is for (its platform tag, compressed tag sets too)."""
    tags = os.path.basename(filename)[:-len(".whl")].split("-")[-1].split(".")
    found = set()
    for tag in tags:
        if tag == "any":
            return set(PIP_PLATFORMS)
        if "linux" in tag and tag.endswith("x86_64"):
            found.add("linux-x64")
        elif tag == "win_amd64":
            found.add("windows-x64")
        elif tag.startswith("macosx_") and tag.endswith(("arm64", "universal2")):
            found.add("macos-arm64")
        if tag.startswith("macosx_") and tag.endswith(("x86_64", "universal2")):
            found.add("macos-x64")
    return found


def wheel_ok(path):
    try:
        with zipfile.ZipFile(path) as z:
            return z.testzip() is None
    except (zipfile.BadZipFile, OSError):
        return False


def fetch_wheel(package, version, platform, cache_dir):
    """The cached wheel of ``package==version`` for a Blender platform; downloads it on a miss."""
    folder = os.path.join(cache_dir, platform)
    pattern = f"{package}-{version}-{PYTHON_TAG}-*.whl"
    cached = [p for p in glob.glob(os.path.join(folder, pattern)) if platform in wheel_platforms(p)]
    if len(cached) == 1 and wheel_ok(cached[0]):
        return cached[0], False
    os.makedirs(cache_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache_dir, prefix=".download-") as temp:
        command = [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check",
                   "--no-deps", "--only-binary=:all:", "--retries", "1", "--timeout", "20", "--platform", PIP_PLATFORMS[platform],
                   "--python-version", PYTHON_VERSION, "--implementation", "cp",
                   "--dest", temp, f"{package}=={version}"]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            lines = (result.stderr + result.stdout).strip().splitlines() or ["(no output)"]
            why = [line.strip() for line in lines if "ERROR" in line or "onnection" in line][-3:] or lines[-1:]
            raise DownloadError(f"pip download of {package}=={version} for {platform} failed: {' / '.join(why)}")
        wheels = glob.glob(os.path.join(temp, "*.whl"))
        if len(wheels) != 1 or platform not in wheel_platforms(wheels[0]):
            raise BuildError(f"pip download for {platform} gave {[os.path.basename(w) for w in wheels]}")
        # Replace the cache folder only once the download is whole.
        if os.path.isdir(folder):
            shutil.rmtree(folder)
        os.makedirs(folder)
        target = os.path.join(folder, os.path.basename(wheels[0]))
        shutil.move(wheels[0], target)
    return target, True


def write_manifest_lists(manifest_path, platforms, wheels):
    """Insert top-level ``platforms`` and ``wheels`` before the manifest's first [table]."""
    with open(manifest_path, "rb") as f:
        existing = tomllib.load(f)
    clash = {"platforms", "wheels"} & set(existing)
    if clash:
        raise BuildError(f"{manifest_path} already sets {sorted(clash)}; the build writes them")
    with open(manifest_path) as f:
        lines = f.read().splitlines(keepends=True)
    first_table = next((i for i, line in enumerate(lines) if line.lstrip().startswith("[")), len(lines))
    block = ["\n", "# Written by tools/build_extension.py into the staged copy only.\n",
             "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n",
             "wheels = [\n", *(f'    "./wheels/{os.path.basename(w)}",\n' for w in wheels), "]\n", "\n"]
    with open(manifest_path, "w") as f:
        f.writelines(lines[:first_table] + block + lines[first_table:])
    with open(manifest_path, "rb") as f:
        written = tomllib.load(f)
    assert written["platforms"] == list(platforms) and len(written["wheels"]) == len(wheels)
    return written


def blender_tools():
    """Paths of Blender's extension CLI and its tag list inside the installed bpy module."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise BuildError("the bpy module is not installed here, so Blender's extension builder is missing "
                         "(run with .venv/bin/python)")
    folder = os.path.join(os.path.dirname(spec.origin), "5.0", "scripts")
    cli = os.path.join(folder, "addons_core", "bl_pkg", "cli", "blender_ext.py")
    tags = os.path.join(folder, "modules", "_bpy_internal", "extensions", "tags.py")
    for path in (cli, tags):
        if not os.path.exists(path):
            raise BuildError(f"{path} is missing from the bpy module")
    return cli, tags


def compile_native(stage_dir, log=print):
    """Compile the packet loop into a staged folder; True if built, False (with one logged line) if not.

    Only on a Linux x86_64 machine (the library is for the linux-x64 zip) with a C compiler
    ($CC or cc); a failed compile is a logged line too, never a failed build.
    """
    if not (sys.platform.startswith("linux") and platform_module.machine() in ("x86_64", "AMD64")):
        log(f"native     not built: this machine is not Linux x86_64, so the {NATIVE_PLATFORM} zip "
            "goes without the packet loop (the bake uses embreex's loop)")
        return False
    compiler = shutil.which(os.environ.get("CC", "cc"))
    if compiler is None:
        log(f"native     not built: no C compiler, so the {NATIVE_PLATFORM} zip goes without the packet loop "
            "(the bake uses embreex's loop)")
        return False
    target = os.path.join(stage_dir, *NATIVE_LIBRARY.split("/"))
    result = subprocess.run([compiler, *COMPILE_FLAGS, "-o", target, os.path.join(stage_dir, NATIVE_SOURCE)],
                            capture_output=True, text=True)
    if result.returncode != 0:
        if os.path.exists(target):
            os.remove(target)
        first = (result.stderr.strip().splitlines() or ["(no output)"])[0]
        log(f"native     not built: {os.path.basename(compiler)} failed ({first}); the {NATIVE_PLATFORM} zip goes "
            "without the packet loop")
        return False
    log(f"native     {NATIVE_LIBRARY} compiled for {NATIVE_PLATFORM}")
    return True


def check_zip(path, platform, wheel, source_bytes, native=False):
    """Problems with one built zip (empty when it is right); ``native``: it must hold the packet loop."""
    problems = []
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        manifest = tomllib.loads(z.read("blender_manifest.toml").decode()) \
            if "blender_manifest.toml" in names else None
    wheels_inside = sorted(n for n in names if n.endswith(".whl"))
    expected = f"wheels/{os.path.basename(wheel)}"
    if wheels_inside != [expected]:
        problems.append(f"holds wheels {wheels_inside}, expected only {expected}")
    if "__init__.py" not in names:
        problems.append("has no __init__.py at its root")
    compiled = sorted(n for n in names if n.endswith((".so", ".dylib", ".dll", ".pyd")))
    if compiled != ([NATIVE_LIBRARY] if native else []):
        problems.append(f"holds compiled libraries {compiled}, expected {[NATIVE_LIBRARY] if native else []}")
    if manifest is None:
        problems.append("has no blender_manifest.toml at its root")
    elif manifest.get("build", {}).get("generated", {}).get("platforms") != [platform]:
        problems.append(f"manifest's generated platforms are not [{platform!r}]")
    limit = os.path.getsize(wheel) + max(source_bytes, MAX_SOURCE_BYTES)
    if os.path.getsize(path) > limit:
        problems.append(f"is {os.path.getsize(path):,} bytes, more than wheel + source ({limit:,})")
    return problems


def folder_bytes(folder):
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(folder) for f in files)


def build(output_dir, platforms, stage_dir, cache_dir, log=print):
    """Stage, fetch wheels, build and check; returns {platform: zip path}.

    The linux-x64 zip is built from stage_dir/linux-x64 (with the packet loop where it compiles),
    the others together from stage_dir/portable (step 4 of the module's docstring).
    """
    cli, tags = blender_tools()
    version = pinned_version("embreex")
    wheels = {}
    for platform in platforms:
        wheels[platform], downloaded = fetch_wheel("embreex", version, platform, cache_dir)
        log(f"{'downloaded' if downloaded else 'cached    '} {os.path.basename(wheels[platform])}")
    if os.path.isdir(stage_dir):
        shutil.rmtree(stage_dir)
    groups = [(name, group) for name, group in (
        ("portable", [p for p in platforms if p != NATIVE_PLATFORM]),
        (NATIVE_PLATFORM, [p for p in platforms if p == NATIVE_PLATFORM])) if group]
    os.makedirs(output_dir, exist_ok=True)
    zips, problems = {}, []
    for name, group in groups:
        folder = stage(os.path.join(stage_dir, name))
        native = name == NATIVE_PLATFORM and compile_native(folder, log)
        source_bytes = folder_bytes(folder)
        staged_wheels = os.path.join(folder, "wheels")
        os.makedirs(staged_wheels)
        unique = list(dict.fromkeys(wheels[p] for p in group))   # a universal2 wheel would serve both macOS
        for wheel in unique:
            shutil.copy2(wheel, staged_wheels)
        manifest = write_manifest_lists(os.path.join(folder, "blender_manifest.toml"), group, unique)
        result = subprocess.run([sys.executable, cli, "build", "--source-dir", folder, "--output-dir", output_dir,
                                 "--split-platforms", "--valid-tags", tags], capture_output=True, text=True)
        if result.returncode != 0:
            raise BuildError(f"Blender's builder failed:\n{result.stdout}{result.stderr}")
        for platform in group:
            path = os.path.join(output_dir, f"{manifest['id']}-{manifest['version']}-{platform.replace('-', '_')}.zip")
            if not os.path.exists(path):
                problems.append(f"{os.path.basename(path)}: not built")
                continue
            problems += [f"{os.path.basename(path)}: {p}" for p in check_zip(path, platform, wheels[platform],
                                                                             source_bytes, native)]
            zips[platform] = path
            log(f"{os.path.basename(path)}  {os.path.getsize(path) / 1e6:.1f} MB  "
                f"({os.path.basename(wheels[platform])}{', packet loop' if native else ''})")
    if problems:
        raise BuildError("\n".join(problems))
    return zips


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--output-dir", default=os.path.join(REPO, "dist"))
    parser.add_argument("--platform", action="append", choices=sorted(PIP_PLATFORMS),
                        help="build only this platform (repeatable; default all four)")
    parser.add_argument("--stage-dir", default=os.path.join(REPO, "build", "extension"))
    parser.add_argument("--cache-dir", default=os.path.join(REPO, "build", "wheel-cache"))
    args = parser.parse_args(argv)
    platforms = args.platform or list(PIP_PLATFORMS)
    try:
        build(os.path.abspath(args.output_dir), platforms, os.path.abspath(args.stage_dir),
              os.path.abspath(args.cache_dir))
    except BuildError as error:
        print(f"build_extension: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
