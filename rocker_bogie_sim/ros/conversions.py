"""Model <-> message conversions. Pure functions: numbers in, messages out (and back).

Frames: ``map`` (the terrain's frame, REP-103, z up); ``odom`` coincides with ``map`` (the
simulator knows the true pose, there is no drift); ``base_link`` is the body centroid with the
body's orientation. Every message is stamped with simulated time.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped, Quaternion, Vector3
from nav_msgs.msg import MapMetaData, OccupancyGrid, Odometry, Path
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from ..errors import TerrainError
from ..model.interference import part_names
from ..model.params import WHEEL_NAMES
from ..model.soils import ROCK, SAND
from ..model.terrain import Terrain
from .keyvalues import kv

__all__ = [
    "window_values",
    "MAP_FRAME",
    "ODOM_FRAME",
    "BASE_FRAME",
    "JOINT_NAMES",
    "header",
    "to_stamp",
    "from_stamp",
    "yaw_quaternion",
    "quaternion_yaw",
    "odometry_is_finite",
    "terrain_to_cloud",
    "cloud_to_terrain",
    "terrain_to_grid",
    "cost_to_grid",
    "odometry",
    "pose_stamped",
    "joint_state",
    "telemetry",
    "rover_markers",
    "candidates_msg",
    "candidates_from",
    "path_msg",
    "ray_markers",
]

MAP_FRAME, ODOM_FRAME, BASE_FRAME = "map", "odom", "base_link"
#: The model's true state (nav_msgs/Odometry in ``map``): what the planner and the look-ahead
#: read the rover's pose from (``odom`` is the wheel odometry, which drifts).
#: JointState names: the two rockers, the two bogies, six steering joints, six wheel spins.
JOINT_NAMES = (
    ["rocker_left", "rocker_right", "bogie_left", "bogie_right"]
    + [f"{w}_steering" for w in WHEEL_NAMES]
    + [f"{w}_wheel" for w in WHEEL_NAMES]
)


def to_stamp(t: float) -> Time:
    """Simulated time (s) as builtin_interfaces/Time."""
    ns = int(round(float(t) * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_stamp(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def yaw_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def odometry_is_finite(msg: Odometry) -> bool:
    """Whether an Odometry's pose is finite and its orientation a unit quaternion (to 1e-3):
    what the planner and the look-ahead need before they use it."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    vals = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    return all(map(math.isfinite, vals)) and abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) < 1e-3


def quaternion_yaw(q: Quaternion) -> float:
    """Yaw (rad) of a quaternion, fixed-axis XYZ (REP-103)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def header(t: float, frame: str = MAP_FRAME) -> Header:
    return Header(stamp=to_stamp(t), frame_id=frame)


# -- terrain ---------------------------------------------------------------------------------

_CLOUD_FIELDS = [
    PointField(name="x", offset=0, datatype=PointField.FLOAT64, count=1),
    PointField(name="y", offset=8, datatype=PointField.FLOAT64, count=1),
    PointField(name="z", offset=16, datatype=PointField.FLOAT64, count=1),
    PointField(name="soil", offset=24, datatype=PointField.UINT8, count=1),
]
_CLOUD_DTYPE = np.dtype(
    {
        "names": ["x", "y", "z", "soil"],
        "formats": ["<f8", "<f8", "<f8", "u1"],
        "offsets": [0, 8, 16, 24],
        "itemsize": 32,
    }
)
_SOIL_TABLE = {ROCK.name: 0, SAND.name: 1}


def terrain_to_cloud(terrain: Terrain, t: float = 0.0) -> PointCloud2:
    """The terrain exactly, as an organized PointCloud2: one point per grid node, row j (along
    y) of width nx (along x), fields x, y, z (float64, m) and soil (uint8: 0 rock, 1 sand), so
    RViz/Foxglove draw it and the planner and traversability nodes rebuild the same Terrain."""
    nx, ny = terrain.shape
    X, Y = terrain.node_xy()
    arr = np.zeros((ny, nx), _CLOUD_DTYPE)
    arr["x"], arr["y"], arr["z"] = X.T, Y.T, terrain.heights.T
    codes = np.array([_SOIL_TABLE.get(s.name, 0) for s in terrain.soils], np.uint8)
    arr["soil"] = codes[terrain.soil_index.T]
    return PointCloud2(
        header=header(t),
        height=ny,
        width=nx,
        fields=_CLOUD_FIELDS,
        is_bigendian=False,
        point_step=_CLOUD_DTYPE.itemsize,
        row_step=_CLOUD_DTYPE.itemsize * nx,
        data=arr.tobytes(),
        is_dense=True,
    )


def cloud_to_terrain(msg: PointCloud2, name: str = "terrain") -> Terrain:
    """Rebuild the Terrain from ``terrain_to_cloud``'s message; TerrainError if it is not one."""
    names = [f.name for f in msg.fields]
    if names[:4] != ["x", "y", "z", "soil"] or msg.point_step != _CLOUD_DTYPE.itemsize or msg.is_bigendian:
        raise TerrainError(
            f"terrain cloud: fields {names} / point_step {msg.point_step} "
            "are not this package's terrain layout"
        )
    nx, ny = msg.width, msg.height
    if nx < 2 or ny < 2 or len(msg.data) != nx * ny * msg.point_step:
        raise TerrainError(f"terrain cloud: {nx} x {ny} points do not match {len(msg.data)} bytes of data")
    arr = np.frombuffer(bytes(msg.data), _CLOUD_DTYPE).reshape(ny, nx)
    X, Y = arr["x"].T, arr["y"].T
    U = float(X[1, 0] - X[0, 0])
    if not (
        U > 0
        and np.allclose(np.diff(X, axis=0), U, atol=1e-9 + 1e-9 * U)
        and np.allclose(np.diff(Y, axis=1), U, atol=1e-9 + 1e-9 * U)
    ):
        raise TerrainError("terrain cloud: nodes are not a regular square grid")
    soil = arr["soil"].T.astype(np.int8)
    return Terrain(arr["z"].T.copy(), U, (float(X[0, 0]), float(Y[0, 0])), soil, (ROCK, SAND), name)


