"""The paper's whole protocol through the ROS stack: wall time, and each trial's speed against the
offline model. Prints figures; asserts nothing.

    python -m benchmarks.bench_campaign [--real-time-factor 100] [--parallel 1] [--trials 3]
                                        [--duration 60]

Runs the installed `snake-campaign` (this interpreter's bin/) on config/campaign_paper.yaml (36
trials x 60 s = 2160 simulated s; --trials/--duration shrink it) with the given real_time_factor
and number of stacks side by side, each in a ROS domain leased from tests/support/rosproc.py, in a
temporary directory outside the source tree. The wall time is the command's, start-up, the
offline model for summary.csv and the plot included. Then, for each trial, the error of its
speed against snake_sim.simulate.run_valves for the same condition and duration, computed here
(not read from summary.csv). Target: at most 4 minutes wall with every trial within 1 %.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from benchmarks import described
from benchmarks.load import load_reported
from tests.support import rosproc

REPO = Path(__file__).resolve().parents[1]
TARGET_WALL_S = 240.0
TARGET_ERROR = 0.01


def main(argv: list[str] | None = None) -> int:
    from snake_control.campaign.config import load_config
    from snake_msgs_py.summary import SIMULATOR_DIRECTION
    from snake_sim.params import RobotParams
    from snake_sim.simulate import run_valves

    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--real-time-factor", type=float, default=100.0)
    parser.add_argument("--parallel", type=int, default=1)
    parser.add_argument("--trials", type=int, default=None, help="per condition (default 3)")
    parser.add_argument("--duration", type=float, default=None, help="s (default 60)")
    parser.add_argument("--keep", type=Path, default=None,
                        help="copy trials.csv, summary.csv and campaign.png here")
    args = parser.parse_args(argv)

    config = load_config(REPO / "config" / "campaign_paper.yaml")
    protocol = config.as_dict()
    protocol["real_time_factor"] = args.real_time_factor
    if args.trials is not None:
        protocol["trials"] = args.trials
    if args.duration is not None:
        protocol["duration_s"] = args.duration
    exe = Path(sys.executable).with_name("snake-campaign")
    if not exe.exists():
        print(f"{exe} not found: pip install '.[ros,test]' first", file=sys.stderr)
        return 2
    leases = [rosproc.DomainLease() for _ in range(args.parallel)]
    try:
        with rosproc.shm_in_use(), tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
            work = Path(tmp)
            (work / "protocol.yaml").write_text(yaml.safe_dump(protocol), encoding="utf-8")
            env = rosproc.isolated_environ(leases[0].domain_id, work / "log")
            (work / "log").mkdir()
            cmd = [str(exe), "--config", "protocol.yaml", "--out", "out",
                   "--domain-ids", *[str(lease.domain_id) for lease in leases]]
            t0 = time.monotonic()
            done = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True,
                                  stdin=subprocess.DEVNULL)
            wall = time.monotonic() - t0
            if done.returncode != 0:
                print(done.stdout, done.stderr[-4000:], sep="\n", file=sys.stderr)
                print(f"snake-campaign exited with {done.returncode}", file=sys.stderr)
                return 1
            with open(work / "out" / "trials.csv", encoding="utf-8") as f:
                rows = list(csv.DictReader(f))
            if args.keep is not None:
                args.keep.mkdir(parents=True, exist_ok=True)
                for name in ("trials.csv", "summary.csv", "campaign.png"):
                    shutil.copy(work / "out" / name, args.keep / name)
    finally:
        for lease in leases:
            lease.release()
        rosproc.shm_clean()
    warnings = [ln for ln in done.stderr.splitlines()
                if "lockstep:" in ln or "watchdog vented" in ln
                or ln.startswith("snake-campaign:")]
    print(f"{len(warnings)} lockstep/watchdog/campaign warnings" + "".join(
        f"\n  {ln}" for ln in warnings[:10]))
    n, duration = len(rows), float(protocol["duration_s"])
    params = dataclasses.replace(RobotParams(), period=float(protocol["period"]),
                                 shift_percent=float(protocol["shift_percent"]))
    offline: dict[tuple[str, str], float] = {}
    worst = 0.0
    for r in rows:
        key = (r["direction"], r["pressure_MPa"])
        if key not in offline:
            offline[key] = run_valves(float(key[1]), duration, SIMULATOR_DIRECTION[key[0]],
                                      params).speed_m_s
        if not r["speed_m_s"]:
            print(f"{r['direction']} {key[1]} MPa trial {r['trial']}: no speed ({r['status']})")
            worst = float("inf")
            continue
        error = abs(float(r["speed_m_s"]) / offline[key] - 1.0)
        worst = max(worst, error)
        print(f"{r['direction']:8s} {key[1]:>5s} MPa trial {r['trial']}: "
              f"{float(r['speed_m_s']) * 100:8.4f} cm/s, offline {offline[key] * 100:8.4f} cm/s, "
              f"error {error * 100:.5f} %")
    print(f"{n} trials x {duration:g} s = {n * duration:g} simulated s, real_time_factor "
          f"{args.real_time_factor:g}, {args.parallel} stack(s): wall {wall:.1f} s "
          f"(target <= {TARGET_WALL_S:g} s); worst speed error {worst * 100:.5f} % "
          f"(target <= {TARGET_ERROR * 100:g} %)")
    return 0


if __name__ == "__main__":
    with load_reported():
        status = main()
    raise SystemExit(status)
