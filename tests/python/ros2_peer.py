#!/usr/bin/env python3
"""A real rclpy node standing in for the CMU challenge platform (issue #15).

Publishes, at the challenge's topic names and layouts (docs: /work/shared/reference/cmu-platform.md
section 1):
  /state_estimation   nav_msgs/Odometry, frame map -> child sensor, --odom-hz (default 100)
  /registered_scan    sensor_msgs/PointCloud2, frame map, PCL padded XYZI (x,y,z,intensity FLOAT32
                      at 0,4,8,16, point_step 32, height 1, is_dense), --scan-hz (default 5),
                      --scan-points points each
  /camera/image       sensor_msgs/Image bgr8, frame camera, --width x --height, --camera-hz (default 5)
  (optionally /terrain_map with the same layout at --terrain-hz, 0 = off)
Every message is stamped with the stamp of the newest odometry (the challenge stamps images with the
rendering pose's odometry stamp), from a clock that starts at --start-s (or, with --stamp-clock
realtime, the machine's CLOCK_REALTIME, each scan and image preceded by a fresh odometry message so
that its stamp is its publish time: the receiver can then measure publish-to-receipt latency).

Subscribes to /way_point_with_heading (Pose2D), /selected_object_marker (Marker) and
/numerical_response (Int32) and prints one JSON line per received message to stdout (flushed):
  {"event":"ready", ...}                      once, after the publishers and subscriptions exist
  {"event":"sent","topic":..,"count":n,..}    every --report-every-s seconds per published topic
  {"event":"received","topic":"/way_point_with_heading","x":..,"y":..,"theta":..}
  {"event":"received","topic":"/selected_object_marker","ns":..,"id":..,...}
  {"event":"received","topic":"/numerical_response","data":..}
  {"event":"exit","reason":..,"sent":{topic:n}}
Exits on SIGINT/SIGTERM or after --duration-s (0 = no limit), or (with --exit-after-received N)
after N received messages.

QoS: sensor topics best effort, keep last --depth (as the challenge's sensor data); the three
output topics are subscribed reliable, keep last 10 (rclpy's default), which matches a reliable
or a best-effort-with-reliable-offer writer.

Run ONLY inside a private network namespace (tests/it/netns.rs), with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST as a second fence (this script sets it if unset).
"""

import argparse
import json
import math
import os
import signal
import struct
import sys
import time

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from geometry_msgs.msg import Pose2D  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import Image, PointCloud2, PointField  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402


def emit(obj):
    sys.stdout.write(json.dumps(obj, sort_keys=True) + "\n")
    sys.stdout.flush()


