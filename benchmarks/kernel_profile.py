"""Where a campaign mission's CPU goes, compiled kernels by name: runs missions of a campaign
spec in one process under Linux ``perf`` (sampling) and prints the share of samples per
function, the model's numba kernels named (JSON):

    python benchmarks/kernel_profile.py --spec config/campaigns/mars_like_waves.yaml --missions 1:21

Needs ``perf`` (Debian: ``apt install linux-perf``). perf cannot name code that numba compiled
at run time: after the missions this process reads the objects LLVM registered with its GDB
JIT interface (``__jit_debug_descriptor``, a symbol of llvmlite's library) and writes perf's map
of them (``/tmp/perf-<pid>.map``), which ``perf report`` then reads. The kernels are loaded and
a short mission run before the sampling starts, so loading is not in the figures.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rocker_bogie_sim.resources import share_dir


class _Entry(ctypes.Structure):
    """One object in LLVM's GDB JIT list (``jit_code_entry`` of GDB's JIT interface)."""


_Entry._fields_ = [
    ("next", ctypes.POINTER(_Entry)),
    ("prev", ctypes.POINTER(_Entry)),
    ("symfile_addr", ctypes.c_void_p),
    ("symfile_size", ctypes.c_uint64),
]


class _Descriptor(ctypes.Structure):
    """The list's head (``jit_descriptor``)."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("action", ctypes.c_uint32),
        ("relevant", ctypes.POINTER(_Entry)),
        ("first", ctypes.POINTER(_Entry)),
    ]


def _readelf(*args: str) -> str:
    """readelf's wide output for ``args``."""
    return subprocess.run(["readelf", "-W", *args], capture_output=True, text=True, check=True).stdout


def _descriptor() -> _Descriptor:
    """LLVM's ``__jit_debug_descriptor`` in this process: a local symbol of llvmlite's library,
    found from its symbol table and where the library is mapped."""
    import llvmlite.binding as llb

    lib = os.path.realpath(llb.ffi.lib._name)
    maps = [line for line in open("/proc/self/maps") if os.path.realpath(line.split()[-1]) == lib]
    offsets = [
        int(line.split()[1], 16)
        for line in _readelf("-s", lib).splitlines()
        if line.endswith(" __jit_debug_descriptor")
    ]
    if not maps or not offsets:
        raise RuntimeError(
            f"no __jit_debug_descriptor in {lib} (a stripped llvmlite?): cannot name the kernels"
        )
    return _Descriptor.from_address(min(int(line.split("-")[0], 16) for line in maps) + offsets[0])


def write_perf_map(workdir: Path) -> Path:
    """perf's map of every function LLVM has loaded into this process (``/tmp/perf-<pid>.map``:
    start address and size in bytes, hex, and the symbol, a line each), from the objects its GDB
    JIT interface holds (each written to ``workdir`` for readelf); returns its path."""
    entry = _descriptor().first
    rows = []
    n = 0
    while entry:
        obj = workdir / f"jit{n}.o"
        obj.write_bytes(ctypes.string_at(entry.contents.symfile_addr, entry.contents.symfile_size))
        n += 1
        sections = {}
        for line in _readelf("-S", str(obj)).splitlines():
            m = re.match(r"\s*\[\s*(\d+)\]\s+\S+\s+\S+\s+([0-9a-f]+)", line)
            if m:
                sections[int(m.group(1))] = int(m.group(2), 16)
        for line in _readelf("-s", str(obj)).splitlines():
            f = line.split()  # Num: Value Size Type Bind Vis Ndx Name; a size of 100000 or more in hex
            if len(f) >= 8 and f[3] == "FUNC" and f[6].isdigit():
                rows.append((sections.get(int(f[6]), 0) + int(f[1], 16), int(f[2], 0), f[7]))
        entry = entry.contents.next
    path = Path(f"/tmp/perf-{os.getpid()}.map")
    with path.open("w") as fh:
        for start, size, name in rows:
            fh.write(f"{start:x} {size:x} {name}\n")
    return path


def _short(symbol: str) -> str:
    """A symbol's readable name: a numba kernel's dotted name (Itanium mangling, each name after
    its length; every overload of a kernel under one name), ``_ZN16rocker_bogie_sim5model7contact
    18wheel_contact_intoB3v66...`` is ``rocker_bogie_sim.model.contact.wheel_contact_into``;
    another's without its version suffix (``hypot@@GLIBC_2.35`` is ``hypot``)."""
    if not symbol.startswith("_ZN"):
        return symbol.split("@")[0]
    names, i = [], 3
    while i < len(symbol) and symbol[i].isdigit():
        j = i
        while j < len(symbol) and symbol[j].isdigit():
            j += 1
        n = int(symbol[i:j])
        names.append(symbol[j : j + n])
        i = j + n
    return ".".join(names) or symbol


