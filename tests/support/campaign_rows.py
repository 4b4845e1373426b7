"""Hand-made rows of a campaign's trials.csv, for the campaign's ROS-free tests."""

from snake_control.campaign.results import TrialKey, TrialRow


def trial_row(direction: str, pressure_mpa: float, trial: int, speed: float | None) -> TrialRow:
    """A 12 s trial: complete with `speed` (m/s, from odom, 8 x speed m travelled), or with no
    speed (`speed` None, as an incomplete trial leaves it)."""
    return TrialRow(TrialKey(direction, pressure_mpa, trial), 12.0, speed,
                    None if speed is None else speed * 8, "odom" if speed is not None else "",
                    f"bags/{direction}_{pressure_mpa:g}_{trial}")
