#!/usr/bin/env python3
"""Writes the seed corpus of the `ros2_decode` fuzz target: one message of each type that
`aeos import-bag` reads, serialised by rosbags (PointCloud2 in the Livox, Ouster and
Velodyne layouts, Livox CustomMsg, Imu, JointState, Odometry).

    .venv/bin/python scripts/fuzz_seeds.py fuzz/corpus/ros2_decode
    .venv/bin/python scripts/fuzz_seeds.py --bag FILE.mcap   # a tiny bag of all of them
"""
import importlib.util
import sys
from pathlib import Path

import numpy as np

spec = importlib.util.spec_from_file_location(
    "check_ros2_bag", Path(__file__).with_name("check_ros2_bag.py"))
check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check)
store = check.typestore_with_livox()
T = store.types


def header():
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=1000, nanosec=5), frame_id="lidar")


def fields(layout):
    """[(name, offset, PointField datatype, numpy format)] -> fields and a numpy dtype."""
    pf = [T["sensor_msgs/msg/PointField"](name=n, offset=o, datatype=d, count=1)
          for n, o, d, _ in layout]
    size = max(o + np.dtype(f).itemsize for _, o, _, f in layout)
    dtype = np.dtype({"names": [n for n, *_ in layout], "formats": [f for *_, f in layout],
                      "offsets": [o for _, o, _, _ in layout], "itemsize": size})
    return pf, dtype


def cloud(layout, n=8):
    pf, dtype = fields(layout)
    points = np.zeros(n, dtype=dtype)
    for name in dtype.names:
        points[name] = np.arange(n)
    return T["sensor_msgs/msg/PointCloud2"](
        header=header(), height=1, width=n, fields=pf, is_bigendian=False,
        point_step=dtype.itemsize, row_step=dtype.itemsize * n,
        data=np.frombuffer(points.tobytes(), dtype=np.uint8), is_dense=True)


XYZ = [("x", 0, 7, "<f4"), ("y", 4, 7, "<f4"), ("z", 8, 7, "<f4")]
LAYOUTS = {
    "livox": XYZ + [("intensity", 12, 7, "<f4"), ("tag", 16, 2, "u1"), ("line", 17, 2, "u1"),
                    ("timestamp", 18, 8, "<f8")],
    "ouster": XYZ + [("t", 12, 6, "<u4"), ("ring", 16, 4, "<u2")],
    "velodyne": XYZ + [("intensity", 12, 7, "<f4"), ("ring", 16, 4, "<u2"), ("time", 18, 7, "<f4")],
}


def seeds():
    V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    for name, layout in LAYOUTS.items():
        yield f"pointcloud2-{name}", cloud(layout), "sensor_msgs/msg/PointCloud2"
    point = T["livox_ros_driver2/msg/CustomPoint"]
    yield "custommsg", T["livox_ros_driver2/msg/CustomMsg"](
        header=header(), timebase=1000, point_num=3, lidar_id=0,
        rsvd=np.zeros(3, dtype=np.uint8),
        points=[point(offset_time=i, x=1.0, y=2.0, z=3.0, reflectivity=100, tag=0, line=1)
                for i in range(3)]), "livox_ros_driver2/msg/CustomMsg"
    yield "imu", T["sensor_msgs/msg/Imu"](
        header=header(), orientation=Q(x=0, y=0, z=0, w=1), orientation_covariance=np.zeros(9),
        angular_velocity=V(x=0.1, y=0, z=0), angular_velocity_covariance=np.zeros(9),
        linear_acceleration=V(x=0, y=0, z=9.8), linear_acceleration_covariance=np.zeros(9)), \
        "sensor_msgs/msg/Imu"
    yield "jointstate", T["sensor_msgs/msg/JointState"](
        header=header(), name=["rotor"], position=np.array([1.5]), velocity=np.array([8.0]),
        effort=np.array([], dtype=np.float64)), "sensor_msgs/msg/JointState"
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=1, y=2, z=3), orientation=Q(x=0, y=0, z=0, w=1))
    twist = T["geometry_msgs/msg/Twist"](linear=V(x=1, y=0, z=0), angular=V(x=0, y=0, z=0))
    yield "odometry", T["nav_msgs/msg/Odometry"](
        header=header(), child_frame_id="body",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36))), \
        "nav_msgs/msg/Odometry"


def tiny_bag(path):
    """A Livox flight in miniature, each message twice, in a one-file MCAP bag: the topics
    that `aeos import-bag` finds by itself, and a CustomMsg and two clouds more beside them."""
    topics = {"pointcloud2-livox": "/livox/lidar", "imu": "/livox/imu",
              "jointstate": "/rotor/joint_states", "odometry": "/ground_truth"}
    import shutil
    import tempfile
    from rosbags.rosbag2 import StoragePlugin, Writer
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
            for name, message, msgtype in seeds():
                topic = topics.get(name, f"/other/{name.replace('-', '_')}")
                conn = writer.add_connection(topic, msgtype, typestore=store)
                for k in range(2):
                    writer.write(conn, 1_000_000_000 + k, store.serialize_cdr(message, msgtype))
        shutil.copy(next(bag.glob("*.mcap")), path)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--bag":
        tiny_bag(sys.argv[2])
        sys.exit(0)
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for name, message, msgtype in seeds():
        data = bytes(store.serialize_cdr(message, msgtype))
        (out / f"seed-{name}").write_bytes(data)
        print(f"{name}: {len(data)} bytes")