def stamp_of(ns):
    from builtin_interfaces.msg import Time

    t = Time()
    t.sec = int(ns // 1_000_000_000)
    t.nanosec = int(ns % 1_000_000_000)
    return t


def padded_xyzi(points):
    """PCL's PointXYZI layout: x,y,z at 0,4,8, 4 bytes padding, intensity at 16, 12 bytes padding."""
    out = bytearray(32 * len(points))
    for i, (x, y, z, inten) in enumerate(points):
        struct.pack_into("<fff4xf", out, 32 * i, x, y, z, inten)
    return bytes(out)


def xyzi_fields():
    fields = []
    for name, off in (("x", 0), ("y", 4), ("z", 8), ("intensity", 16)):
        f = PointField()
        f.name = name
        f.offset = off
        f.datatype = PointField.FLOAT32
        f.count = 1
        fields.append(f)
    return fields


class Peer(Node):
    def __init__(self, args):
        super().__init__(args.node_name)
        self.args = args
        self.t0_wall = time.monotonic()
        self.sent = {}
        self.received = 0
        sensor_qos = QoSProfile(
            depth=args.depth,
            history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.BEST_EFFORT,
        )
        if args.reliable_sensors:
            sensor_qos.reliability = ReliabilityPolicy.RELIABLE
        out_qos = QoSProfile(
            depth=10,
            history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE,
        )
        if args.best_effort_outputs:
            out_qos.reliability = ReliabilityPolicy.BEST_EFFORT

        self.pub_odom = self.create_publisher(Odometry, args.odom_topic, sensor_qos)
        self.pub_scan = self.create_publisher(PointCloud2, args.scan_topic, sensor_qos)
        self.pub_img = self.create_publisher(Image, args.camera_topic, sensor_qos)
        self.pub_terrain = None
        if args.terrain_hz > 0:
            self.pub_terrain = self.create_publisher(
                PointCloud2, args.terrain_topic, sensor_qos
            )

        # The traversable area as the challenge's waypoint converter offers it: latched (reliable,
        # transient local), a 0.2 m grid of floor points with z = 0.
        self.pub_trav = None
        if args.traversable_hz > 0:
            latched = QoSProfile(
                depth=1,
                history=HistoryPolicy.KEEP_LAST,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
            )
            self.pub_trav = self.create_publisher(PointCloud2, args.traversable_topic, latched)
            half = args.traversable_half_m
            n = int(round(2 * half / 0.2)) + 1
            grid = [(-half + 0.2 * i, -half + 0.2 * j, 0.0, 0.0) for i in range(n) for j in range(n)]
            self.trav_points = len(grid)
            self.trav_bytes = padded_xyzi(grid)
            self.create_timer(1.0 / args.traversable_hz, self.tick_traversable)

        self.create_subscription(Pose2D, "/way_point_with_heading", self.on_waypoint, out_qos)
        self.create_subscription(Marker, "/selected_object_marker", self.on_marker, out_qos)
        self.create_subscription(Int32, "/numerical_response", self.on_count, out_qos)

        # Fixed payloads (built once: the rates are what is measured, not Python's packing speed).
        self.cloud_bytes = padded_xyzi(self.cloud_points(args.scan_points))
        self.image_bytes = self.image_pattern(args.width, args.height)
        self.newest_odom_ns = None

        if args.odom_hz > 0:
            self.create_timer(1.0 / args.odom_hz, self.tick_odom)
        if args.scan_hz > 0:
            self.create_timer(1.0 / args.scan_hz, self.tick_scan)
        if args.camera_hz > 0:
            self.create_timer(1.0 / args.camera_hz, self.tick_image)
        if self.pub_terrain is not None:
            self.create_timer(1.0 / args.terrain_hz, self.tick_terrain)
        if args.report_every_s > 0:
            self.create_timer(args.report_every_s, self.report)

    # --- payloads -------------------------------------------------------------------------------
    @staticmethod
    def cloud_points(n):
        # A ring of points 3 m around the origin at two heights: finite, deterministic.
        pts = []
        for i in range(n):
            a = 2.0 * math.pi * i / max(n, 1)
            z = 0.2 if i % 2 == 0 else 1.0
            pts.append((3.0 * math.cos(a), 3.0 * math.sin(a), z, float(i % 7)))
        return pts

    @staticmethod
    def image_pattern(w, h):
        # bgr8: a horizontal blue ramp, green = row parity, red constant 40.
        row = bytearray(3 * w)
        for u in range(w):
            row[3 * u] = (u * 255) // max(w - 1, 1)
            row[3 * u + 2] = 40
        rows = []
        for v in range(h):
            r = bytearray(row)
            g = 200 if v % 2 else 0
            for u in range(w):
                r[3 * u + 1] = g
            rows.append(bytes(r))
        return b"".join(rows)

    # --- clock ----------------------------------------------------------------------------------
    def now_ns(self):
        if self.args.stamp_clock == "realtime":
            return time.time_ns()
        return int(self.args.start_s * 1e9) + int((time.monotonic() - self.t0_wall) * 1e9)

    def fresh_stamp(self):
        """With --stamp-clock realtime (latency figures), a scan or image is stamped at its publish
        time: an odometry message goes out first so the stamp is still an odometry stamp, as on the
        challenge."""
        if self.args.stamp_clock == "realtime" and self.args.odom_hz > 0:
            self.tick_odom()

    def stamp_ns(self):
        return self.newest_odom_ns if self.newest_odom_ns is not None else self.now_ns()

    def count(self, topic):
        self.sent[topic] = self.sent.get(topic, 0) + 1

    # --- publishers -----------------------------------------------------------------------------
    def tick_odom(self):
        ns = self.now_ns()
        t = time.monotonic() - self.t0_wall
        m = Odometry()
        m.header.stamp = stamp_of(ns)
        m.header.frame_id = "map"
        m.child_frame_id = "sensor"
        # A slow straight drive along +x at --speed m/s, yaw --yaw rad, sensor height 0.75.
        yaw = self.args.yaw
        m.pose.pose.position.x = self.args.x0 + self.args.speed * t * math.cos(yaw)
        m.pose.pose.position.y = self.args.y0 + self.args.speed * t * math.sin(yaw)
        m.pose.pose.position.z = 0.75
        m.pose.pose.orientation.z = math.sin(yaw / 2.0)
        m.pose.pose.orientation.w = math.cos(yaw / 2.0)
        m.twist.twist.linear.x = self.args.speed
        self.pub_odom.publish(m)
        self.newest_odom_ns = ns
        self.count(self.args.odom_topic)

    def cloud_msg(self, frame):
        m = PointCloud2()
        m.header.stamp = stamp_of(self.stamp_ns())
        m.header.frame_id = frame
        m.height = 1
        m.width = self.args.scan_points
        m.fields = xyzi_fields()
        m.is_bigendian = False
        m.point_step = 32
        m.row_step = 32 * self.args.scan_points
        m.data = self.cloud_bytes
        m.is_dense = True
        return m

    def tick_scan(self):
        self.fresh_stamp()
        self.pub_scan.publish(self.cloud_msg("map"))
        self.count(self.args.scan_topic)

    def tick_terrain(self):
        self.fresh_stamp()
        self.pub_terrain.publish(self.cloud_msg("map"))
        self.count(self.args.terrain_topic)

    def tick_traversable(self):
        m = PointCloud2()
        m.header.stamp = stamp_of(self.stamp_ns())
        m.header.frame_id = "map"
        m.height = 1
        m.width = self.trav_points
        m.fields = xyzi_fields()
        m.is_bigendian = False
        m.point_step = 32
        m.row_step = 32 * self.trav_points
        m.data = self.trav_bytes
        m.is_dense = True
        self.pub_trav.publish(m)
        self.count(self.args.traversable_topic)

    def tick_image(self):
        self.fresh_stamp()
        m = Image()
        m.header.stamp = stamp_of(self.stamp_ns())
        m.header.frame_id = "camera"
        m.height = self.args.height
        m.width = self.args.width
        m.encoding = "bgr8"
        m.is_bigendian = 0
        m.step = 3 * self.args.width
        m.data = self.image_bytes
        self.pub_img.publish(m)
        self.count(self.args.camera_topic)

    def report(self):
        emit(
            {
                "event": "sent",
                "t_s": round(time.monotonic() - self.t0_wall, 3),
                "sent": dict(self.sent),
            }
        )

    # --- subscriptions --------------------------------------------------------------------------
    def got(self, obj):
        obj["event"] = "received"
        obj["t_s"] = round(time.monotonic() - self.t0_wall, 3)
        emit(obj)
        self.received += 1

    def on_waypoint(self, m):
        self.got({"topic": "/way_point_with_heading", "x": m.x, "y": m.y, "theta": m.theta})

    def on_marker(self, m):
        q = m.pose.orientation
        self.got(
            {
                "topic": "/selected_object_marker",
                "frame_id": m.header.frame_id,
                "ns": m.ns,
                "id": m.id,
                "type": m.type,
                "action": m.action,
                "position": [m.pose.position.x, m.pose.position.y, m.pose.position.z],
                "yaw": math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)),
                "scale": [m.scale.x, m.scale.y, m.scale.z],
                "color": [m.color.r, m.color.g, m.color.b, m.color.a],
            }
        )

    def on_count(self, m):
        self.got({"topic": "/numerical_response", "data": m.data})