def cloud_xyz(msg: PointCloud2) -> np.ndarray:
    """The x, y, z of every point of a PointCloud2 (N, 3) float32, m (NaN rows kept);
    TerrainError unless x, y and z are little-endian float32 fields of one point."""
    fields = {f.name: f for f in msg.fields}
    if msg.is_bigendian or any(
        n not in fields or fields[n].datatype != PointField.FLOAT32 or fields[n].count != 1 for n in "xyz"
    ):
        raise TerrainError(f"cloud: needs little-endian float32 x, y, z fields, has {sorted(fields)}")
    n = msg.width * msg.height
    step = msg.point_step
    if step < 12 or len(msg.data) != n * step or max(fields[c].offset for c in "xyz") + 4 > step:
        raise TerrainError(
            f"cloud: {msg.width} x {msg.height} points of {step} bytes do not match {len(msg.data)} bytes"
        )
    dtype = np.dtype(
        {
            "names": list("xyz"),
            "formats": ["<f4"] * 3,
            "offsets": [fields[c].offset for c in "xyz"],
            "itemsize": step,
        }
    )
    arr = np.frombuffer(bytes(msg.data), dtype)
    return np.column_stack([arr["x"], arr["y"], arr["z"]])


def terrain_to_grid(terrain: Terrain, t: float = 0.0) -> OccupancyGrid:
    """The height map for display as an OccupancyGrid: 0 at the lowest node, 100 at the highest
    (flat ground is all 0). Cells are the grid's nodes, the first cell centred on node (0, 0)."""
    h = terrain.heights
    span = float(h.max() - h.min())
    scaled = np.zeros_like(h) if span <= 0 else 100.0 * (h - h.min()) / span
    U = terrain.resolution
    x0, y0 = terrain.origin
    info = MapMetaData(
        map_load_time=to_stamp(t),
        resolution=float(U),
        width=h.shape[0],
        height=h.shape[1],
        origin=Pose(
            position=Point(x=x0 - 0.5 * U, y=y0 - 0.5 * U, z=float(h.min())), orientation=Quaternion(w=1.0)
        ),
    )
    return OccupancyGrid(
        header=header(t), info=info, data=np.round(scaled.T).astype(np.int8).ravel().tolist()
    )


def cost_to_grid(grid: np.ndarray, origin: Sequence[float], resolution: float, t: float) -> OccupancyGrid:
    """A (ny, nx) int8 cost grid (-1 unknown, 0..100) from ``lookahead.cost_grid``."""
    ny, nx = grid.shape
    info = MapMetaData(
        map_load_time=to_stamp(t),
        resolution=float(resolution),
        width=nx,
        height=ny,
        origin=Pose(
            position=Point(x=float(origin[0]), y=float(origin[1]), z=0.0), orientation=Quaternion(w=1.0)
        ),
    )
    return OccupancyGrid(header=header(t), info=info, data=grid.astype(np.int8).ravel().tolist())


# -- rover state ----------------------------------------------------------------------------


