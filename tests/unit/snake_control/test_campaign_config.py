"""snake_control.campaign.config: the protocol file, its checks and the simulation's step."""

from __future__ import annotations

from pathlib import Path

import pytest

from snake_control.campaign.config import (
    ConfigError,
    config_from_mapping,
    load_config,
    sim_step_s,
)
from snake_control.campaign.results import TrialKey, protocol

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
