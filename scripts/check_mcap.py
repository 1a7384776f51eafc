#!/usr/bin/env python3
"""Checks an AEOS flight log with the official Python MCAP reader.

Reads the file with CRC validation, counts the messages per channel, decodes every
foxglove.PointCloud with mcap-protobuf-support and checks it against its raw twin
(same number of points). Prints one JSON line; exits 1 with a reason on any failure.
"""
import json
import struct
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main(path: str) -> int:
    counts = {}
    raw_points = {}
    clouds = []
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            print(f"{path}: no summary section", file=sys.stderr)
            return 1
        factory = DecoderFactory()
        decoders = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.message_encoding == "aeos-raw" and channel.topic == "lidar/scan":
                # LidarScan: Trace (80 B), start, end (u64), sensor_id, len (u32), ...
                (length,) = struct.unpack_from("<I", message.data, 80 + 16 + 4)
                raw_points.setdefault(channel.topic, []).append(length)
            if schema is not None and schema.name == "foxglove.PointCloud":
                if schema.id not in decoders:
                    decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
                decoded = decoders[schema.id](message.data)
                stride = decoded.point_stride
                names = [field.name for field in decoded.fields]
                if stride <= 0 or len(decoded.data) % stride != 0:
                    print(f"{channel.topic}: bad stride {stride} for {len(decoded.data)} bytes",
                          file=sys.stderr)
                    return 1
                if names[:3] != ["x", "y", "z"]:
                    print(f"{channel.topic}: fields {names}", file=sys.stderr)
                    return 1
                clouds.append((channel.topic, len(decoded.data) // stride, decoded.frame_id))
    scan_clouds = [n for topic, n, _ in clouds if topic == "foxglove/lidar/scan"]
    if raw_points.get("lidar/scan", []) != scan_clouds:
        print(f"point counts differ: raw {raw_points.get('lidar/scan')} vs clouds {scan_clouds}",
              file=sys.stderr)
        return 1
    print(json.dumps({
        "file": path,
        "messages": sum(counts.values()),
        "channels": counts,
        "point_clouds": len(clouds),
        "points_in_scans": sum(scan_clouds),
        "statistics_message_count": summary.statistics.message_count if summary.statistics else None,
    }))
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: check_mcap.py FILE.mcap", file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