def _pose(rec: dict[str, np.ndarray], quat: np.ndarray, b: int = 0) -> Pose:
    q = quat[b]
    return Pose(
        position=Point(x=float(rec["x"][b]), y=float(rec["y"][b]), z=float(rec["z"][b])),
        orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def odometry(rec: dict[str, np.ndarray], quat: np.ndarray, b: int = 0, frame: str = MAP_FRAME) -> Odometry:
    """nav_msgs/Odometry of the model's true state (``ground_truth/odom``): pose in ``frame``
    (the map), twist in ``base_link`` (forward, lateral and vertical speed m/s, yaw rate
    rad/s); covariances zero (exact)."""
    msg = Odometry(header=header(float(rec["time"][b]), frame), child_frame_id=BASE_FRAME)
    msg.pose.pose = _pose(rec, quat, b)
    msg.twist.twist.linear = Vector3(
        x=float(rec["speed"][b]), y=float(rec["lateral_velocity"][b]), z=float(rec["vertical_velocity"][b])
    )
    msg.twist.twist.angular = Vector3(x=0.0, y=0.0, z=float(rec["yaw_rate"][b]))
    return msg


def pose_stamped(rec: dict[str, np.ndarray], quat: np.ndarray, b: int = 0) -> PoseStamped:
    return PoseStamped(header=header(float(rec["time"][b])), pose=_pose(rec, quat, b))


def joint_state(rec: dict[str, np.ndarray], b: int = 0) -> JointState:
    """Rocker and bogie angles (rad), steering angles (rad), wheel spin angle (rad), rate
    (rad/s) and motor torque (N m, as effort)."""
    joints = [rec["rocker_left"][b], rec["rocker_right"][b], rec["bogie_left"][b], rec["bogie_right"][b]]
    pos = joints + list(rec["steering"][b]) + list(rec["wheel_angle"][b])
    vel = [0.0] * 10 + list(rec["wheel_rate"][b])
    eff = [0.0] * 10 + list(rec["torque"][b])
    return JointState(
        header=header(float(rec["time"][b]), BASE_FRAME),
        name=list(JOINT_NAMES),
        position=[float(v) for v in pos],
        velocity=[float(v) for v in vel],
        effort=[float(v) for v in eff],
    )


def window_values(window: dict[str, Any] | None) -> dict[str, Any]:
    """The feature window's telemetry values (``model.window``): ``window`` none, before, on or
    after the feature, and over it so far ``window_time_s``, ``window_work_J``,
    ``window_energy_J``, ``window_efficiency`` and ``window_average_power_W`` (NaN where not
    defined yet); nothing without a window."""
    if window is None:
        return {}
    phase = "after" if window["closed"] else ("on" if window["entered"] else "before")
    nan = lambda v: math.nan if v is None or not window["entered"] else float(v)  # noqa: E731
    return {
        "window": phase,
        "window_time_s": nan(window["time_s"]),
        "window_work_J": nan(window["work_J"]),
        "window_energy_J": nan(window["energy_J"]),
        "window_efficiency": nan(window["efficiency"]),
        "window_average_power_W": nan(window["average_power_W"]),
    }


def telemetry(
    rec: dict[str, np.ndarray],
    status: str,
    events: list[str],
    soils: list[str],
    contacts: np.ndarray,
    extra: dict[str, Any],
    b: int = 0,
) -> DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray: one status "rover" (power, work, energy, distance,
    events, status, the parts touching the terrain) and one per wheel (normal force, contact
    angle and point, tractive force, sinkage, slip, torque, power, soil). Level WARN on one side
    lifting off, a stop hit or interference, ERROR once tipped or stalled; rqt_runtime_monitor
    and Foxglove's diagnostics panel show it."""
    t = float(rec["time"][b])
    level = DiagnosticStatus.OK
    if status in ("tipped", "stalled", "off_map", "no_placement"):
        level = DiagnosticStatus.ERROR
    elif (
        "side_lift" in events or "stop_hit" in events or "not_converged" in events or "interference" in events
    ):
        level = DiagnosticStatus.WARN
    power = rec["power"][b]
    rover = DiagnosticStatus(
        level=level,
        name="rover",
        hardware_id="rocker_bogie_sim",
        message=status + (f" ({', '.join(events)})" if events else ""),
    )
    rover.values = [
        kv("status", status),
        kv("events", ",".join(events)),
        kv("time_s", t),
        kv("speed_mps", float(rec["speed"][b])),
        kv("power_W", float(power.sum())),
        kv("work_J", float(rec["work"][b])),
        kv("energy_J", float(rec["energy"][b])),
        kv("distance_m", float(rec["distance"][b])),
        kv("roll_rad", float(rec["roll"][b])),
        kv("pitch_rad", float(rec["pitch"][b])),
    ]
    fields = rec.dtype.names if isinstance(rec, np.ndarray) else rec
    if "interference" in fields:  # which parts touch the terrain (empty: none)
        rover.values.append(kv("interference", ",".join(part_names(int(rec["interference"][b])))))
    rover.values += [kv(k, v) for k, v in extra.items()]
    out = [rover]
    for w, name in enumerate(WHEEL_NAMES):
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name=f"wheel/{name}",
            hardware_id="rocker_bogie_sim",
            message="in contact" if rec["normal_force"][b, w] > 0 else "off the ground",
        )
        st.values = [
            kv("normal_force_N", float(rec["normal_force"][b, w])),
            kv("contact_angle_rad", float(rec["contact_angle"][b, w])),
            kv("contact_x_m", float(contacts[b, w, 0])),
            kv("contact_y_m", float(contacts[b, w, 1])),
            kv("contact_z_m", float(contacts[b, w, 2])),
            kv("tractive_force_N", float(rec["tractive_force"][b, w])),
            kv("sinkage_m", float(rec["sinkage"][b, w])),
            kv("slip_m", float(rec["slip"][b, w])),
            kv("torque_Nm", float(rec["torque"][b, w])),
            kv("power_W", float(power[w])),
            kv("soil", soils[w]),
        ]
        out.append(st)
    return DiagnosticArray(header=header(t, BASE_FRAME), status=out)


