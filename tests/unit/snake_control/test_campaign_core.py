"""snake-campaign's ROS-free parts: the protocol's checks, the CSV files, the speed from poses,
the bag writer read back by an independent reader, and the refusals of the command line."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from snake_control.campaign.config import (
    CampaignConfig,
    ConfigError,
    config_from_mapping,
    load_config,
    sim_step_s,
)
from snake_control.campaign.results import (
    INCOMPLETE,
    TrialKey,
    TrialRow,
    protocol,
    read_trials,
    summarize,
    write_trials,
)
from snake_control.campaign.speed import (
    MAX_GAP_PERIODS,
    Pose2D,
    trial_speed,
    yaw_from_quaternion,
)

REPO = Path(__file__).resolve().parents[3]


def test_the_paper_protocol_is_the_default_file() -> None:
    c = load_config(REPO / "config" / "campaign_paper.yaml")
    assert c.pressures_MPa == (0.40, 0.45, 0.50, 0.55, 0.60, 0.65)
    assert c.directions == ("forward", "reverse")
    assert (c.trials, c.duration_s, c.period, c.shift_percent) == (3, 60.0, 2.0, 33)
    assert c.n_trials == 36
    keys = protocol(c)
    assert len(keys) == 36 and len(set(keys)) == 36
    assert keys[0] == TrialKey("forward", 0.40, 1) and keys[-1] == TrialKey("reverse", 0.65, 3)


@pytest.mark.parametrize("data,names", [
    ({"pressure": 0.5}, ["unknown key 'pressure'", "allowed keys"]),
    ({"pressures_MPa": []}, ["pressures_MPa", "non-empty list"]),
    ({"pressures_MPa": [0.5, 0.7]}, ["pressures_MPa = 0.7", "max_pressure = 0.65 MPa"]),
    ({"pressures_MPa": [0.5, 0.5]}, ["pressures_MPa = 0.5", "twice"]),
    ({"pressures_MPa": [0.0]}, ["pressures_MPa = 0.0", "above 0"]),
    ({"pressures_MPa": ["high"]}, ["pressures_MPa = 'high'"]),
    ({"directions": ["sideways"]}, ["directions = 'sideways'", "forward or reverse"]),
    ({"directions": []}, ["directions", "non-empty list"]),
    ({"trials": 0}, ["trials = 0", "integer 1 to"]),
    ({"trials": 2.5}, ["trials = 2.5"]),
    ({"duration_s": 5.0}, ["duration_s = 5.0", "6 to 3600 s", "warm-up"]),
    ({"duration_s": 12.005}, ["duration_s = 12.005", "multiple of 0.01 s"]),
    ({"period": 0.1}, ["period = 0.1", "0.2 to 60 s"]),
    ({"shift_percent": 120}, ["shift_percent = 120", "0 to 100 %"]),
    ({"max_pressure": 1.2}, ["max_pressure = 1.2", "at most 0.9 MPa"]),
    ({"real_time_factor": 0.0}, ["real_time_factor = 0.0", "0.1 to 1000"]),
    ({"robot_params": "no/such.yaml"}, ["robot_params = 'no/such.yaml'", "no such file"]),
    ({"tracker_topic": "not a topic"}, ["tracker_topic = 'not a topic'"]),
    ({"mode": "slither"}, ["mode = 'slither'", "undulation, peristaltic"]),
])
def test_refused_values_name_the_key_the_value_and_what_is_allowed(data, names) -> None:
    with pytest.raises(ConfigError) as err:
        config_from_mapping(data)
    text = str(err.value)
    assert "\n" not in text
    for name in names:
        assert name in text, text


def test_the_protocol_runs_the_papers_section_3_2_gait(tmp_path: Path) -> None:
    """mode: peristaltic is a protocol of its own: kept, compared on --resume, and the offline
    model's speed is the peristaltic run's."""
    from snake_control.campaign.results import model_speed
    from snake_sim.simulate import run_valves

    c = config_from_mapping({"mode": "peristaltic", "directions": ["forward"],
                             "pressures_MPa": [0.55], "duration_s": 8.0})
    assert c.mode == "peristaltic" and c.as_dict()["mode"] == "peristaltic"
    assert c != config_from_mapping({"directions": ["forward"], "pressures_MPa": [0.55],
                                     "duration_s": 8.0})
    assert model_speed(c, "forward", 0.55) == run_valves(0.55, 8.0, mode="peristaltic").speed_m_s


def test_a_lower_max_pressure_moves_the_limit() -> None:
    c = config_from_mapping({"max_pressure": 0.5, "pressures_MPa": [0.3, 0.5]})
    assert c.pressures_MPa == (0.3, 0.5)
    with pytest.raises(ConfigError, match=r"max_pressure = 0\.5 MPa"):
        config_from_mapping({"max_pressure": 0.5, "pressures_MPa": [0.55]})


def test_malformed_files_are_refused(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("pressures_MPa: [0.4\n")
    with pytest.raises(ConfigError, match="not YAML"):
        load_config(bad)
    bad.write_text("- 0.4\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_config(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.yaml")


def test_the_simulation_step_puts_every_edge_on_a_tick() -> None:
    assert sim_step_s(2.0, 33) == 0.02   # edges at multiples of 0.02 s
    assert sim_step_s(1.0, 33) == 0.01
    assert sim_step_s(2.0, 25) == 0.02
    assert sim_step_s(1.7, 13) == 0.001  # no coarser grid holds 0.221 s


def _row(d: str, p: float, k: int, speed: float | None) -> TrialRow:
    return TrialRow(TrialKey(d, p, k), 12.0, speed, None if speed is None else speed * 8,
                    "odom" if speed is not None else "", f"bags/{d}_{p:g}_{k}")


def test_trials_csv_round_trips_in_protocol_order(tmp_path: Path) -> None:
    rows = [_row("reverse", 0.4, 1, 0.007), _row("forward", 0.6, 2, 0.018),
            _row("forward", 0.6, 1, None).incomplete(3.5), _row("forward", 0.4, 1, 0.0095)]
    path = tmp_path / "trials.csv"
    write_trials(path, rows)
    lines = path.read_text().splitlines()
    assert lines[0] == ("direction,pressure_MPa,trial,duration_s,speed_m_s,distance_m,source,"
                        "bag,status")
    assert [ln.split(",")[:3] for ln in lines[1:]] == [
        ["forward", "0.4", "1"], ["forward", "0.6", "1"], ["forward", "0.6", "2"],
        ["reverse", "0.4", "1"]]
    assert lines[2] == "forward,0.6,1,3.5,,,,bags/forward_0.6_1,incomplete"
    back = read_trials(path)
    assert sorted(back, key=lambda r: r.key) == sorted(rows, key=lambda r: r.key)
    assert [r.status for r in back].count(INCOMPLETE) == 1


def test_summary_is_mean_and_sample_std_of_complete_trials() -> None:
    config = CampaignConfig(pressures_MPa=(0.4, 0.6), directions=("forward",), trials=3)
    rows = [_row("forward", 0.4, 1, 0.010), _row("forward", 0.4, 2, 0.012),
            _row("forward", 0.4, 3, 0.011).incomplete(2.0), _row("forward", 0.6, 1, 0.02)]
    out = summarize(config, rows, {("forward", 0.4): 0.0105, ("forward", 0.6): None})
    assert [(r.pressure_MPa, r.n) for r in out] == [(0.4, 2), (0.6, 1)]
    assert out[0].mean_speed_m_s == pytest.approx(0.011)
    assert out[0].std_speed_m_s == pytest.approx(np.std([0.010, 0.012], ddof=1))
    assert out[0].model_speed_m_s == 0.0105
    assert out[1].std_speed_m_s is None and out[1].cells()[4:] == ["", ""]


def test_speed_from_poses_is_the_model_metric() -> None:
    """A body heading 30 degrees left moving along its axis at 1 cm/s with a sideways wobble:
    the metric gives 1 cm/s (the wobble averages out over whole periods), signed by heading."""
    period, t0, duration = 2.0, 100.0, 12.0
    yaw = math.radians(30)
    axis = np.array([math.cos(yaw), math.sin(yaw)])
    normal = np.array([-axis[1], axis[0]])
    poses = []
    for t in np.arange(t0 - 0.5, t0 + duration + 0.5, 0.037):
        xy = 0.01 * (t - t0) * axis + 0.003 * math.sin(2 * math.pi * (t - t0) / period) * normal
        poses.append(Pose2D(float(t), float(xy[0]), float(xy[1]), yaw))
    forward = trial_speed(poses, t0, duration, period)
    assert forward.speed_m_s == pytest.approx(0.01, rel=2e-3)
    assert forward.distance_m == pytest.approx(0.12, rel=1e-2)
    backwards = [Pose2D(p.t, p.x, p.y, yaw + math.pi) for p in poses]  # tail first
    assert trial_speed(backwards, t0, duration, period).speed_m_s == pytest.approx(-0.01,
                                                                                   rel=2e-3)
    short = trial_speed([p for p in poses if p.t < t0 + 5], t0, duration, period)
    assert short.speed_m_s is None and "before the end" in short.why
    assert trial_speed(poses[:1], t0, duration, period).speed_m_s is None


def test_a_long_tracker_loss_mid_trial_gives_no_speed() -> None:
    """A gap of poses up to a quarter period is interpolated; a longer one (the tracker lost the
    robot) leaves the trial without a speed, saying where, so the operator is asked."""
    period, t0, duration = 2.0, 100.0, 12.0
    poses = [Pose2D(float(t), 0.01 * (t - t0), 0.002 * math.sin(2 * math.pi * (t - t0) / period),
                    0.0) for t in np.arange(t0 - 1.5, t0 + duration + 1.5, 0.02)]
    limit = MAX_GAP_PERIODS * period

    def without(a: float, b: float) -> list[Pose2D]:
        return [p for p in poses if not t0 + a < p.t < t0 + b]

    short = trial_speed(without(6.0, 6.0 + limit - 0.03), t0, duration, period)
    assert short.speed_m_s == pytest.approx(0.01, rel=2e-3), short.why
    for a in (6.0, -0.1, duration - limit):  # mid-trial, over the start, up to the end
        long = trial_speed(without(a, a + limit + 0.05), t0, duration, period)
        assert long.speed_m_s is None, a
        assert "no pose for" in long.why and f"allowed is a gap up to {MAX_GAP_PERIODS:g}" \
            in long.why, long.why
    # a gap wholly before the start or after the end is not the trial's
    assert trial_speed(without(-1.4, -0.1), t0, duration, period).speed_m_s is not None
    assert trial_speed(without(duration + 0.1, duration + 1.4), t0, duration,
                       period).speed_m_s is not None


def test_yaw_from_quaternion() -> None:
    for yaw in (-3.0, -1.0, 0.0, 0.5, 2.0):
        assert yaw_from_quaternion(math.sin(yaw / 2), math.cos(yaw / 2)) == pytest.approx(yaw)


def test_a_bag_reads_back_with_an_independent_reader(tmp_path: Path) -> None:
    """rosbags writes, the mcap package reads: rosbag2 metadata, ros2msg schemas, CDR bytes."""
    from mcap.reader import make_reader

    from snake_control.campaign.bag import TrialBag

    bag = TrialBag(tmp_path / "bags" / "forward_0.4_1",
                   {"valve_states": "std_msgs/msg/UInt8MultiArray",
                    "odom": "nav_msgs/msg/Odometry"})
    payload = bytes.fromhex("000100000000000000000000000600000001000100010000")
    for i in range(5):
        bag.write("valve_states", 10**9 + i * 10**7, payload)
    bag.close()
    bag.write("valve_states", 5 * 10**9, payload)  # after close: dropped
    meta = yaml.safe_load((tmp_path / "bags/forward_0.4_1/metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 5
    files = list((tmp_path / "bags/forward_0.4_1").glob("*.mcap"))
    assert len(files) == 1
    with open(files[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
        assert set(channels) == {"valve_states", "odom"}
        assert schemas[channels["valve_states"].schema_id].name == "std_msgs/msg/UInt8MultiArray"
        assert schemas[channels["odom"].schema_id].encoding == "ros2msg"
        got = [(m.log_time, m.data) for _, _, m in reader.iter_messages()]
    assert [t for t, _ in got] == [10**9 + i * 10**7 for i in range(5)]
    assert all(d == payload for _, d in got)


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([sys.executable, "-m", "snake_control.executables", "campaign",
                           *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL)


def test_refused_configuration_exits_2_before_anything_starts(tmp_path: Path) -> None:
    config = tmp_path / "c.yaml"
    config.write_text("pressures_MPa: [0.4, 0.7]\n")
    done = _cli("--config", str(config), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert done.returncode == 2, done
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "pressures_MPa = 0.7" in lines[0] and "0.65" in lines[0], lines
    assert not (tmp_path / "out").exists()
    assert "started" not in done.stdout and "stack" not in done.stdout


def test_an_existing_campaign_needs_resume(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    write_trials(out / "trials.csv", [_row("forward", 0.4, 1, 0.01)])
    done = _cli("--out", str(out), cwd=tmp_path)
    assert done.returncode == 2 and "--resume" in done.stderr, done
    (out / "campaign.yaml").write_text(yaml.safe_dump({**CampaignConfig().as_dict(),
                                                       "trials": 5}))
    done = _cli("--out", str(out), "--resume", cwd=tmp_path)
    assert done.returncode == 2, done
    assert "trials = 3" in done.stderr and "ran trials = 5" in done.stderr, done.stderr
    done = _cli("--out", str(out), "--hardware", "--parallel", "2", cwd=tmp_path)
    assert done.returncode == 2 and "--parallel" in done.stderr, done.stderr
