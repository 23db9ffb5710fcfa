"""Rewrite the /opt/python/cp311-cp311 paths that the ROS 2 Jazzy PyPI wheels hard-code in their CMake exports.

The wheels were built in a manylinux container whose Python lived under /opt/python/cp311-cp311;
their exported CMake targets name its include directories, so a package that generates messages
against them fails to configure anywhere else. This points them at this interpreter's real paths.
Idempotent: a second run finds nothing to change.
"""
import pathlib
import sys
import sysconfig

import numpy

BUILD_PREFIX = "/opt/python/cp311-cp311"


def replacements() -> dict[str, str]:
    return {
        f"{BUILD_PREFIX}/include/python3.11": sysconfig.get_paths()["include"],
        f"{BUILD_PREFIX}/lib/python3.11/site-packages/numpy/_core/include": numpy.get_include(),
    }


def main() -> int:
    prefix = pathlib.Path(sys.prefix)
    table = replacements()
    changed = 0
    for path in (prefix / "share").rglob("*.cmake"):
        text = path.read_text()
        if BUILD_PREFIX not in text:
            continue
        for old, new in table.items():
            text = text.replace(old, new)
        if BUILD_PREFIX in text:
            print(f"fix_ros_wheel_paths: unknown {BUILD_PREFIX} path left in {path}", file=sys.stderr)
            return 1
        path.write_text(text)
        changed += 1
    print(f"fix_ros_wheel_paths: rewrote {changed} CMake file(s) under {prefix / 'share'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
