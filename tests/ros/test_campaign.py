"""snake-campaign end to end: real gait and simulation nodes (or the bridge and the firmware in
simavr) started by the campaign, every output file checked, every bag read back with the `mcap`
package (not the writer)."""

from __future__ import annotations

import csv
import itertools
import os
import signal
import statistics
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
import yaml

from snake_sim.simulate import run_valves
from tests.support import rosproc
from tests.support.figures import assert_drawn_figure

pytestmark = pytest.mark.ros

#: The CI campaign: 2 pressures x 2 directions x 2 trials x 12 s, in sim time.
CI_PRESSURES_MPA = (0.40, 0.60)
CI_DURATION_S = 12.0
CI_PROTOCOL = {"pressures_MPa": list(CI_PRESSURES_MPA), "directions": ["forward", "reverse"],
               "trials": 2, "duration_s": CI_DURATION_S, "real_time_factor": 50.0}
EDGES_PER_PERIOD = 6
#: How close a lockstep trial is to the offline run_valves (measured: about 1e-7).
LOCKSTEP_REL = 1e-3
SIM_TOPICS = {"valve_states", "pressure_setpoints", "applied/valve_states", "applied/pressures",
              "/diagnostics", "odom", "link_poses", "joint_states"}


def campaign(env: rosproc.RosEnv, tmp: Path, protocol: dict[str, Any], out: Path,
             *args: str, stdin: int | None = subprocess.DEVNULL) -> subprocess.Popen[str]:
    """Start `snake-campaign` from this source tree (its children run the same tree)."""
    config = tmp / f"{out.name}.yaml"
    config.write_text(yaml.safe_dump(protocol), encoding="utf-8")
    return subprocess.Popen(
        [*rosproc.executable_argv("campaign"), "--config", str(config), "--out", str(out),
         *args], cwd=rosproc.SOURCE_ROOT, env=env.environ(), stdin=stdin,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc: subprocess.Popen[str], timeout: float = 600,
           stdin: str | None = None) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(stdin, timeout=timeout)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        raise AssertionError(f"snake-campaign did not end in {timeout} s:\n{out}\n{err}") \
            from None
    return proc.returncode, out, err


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def read_bag(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """topic -> [(log time ns, CDR bytes)], with the mcap package; metadata.yaml checked."""
    from mcap.reader import make_reader

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 9, meta
    files = [bag / f for f in meta["relative_file_paths"]]
    assert len(files) == 1 and files[0].suffix == ".mcap" and files[0].exists(), files
    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(files[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, files[0]
        for channel in summary.channels.values():
            out[channel.topic] = []
        for _, channel, message in reader.iter_messages():
            out[channel.topic].append((message.log_time, bytes(message.data)))
    assert sum(len(v) for v in out.values()) == meta["message_count"]
    return out


def odom_stamps(messages: Sequence[tuple[int, bytes]]) -> list[float]:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message

    return [(m := deserialize_message(data, Odometry)).header.stamp.sec
            + 1e-9 * m.header.stamp.nanosec for _, data in messages]


@pytest.mark.slow
def test_ci_campaign_on_the_simulation(ros_env: rosproc.RosEnv, tmp_path: Path) -> None:
    out = tmp_path / "ci"
    code, stdout, stderr = finish(campaign(ros_env, tmp_path, CI_PROTOCOL, out))
    assert code == 0, stdout + stderr
    # progress: trial i of N, condition, elapsed and remaining, the last speed
    assert "trial 8/8 (reverse 0.6 MPa trial 2):" in stdout, stdout
    assert "remaining ~" in stdout and "cm/s from odom" in stdout, stdout
    trials = rows(out / "trials.csv")
    assert [(r["direction"], r["pressure_MPa"], r["trial"]) for r in trials] == [
        (d, p, k) for d in ("forward", "reverse") for p in ("0.4", "0.6") for k in ("1", "2")]
    summary = {(r["direction"], r["pressure_MPa"]): r for r in rows(out / "summary.csv")}
    assert len(summary) == 4
    # the oracle is the offline model run here, not the campaign's own model column
    offline = {(d, str(p)): run_valves(p, CI_DURATION_S, simulated).speed_m_s
               for d, simulated in (("forward", "forward"), ("reverse", "reverse-signals"))
               for p in CI_PRESSURES_MPA}
    for key, s in summary.items():
        assert float(s["model_speed_m_s"]) == pytest.approx(offline[key], rel=1e-9), key
    for r in trials:
        assert (r["status"], r["source"], r["duration_s"]) == ("complete", "odom", "12.0"), r
        model = offline[(r["direction"], r["pressure_MPa"])]
        assert abs(model) > 0.004, model  # the model moves: there is something to compare
        # the bound is 2 %; lockstep makes every trial the offline run to about 1e-7,
        # and a missed edge costs 0.1 % to several %, so 0.1 % is what tells the two apart
        assert float(r["speed_m_s"]) == pytest.approx(model, rel=LOCKSTEP_REL), (r, model)
        assert float(r["distance_m"]) > 0.03, r
    for s in summary.values():
        assert s["n"] == "2"
        speeds = [float(r["speed_m_s"]) for r in trials
                  if (r["direction"], r["pressure_MPa"]) == (s["direction"], s["pressure_MPa"])]
        assert float(s["mean_speed_m_s"]) == pytest.approx(statistics.mean(speeds), abs=1e-12)
        assert float(s["std_speed_m_s"]) == pytest.approx(statistics.stdev(speeds), abs=1e-9)
    assert_drawn_figure(out / "campaign.png")
    for r in trials:
        bag = read_bag(out / r["bag"])
        assert set(bag) == SIM_TOPICS, sorted(bag)
        counts = {topic: len(v) for topic, v in bag.items()}
        # the gait publishes at each of its 6 edges a period (36 in 12 s) and repeats between
        edges = EDGES_PER_PERIOD * 12.0 / 2.0
        assert counts["valve_states"] > edges and counts["pressure_setpoints"] > edges, counts
        changes = sum(1 for (_, a), (_, b) in zip(bag["valve_states"], bag["valve_states"][1:],
                                                  strict=False)
                      if a != b)
        assert changes >= edges, changes
        assert all(n >= 1 for n in counts.values()), counts
        stamps = odom_stamps(bag["odom"])
        assert stamps == sorted(stamps)
        assert stamps[-1] - stamps[0] >= 12.0, (stamps[0], stamps[-1])
        # log times are simulated time at receipt (the campaign's node follows /clock), not
        # the system clock (1.8e9 s): the odometry's own stamps, give or take how far the
        # campaign's clock is behind or ahead, seconds of simulated time at 50x when loaded
        log_s = sorted(t * 1e-9 for topic in bag for t, _ in bag[topic])
        assert stamps[0] - 60.0 <= log_s[0] and log_s[-1] <= stamps[-1] + 60.0, \
            (r["bag"], log_s[0], log_s[-1], stamps[0], stamps[-1])


@pytest.mark.slow
def test_sigint_then_resume_runs_only_the_rest(ros_env: rosproc.RosEnv, tmp_path: Path) -> None:
    """Ctrl-C in the middle of a trial: it is marked incomplete and the campaign stops (130);
    --resume reruns it and the trials not run, leaves the complete ones (and their bags) alone,
    and ends with the rows of an uninterrupted run (at another real-time factor): the same
    rows, the same speeds; the first trial of a freshly started stack included (it once came
    out 1.4 % off, from edges the lockstep missed)."""
    protocol = {"pressures_MPa": [0.5], "directions": ["forward", "reverse"], "trials": 2,
                "duration_s": 12.0, "real_time_factor": 4.0}
    out = tmp_path / "cut"
    proc = campaign(ros_env, tmp_path, protocol, out)
    second_bag = out / "bags" / "forward_0.5_2"

    def second_trial_running() -> bool:
        if proc.poll() is not None:
            raise AssertionError(f"snake-campaign ended early: {proc.communicate()}")
        done = rows(out / "trials.csv") if (out / "trials.csv").exists() else []
        return len(done) == 1 and second_bag.exists()

    rosproc.wait_for(second_trial_running, 300, "the second trial to start", poll_s=0.02)
    os.kill(proc.pid, signal.SIGINT)
    code, stdout, stderr = finish(proc)
    assert code == 130, stdout + stderr
    assert "--resume" in stderr
    cut = rows(out / "trials.csv")
    assert [(r["trial"], r["status"]) for r in cut] == [("1", "complete"), ("2", "incomplete")], \
        stdout + stderr
    assert cut[1]["speed_m_s"] == "" and float(cut[1]["duration_s"]) < 12.0, cut[1]
    kept = out / cut[0]["bag"]
    kept_mtimes = {p.name: p.stat().st_mtime_ns for p in kept.iterdir()}

    code, stdout, stderr = finish(campaign(ros_env, tmp_path, protocol, out, "--resume"))
    assert code == 0, stdout + stderr
    assert "1 already complete, 3 to run" in stdout, stdout
    resumed = rows(out / "trials.csv")
    assert resumed[0] == cut[0]
    assert {p.name: p.stat().st_mtime_ns for p in kept.iterdir()} == kept_mtimes
    assert all(r["status"] == "complete" for r in resumed), resumed

    # an uninterrupted run of the same protocol, faster: lockstep makes the factor irrelevant
    whole_out = tmp_path / "whole"
    code, stdout, stderr = finish(campaign(ros_env, tmp_path, {**protocol,
                                                              "real_time_factor": 50.0},
                                           whole_out))
    assert code == 0, stdout + stderr
    whole = rows(whole_out / "trials.csv")
    assert len(whole) == len(resumed) == 4
    for a, b in zip(resumed, whole, strict=True):
        for column in ("direction", "pressure_MPa", "trial", "duration_s", "source", "bag",
                       "status"):
            assert a[column] == b[column], (a, b)
    model = {(r["direction"], r["pressure_MPa"]): float(r["model_speed_m_s"])
             for r in rows(out / "summary.csv")}
    for a, b in zip(resumed, whole, strict=True):
        assert float(a["speed_m_s"]) == pytest.approx(float(b["speed_m_s"]), rel=LOCKSTEP_REL)
        assert float(a["speed_m_s"]) == pytest.approx(model[(a["direction"], a["pressure_MPa"])],
                                                      rel=LOCKSTEP_REL), a


def _with_firmware(tmp_path: Path) -> Any:
    from tests.support import firmware_harness as fh

    fh.skip_without_toolchain("the --hardware campaign tests")
    elf, harness = fh.build()
    return fh.FirmwareHarness(elf, harness, tmp_path / "ttyUNO", realtime=True).start()


def _hardware_args(uno: Any) -> list[str]:
    profile = rosproc.SOURCE_ROOT / "config" / "hardware_itv2050.yaml"
    return ["--hardware", "--ros-args", "-p", f"port:={uno.link}", "-p", "boot_wait_s:=0.0",
            "-p", f"hardware_profile:={profile}", "-p", "diagnostics_period_s:=0.2"]


#: Two trials of 1.5 s on the robot (three periods of 0.5 s).
ROBOT_PROTOCOL = {"pressures_MPa": [0.5], "directions": ["forward"], "trials": 2,
                  "duration_s": 1.5, "period": 0.5}


#: The tracker test's trials: three periods of the robot's 2 s (the speed's metric needs two
#: of warm-up and a whole one after them).
TRACKER_PERIOD_S = 2.0
TRACKER_TRIAL_S = 6.0


@pytest.mark.firmware
@pytest.mark.slow
def test_hardware_campaign_with_the_firmware_in_simavr(ros_env: rosproc.RosEnv,
                                                       tmp_path: Path) -> None:
    """--hardware: the real bridge and the firmware in simavr; the operator's Enter and
    distances come from a script on stdin."""
    from tests.support import firmware_harness as fh

    uno = _with_firmware(tmp_path)
    try:
        out = tmp_path / "robot"
        proc = campaign(ros_env, tmp_path, ROBOT_PROTOCOL, out, *_hardware_args(uno),
                        stdin=subprocess.PIPE)
        # trial 1: Enter, 12.5 cm; trial 2: Enter, no distance
        code, stdout, stderr = finish(proc, stdin="\n12.5\n\n\n")
        events = uno.snapshot()
    finally:
        uno.stop()
    assert code == 0, stdout + stderr
    assert stdout.count("press Enter to start") == 2, stdout
    assert stdout.count("distance travelled in cm") == 2, stdout
    trials = rows(out / "trials.csv")
    assert [(r["trial"], r["status"], r["source"]) for r in trials] == [
        ("1", "complete", "operator"), ("2", "complete", "")], trials
    assert float(trials[0]["distance_m"]) == pytest.approx(0.125)
    assert float(trials[0]["speed_m_s"]) == pytest.approx(0.125 / 1.5)
    assert trials[1]["speed_m_s"] == trials[1]["distance_m"] == ""
    # the gait's pattern reached the firmware's pins, and they ended vented
    valves = fh.valve_timeline(events, fh_profile_pins())
    states = {s for _, s in valves}
    assert len(states) >= 3, states
    assert valves[-1][1] == (0,) * 6, valves[-5:]
    for r in trials:
        bag = read_bag(out / r["bag"])
        assert {"valve_states", "pressure_setpoints", "applied/valve_states",
                "applied/pressures", "/diagnostics"} <= set(bag), sorted(bag)
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import UInt8MultiArray

        # the trial's pattern is in the bag (a starved gait publishes the pattern of the time
        # it wakes up at, so under load it may skip edges: not all 18 are required), and it
        # ends with the stop's safe state
        data = [d for _, d in bag["valve_states"]]
        changes = sum(1 for a, b in itertools.pairwise(data) if a != b)
        assert changes >= 3, changes
        assert not any(deserialize_message(data[-1], UInt8MultiArray).data)
        assert len(bag["applied/valve_states"]) >= 1, bag.keys()
    summary = rows(out / "summary.csv")
    assert summary[0]["n"] == "1" and summary[0]["std_speed_m_s"] == ""


@pytest.mark.firmware
@pytest.mark.slow
def test_hardware_campaign_measures_from_a_tracker(ros_env: rosproc.RosEnv,
                                                   tmp_path: Path) -> None:
    """With tracker_topic the speed comes from its poses (here a PoseStamped from the test,
    2 cm/s along the body's axis, stamped on the system clock) by the model's metric."""
    import threading
    import time

    from geometry_msgs.msg import PoseStamped

    uno = _with_firmware(tmp_path)
    probe = rosproc.Probe(ros_env.domain_id, "tracker")
    running = threading.Event()
    running.set()
    pub = probe.publisher("tracker", PoseStamped)
    t_start = time.time()

    def publish() -> None:  # a camera at 50 Hz: x = 2 cm/s * t, heading +x
        while running.is_set():
            now = time.time()
            msg = PoseStamped()
            msg.header.stamp.sec, frac = int(now), now - int(now)
            msg.header.stamp.nanosec = int(frac * 1e9)
            msg.header.frame_id = "camera"
            msg.pose.position.x = 0.02 * (now - t_start)
            msg.pose.orientation.w = 1.0
            pub.publish(msg)
            time.sleep(0.02)

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        out = tmp_path / "tracked"
        # The robot's own period (2 s): the speed rule allows a gap of poses up to a quarter of
        # it (campaign.speed.MAX_GAP_PERIODS), 0.5 s, which a loaded test process publishing at
        # 50 Hz stays inside; at the other tests' 0.5 s period the 0.125 s allowed was once
        # exceeded under load (no tracker speed for trial 2).
        protocol = {**ROBOT_PROTOCOL, "tracker_topic": "tracker", "period": TRACKER_PERIOD_S,
                    "duration_s": TRACKER_TRIAL_S}
        proc = campaign(ros_env, tmp_path, protocol, out, *_hardware_args(uno),
                        stdin=subprocess.PIPE)
        # Enter for each trial; no distance asked: the tracker measured both
        code, stdout, stderr = finish(proc, stdin="\n\n")
    finally:
        running.clear()
        thread.join(timeout=5)
        probe.close()
        uno.stop()
    assert code == 0, stdout + stderr
    assert "tracker_topic tracker: geometry_msgs/msg/PoseStamped" in stdout, stdout
    trials = rows(out / "trials.csv")
    assert [(r["source"], r["status"]) for r in trials] == [("tracker", "complete")] * 2
    for r in trials:
        assert float(r["speed_m_s"]) == pytest.approx(0.02, rel=0.02), r
        assert "tracker" in read_bag(out / r["bag"])
    assert "distance travelled in cm" not in stdout, stdout  # the prompt is only a fallback
    for r in trials:  # the tracker's
        assert float(r["distance_m"]) == pytest.approx(0.02 * TRACKER_TRIAL_S, rel=0.05)


@pytest.mark.firmware
@pytest.mark.slow
def test_hardware_trial_starts_only_once_the_link_is_up(ros_env: rosproc.RosEnv,
                                                        tmp_path: Path) -> None:
    """Against snake-virtual-uno with the bridge listening 10 s for a READY before its HELLO
    (boot_wait_s, as for a real Uno's DTR reset): the operator's Enter comes at once, but the
    trial's gait starts only after a /diagnostics report in the trial's own bag said the link
    is up, so its first commands reach the firmware (the bridge applies them)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import UInt8MultiArray

    from tests.support import firmware_harness as fh
    from tests.support.virtual_uno import VirtualUno

    fh.skip_without_toolchain("the --hardware campaign tests")
    uno = VirtualUno(tmp_path)
    try:
        profile = rosproc.SOURCE_ROOT / "config" / "hardware_itv2050.yaml"
        out = tmp_path / "late_link"
        # at the robot's 2 s period the first pattern lasts a third of a second, several of
        # the firmware's STATUS reports (every 50 ms of its time) even when simavr runs late;
        # at 0.5 s it lasted 83 ms and a loaded run's reports missed it
        protocol = {**ROBOT_PROTOCOL, "trials": 1, "period": TRACKER_PERIOD_S,
                    "duration_s": TRACKER_TRIAL_S}
        proc = campaign(ros_env, tmp_path, protocol, out, "--hardware",
                        "--ros-args", "-p", f"port:={uno.pty()}", "-p", "boot_wait_s:=10.0",
                        "-p", f"hardware_profile:={profile}",
                        "-p", "diagnostics_period_s:=0.2", stdin=subprocess.PIPE)
        code, stdout, stderr = finish(proc, stdin="\n\n")
    finally:
        uno.stop()
    assert code == 0, stdout + stderr
    (trial,) = rows(out / "trials.csv")
    assert trial["status"] == "complete", trial
    bag = read_bag(out / trial["bag"])

    def link(data: bytes) -> str:
        msg = deserialize_message(data, DiagnosticArray)
        return str(next(kv.value for st in msg.status for kv in st.values if kv.key == "link"))

    def first_open(topic: str) -> int:
        return next(t for t, d in bag[topic]
                    if any(deserialize_message(d, UInt8MultiArray).data))

    reports = [(t, link(d)) for t, d in bag["/diagnostics"]]
    assert reports[0][1] != "up", "the link was up before the trial: nothing was waited for"
    first_up = next(t for t, state in reports if state == "up")
    assert first_up <= first_open("valve_states"), (reports, first_open("valve_states"))
    # the first pattern the gait sent is the first the bridge applied
    commanded = next(d for _, d in bag["valve_states"]
                     if any(deserialize_message(d, UInt8MultiArray).data))
    applied = next(d for _, d in bag["applied/valve_states"]
                   if any(deserialize_message(d, UInt8MultiArray).data))
    assert bytes(deserialize_message(commanded, UInt8MultiArray).data) == \
        bytes(deserialize_message(applied, UInt8MultiArray).data)


def fh_profile_pins() -> Sequence[int]:
    from snake_control.hardware import profile as hardware_profile

    return hardware_profile.load().valve_pins


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-x", "-q"]))
