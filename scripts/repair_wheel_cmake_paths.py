"""Rewrite the build-machine paths hard-coded in the ROS 2 wheels' CMake config files.

The PyPI wheels of ROS 2 Jazzy ship CMake config files that name the Python include
directory and the numpy include directory of the machine that built them. CMake's generate
step then fails with "Imported target ... includes non-existent path". This script replaces
those paths with the ones of the running interpreter. Idempotent.

Usage: python scripts/repair_wheel_cmake_paths.py <prefix>   (the virtual environment)
"""

import pathlib
import sys
import sysconfig

import numpy

BUILD_MACHINE_PATHS = {
    "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include": numpy.get_include(),
    "/opt/python/cp311-cp311/include/python3.11": sysconfig.get_paths()["include"],
}


def repair(prefix: pathlib.Path) -> int:
    """Rewrite every CMake file under ``prefix/share``; return the number of files changed."""
    changed = 0
    for path in (prefix / "share").rglob("*.cmake"):
        text = path.read_text(errors="surrogateescape")
        new = text
        for old, here in BUILD_MACHINE_PATHS.items():
            new = new.replace(old, here)
        if new != text:
            path.write_text(new, errors="surrogateescape")
            changed += 1
    return changed


def main() -> None:
    if len(sys.argv) != 2:
        sys.exit("usage: repair_wheel_cmake_paths.py <prefix>")
    prefix = pathlib.Path(sys.argv[1]).resolve()
    if not (prefix / "share").is_dir():
        sys.exit(f"repair_wheel_cmake_paths: no share/ folder under prefix {prefix}")
    print(f"repaired build-machine paths in {repair(prefix)} CMake files under {prefix}/share")


if __name__ == "__main__":
    main()