def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _pt(v) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def rover_markers(
    kin,
    contact_points: np.ndarray,
    normal_force: np.ndarray,
    quat: np.ndarray,
    t: float,
    wheel_radius: float,
    tire_width: float,
    body_size: Sequence[float],
    b: int = 0,
) -> MarkerArray:
    """The rover for RViz/Foxglove (map frame): body box, links as lines, six wheel cylinders
    and the contact forces as arrows (length 0.01 m per N)."""
    hdr = header(t)
    out = [_body_marker(hdr, kin.position[b], quat[b], body_size), _links_marker(hdr, kin, b)]
    for w in range(6):
        out.append(
            _wheel_marker(hdr, w, kin.wheel_centres[b, w], kin.wheel_axle[b, w], wheel_radius, tire_width)
        )
        out.append(
            _force_marker(hdr, w, contact_points[b, w], kin.wheel_centres[b, w], float(normal_force[b, w]))
        )
    return MarkerArray(markers=out)


def _body_marker(hdr, position, q, body_size: Sequence[float]) -> Marker:
    body = Marker(
        header=hdr, ns="rover", id=0, type=Marker.CUBE, action=Marker.ADD, color=_color(0.8, 0.8, 0.8)
    )
    body.pose = Pose(
        position=_pt(position),
        orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )
    body.scale = Vector3(x=float(body_size[0]), y=float(body_size[1]), z=float(body_size[2]))
    return body


def _links_marker(hdr, kin, b: int) -> Marker:
    """Each side's rocker and bogie as lines: rocker pivot to rear wheel and to bogie pivot,
    bogie pivot to front and middle wheels."""
    links = Marker(
        header=hdr, ns="rover", id=1, type=Marker.LINE_LIST, action=Marker.ADD, color=_color(0.2, 0.3, 0.9)
    )
    links.pose.orientation.w = 1.0
    links.scale.x = 0.01
    for s, (front, mid, rear) in enumerate(((0, 1, 2), (3, 4, 5))):
        rp, bp = kin.rocker_pivots[b, s], kin.bogie_pivots[b, s]
        wc = kin.wheel_centres[b]
        links.points += [
            _pt(rp),
            _pt(wc[rear]),
            _pt(rp),
            _pt(bp),
            _pt(bp),
            _pt(wc[front]),
            _pt(bp),
            _pt(wc[mid]),
        ]
    return links


def _wheel_marker(hdr, w: int, centre, axle, wheel_radius: float, tire_width: float) -> Marker:
    """Wheel ``w`` as a cylinder whose axis (its z) lies along the ``axle``."""
    m = Marker(
        header=hdr,
        ns="wheels",
        id=w,
        type=Marker.CYLINDER,
        action=Marker.ADD,
        color=_color(0.1, 0.1, 0.1),
    )
    # A cylinder's axis is its z: rotate z onto the axle.
    z = np.array([0.0, 0.0, 1.0])
    ax = np.cross(z, axle)
    s, c = np.linalg.norm(ax), float(np.dot(z, axle))
    ang = math.atan2(s, c)
    ax = ax / s if s > 1e-12 else np.array([1.0, 0.0, 0.0])
    m.pose = Pose(
        position=_pt(centre),
        orientation=Quaternion(
            x=float(ax[0] * math.sin(ang / 2)),
            y=float(ax[1] * math.sin(ang / 2)),
            z=float(ax[2] * math.sin(ang / 2)),
            w=math.cos(ang / 2),
        ),
    )
    m.scale = Vector3(x=2 * wheel_radius, y=2 * wheel_radius, z=tire_width)
    return m


