"""Stands in for the autopilot on a UDP port, with pymavlink: receives ODOMETRY and HEARTBEAT
from aeos-mavlink, answers its TIMESYNC requests with a clock that runs OFFSET_NS ahead of
CLOCK_MONOTONIC, sends an autopilot's HEARTBEAT back, and prints every ODOMETRY and
HEARTBEAT it got as one JSON object per line.

usage: receive_odometry.py PORT N_ODOMETRY OFFSET_NS TIMEOUT_S
Prints READY once listening. Exits 0 after N_ODOMETRY ODOMETRY and at least one HEARTBEAT,
1 on timeout (after printing what it has).
"""

import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"  # ODOMETRY's reset_counter, estimator_type, quality are v2 extensions

from pymavlink import mavutil  # noqa: E402


def plain(value):
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def main():
    port, wanted, offset_ns, timeout_s = (int(a) for a in sys.argv[1:5])
    link = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}", dialect="common", source_system=1, source_component=1
    )
    print("READY", flush=True)
    odometry = heartbeats = answered = 0
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = link.recv_match(blocking=True, timeout=0.5)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "TIMESYNC" and msg.tc1 == 0:
            # pymavlink's common dialect has no target fields in TIMESYNC: they go out as 0.
            link.mav.timesync_send(time.monotonic_ns() + offset_ns, msg.ts1)
            answered += 1
            continue
        if kind not in ("ODOMETRY", "HEARTBEAT"):
            continue
        fields = {k: plain(v) for k, v in msg.to_dict().items()}
        fields["src_system"] = msg.get_srcSystem()
        fields["src_component"] = msg.get_srcComponent()
        fields["mavlink2"] = msg.get_msgbuf()[0] == 0xFD
        print(json.dumps(fields), flush=True)
        if kind == "HEARTBEAT":
            heartbeats += 1
            link.mav.heartbeat_send(
                mavutil.mavlink.MAV_TYPE_QUADROTOR,
                mavutil.mavlink.MAV_AUTOPILOT_PX4,
                0,
                0,
                mavutil.mavlink.MAV_STATE_ACTIVE,
            )
        else:
            odometry += 1
        if odometry >= wanted and heartbeats >= 1:
            print(json.dumps({"mavpackettype": "DONE", "timesync_answered": answered}), flush=True)
            return 0
    print(f"timeout: {odometry} ODOMETRY, {heartbeats} HEARTBEAT", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
