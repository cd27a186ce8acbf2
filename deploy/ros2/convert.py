"""relink's bus as ROS 2 messages (rosbags' message classes): a fold of relink samples into the
(topic, message) pairs a ROS 2 graph would carry. No I/O: the bridge and the rosbag2 export both
drive it.

| relink sample            | ROS 2 topic                | type                                |
|--------------------------|----------------------------|-------------------------------------|
| sim/map (MapSnapshot)    | /map (transient local)     | nav_msgs/msg/OccupancyGrid          |
| sim/tick (Tick)          | /clock                     | rosgraph_msgs/msg/Clock             |
| sim/obs/i (Observation)  | /robot<i>/pose, /scan, /tf | PoseStamped, LaserScan, TFMessage   |
| radio/links (LinkGraph)  | /relink/links              | visualization_msgs/msg/MarkerArray  |
| sim/end (TrialEnd)       | /relink/chain              | visualization_msgs/msg/MarkerArray  |

Times are simulated seconds (stamps follow /clock: run ROS nodes with use_sim_time); positions
metres in the map frame (REP-103). The lidar's beams are fixed to the map's axes (beam i at
angle_min + i * increment from +x of the map, whatever the heading), so the scan's frame
`robot<i>/scan` sits at the robot with no rotation, and /tf says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from protocol.codec import DecodeError, decode
from protocol.comms import BASE
from protocol.drops import Drops
from protocol.keys import Keys
from protocol.messages import LinkGraph, MapSnapshot, Observation, Tick, TrialEnd
from protocol.mission import Mission
from protocol.snapshot import grid_of

from .format import BEST_EFFORT, TRANSIENT_LOCAL, Qos

MAP_FRAME = "map"
MAP_QOS = Qos(durability=TRANSIENT_LOCAL, depth=1)  # as nav2's map_server offers /map
CLOCK_QOS = Qos(reliability=BEST_EFFORT, depth=1)  # rclcpp's ClockQoS
DEFAULT_QOS = Qos(depth=10)
DEFAULT_DT = 0.2


@dataclass(frozen=True)
class Topic:
    name: str
    msgtype: str
    qos: Qos = DEFAULT_QOS


MAP = Topic("/map", "nav_msgs/msg/OccupancyGrid", MAP_QOS)
CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", CLOCK_QOS)
TF = Topic("/tf", "tf2_msgs/msg/TFMessage", Qos(depth=100))
LINKS = Topic("/relink/links", "visualization_msgs/msg/MarkerArray")
CHAIN = Topic("/relink/chain", "visualization_msgs/msg/MarkerArray")


def robot(agent: int) -> str:
    return f"robot{agent}"


def pose_topic(agent: int) -> Topic:
    return Topic(f"/{robot(agent)}/pose", "geometry_msgs/msg/PoseStamped")


def scan_topic(agent: int) -> Topic:
    return Topic(f"/{robot(agent)}/scan", "sensor_msgs/msg/LaserScan")


class Messages:
    """Builders of the ROS messages the bridge publishes, from one rosbags typestore."""

    def __init__(self, store) -> None:
        self.store = store
        self.T = store.types

    def time(self, t: float):
        ns = max(0, round(t * 1e9))
        return self.T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(self, t: float, frame: str = MAP_FRAME):
        return self.T["std_msgs/msg/Header"](stamp=self.time(t), frame_id=frame)

    def point(self, x: float, y: float, z: float = 0.0):
        return self.T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z))

    def quaternion(self, yaw: float = 0.0):
        return self.T["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0)
        )

    def pose(self, x: float, y: float, yaw: float = 0.0):
        return self.T["geometry_msgs/msg/Pose"](position=self.point(x, y), orientation=self.quaternion(yaw))

    def color(self, r: float, g: float, b: float, a: float = 1.0):
        return self.T["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a)

    def clock(self, t: float):
        return self.T["rosgraph_msgs/msg/Clock"](clock=self.time(t))

    def occupancy_grid(self, snap: MapSnapshot, t: float):
        """The true map: row-major from the cell at `origin` (row = y, as ROS has it)."""
        grid = grid_of(snap)
        info = self.T["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(t),
            resolution=float(snap.resolution),
            width=snap.cols,
            height=snap.rows,
            origin=self.pose(*snap.origin),
        )
        data = np.where(grid.occupied.ravel(), 100, 0).astype(np.int8)
        return self.T["nav_msgs/msg/OccupancyGrid"](header=self.header(t), info=info, data=data)

    def pose_stamped(self, obs: Observation, t: float):
        return self.T["geometry_msgs/msg/PoseStamped"](
            header=self.header(t), pose=self.pose(obs.x, obs.y, obs.theta)
        )

    def laser_scan(self, obs: Observation, t: float, dt: float):
        ranges = np.frombuffer(obs.ranges, dtype="<f4").astype(np.float32)
        n = len(ranges)
        return self.T["sensor_msgs/msg/LaserScan"](
            header=self.header(t, f"{robot(obs.agent)}/scan"),
            angle_min=float(obs.angle_min),
            angle_max=float(obs.angle_min + obs.angle_increment * max(n - 1, 0)),
            angle_increment=float(obs.angle_increment),
            time_increment=0.0,  # every beam of a tick is taken at once
            scan_time=float(dt),
            range_min=0.0,
            range_max=float(obs.range_max),
            ranges=ranges,
            intensities=np.zeros(0, dtype=np.float32),
        )

    def scan_transform(self, obs: Observation, t: float):
        T = self.T
        transform = T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=float(obs.x), y=float(obs.y), z=0.0),
            rotation=self.quaternion(0.0),
        )
        stamped = T["geometry_msgs/msg/TransformStamped"](
            header=self.header(t), child_frame_id=f"{robot(obs.agent)}/scan", transform=transform
        )
        return T["tf2_msgs/msg/TFMessage"](transforms=[stamped])

    def marker(self, t: float, ns: str, kind: int, points: list, color, width: float):
        T = self.T
        return T["visualization_msgs/msg/Marker"](
            header=self.header(t),
            ns=ns,
            id=0,
            type=kind,
            action=0,  # ADD (also modifies the marker of the same ns and id)
            pose=self.pose(0.0, 0.0),
            scale=T["geometry_msgs/msg/Vector3"](x=width, y=width, z=width),
            color=color,
            lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False,
            points=points,
            colors=[],
            texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](
                header=self.header(t, ""), format="", data=np.zeros(0, dtype=np.uint8)
            ),
            uv_coordinates=[],
            text="",
            mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
            mesh_use_embedded_materials=False,
        )

    def marker_array(self, markers: list):
        return self.T["visualization_msgs/msg/MarkerArray"](markers=markers)

    def serialize(self, msg) -> bytes:
        return bytes(self.store.serialize_cdr(msg, msg.__msgtype__))


LINE_STRIP, LINE_LIST = 4, 5


@dataclass
class Translator:
    """Folds relink samples into ROS messages. Keeps what a later sample needs: the tick length
    and base (from the mission), the last known position of every node (for the links). A sample
    that does not decode is dropped and counted in `drops`."""

    messages: Messages
    keys: Keys
    dt: float = DEFAULT_DT
    base: tuple[float, float] | None = None
    positions: dict[int, tuple[float, float]] = field(default_factory=dict)
    t: float = 0.0
    drops: Drops = field(default_factory=lambda: Drops("ros2"))

    def set_mission(self, mission: Mission) -> None:
        self.dt, self.base = mission.dt, tuple(mission.base)
        self.positions[BASE] = self.base

    def take(self, key: str, payload: bytes) -> list[tuple[Topic, object]]:
        keys, m = self.keys, self.messages
        node = keys.node_of(key)
        try:
            if key == keys.mission():
                self.set_mission(Mission.from_bytes(payload))
            elif key == keys.map():
                snap = decode(payload, MapSnapshot)
                return [(MAP, m.occupancy_grid(snap, snap.k * self.dt))]
            elif key == keys.tick():
                tick = decode(payload, Tick)
                self.t = tick.t
                self.positions.update({p.agent: (p.x, p.y) for p in tick.poses})
                return [(CLOCK, m.clock(tick.t))]
            elif node is not None and key == keys.obs(node):
                obs = decode(payload, Observation)
                if obs.agent != node:
                    self.drops.add(key, "agent-mismatch")
                    return []
                t = obs.k * self.dt
                self.positions[obs.agent] = (obs.x, obs.y)
                return [
                    (pose_topic(obs.agent), m.pose_stamped(obs, t)),
                    (scan_topic(obs.agent), m.laser_scan(obs, t, self.dt)),
                    (TF, m.scan_transform(obs, t)),
                ]
            elif key == keys.radio_links():
                return [(LINKS, self.links(decode(payload, LinkGraph)))]
            elif key == keys.end():
                return [(CHAIN, self.chain(decode(payload, TrialEnd)))]
        except DecodeError as exc:
            self.drops.add(key, exc.reason)
        except (ValueError, KeyError, TypeError):  # a mission that is not one
            self.drops.add(key, "invalid")
        return []

    def links(self, graph: LinkGraph):
        """Each pair of nodes that heard each other in the tick, once, between their last known
        positions (a node whose position is not known yet is left out)."""
        m, pos = self.messages, self.positions
        pairs = sorted({(min(a, b), max(a, b)) for a, b in graph.edges if a in pos and b in pos})
        points = [m.point(*pos[n]) for pair in pairs for n in pair]
        t = graph.k * self.dt
        return m.marker_array([m.marker(t, "links", LINE_LIST, points, m.color(0.1, 0.8, 0.2), 0.15)])

    def chain(self, end: TrialEnd):
        """The chain of the result, from the base (when known) through each link in order."""
        m = self.messages
        points = ([m.point(*self.base)] if self.base is not None else []) + [
            m.point(link.x, link.y) for link in end.result.chain
        ]
        return m.marker_array([m.marker(self.t, "chain", LINE_STRIP, points, m.color(0.9, 0.3, 0.1), 0.3)])


def typestore():
    """rosbags' ROS 2 Jazzy typestore: message classes, CDR and RIHS01 hashes."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)
