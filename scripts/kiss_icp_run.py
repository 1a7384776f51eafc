#!/usr/bin/env python3
"""Runs KISS-ICP over the scans that `aeos export-scans` wrote and writes its poses as TUM.

Usage: kiss_icp_run.py DIR OUT.tum

DIR holds scans/NNNNNN.bin (little-endian float32 rows x, y, z, t: the point in the body
frame, t in seconds after the scan start) and times.txt (each scan's end time in seconds).
KISS-ICP runs with the library's default config except max_range 40 m, min_range 0.1 m and
deskew on. Its pose is of the body frame (the frame the points are in) in its own world
frame, at the scan's last point: KISS-ICP deskews every scan to its latest timestamp.
"""

import sys
import time
from pathlib import Path

import numpy as np
from kiss_icp.config import KISSConfig
from kiss_icp.kiss_icp import KissICP
from pyquaternion import Quaternion

MAX_RANGE_M = 40.0
MIN_RANGE_M = 0.1


def kiss_config() -> KISSConfig:
    config = KISSConfig()
    config.data.max_range = MAX_RANGE_M
    config.data.min_range = MIN_RANGE_M
    config.data.deskew = True
    # What kiss_icp.config.load_config does when no voxel size is set.
    if config.mapping.voxel_size is None:
        config.mapping.voxel_size = float(config.data.max_range / 100.0)
    return config


def read_scan(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The points (N x 3, float64) and their times normalised to [0, 1] in the scan."""
    raw = np.fromfile(path, dtype="<f4")
    if raw.size % 4 != 0:
        raise ValueError(f"{path}: {raw.size * 4} bytes is not a whole number of (x, y, z, t) rows")
    rows = raw.reshape(-1, 4).astype(np.float64)
    points, times_s = rows[:, :3], rows[:, 3]
    if times_s.size == 0:
        return points, times_s
    first, last = times_s.min(), times_s.max()
    span = last - first
    normalised = (times_s - first) / span if span > 0 else np.ones_like(times_s)
    return points, normalised


def tum_line(time_s: float, pose: np.ndarray) -> str:
    x, y, z = pose[:3, 3]
    q = Quaternion(matrix=pose[:3, :3], atol=1e-6, rtol=1e-6).normalised
    return (
        f"{time_s:.9f} {x:.6f} {y:.6f} {z:.6f} "
        f"{q.x:.9f} {q.y:.9f} {q.z:.9f} {q.w:.9f}"
    )


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    scan_dir, out_path = Path(sys.argv[1]), Path(sys.argv[2])
    times_path = scan_dir / "times.txt"
    try:
        end_times_s = np.loadtxt(times_path, dtype=np.float64, ndmin=1)
    except OSError as e:
        print(f"error: cannot read {times_path}: {e}", file=sys.stderr)
        return 1
    scan_paths = sorted((scan_dir / "scans").glob("*.bin"))
    if len(scan_paths) != len(end_times_s):
        print(
            f"error: {len(scan_paths)} scans in {scan_dir / 'scans'} but "
            f"{len(end_times_s)} times in {times_path}",
            file=sys.stderr,
        )
        return 1

    odometry = KissICP(config=kiss_config())
    lines = []
    skipped_empty = 0
    started = time.perf_counter()
    for scan_path, end_time_s in zip(scan_paths, end_times_s):
        points, timestamps = read_scan(scan_path)
        if len(points) == 0:
            skipped_empty += 1
            continue
        odometry.register_frame(points, timestamps)
        lines.append(tum_line(float(end_time_s), odometry.last_pose))
    seconds = time.perf_counter() - started

    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text("# timestamp tx ty tz qx qy qz qw\n" + "\n".join(lines) + "\n")
    print(
        f"KISS-ICP: {len(lines)} poses in {out_path} "
        f"({skipped_empty} empty scan(s) skipped, {seconds:.1f} s, "
        f"{len(lines) / max(seconds, 1e-9):.1f} scans/s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
