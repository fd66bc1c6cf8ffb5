#!/usr/bin/env python3
"""Build this repository's ROS 2 interface packages into a venv of PyPI ROS wheels.

    python interfaces/build.py --prefix .venv [--stamp .venv/.interfaces-built] [PACKAGE ...]

``make venv`` runs it after installing requirements.txt. The PyPI wheels carry ament_cmake and
the rosidl generators but no tf2_msgs, so ``tf2_msgs`` (TFMessage, upstream's definition) and
``rocker_bogie_sim_msgs`` (msg_defs/) are generated and compiled here with plain CMake:

1. the wheels' ``share/*/cmake/export_*__rosidl_generator_pyExport.cmake`` name the Python and
   numpy include folders of the machine that built the wheels; they are pointed at this
   interpreter's (``sysconfig.get_paths()['include']``, ``numpy.get_include()``);
2. ``cmake -S interfaces/<pkg> -B <build> -DCMAKE_INSTALL_PREFIX=<venv>``, ``cmake --build``,
   ``cmake --install`` with ``AMENT_PREFIX_PATH`` and ``CMAKE_PREFIX_PATH`` set to the venv;
3. the packages must then import from the venv's Python with no sourcing.

Without a C and C++ compiler or cmake it says so and exits 0 without the stamp: everything
else works, the simulator just does not publish /tf, /tf_static and physics, and the tests
that need these types are skipped with that reason. A failed build with the tools present
exits 1 with the end of the build log. On a full ROS 2 install use colcon instead (README).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
PACKAGES = ("tf2_msgs", "rocker_bogie_sim_msgs")
#: What each package must offer to Python once installed.
CHECKS = {
    "tf2_msgs": "from tf2_msgs.msg import TFMessage",
    "rocker_bogie_sim_msgs": "from rocker_bogie_sim_msgs.msg import PhysicsStep, WheelState",
}
_INCLUDES = re.compile(r'(INTERFACE_INCLUDE_DIRECTORIES ")([^"]*)(")')


def missing_tools(prefix: Path) -> list[str]:
    """Names of the build tools that are not on PATH (the venv's bin/ included)."""
    path = os.pathsep.join([str(prefix / "bin"), os.environ.get("PATH", "")])
    wanted = {
        "C compiler (cc, gcc or $CC)": [os.environ.get("CC", ""), "cc", "gcc", "clang"],
        "C++ compiler (c++, g++ or $CXX)": [os.environ.get("CXX", ""), "c++", "g++", "clang++"],
        "cmake": ["cmake"],
    }
    return [
        what for what, names in wanted.items() if not any(n and shutil.which(n, path=path) for n in names)
    ]


def fix_wheel_include_dirs(prefix: Path, python: Path) -> int:
    """Point the wheels' rosidl_generator_py CMake exports at this machine's Python and numpy
    headers; returns how many files changed (0 when already done)."""
    out = subprocess.run(
        [
            str(python),
            "-c",
            "import sysconfig, numpy; print(sysconfig.get_paths()['include']); print(numpy.get_include())",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    python_inc, numpy_inc = out.stdout.split()
    if not (Path(python_inc) / "Python.h").is_file():
        raise SystemExit(
            f"interfaces: {python_inc}/Python.h is missing: install the Python development headers "
            f"(Debian: python3-dev) to build the interface packages"
        )
    changed = 0
    for f in sorted((prefix / "share").glob("*/cmake/export_*__rosidl_generator_pyExport.cmake")):
        text = f.read_text()
        new = _INCLUDES.sub(lambda m: f"{m.group(1)}{python_inc};{numpy_inc}{m.group(3)}", text)
        if new != text:
            f.write_text(new)
            changed += 1
    return changed


def build_package(name: str, prefix: Path, build_root: Path, python: Path, jobs: int) -> None:
    """Configure, build and install interfaces/<name> into ``prefix`` (logs in the build folder)."""
    src, build = HERE / name, build_root / name
    build.mkdir(parents=True, exist_ok=True)
    env = dict(
        os.environ,
        AMENT_PREFIX_PATH=str(prefix),
        CMAKE_PREFIX_PATH=str(prefix),
        PATH=os.pathsep.join([str(prefix / "bin"), os.environ.get("PATH", "")]),
    )
    env.pop("PYTHONPATH", None)
    steps = [
        (
            "configure",
            [
                "cmake",
                "-S",
                str(src),
                "-B",
                str(build),
                f"-DCMAKE_INSTALL_PREFIX={prefix}",
                f"-DPython3_EXECUTABLE={python}",
                "-DBUILD_TESTING=OFF",
                "-DCMAKE_BUILD_TYPE=Release",
            ],
        ),
        ("build", ["cmake", "--build", str(build), "--parallel", str(jobs)]),
        ("install", ["cmake", "--install", str(build)]),
    ]
    for step, cmd in steps:
        log = build / f"{step}.log"
        with open(log, "w") as fh:
            rc = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env).returncode
        if rc != 0:
            tail = "".join(log.read_text(errors="replace").splitlines(keepends=True)[-40:])
            raise SystemExit(f"{tail}\ninterfaces: {step} of {name} failed (exit {rc}); full log: {log}")


def check_import(name: str, python: Path) -> None:
    env = {
        k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "LD_LIBRARY_PATH")
    }
    out = subprocess.run([str(python), "-c", CHECKS[name]], capture_output=True, text=True, env=env)
    if out.returncode != 0:
        raise SystemExit(
            f"{out.stderr}\ninterfaces: {name} was installed but does not import: {CHECKS[name]}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--prefix", type=Path, required=True, help="the venv (install prefix of the ROS wheels)")
    ap.add_argument("--build-dir", type=Path, default=None, help="default: <prefix>/build/interfaces")
    ap.add_argument("--stamp", type=Path, default=None, help="touched after every package built and imported")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("packages", nargs="*", default=list(PACKAGES), help=f"default: {' '.join(PACKAGES)}")
    args = ap.parse_args(argv)
    unknown = sorted(set(args.packages) - set(PACKAGES))
    if unknown:
        ap.error(f"unknown package {unknown[0]!r}: allowed {', '.join(PACKAGES)}")
    prefix = args.prefix.resolve()
    python = prefix / "bin" / "python"
    if not python.exists():
        print(f"interfaces: {python} not found: create the venv first (make venv)", file=sys.stderr)
        return 1
    missing = missing_tools(prefix)
    if missing:
        print(
            "*" * 78 + "\n"
            f"interfaces: NOT BUILT ({', '.join(args.packages)}): no {', no '.join(missing)} found.\n"
            "  Everything else works, but the simulator does not publish /tf, /tf_static or physics,\n"
            "  and the tests that need tf2_msgs or rocker_bogie_sim_msgs are skipped.\n"
            "  Install them (Debian: apt-get install gcc g++ cmake) and run `make venv` again.\n" + "*" * 78,
            file=sys.stderr,
        )
        return 0
    fix_wheel_include_dirs(prefix, python)
    build_root = (args.build_dir or prefix / "build" / "interfaces").resolve()
    for name in args.packages:
        print(f"interfaces: building {name} into {prefix}", file=sys.stderr)
        build_package(name, prefix, build_root, python, max(1, args.jobs))
        check_import(name, python)
    if args.stamp:
        args.stamp.touch()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
