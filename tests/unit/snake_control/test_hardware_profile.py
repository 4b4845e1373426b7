"""Hardware profiles (config/hardware_*.yaml): loading, validation errors, the Pa -> signal map."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from snake_control.hardware import profile as hp
from snake_control.hardware.protocol import SIGNAL_FULL_SCALE, duty_of_signal

CONFIG = Path(__file__).resolve().parents[3] / "config"


def test_default_is_itv2050_and_reaches_the_papers_pressures() -> None:
    prof = hp.load()
    assert prof.regulator_model == "SMC ITV2050-312L"
    assert prof.check_setpoints([400e3, 550e3, 650e3]) == (400e3, 550e3, 650e3)
    assert prof.baud == 115200
    assert prof.valve_pins == (2, 3, 4, 5, 6, 7)


def test_itv2010_refuses_the_papers_pressures_with_a_clear_error() -> None:
    prof = hp.load(CONFIG / "hardware_itv2010.yaml")
    with pytest.raises(hp.SetpointOutOfRangeError) as err:
        prof.check_setpoints([0.0, 400e3, 0.0])
    text = str(err.value)
    assert "middle_regulator = 400000 Pa" in text
    assert "ITV2010-312L" in text and "5000 to 100000 Pa" in text
    assert prof.check_setpoints([5e3, 0.0, 100e3]) == (5e3, 0.0, 100e3)


@pytest.mark.parametrize("bad", [1000.0, 650001.0, -1.0, float("nan"), float("inf")])
def test_out_of_range_setpoints_are_refused(bad: float) -> None:
    with pytest.raises(hp.SetpointOutOfRangeError, match="allowed 0 \\(vent\\) or 5000 to 650000"):
        hp.load().check_setpoints([0.0, bad, 0.0])


def test_zero_is_always_allowed() -> None:
    for name in ("hardware_itv2050.yaml", "hardware_itv2010.yaml"):
        assert hp.load(CONFIG / name).check_setpoints([0.0] * 3) == (0.0, 0.0, 0.0)


def test_signal_mapping_is_linear_over_0_to_10_v() -> None:
    prof = hp.load()
    assert prof.to_signal(0.0) == 0
    assert prof.signal_v(450e3) == pytest.approx(5.0)
    assert prof.to_signal(450e3) == round(SIGNAL_FULL_SCALE / 2)
    for p in (5e3, 123e3, 400e3, 650e3):
        assert prof.from_signal(prof.to_signal(p)) == pytest.approx(p, abs=900e3 / 65535)
    assert duty_of_signal(SIGNAL_FULL_SCALE) == 255
    assert duty_of_signal(prof.to_signal(400e3)) == 113
    assert duty_of_signal(128) == 0 and duty_of_signal(129) == 1  # rounds to nearest


def test_the_profile_maximum_rounds_as_the_firmware_clamp() -> None:
    """config.h rounds MAX_SIGNAL to nearest, as to_signal does: 650 of 900 kPa is 47331, so a
    command at the profile's limit does not trip the firmware's CLAMPED flag."""
    prof = hp.load()
    assert prof.max_signal == prof.to_signal(650e3) == (650 * 65535 + 450) // 900 == 47331
    itv2010 = hp.load(CONFIG / "hardware_itv2010.yaml")
    assert itv2010.max_signal == (100 * 65535 + 50) // 100


def _profile_dict() -> dict[str, Any]:
    data = yaml.safe_load((CONFIG / "hardware_itv2050.yaml").read_text())
    assert isinstance(data, dict)
    return data


@pytest.mark.parametrize(("section", "key", "value", "message"), [
    ("valves", "pins", [2, 3, 4, 5, 6], "valves.pins = [2, 3, 4, 5, 6]; allowed: 6 distinct"),
    ("valves", "pins", [0, 3, 4, 5, 6, 7], "D0/D1 are the serial port"),
    ("regulator", "pins", [9, 10, 12], "PWM pins"),
    ("regulator", "pins", [9, 10, 2], "not used by valves.pins"),
    ("regulator", "pressure_range_mpa", [0.9, 0.005], "[low, high]"),
    ("regulator", "full_scale_mpa", 0.5,
     "regulator.full_scale_mpa = 0.5; allowed: a number >= 0.9"),
    ("serial", "baud", 12345, "serial.baud = 12345; allowed: one of"),
    ("serial", "port", "", "serial.port = ''"),
    ("output_stage", "full_scale_v", 5.0, "output_stage.full_scale_v = 5.0"),
    ("regulator", "time_constant_s", 0, "regulator.time_constant_s = 0; allowed: a number > 0"),
    ("regulator", "time_constant_s", 11.0, "allowed: a number > 0 and <= 10"),
    ("regulator", "time_constant_s", True, "regulator.time_constant_s = True"),
    ("regulator", "settling_time_s", 0.1,
     "regulator.settling_time_s = 0.1; allowed: a number >= 0.15 and <= 60"),
    ("regulator", "monitor_range_v", [5.0, 6.0], "a low end below monitor_input.adc_reference_v"),
    ("monitor_input", "adc_reference_v", 12.0,
     "monitor_input.adc_reference_v = 12.0; allowed: a number > 0 and <= 5.5"),
])
def test_invalid_profiles_name_key_value_and_range(tmp_path: Path, section: str, key: str,
                                                   value: Any, message: str) -> None:
    data = copy.deepcopy(_profile_dict())
    data[section][key] = value
    file = tmp_path / "bad.yaml"
    file.write_text(yaml.safe_dump(data))
    with pytest.raises(hp.ProfileError) as err:
        hp.load(file)
    assert message in str(err.value)
    assert str(file) in str(err.value)


def test_monitor_counts_map_to_pascals_over_1_to_5_v() -> None:
    """1 V reads 0 Pa, 5 V full scale; one ADC count (5 V / 1024) is 1.1 kPa of an ITV2050."""
    prof = hp.load()
    assert prof.monitor_pa(prof.monitor_count(0.0)) == pytest.approx(0.0, abs=1100)
    assert prof.monitor_count(0.0) == 204  # floor(1 V * 1024 / 5 V)
    assert prof.monitor_count(900e3) == 1023  # 5 V is the top of the ADC's range
    assert prof.monitor_resolution_pa == pytest.approx(0.9e6 / (4.0 / (5.0 / 1024)))
    for p in (0.0, 5e3, 123e3, 400e3, 650e3, 899e3):
        count = prof.monitor_count(p)
        # monitor_pa gives the bottom of the count's step: p lies within one step above it.
        assert 0.0 <= p - prof.monitor_pa(count) < prof.monitor_resolution_pa
    assert prof.monitor_pa(0) < 0, "no monitor signal must not read as a plausible pressure"
    itv2010 = hp.load(CONFIG / "hardware_itv2010.yaml")
    assert itv2010.monitor_resolution_pa == pytest.approx(0.1e6 / 4.0 * 5.0 / 1024)


def test_regulator_timing_is_loaded_from_the_file(tmp_path: Path) -> None:
    for name in ("hardware_itv2050.yaml", "hardware_itv2010.yaml"):
        prof = hp.load(CONFIG / name)
        assert (prof.time_constant_s, prof.settling_time_s) == (0.15, 0.6)
        assert prof.adc_reference_v == 5.0
    data = _profile_dict()
    data["regulator"]["time_constant_s"] = 0.3
    data["regulator"]["settling_time_s"] = 1.2
    file = tmp_path / "slow.yaml"
    file.write_text(yaml.safe_dump(data))
    slow = hp.load(file)
    assert (slow.time_constant_s, slow.settling_time_s) == (0.3, 1.2)


def test_missing_key_and_missing_file(tmp_path: Path) -> None:
    data = _profile_dict()
    del data["regulator"]["model"]
    file = tmp_path / "p.yaml"
    file.write_text(yaml.safe_dump(data))
    with pytest.raises(hp.ProfileError, match=r"missing key regulator\.model"):
        hp.load(file)
    with pytest.raises(hp.ProfileError, match="cannot read"):
        hp.load(tmp_path / "nope.yaml")


def test_profiles_match_the_firmware_pins() -> None:
    """config.h is the firmware's truth; the shipped profiles must agree with it."""
    header = (CONFIG.parent / "firmware" / "snake_firmware" / "config.h").read_text()
    assert "REGULATOR_PINS[3] = {9, 10, 11}" in header
    assert "#define VALVE_FIRST_BIT 2" in header
    for name in ("hardware_itv2050.yaml", "hardware_itv2010.yaml"):
        prof = hp.load(CONFIG / name)
        assert prof.regulator_pins == (9, 10, 11)
        assert prof.valve_pins == tuple(range(2, 8))