def parse():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--node-name", default="challenge_peer")
    p.add_argument("--odom-topic", default="/state_estimation")
    p.add_argument("--scan-topic", default="/registered_scan")
    p.add_argument("--terrain-topic", default="/terrain_map")
    p.add_argument("--camera-topic", default="/camera/image")
    p.add_argument("--odom-hz", type=float, default=100.0)
    p.add_argument("--scan-hz", type=float, default=5.0)
    p.add_argument("--terrain-hz", type=float, default=0.0)
    p.add_argument("--traversable-topic", default="/traversable_area")
    p.add_argument("--traversable-hz", type=float, default=0.0, help="0 = off")
    p.add_argument("--traversable-half-m", type=float, default=5.0, help="half side of the grid")
    p.add_argument("--camera-hz", type=float, default=5.0)
    p.add_argument("--scan-points", type=int, default=1000)
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=160)
    p.add_argument("--depth", type=int, default=5, help="keep-last depth of the sensor publishers")
    p.add_argument("--reliable-sensors", action="store_true")
    p.add_argument("--best-effort-outputs", action="store_true")
    p.add_argument("--start-s", type=float, default=1000.0, help="stamp of the first message (s)")
    p.add_argument(
        "--stamp-clock",
        choices=("sim", "realtime"),
        default="sim",
        help="sim: --start-s plus the time since start; realtime: CLOCK_REALTIME ns (latency figures)",
    )
    p.add_argument("--x0", type=float, default=0.0)
    p.add_argument("--y0", type=float, default=0.0)
    p.add_argument("--yaw", type=float, default=0.0)
    p.add_argument("--speed", type=float, default=0.0, help="m/s along the heading")
    p.add_argument("--duration-s", type=float, default=60.0, help="0 = until a signal")
    p.add_argument("--exit-after-received", type=int, default=0, help="0 = never")
    p.add_argument("--report-every-s", type=float, default=1.0, help="0 = no 'sent' lines")
    return p.parse_args()


def main():
    args = parse()
    if args.width <= 0 or args.height <= 0 or args.scan_points <= 0:
        sys.exit("width, height and scan-points must be positive")
    stop = {"reason": None}

    def on_signal(signum, _frame):
        stop["reason"] = signal.Signals(signum).name

    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = Peer(args)
    emit(
        {
            "event": "ready",
            "pid": os.getpid(),
            "domain_id": int(os.environ.get("ROS_DOMAIN_ID", "0") or 0),
            "rmw": os.environ.get("RMW_IMPLEMENTATION", "default"),
            "image": [args.width, args.height, "bgr8"],
            "scan_points": args.scan_points,
        }
    )
    deadline = None if args.duration_s <= 0 else time.monotonic() + args.duration_s
    try:
        while stop["reason"] is None:
            rclpy.spin_once(node, timeout_sec=0.05)
            if deadline is not None and time.monotonic() >= deadline:
                stop["reason"] = "duration"
            if args.exit_after_received and node.received >= args.exit_after_received:
                stop["reason"] = "received"
    finally:
        emit({"event": "exit", "reason": stop["reason"], "sent": dict(node.sent)})
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
