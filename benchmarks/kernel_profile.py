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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rocker_bogie_sim.resources import share_dir


class _Entry(ctypes.Structure):
    pass


_Entry._fields_ = [
    ("next", ctypes.POINTER(_Entry)),
    ("prev", ctypes.POINTER(_Entry)),
    ("symfile_addr", ctypes.c_void_p),
    ("symfile_size", ctypes.c_uint64),
]


class _Descriptor(ctypes.Structure):
    _fields_ = [
        ("version", ctypes.c_uint32),
        ("action", ctypes.c_uint32),
        ("relevant", ctypes.POINTER(_Entry)),
        ("first", ctypes.POINTER(_Entry)),
    ]


def _readelf(*args: str) -> str:
    return subprocess.run(["readelf", "-W", *args], capture_output=True, text=True, check=True).stdout


def write_perf_map(workdir: Path) -> int:
    """perf's map (``/tmp/perf-<pid>.map``: start, size, name per line) of every function LLVM
    has loaded into this process; returns how many."""
    import llvmlite.binding as llb

    lib = llb.ffi.lib._name
    base = min(int(line.split("-")[0], 16) for line in open("/proc/self/maps") if line.rstrip().endswith(lib))
    offset = next(
        int(line.split()[1], 16)
        for line in _readelf("-s", lib).splitlines()
        if line.endswith(" __jit_debug_descriptor")
    )
    entry = _Descriptor.from_address(base + offset).first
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
            f = line.split()
            if len(f) >= 8 and f[3] == "FUNC" and f[6].isdigit():
                rows.append((sections.get(int(f[6]), 0) + int(f[1], 16), int(f[2]), f[7]))
        entry = entry.contents.next
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as fh:
        for start, size, name in rows:
            fh.write(f"{start:x} {size:x} {name}\n")
    return len(rows)


def _short(symbol: str) -> str:
    """A numba symbol's dotted name (Itanium mangling, each name after its length):
    ``_ZN16rocker_bogie_sim5model7contact18wheel_contact_intoB3v66...`` is
    ``rocker_bogie_sim.model.contact.wheel_contact_into``."""
    if not symbol.startswith("_ZN"):
        return symbol
    names, i = [], 3
    while i < len(symbol) and symbol[i].isdigit():
        j = i
        while symbol[j].isdigit():
            j += 1
        n = int(symbol[i:j])
        names.append(symbol[j : j + n])
        i = j + n
    return ".".join(names) or symbol


def run_missions(spec_path: str, first: int, stop: int, ready: Path, done: Path) -> None:
    """The sampled process: kernels loaded, ``ready`` written, missions first..stop-1, then
    ``ran`` written (perf stops), the perf map written, ``done`` written."""
    from rocker_bogie_sim.studies import campaign as C

    spec = C.load_spec(spec_path)
    C.run_one(dict(C.mission(spec, 0), max_time=2.0))
    ready.write_text(str(os.getpid()))
    time.sleep(1.0)  # perf attaches
    cpu = time.process_time()
    for i in range(first, stop):
        C.run_one(C.mission(spec, i))
    cpu = time.process_time() - cpu
    (ready.parent / "ran").write_text("")
    time.sleep(1.0)  # perf stops
    n = write_perf_map(ready.parent)
    done.write_text(json.dumps({"cpu_s": round(cpu, 3), "functions_mapped": n}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(share_dir() / "config" / "campaigns" / "mars_like_waves.yaml"))
    ap.add_argument("--missions", default="1:21", help="first:stop (stop excluded)")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--freq", type=int, default=999, help="samples per second")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    first, stop = (int(v) for v in args.missions.split(":"))
    if args.child:
        work = Path(args.child[0])
        run_missions(args.spec, int(args.child[1]), int(args.child[2]), work / "ready", work / "done")
        return 0
    work = Path(tempfile.mkdtemp(prefix="kernel_profile_"))
    child = subprocess.Popen(
        [sys.executable, __file__, "--spec", args.spec, "--child", str(work), str(first), str(stop)]
    )
    while not (work / "ready").exists():
        if child.poll() is not None:
            raise RuntimeError("the mission process ended before it was ready")
        time.sleep(0.1)
    data = work / "perf.data"
    wait = f"while [ ! -f {work / 'ran'} ]; do sleep 0.2; done"
    subprocess.run(
        ["perf", "record", "-q", "-F", str(args.freq), "-p", (work / "ready").read_text(), "-o", str(data),
         "--", "sh", "-c", wait],
        check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    child.wait()
    report = subprocess.run(
        ["perf", "report", "-i", str(data), "--stdio", "--sort", "dso,sym", "-q"],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    rows, by_dso = [], {}
    for line in report.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+(\S.*?)\s+\[[.k]\]\s+(\S+)", line)
        if not m:
            continue
        share, dso, sym = float(m.group(1)), m.group(2).strip(), m.group(3)
        dso = "compiled kernels" if dso.startswith("[JIT]") else dso
        by_dso[dso] = round(by_dso.get(dso, 0.0) + share, 2)
        rows.append((share, dso, _short(sym)))
    merged: dict[tuple[str, str], float] = {}
    for share, dso, name in rows:
        merged[(dso, name)] = merged.get((dso, name), 0.0) + share
    top = sorted(merged.items(), key=lambda kv: -kv[1])[: args.top]
    out = {
        "command": "python benchmarks/" + Path(__file__).name + " " + " ".join(sys.argv[1:]),
        "spec": args.spec,
        "missions": [first, stop],
        **json.loads((work / "done").read_text()),
        "share_percent_by_library": dict(sorted(by_dso.items(), key=lambda kv: -kv[1])[:8]),
        "share_percent_by_function": [
            {"function": name, "library": dso, "percent": round(share, 2)} for (dso, name), share in top
        ],
    }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
