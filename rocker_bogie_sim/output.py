"""Run output: CSV and NPZ export of a run's records, and the plots a person looks at.

Kept apart from the model: it writes files and draws (matplotlib, Agg backend, PNG).
Records are the simulator's stacked step records, arrays (T, B, ...) in SI units.
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .model.kinematics import Configuration, forward_kinematics
from .model.params import WHEEL_NAMES, VehicleParams
from .model.terrain import Terrain

__all__ = ["rover_slice", "write_csv", "write_npz", "plot_side_profile", "plot_time_series"]

PER_WHEEL = ("normal_force", "contact_angle", "tractive_force", "sinkage", "resistance", "slip", "torque", "power",
             "steering")


def rover_slice(records: Mapping[str, np.ndarray], rover: int = 0) -> dict[str, np.ndarray]:
    """One rover's records, cut at the step where it finished (status no longer running)."""
    status = records["status"][:, rover]
    done = np.nonzero(status != 0)[0]
    end = int(done[0]) + 1 if done.size else len(status)
    return {k: v[:end, rover] for k, v in records.items()}


def write_csv(path: Path, rec: Mapping[str, np.ndarray]) -> Path:
    """One row per step; per-wheel quantities get one column per wheel (``normal_force_front_left``)."""
    path = Path(path)
    keys = [k for k in rec if rec[k].ndim == 1]
    wheel_keys = [k for k in rec if rec[k].ndim == 2 and rec[k].shape[1] == 6]
    header = keys + [f"{k}_{w}" for k in wheel_keys for w in WHEEL_NAMES]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(len(rec["time"])):
            row = [repr(float(rec[k][i])) for k in keys]
            for k in wheel_keys:
                row.extend(repr(float(v)) for v in rec[k][i])
            w.writerow(row)
    return path


def write_npz(path: Path, records: Mapping[str, np.ndarray], summary: Any = None) -> Path:
    """All records (T, B, ...) in one compressed NPZ, plus the wheel names and the summary as JSON."""
    import json

    path = Path(path)
    extra = {"wheel_names": np.array(WHEEL_NAMES)}
    if summary is not None:
        extra["summary_json"] = np.array(json.dumps(summary))
    np.savez_compressed(path, **records, **extra)
    return path


def _kinematics(p: VehicleParams, rec: Mapping[str, np.ndarray], idx: np.ndarray):
    cfg = Configuration.make(rec["x"][idx], rec["y"][idx], rec["z"][idx], rec["level_yaw"][idx], rec["level_roll"][idx],
                             rec["body_pitch"][idx], rec["rocker_left"][idx], rec["bogie_left"][idx],
                             rec["bogie_right"][idx], rec["steering"][idx])
    return forward_kinematics(p, cfg)


def plot_side_profile(path: Path, p: VehicleParams, terrain: Terrain, rec: Mapping[str, np.ndarray],
                      frames: int = 6, title: str = "") -> Path:
    """Side view (x, z) of the terrain under the path with the rover's left side drawn at intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(rec["time"])
    idx = np.unique(np.linspace(0, n - 1, min(frames, n)).astype(int))
    kin = _kinematics(p, rec, idx)
    fig, ax = plt.subplots(figsize=(11, 4))
    # Terrain under the left wheels' track.
    xs = np.linspace(rec["x"].min() - 0.5, rec["x"].max() + 0.5, 600)
    x0, x1, y0, y1 = terrain.bounds
    xs = xs[(xs >= x0) & (xs <= x1)]
    y_track = np.interp(xs, rec["x"], rec["y"]) + p.half_track * np.cos(np.interp(xs, rec["x"], rec["level_yaw"]))
    y_track = np.clip(y_track, y0, y1)
    ax.fill_between(xs, terrain.height(xs, y_track), np.nanmin(terrain.height(xs, y_track)) - 0.05,
                    color="#c8b68a", alpha=0.8, label="terrain (left track)")
    colors = plt.cm.viridis(np.linspace(0, 1, len(idx)))
    for k, col in enumerate(colors):
        wc = kin.wheel_centres[k, :3]
        P, Q = kin.rocker_pivots[k, 0], kin.bogie_pivots[k, 0]
        ax.plot([wc[2, 0], P[0], Q[0]], [wc[2, 2], P[2], Q[2]], "-", color=col, lw=1.5)
        ax.plot([wc[0, 0], Q[0], wc[1, 0]], [wc[0, 2], Q[2], wc[1, 2]], "-", color=col, lw=1.5)
        for c in wc:
            ax.add_patch(plt.Circle((c[0], c[2]), p.r, fill=False, color=col, lw=1.0))
        ax.plot(kin.position[k, 0], kin.position[k, 2], "s", color=col, ms=4)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(title or "side profile, left side drawn every few seconds (colour: time)")
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_time_series(path: Path, rec: Mapping[str, np.ndarray], title: str = "") -> Path:
    """Joint angles, normal forces, speed and motor power against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = rec["time"]
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    for key in ("rocker_left", "bogie_left", "bogie_right", "roll", "pitch"):
        axes[0].plot(t, np.degrees(rec[key]), label=key)
    axes[0].set_ylabel("angle (deg)")
    axes[0].legend(ncol=5, fontsize=8)
    for i, name in enumerate(WHEEL_NAMES):
        axes[1].plot(t, rec["normal_force"][:, i], label=name)
    axes[1].set_ylabel("normal force (N)")
    axes[1].legend(ncol=3, fontsize=8)
    axes[2].plot(t, rec["speed"], label="forward speed")
    axes[2].set_ylabel("speed (m/s)")
    axes[3].plot(t, rec["power"].sum(-1), label="motor power, all wheels")
    axes[3].set_ylabel("power (W)")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
