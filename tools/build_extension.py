"""Build the OctaWave extension zips with Blender's own extension tool.

Downloads the scipy, PyWavelets and threadpoolctl wheels (never numpy: Blender ships it) for each platform
and Python version, stages ``addon/`` with a manifest that lists them, then runs
``blender_ext.py build --split-platforms`` and ``validate`` from the bpy module.

    python tools/build_extension.py [--platforms linux-x64,...] [--pythons 3.11,3.13] [--out build/dist]
"""

import argparse
import glob
import os
import re
import shutil
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUNDLED = ("scipy==1.17.1", "PyWavelets==1.9.0", "threadpoolctl==3.8.0")
PYTHONS = ("3.11", "3.13")  # Blender 4.2–5.0, Blender 5.1+
# Blender platform name -> wheel platform tags pip may pick from, best first.
PLATFORMS = {
    "linux-x64": ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64"),
    "linux-arm64": ("manylinux_2_28_aarch64", "manylinux_2_27_aarch64", "manylinux_2_17_aarch64"),
    "windows-x64": ("win_amd64",),
    "macos-arm64": ("macosx_14_0_arm64", "macosx_12_0_arm64", "macosx_11_0_arm64"),
    "macos-x64": ("macosx_14_0_x86_64", "macosx_10_14_x86_64", "macosx_10_13_x86_64", "macosx_10_9_x86_64"),
}


def blender_ext_tool():
    """Path of ``blender_ext.py`` inside the installed bpy module."""
    import bpy

    tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    if not os.path.isfile(tool):
        sys.exit(f"build: {tool} not found in the bpy module")
    return tool


def download_wheels(platform, python, cache):
    """Download the bundled wheels for one platform and Python; returns their paths."""
    target = os.path.join(cache, platform, python)
    os.makedirs(target, exist_ok=True)
    command = [sys.executable, "-m", "pip", "download", "--quiet", "--only-binary=:all:", "--no-deps",
               "--python-version", python, "--implementation", "cp", "-d", target, *BUNDLED]
    for tag in PLATFORMS[platform]:
        command += ["--platform", tag]
    subprocess.run(command, check=True)
    wheels = sorted(glob.glob(os.path.join(target, "*.whl")))
    if len(wheels) != len(BUNDLED):
        sys.exit(f"build: expected {len(BUNDLED)} wheels for {platform} / Python {python}, found {len(wheels)}")
    return wheels


def stage(wheels, platforms, stage_dir):
    """Copy the package and its wheels into ``stage_dir`` with a manifest that lists them."""
    shutil.rmtree(stage_dir, ignore_errors=True)
    shutil.copytree(os.path.join(REPO, "addon"), stage_dir,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    os.makedirs(os.path.join(stage_dir, "wheels"))
    for wheel in wheels:
        shutil.copy2(wheel, os.path.join(stage_dir, "wheels"))
    with open(os.path.join(REPO, "blender_manifest.toml"), encoding="utf-8") as handle:
        manifest = handle.read()
    names = sorted({os.path.basename(w) for w in wheels})
    listing = "wheels = [\n" + "".join(f'  "./wheels/{name}",\n' for name in names) + "]\n"
    listing += "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n"
    manifest = re.sub(r"\n\[permissions\]", "\n" + listing + "\n[permissions]", manifest, count=1)
    with open(os.path.join(stage_dir, "blender_manifest.toml"), "w", encoding="utf-8") as handle:
        handle.write(manifest)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--platforms", default=",".join(PLATFORMS),
                        help=f"comma-separated Blender platforms (default: {','.join(PLATFORMS)})")
    parser.add_argument("--pythons", default=",".join(PYTHONS), help="comma-separated Python versions")
    parser.add_argument("--out", default=os.path.join(REPO, "build", "dist"), help="output folder for the zips")
    parser.add_argument("--cache", default=os.path.join(REPO, "build", "wheels"), help="wheel download cache")
    args = parser.parse_args(argv)
    platforms = [p for p in args.platforms.split(",") if p]
    unknown = sorted(set(platforms) - set(PLATFORMS))
    if unknown:
        sys.exit(f"build: unknown platform {unknown[0]} (choose from {', '.join(PLATFORMS)})")
    wheels = [w for p in platforms for py in args.pythons.split(",") for w in download_wheels(p, py, args.cache)]
    stage_dir = os.path.join(REPO, "build", "stage")
    stage(wheels, platforms, stage_dir)
    tool = blender_ext_tool()
    os.makedirs(args.out, exist_ok=True)
    subprocess.run([sys.executable, tool, "build", "--source-dir", stage_dir, "--output-dir", args.out,
                    "--split-platforms"], check=True)
    zips = sorted(glob.glob(os.path.join(args.out, "octawave-*.zip")))
    for path in zips:
        subprocess.run([sys.executable, tool, "validate", path], check=True)
        print(f"built {os.path.relpath(path, REPO)} ({os.path.getsize(path) / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
