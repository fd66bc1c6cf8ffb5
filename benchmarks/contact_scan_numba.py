"""What a compiled kernel would buy: the rim scan's depth profile in numpy and in numba.

At B = 256 the rim scan (``tire_contact_forces``: 6 x 91 rim samples per rover, a terrain
triangle lookup and a depth for each) is about 60 % of a step (cProfile, 2026-12-15; what
compiling only the lookups buys a whole step: ``benchmarks/step_numba.py``). This measures that profile
(rim points, triangle lookup, height, node-interpolated n_z, depth normal to the terrain) for
B x 6 wheels both ways on the same inputs, checks they agree, and prints JSON.

numba is not a dependency of the package; run this in an environment that has it, e.g.
``python -m venv /tmp/nb && /tmp/nb/bin/pip install numba==0.68.1 numpy==2.4.6 pyyaml==6.0.4``
then ``PYTHONPATH=. /tmp/nb/bin/python benchmarks/contact_scan_numba.py``. Without numba it says
so and exits 0.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np

from rocker_bogie_sim.model.contact import rim_points
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain


def numpy_profile(terrain, centre, heading, up, r, beta):
    pts = rim_points(centre, heading, up, r, beta)
    ground, n_z = terrain.height_and_slope(pts[..., 0], pts[..., 1])
    return (ground - pts[..., 2]) * n_z


def main() -> None:
    try:
        import numba
    except ImportError:
        print(json.dumps({"benchmark": "contact_scan_numba", "skipped": "numba is not installed"}))
        return

    @numba.njit(parallel=True, fastmath=False, cache=False)
    def profile(centre, heading, up, r, beta, ox, oy, inv_res, nx, ny, planes, node_nz):
        N, n = centre.shape[0], beta.shape[0]
        out = np.empty((N, n))
        sb, cb = np.sin(beta), np.cos(beta)
        for w in numba.prange(N):
            for k in range(n):
                px = centre[w, 0] + r * (sb[k] * heading[w, 0] - cb[k] * up[w, 0])
                py = centre[w, 1] + r * (sb[k] * heading[w, 1] - cb[k] * up[w, 1])
                pz = centre[w, 2] + r * (sb[k] * heading[w, 2] - cb[k] * up[w, 2])
                fx, fy = (px - ox) * inv_res, (py - oy) * inv_res
                if not (0.0 <= fx <= nx - 1 and 0.0 <= fy <= ny - 1):
                    out[w, k] = np.nan
                    continue
                i = min(int(fx), nx - 2)
                j = min(int(fy), ny - 2)
                u, v = fx - i, fy - j
                t = (i * (ny - 1) + j) * 2 + (1 if u < v else 0)
                z = planes[t, 0] + u * planes[t, 1] + v * planes[t, 2]
                nz = node_nz[t, 0] + u * node_nz[t, 1] + v * node_nz[t, 2]
                out[w, k] = (z - pz) * nz
        return out

    p = load_vehicle("rocky3")
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    res = {"benchmark": "contact_scan_numba", "numba": numba.__version__, "numpy": np.__version__,
           "threads": numba.get_num_threads(), "results": []}
    rng = np.random.default_rng(0)
    for name in ("terrain_I", "mars_random"):
        terrain = load_terrain(name)
        for B in (1, 256):
            sim = Simulator(p, terrain, ControllerParams(), batch=B)
            if name == "mars_random":
                sim.reset(rng.uniform(3, 7, B), rng.uniform(3, 7, B), rng.uniform(-0.3, 0.3, B))
            else:
                sim.reset(np.full(B, 2.0), np.linspace(1.0, 4.0, B), 0.0)
            k = sim.kin
            beta = np.linspace(-np.radians(135.0), np.radians(135.0), 91)
            c, h, u = (np.ascontiguousarray(a.reshape(-1, 3)) for a in (k.wheel_centres, k.wheel_heading, k.wheel_up))
            table = terrain._plane_table()
            planes, node_nz = np.ascontiguousarray(table[:, :3]), np.ascontiguousarray(table[:, 3:])
            nx, ny = terrain.shape
            args = (c, h, u, p.r, beta, float(terrain.origin[0]), float(terrain.origin[1]), 1.0 / terrain.resolution,
                    nx, ny, planes, node_nz)
            ref = numpy_profile(terrain, c, h, u, p.r, beta)
            got = profile(*args)  # compiles on the first call
            agree = float(np.nanmax(np.abs(ref - got)))
            t0 = time.perf_counter()
            for _ in range(steps):
                numpy_profile(terrain, c, h, u, p.r, beta)
            t_np = (time.perf_counter() - t0) / steps
            t0 = time.perf_counter()
            for _ in range(steps):
                profile(*args)
            t_nb = (time.perf_counter() - t0) / steps
            res["results"].append({"terrain": name, "B": B, "samples": int(ref.size), "numpy_us": 1e6 * t_np,
                                   "numba_us": 1e6 * t_nb, "speedup": t_np / t_nb, "max_abs_difference_m": agree})
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
