"""What compiling the terrain lookups buys a whole step: ``benchmarks/step.py``'s measurement
with ``Terrain.height`` and ``Terrain.height_and_slope`` (the triangle lookup and plane
evaluation under every rim sample, the core of the rim scan) replaced by numba kernels, and
without, in the same process on the same inputs. Prints one JSON object.

numba is not a dependency of the package; run this in an environment that has it, e.g.
``python -m venv /tmp/nb && /tmp/nb/bin/pip install numba==0.68.1 numpy==2.4.6 pyyaml==6.0.4``
then ``PYTHONPATH=.:benchmarks /tmp/nb/bin/python benchmarks/step_numba.py [STEPS]``. Without
numba it says so and exits 0. The kernels are checked against numpy on random points (on and
off the map) before anything is timed; the step's other parts stay numpy.
"""
from __future__ import annotations

import json
import sys

import numpy as np

from step import measure  # benchmarks/ is the script's own directory

from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.terrain import Terrain, load_terrain


def compiled_lookups():
    """(height, height_and_slope) as numba-backed replacements for the Terrain methods."""
    import numba

    @numba.njit(parallel=True, cache=False)
    def kernel(x, y, ox, oy, inv_res, nx, ny, table, with_slope):
        n = x.shape[0]
        z = np.empty(n)
        nz = np.empty(n if with_slope else 0)
        for m in numba.prange(n):
            fx, fy = (x[m] - ox) * inv_res, (y[m] - oy) * inv_res
            if not (0.0 <= fx <= nx - 1 and 0.0 <= fy <= ny - 1):  # also False for NaN
                z[m] = np.nan
                if with_slope:
                    nz[m] = np.nan
                continue
            i, j = min(int(fx), nx - 2), min(int(fy), ny - 2)
            u, v = fx - i, fy - j
            t = (i * (ny - 1) + j) * 2 + (1 if u < v else 0)
            z[m] = table[t, 0] + u * table[t, 1] + v * table[t, 2]
            if with_slope:
                nz[m] = table[t, 3] + u * table[t, 4] + v * table[t, 5]
        return z, nz

    def call(self, x, y, with_slope):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        shape = x.shape
        z, nz = kernel(np.ascontiguousarray(x).ravel(), np.ascontiguousarray(y).ravel(), float(self.origin[0]),
                       float(self.origin[1]), 1.0 / self.resolution, self.shape[0], self.shape[1],
                       np.ascontiguousarray(self._plane_table()), with_slope)
        return z.reshape(shape), (nz.reshape(shape) if with_slope else None)

    def height(self, x, y):
        return call(self, x, y, False)[0]

    def height_and_slope(self, x, y):
        return call(self, x, y, True)

    return height, height_and_slope, numba.__version__, numba.get_num_threads()


def main() -> None:
    try:
        height, height_and_slope, version, threads = compiled_lookups()
    except ImportError:
        print(json.dumps({"benchmark": "step_numba", "skipped": "numba is not installed"}))
        return
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    p = load_vehicle("rocky3")
    out = {"benchmark": "Simulator.step, terrain lookups numpy vs numba", "numba": version, "threads": threads,
           "numpy": np.__version__, "steps": steps, "results": {}}
    numpy_methods = (Terrain.height, Terrain.height_and_slope)
    rng = np.random.default_rng(1)
    for name in ("terrain_I", "mars_random"):
        t = load_terrain(name)
        x0, x1, y0, y1 = t.bounds
        xs = rng.uniform(x0 - 0.5, x1 + 0.5, 100_000)
        ys = rng.uniform(y0 - 0.5, y1 + 0.5, 100_000)
        ref_z, ref_nz = t.height_and_slope(xs, ys)
        got_z, got_nz = height_and_slope(t, xs, ys)
        same_nan = bool(np.array_equal(np.isnan(ref_z), np.isnan(got_z)))
        diff = float(max(np.nanmax(np.abs(ref_z - got_z)), np.nanmax(np.abs(ref_nz - got_nz))))
        if not same_nan or diff > 1e-12:
            raise SystemExit(f"numba lookup disagrees with numpy on {name}: max difference {diff}, NaNs equal {same_nan}")
        rows = []
        for B in (1, 16, 64, 256):
            row = {"B": B}
            for label, methods in (("numpy", numpy_methods), ("numba", (height, height_and_slope))):
                Terrain.height, Terrain.height_and_slope = methods
                try:
                    m = measure(p, t, B, steps, np.random.default_rng(0))
                finally:
                    Terrain.height, Terrain.height_and_slope = numpy_methods
                row[label] = {k: m[k] for k in ("us_per_rover_step", "rover_steps_per_s", "real_time_factor_per_rover",
                                                "not_converged_steps", "rate_limited_steps")}
            row["speedup"] = row["numpy"]["us_per_rover_step"] / row["numba"]["us_per_rover_step"]
            rows.append(row)
        out["results"][name] = {"lookup_max_abs_difference": diff, "rows": rows}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
