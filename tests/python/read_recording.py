"""Read a recording (a bare .mcap or a rosbag2 folder) with the ROS 2 ecosystem's own readers and
print one JSON summary on stdout, for tests/it/recording.rs to assert on.

    python read_recording.py PATH

Two independent readers:
- PyPI `mcap` + `mcap-ros2-support` (`mcap_ros2.decoder.DecoderFactory`): every CDR message
  decoded by the schema text the file carries; the JSON channel parsed with `json`.
- `rosbags` (`AnyReader`): the file or folder opened as a rosbag2 recording, every CDR message
  deserialised by the typestore built from the file's own `ros2msg` definitions.

The summary: header profile and library, per topic the schema name, message encoding and count
(from each reader), the first image's size/encoding/step/data length, the first scan's fields and
point count, the first odometry's pose, the marker, count and waypoint values, and the trace
channel's first value.
"""

import json
import sys
from pathlib import Path


def field_table(fields):
    return [[f.name, f.offset, f.datatype, f.count] for f in fields]


def summarise(kind, topic, msg, out):
    first = out.setdefault("first", {})
    if kind == "sensor_msgs/msg/Image":
        first.setdefault(topic, {
            "width": msg.width, "height": msg.height, "encoding": msg.encoding,
            "step": msg.step, "data_len": len(msg.data), "frame_id": msg.header.frame_id,
            "stamp_ns": msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
        })
    elif kind == "sensor_msgs/msg/PointCloud2":
        first.setdefault(topic, {
            "fields": field_table(msg.fields), "point_step": msg.point_step,
            "width": msg.width, "height": msg.height, "row_step": msg.row_step,
            "data_len": len(msg.data), "is_dense": bool(msg.is_dense),
            "frame_id": msg.header.frame_id,
        })
    elif kind == "nav_msgs/msg/Odometry":
        p = msg.pose.pose.position
        first.setdefault(topic, {
            "x": p.x, "y": p.y, "z": p.z, "frame_id": msg.header.frame_id,
            "child_frame_id": msg.child_frame_id,
        })
    elif kind == "visualization_msgs/msg/Marker":
        out.setdefault("markers", []).append({
            "ns": msg.ns, "id": msg.id, "type": msg.type, "action": msg.action,
            "x": msg.pose.position.x, "y": msg.pose.position.y, "z": msg.pose.position.z,
            "scale": [msg.scale.x, msg.scale.y, msg.scale.z], "frame_id": msg.header.frame_id,
            "alpha": msg.color.a,
        })
    elif kind == "std_msgs/msg/Int32":
        out.setdefault("counts", []).append(msg.data)
    elif kind == "geometry_msgs/msg/Pose2D":
        out.setdefault("waypoints", []).append([msg.x, msg.y, msg.theta])
    elif kind == "std_msgs/msg/String":
        out.setdefault("strings", []).append(msg.data)


def with_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
    out = {"topics": {}}
    factory = DecoderFactory()
    decoders = {}
    for f in files:
        with f.open("rb") as stream:
            reader = make_reader(stream)
            header = reader.get_header()
            out["profile"] = header.profile
            out["library"] = header.library
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                name = schema.name if schema else ""
                t = out["topics"].setdefault(channel.topic, {
                    "schema": name, "schema_encoding": schema.encoding if schema else "",
                    "encoding": channel.message_encoding, "count": 0})
                t["count"] += 1
                if channel.message_encoding == "json":
                    out.setdefault("json", {}).setdefault(channel.topic, json.loads(message.data))
                    continue
                key = channel.id
                if key not in decoders:
                    decoders[key] = factory.decoder_for(channel.message_encoding, schema)
                msg = decoders[key](message.data)
                summarise(name, channel.topic, msg, out)
    return out


def with_rosbags(path):
    from rosbags.highlevel import AnyReader

    out = {"topics": {}}
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.ext.serialization_format == "cdr"]
        for c in reader.connections:
            t = out["topics"].setdefault(c.topic, {"schema": c.msgtype, "count": 0,
                                                   "encoding": c.ext.serialization_format})
            t["count"] += c.msgcount
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            summarise(conn.msgtype, conn.topic, msg, out)
    return out


def main():
    path = Path(sys.argv[1])
    result = {"mcap": with_mcap(path), "rosbags": with_rosbags(path)}
    print(json.dumps(result, sort_keys=True))


if __name__ == "__main__":
    main()