def run_missions(spec_path: str, first: int, stop: int, work: Path) -> None:
    """The sampled process: the kernels loaded, then ``work/ready``; once perf samples
    (``work/go``) missions first..stop-1, then ``work/ran`` (perf stops), the perf map written,
    ``work/done`` (the CPU seconds of the missions and the map's path, JSON)."""
    from rocker_bogie_sim.studies import campaign as C

    spec = C.load_spec(spec_path)
    C.run_one(dict(C.mission(spec, 0), max_time=2.0))
    (work / "ready").touch()
    while not (work / "go").exists():
        time.sleep(0.05)
    cpu = time.process_time()
    for i in range(first, stop):
        C.run_one(C.mission(spec, i))
    cpu = time.process_time() - cpu
    (work / "ran").touch()
    time.sleep(0.5)  # the readelf runs below are not the missions'
    (work / "done.tmp").write_text(json.dumps({"cpu_s": round(cpu, 3), "map": str(write_perf_map(work))}))
    (work / "done.tmp").rename(work / "done")


def _sample(args, work: Path, first: int, stop: int) -> Path:
    """Runs the missions in a child process under ``perf record`` (started on it once its kernels
    are loaded); returns perf's data file."""
    child = subprocess.Popen(
        [sys.executable, __file__, "--spec", args.spec, "--child", str(work), str(first), str(stop)]
    )
    data = work / "perf.data"
    try:
        while not (work / "ready").exists():
            if child.poll() is not None:
                raise RuntimeError(
                    f"the mission process ended (status {child.returncode}) before it was ready"
                )
            time.sleep(0.1)
        # perf runs this command once it samples the child: the child's missions start then
        wait = f"touch {work / 'go'}; while [ ! -f {work / 'ran'} ]; do sleep 0.2; done"
        perf = ["perf", "record", "-q", "-F", str(args.freq), "-p", str(child.pid), "-o", str(data)]
        subprocess.run([*perf, "--", "sh", "-c", wait], check=True, stdout=subprocess.DEVNULL)
        if child.wait() != 0:
            raise RuntimeError(f"the mission process failed (status {child.returncode})")
    finally:
        if child.poll() is None:
            child.kill()
    return data


def _shares(report: str, top: int) -> tuple[dict, list]:
    """The share (%) of perf's samples per library and the ``top`` functions, from ``perf report
    --sort dso,sym`` text; the compiled kernels' library named as such."""
    by_dso: dict[str, float] = {}
    by_function: dict[tuple[str, str], float] = {}
    for line in report.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+(\S.*?)\s+\[[.k]\]\s+(\S+)", line)
        if m:
            share, dso, name = float(m.group(1)), m.group(2).strip(), _short(m.group(3))
            dso = "compiled kernels" if dso.startswith("[JIT]") else dso
            by_dso[dso] = by_dso.get(dso, 0.0) + share
            by_function[(dso, name)] = by_function.get((dso, name), 0.0) + share
    libraries = {k: round(v, 2) for k, v in sorted(by_dso.items(), key=lambda kv: -kv[1])[:8]}
    functions = [
        {"function": name, "library": dso, "percent": round(share, 2)}
        for (dso, name), share in sorted(by_function.items(), key=lambda kv: -kv[1])[:top]
    ]
    return libraries, functions


def main(argv=None) -> int:
    """The profile as JSON on stdout (see the module doc)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(share_dir() / "config" / "campaigns" / "mars_like_waves.yaml"))
    ap.add_argument("--missions", default="1:21", help="first:stop (stop excluded)")
    ap.add_argument("--top", type=int, default=25, help="how many functions to list")
    ap.add_argument("--freq", type=int, default=999, help="samples per second")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        run_missions(args.spec, int(args.child[1]), int(args.child[2]), Path(args.child[0]))
        return 0
    for tool, package in (("perf", "linux-perf"), ("readelf", "binutils")):
        if shutil.which(tool) is None:
            sys.exit(f"kernel_profile needs {tool} (Debian: apt install {package})")
    first, stop = (int(v) for v in args.missions.split(":"))
    work = Path(tempfile.mkdtemp(prefix="kernel_profile_"))
    try:
        data = _sample(args, work, first, stop)
        done = json.loads((work / "done").read_text())
        report = subprocess.run(
            ["perf", "report", "-i", str(data), "--stdio", "--sort", "dso,sym", "-q"],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
    finally:
        mapped = work / "done"
        if mapped.exists():
            Path(json.loads(mapped.read_text())["map"]).unlink(missing_ok=True)
        shutil.rmtree(work, ignore_errors=True)
    libraries, functions = _shares(report, args.top)
    out = {
        "command": "python benchmarks/" + Path(__file__).name + " " + " ".join(sys.argv[1:]),
        "spec": args.spec,
        "missions": [first, stop],
        "cpu_s": done["cpu_s"],
        "share_percent_by_library": libraries,
        "share_percent_by_function": functions,
    }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
