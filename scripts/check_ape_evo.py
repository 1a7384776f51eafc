#!/usr/bin/env python3
"""Prints evo's APE statistics for the TUM trajectory pairs that `aeos ape` is checked on.

Usage: check_ape_evo.py DATA_DIR [--cli]

DATA_DIR holds the TUM files (shared/data/trajectories). For each pair and each alignment
(se3 = `evo_ape tum REF EST -a`, sim3 = `-a --correct_scale`, none = no flag) it runs evo's
APE on the translation part with t_max_diff 0.01 s and prints one JSON object on stdout:

  {"evo": "1.38.1", "cases": [{"pair": "fr1_xyz", "ref": ..., "est": ..., "align": "se3",
    "pairs": 785, "stats": {"rmse": ..., "mean": ..., ...}}, ...]}

By default evo's Python API is called the way its `evo_ape` command does (read both files,
`sync_with`, `evo.main_ape.ape`). With --cli the `evo_ape` program next to this Python is
run instead and its --save_results zip is read back.

Used by tests/ape_vs_evo.rs with the Python of scripts/requirements-check.txt.
"""

import json
import os
import subprocess
import sys
import tempfile
from importlib.metadata import version
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

PAIRS = [
    ("fr1_xyz", "freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"),
    ("fr2_desk", "fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt"),
]
ALIGNMENTS = {
    "se3": ["-a"],
    "sim3": ["-a", "--correct_scale"],
    "none": [],
}
T_MAX_DIFF = 0.01
STATS = ["rmse", "mean", "median", "std", "min", "max", "sse"]


def with_api(ref: Path, est: Path, align: str) -> dict:
    from evo.core import metrics
    from evo.main_ape import ape
    from evo.tools import file_interface

    traj_ref = file_interface.read_tum_trajectory_file(str(ref))
    traj_est = file_interface.read_tum_trajectory_file(str(est))
    traj_ref, traj_est = traj_ref.sync_with(
        traj_est, max_diff=T_MAX_DIFF, offset_2=0.0
    )
    result = ape(
        traj_ref=traj_ref,
        traj_est=traj_est,
        pose_relation=metrics.PoseRelation.translation_part,
        align=align in ("se3", "sim3"),
        correct_scale=align == "sim3",
    )
    return {
        "pairs": int(traj_est.num_poses),
        "stats": {k: float(result.stats[k]) for k in STATS},
    }


def with_cli(ref: Path, est: Path, align: str) -> dict:
    from evo.tools import file_interface

    evo_ape = Path(sys.executable).parent / "evo_ape"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ape.zip"
        cmd = [
            str(evo_ape), "tum", str(ref), str(est), *ALIGNMENTS[align],
            "--t_max_diff", str(T_MAX_DIFF), "--save_results", str(out),
            "--no_warnings",
        ]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            sys.exit(f"{' '.join(cmd)} failed:\n{run.stdout}\n{run.stderr}")
        result = file_interface.load_res_file(str(out))
    return {
        "pairs": int(len(result.np_arrays["error_array"])),
        "stats": {k: float(result.stats[k]) for k in STATS},
    }


def main() -> None:
    try:
        import evo  # noqa: F401
    except ImportError:
        sys.exit(
            f"{sys.executable}: evo is not installed; "
            "pip install -r scripts/requirements-check.txt"
        )
    args = [a for a in sys.argv[1:] if a != "--cli"]
    if len(args) != 1:
        sys.exit(__doc__)
    data = Path(args[0])
    compute = with_cli if "--cli" in sys.argv[1:] else with_api
    cases = []
    for name, ref_file, est_file in PAIRS:
        ref, est = data / ref_file, data / est_file
        for align in ALIGNMENTS:
            case = {"pair": name, "ref": str(ref), "est": str(est), "align": align}
            case.update(compute(ref, est, align))
            cases.append(case)
    print(json.dumps({"evo": version("evo"), "cases": cases}, indent=1))


if __name__ == "__main__":
    main()