def _force_marker(hdr, w: int, p, centre, normal_force: float) -> Marker:
    """Wheel ``w``'s contact force as an arrow from the contact point ``p`` toward the wheel
    centre, 0.01 m per N."""
    f = Marker(
        header=hdr,
        ns="contact_forces",
        id=w,
        type=Marker.ARROW,
        action=Marker.ADD,
        color=_color(0.9, 0.2, 0.1),
    )
    f.pose.orientation.w = 1.0
    f.points = [
        _pt(p),
        _pt(p + (centre - p) / max(np.linalg.norm(centre - p), 1e-9) * 0.01 * normal_force),
    ]
    f.scale = Vector3(x=0.01, y=0.02, z=0.02)
    return f


# -- planner <-> traversability (the verdicts: protocol.py) ------------------------------------


def candidates_msg(targets: np.ndarray, headings: np.ndarray, t: float) -> PoseArray:
    """Look-ahead request: one pose per candidate, its position the point wheel one is driven
    at (m) and its orientation the ray's heading; header.stamp identifies the request."""
    msg = PoseArray(header=header(t))
    for (x, y), h in zip(targets, headings):
        msg.poses.append(
            Pose(position=Point(x=float(x), y=float(y), z=0.0), orientation=yaw_quaternion(float(h)))
        )
    return msg


def candidates_from(msg: PoseArray) -> tuple[np.ndarray, np.ndarray]:
    pts = np.array([[p.position.x, p.position.y] for p in msg.poses], float).reshape(-1, 2)
    hd = np.array([quaternion_yaw(p.orientation) for p in msg.poses], float)
    return pts, hd


def path_msg(points: np.ndarray, t: float, terrain: Terrain | None = None) -> Path:
    """nav_msgs/Path through (N, 2) points (m), on the terrain's surface when it is given."""
    msg = Path(header=header(t))
    pts = np.asarray(points, float).reshape(-1, 2)
    z = terrain.height(pts[:, 0], pts[:, 1]) if terrain is not None else np.zeros(len(pts))
    for k, (x, y) in enumerate(pts):
        yaw = math.atan2(*(pts[min(k + 1, len(pts) - 1)] - pts[max(k - 1, 0)])[::-1]) if len(pts) > 1 else 0.0
        msg.poses.append(
            PoseStamped(
                header=msg.header,
                pose=Pose(
                    position=Point(x=float(x), y=float(y), z=float(z[k])), orientation=yaw_quaternion(yaw)
                ),
            )
        )
    return msg


def ray_markers(
    samples: np.ndarray,
    cost: np.ndarray,
    safe: np.ndarray | None,
    chosen: int | None,
    t: float,
    terrain: Terrain | None = None,
) -> MarkerArray:
    """The scanned rays as line strips: green to red by cost, grey off the map, magenta when
    vetoed by the look-ahead, thick for the chosen one."""
    hdr = header(t)
    out = [Marker(header=hdr, ns="rays", id=0, action=Marker.DELETEALL)]
    finite = cost[np.isfinite(cost)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    for k in range(samples.shape[0]):
        m = Marker(header=hdr, ns="rays", id=k + 1, type=Marker.LINE_STRIP, action=Marker.ADD)
        m.pose.orientation.w = 1.0
        m.scale.x = 0.03 if k == chosen else 0.01
        if not np.isfinite(cost[k]):
            m.color = _color(0.5, 0.5, 0.5, 0.5)
        elif safe is not None and not safe[k]:
            m.color = _color(0.9, 0.0, 0.9)
        else:
            f = 0.0 if hi <= lo else (cost[k] - lo) / (hi - lo)
            m.color = _color(f, 1.0 - f, 0.0)
        pts = samples[k]
        z = (
            terrain.height(
                *np.clip(
                    pts, [terrain.bounds[0], terrain.bounds[2]], [terrain.bounds[1], terrain.bounds[3]]
                ).T
            )
            if terrain is not None
            else np.zeros(len(pts))
        )
        m.points = [Point(x=float(x), y=float(y), z=float(zz) + 0.02) for (x, y), zz in zip(pts, z)]
        out.append(m)
    return MarkerArray(markers=out)