def _makefile_kpa(regulator: str) -> dict[str, float]:
    """FULL_SCALE_KPA and MAX_PRESSURE_KPA of one REGULATOR branch of firmware/Makefile."""
    text = (CONFIG.parent / "firmware" / "Makefile").read_text()
    branch = re.search(rf"ifeq \(\$\(REGULATOR\),{regulator}\)\n(.*?)\n(?:else|endif)", text,
                       re.S)
    assert branch is not None, f"no REGULATOR={regulator} branch in the Makefile"
    values = dict(re.findall(r"^\s*(\w+_KPA) \?= (\d+)\s*$", branch.group(1), re.M))
    assert set(values) == {"FULL_SCALE_KPA", "MAX_PRESSURE_KPA"}, values
    return {k: float(v) for k, v in values.items()}


@pytest.mark.parametrize(("regulator", "profile"), [("itv2050", "hardware_itv2050.yaml"),
                                                    ("itv2010", "hardware_itv2010.yaml")])
def test_profiles_match_the_firmware_limits(regulator: str, profile: str) -> None:
    """The firmware build for a regulator clamps at the profile's limit, on its full scale."""
    kpa = _makefile_kpa(regulator)
    prof = hp.load(CONFIG / profile)
    assert kpa["FULL_SCALE_KPA"] * 1e3 == pytest.approx(prof.full_scale_pa)
    assert kpa["MAX_PRESSURE_KPA"] * 1e3 == pytest.approx(prof.limit_max_pa)
