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

__all__ = [
    "rover_slice",
    "write_csv",
    "write_npz",
    "plot_side_profile",
    "plot_time_series",
    "plot_urdf_on_terrain",
]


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
    cfg = Configuration.make(
        rec["x"][idx],
        rec["y"][idx],
        rec["z"][idx],
        rec["level_yaw"][idx],
        rec["level_roll"][idx],
        rec["body_pitch"][idx],
        rec["rocker_left"][idx],
        rec["bogie_left"][idx],
        rec["bogie_right"][idx],
        rec["steering"][idx],
    )
    return forward_kinematics(p, cfg)


def plot_side_profile(
    path: Path,
    p: VehicleParams,
    terrain: Terrain,
    rec: Mapping[str, np.ndarray],
    frames: int = 6,
    title: str = "",
    dpi: int = 110,
) -> Path:
    """Side view (x, z) of the terrain under the path with the rover's left side drawn at intervals
    (PNG at ``dpi``, cropped to the drawing)."""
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
    y_track = np.interp(xs, rec["x"], rec["y"]) + p.half_track * np.cos(
        np.interp(xs, rec["x"], rec["level_yaw"])
    )
    y_track = np.clip(y_track, y0, y1)
    ax.fill_between(
        xs,
        terrain.height(xs, y_track),
        np.nanmin(terrain.height(xs, y_track)) - 0.05,
        color="#c8b68a",
        alpha=0.8,
        label="terrain (left track)",
    )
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
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def plot_time_series(path: Path, rec: Mapping[str, np.ndarray], title: str = "", dpi: int = 110) -> Path:
    """Joint angles, normal forces, speed and motor power against time (PNG at ``dpi``)."""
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
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)


def _box_faces(size, R, p) -> list[np.ndarray]:
    """The six faces (4 corners each, world m) of a box of ``size`` centred at p, axes R."""
    h = 0.5 * np.asarray(size, float)
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    w = p + c @ R.T
    quads = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [w[list(q)] for q in quads]


def _cylinder_faces(radius: float, length: float, R, p, n: int = 28) -> list[np.ndarray]:
    """Two end discs and the side strips of a cylinder along its z (URDF), world m."""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)], -1)
    top, bot = p + (ring + [0, 0, length / 2]) @ R.T, p + (ring - [0, 0, length / 2]) @ R.T
    return [top, bot] + [np.array([top[k], top[(k + 1) % n], bot[(k + 1) % n], bot[k]]) for k in range(n)]


def _urdf_joint_angles(cfg: Configuration) -> dict[str, float]:
    """The URDF's joint angles (rad) in configuration ``cfg``: rockers, bogies, steering, and
    every wheel's spin at 0."""
    q = dict(
        zip(["rocker_left", "rocker_right", "bogie_left", "bogie_right"], np.ravel(cfg.joints()).tolist())
    )
    steering = np.ravel(cfg.steering)
    for k, w in enumerate(WHEEL_NAMES):
        q[f"{w}_steering"], q[f"{w}_wheel"] = float(steering[k]), 0.0
    return q


def _draw_terrain_patch(ax, terrain: Terrain, cx: float, cy: float, margin: float):
    """The terrain within ``margin`` (m) of (cx, cy) as a surface on the 3-D axes ``ax``
    (coloured by height, sand tinted yellow); returns its grid (xs, ys, Z; m)."""
    import matplotlib.pyplot as plt

    x0, x1, y0, y1 = terrain.bounds
    xs = np.linspace(max(x0, cx - margin), min(x1, cx + margin), 70)
    ys = np.linspace(max(y0, cy - margin), min(y1, cy + margin), 70)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    Z = terrain.height(X, Y)
    span = max(float(np.ptp(Z)), 1e-6)
    face = plt.cm.gist_earth(0.55 + 0.3 * (Z - Z.min()) / span)
    sand = np.array([terrain.soil_name(int(s)) == "sand" for s in np.ravel(terrain.soil_at(X, Y))]).reshape(
        X.shape
    )
    face[sand] = 0.5 * face[sand] + 0.5 * np.array([0.93, 0.80, 0.45, 1.0])
    ax.computed_zorder = False  # the rover above the ground it stands on; its own faces sorted by depth
    ax.plot_surface(
        X, Y, Z, facecolors=face, rstride=1, cstride=1, linewidth=0, antialiased=False, shade=True, zorder=0
    )
    return xs, ys, Z


