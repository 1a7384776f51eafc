#!/usr/bin/env python3
"""Third-party checks of the project's ROS 2 bags, with the `rosbags` library (its own CDR
serialiser and message types):

  rewrite EXPORTED OUT_POINTCLOUD2 OUT_CUSTOMMSG
      reads a bag of `aeos export-bag` and writes its sensors again, by rosbags, as two bags:
      one with the LiDAR as PointCloud2 in livox_ros_driver2's layout, one as
      livox_ros_driver2/msg/CustomMsg (timebase + per-point offset_time, reflectivity u8).
  drop BAG TOPIC OUT
      writes BAG again, by rosbags, without TOPIC (a flight without its rotor topic is what a
      LiDAR fixed to the body records).
  odometry BAG TOPIC TUM
      prints the largest difference between the bag's Odometry on TOPIC and a TUM file
      (stamps exact, as header sec + nanosec; poses to float precision); exits 1 above 1e-9.
"""
import sys
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Writer, StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

CUSTOM_POINT = """uint32 offset_time
float32 x
float32 y
float32 z
uint8 reflectivity
uint8 tag
uint8 line
"""
CUSTOM_MSG = """std_msgs/Header header
uint64 timebase
uint32 point_num
uint8 lidar_id
uint8[3] rsvd
CustomPoint[] points
"""
SENSOR_TOPICS = ("/livox/imu", "/rotor/joint_states", "/ground_truth")


def typestore_with_livox():
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    types.update(get_types_from_msg(CUSTOM_POINT, "livox_ros_driver2/msg/CustomPoint"))
    types.update(get_types_from_msg(CUSTOM_MSG, "livox_ros_driver2/msg/CustomMsg"))
    store.register(types)
    return store


def livox_points(cloud):
    """The livox_ros_driver2 PointCloud2 layout as a numpy structured array."""
    names = [f.name for f in cloud.fields]
    assert names == ["x", "y", "z", "intensity", "tag", "line", "timestamp"], names
    dtype = np.dtype({"names": names,
                      "formats": ["<f4", "<f4", "<f4", "<f4", "u1", "u1", "<f8"],
                      "offsets": [0, 4, 8, 12, 16, 17, 18], "itemsize": cloud.point_step})
    return np.frombuffer(bytes(cloud.data), dtype=dtype, count=cloud.width * cloud.height)


def rewrite(exported, out_pc2, out_custom):
    store = typestore_with_livox()
    Msg = store.types
    with AnyReader([Path(exported)], default_typestore=store) as reader, \
            Writer(Path(out_pc2), version=8, storage_plugin=StoragePlugin.MCAP) as pc2, \
            Writer(Path(out_custom), version=8, storage_plugin=StoragePlugin.MCAP) as custom:
        conns = {}
        for c in reader.connections:
            if c.topic == "/livox/lidar" or c.topic in SENSOR_TOPICS:
                conns[c.topic] = (
                    pc2.add_connection(c.topic, c.msgtype, typestore=store),
                    custom.add_connection(
                        c.topic,
                        "livox_ros_driver2/msg/CustomMsg" if c.topic == "/livox/lidar" else c.msgtype,
                        typestore=store))
        wanted = [c for c in reader.connections if c.topic in conns]
        clouds = 0
        for conn, stamp, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            to_pc2, to_custom = conns[conn.topic]
            pc2.write(to_pc2, stamp, store.serialize_cdr(msg, conn.msgtype))
            if conn.topic != "/livox/lidar":
                custom.write(to_custom, stamp, store.serialize_cdr(msg, conn.msgtype))
                continue
            clouds += 1
            points = livox_points(msg)
            timebase = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            offsets = points["timestamp"].astype(np.float64) - timebase
            assert (offsets >= 0).all() and (offsets < 2**32).all()
            custom_points = [
                Msg["livox_ros_driver2/msg/CustomPoint"](
                    offset_time=int(o), x=float(p["x"]), y=float(p["y"]), z=float(p["z"]),
                    reflectivity=int(min(max(round(float(p["intensity"])), 0), 255)),
                    tag=int(p["tag"]), line=int(p["line"]))
                for p, o in zip(points, offsets)]
            out = Msg["livox_ros_driver2/msg/CustomMsg"](
                header=msg.header, timebase=timebase, point_num=len(custom_points), lidar_id=0,
                rsvd=np.zeros(3, dtype=np.uint8), points=custom_points)
            custom.write(to_custom, stamp,
                         store.serialize_cdr(out, "livox_ros_driver2/msg/CustomMsg"))
    print(f"rewrote {clouds} clouds into {out_pc2} (PointCloud2) and {out_custom} (CustomMsg)")


def drop(bag, topic, out):
    store = get_typestore(Stores.ROS2_HUMBLE)
    with AnyReader([Path(bag)], default_typestore=store) as reader, \
            Writer(Path(out), version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        keep = [c for c in reader.connections if c.topic != topic]
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=store) for c in keep}
        for conn, stamp, raw in reader.messages(connections=keep):
            writer.write(conns[conn.id], stamp, raw)
    print(f"wrote {out} without {topic}")


def odometry(bag, topic, tum):
    expected = np.loadtxt(tum, ndmin=2)
    rows, stamps = [], []
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            sys.exit(f"{bag}: no topic {topic}; it has {[c.topic for c in reader.connections]}")
        for conn, _, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            p, q = m.pose.pose.position, m.pose.pose.orientation
            stamps.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
            rows.append([p.x, p.y, p.z, q.x, q.y, q.z, q.w])
    rows = np.array(rows)
    if rows.shape != (len(expected), 7):
        sys.exit(f"{len(rows)} poses in the bag, {len(expected)} in {tum}")
    stamp_diff = np.abs(np.array(stamps) - np.round(expected[:, 0] * 1e9)).max()
    pose_diff = np.abs(rows - expected[:, 1:]).max()
    print(f"{len(rows)} poses: largest stamp difference {stamp_diff:.0f} ns, "
          f"largest pose difference {pose_diff:.3g}")
    if stamp_diff > 1000 or pose_diff > 1e-9:
        sys.exit(1)


if __name__ == "__main__":
    commands = {"rewrite": (rewrite, 3), "drop": (drop, 3), "odometry": (odometry, 3)}
    if len(sys.argv) < 2 or sys.argv[1] not in commands or len(sys.argv) != 2 + commands[sys.argv[1]][1]:
        sys.exit(__doc__)
    command, _ = commands[sys.argv[1]]
    command(*sys.argv[2:])