def _urdf_visual_faces(root, poses: Mapping, base_R: np.ndarray, base_p: np.ndarray, colours: Mapping):
    """The polygons (world frame, m) of the boxes and cylinders among the visuals of the URDF
    ``root`` (an ElementTree element), its links at ``poses`` (base_link frame) and base_link
    at (``base_R``, ``base_p``); returns (faces, their RGBA colours)."""
    from .ros.urdf import rpy_matrix

    faces, rgbas = [], []
    for link in root.findall("link"):
        if link.get("name") not in poses:
            continue  # the fixed sensor mounts (parse_joints leaves them out)
        R_l, p_l = poses[link.get("name")]
        R_w, p_w = base_R @ R_l, base_p + base_R @ p_l
        for vis in link.findall("visual"):
            o = vis.find("origin")
            xyz = [float(v) for v in o.get("xyz", "0 0 0").split()] if o is not None else [0.0, 0.0, 0.0]
            rpy = [float(v) for v in o.get("rpy", "0 0 0").split()] if o is not None else [0.0, 0.0, 0.0]
            R, p = R_w @ rpy_matrix(*rpy), p_w + R_w @ np.asarray(xyz)
            geom = vis.find("geometry")[0]
            if geom.tag == "box":
                parts = _box_faces([float(v) for v in geom.get("size").split()], R, p)
            elif geom.tag == "cylinder":
                parts = _cylinder_faces(float(geom.get("radius")), float(geom.get("length")), R, p)
            else:
                continue
            mat = vis.find("material")
            rgba = colours.get(mat.get("name") if mat is not None else "", [0.5, 0.5, 0.5, 1.0])
            faces += parts
            rgbas += [rgba] * len(parts)
    return faces, rgbas


def plot_urdf_on_terrain(
    path: Path, urdf_xml: str, kin, cfg: Configuration, terrain: Terrain, title: str = "", margin: float = 0.6
) -> Path:
    """A 3-D picture of the URDF's visuals (boxes, cylinders) in the pose of ``cfg`` (its
    joint angles chained through the URDF's joints, base_link at the centroid with the body's
    orientation ``kin.body_frame``) over the terrain around it (coloured by height; sand
    tinted yellow), drawn offline with matplotlib."""
    import xml.etree.ElementTree as ET

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from .ros.urdf import link_poses, parse_joints

    poses = link_poses(parse_joints(urdf_xml), _urdf_joint_angles(cfg))
    base_R, base_p = np.asarray(kin.body_frame), np.asarray(kin.position)
    root = ET.fromstring(urdf_xml)
    colours = {
        m.get("name"): [float(c) for c in m.find("color").get("rgba").split()]
        for m in root.findall("material")
        if m.find("color") is not None
    }
    fig = plt.figure(figsize=(10, 7))
    ax = fig.add_subplot(projection="3d")
    xs, ys, Z = _draw_terrain_patch(ax, terrain, float(base_p[0]), float(base_p[1]), margin)
    faces, rgbas = _urdf_visual_faces(root, poses, base_R, base_p, colours)
    ax.add_collection3d(
        Poly3DCollection(faces, facecolors=rgbas, edgecolor=(0, 0, 0, 0.3), linewidth=0.3, zorder=1)
    )
    for axis, col in zip(range(3), ("r", "g", "b")):  # base_link's axes, 0.1 m
        tip = base_p + 0.1 * base_R[:, axis]
        ax.plot([base_p[0], tip[0]], [base_p[1], tip[1]], [base_p[2], tip[2]], color=col, lw=2, zorder=2)
    zlo = float(Z.min())
    zhi = max(float(Z.max()), float(base_p[2]) + 0.15)
    ax.set_xlim(xs[0], xs[-1])
    ax.set_ylim(ys[0], ys[-1])
    ax.set_zlim(zlo, zhi)
    ax.set_box_aspect((xs[-1] - xs[0], ys[-1] - ys[0], zhi - zlo))
    ax.view_init(elev=28, azim=-125)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title or "URDF on the terrain")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
