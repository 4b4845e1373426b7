"""Is each regulator delivering what it is told? Setpoint against measured pressure. No ROS.

The bridge feeds every STATUS (the setpoints the firmware applies, the pressures the regulators'
monitor outputs read back) into a PressureMonitor. A regulator is *off* while its reading
differs from its setpoint by more than max(10 % of the setpoint, 0.02 MPa); one that stays off
for longer than the regulator's settling time plus 1 s is a fault: an empty air supply, a leak,
a regulator unplugged or miswired, or (setpoint 0, "vented") a reading that stays up while the
regulator should have let the air out. A change of setpoint gives the regulator its settling
time again (it is still on its way). The fault clears as soon as the reading is back in band.

Times are in seconds of any monotonic clock the caller chooses (the bridge: time.monotonic()).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from snake_msgs_py.contract import PA_PER_MPA
from snake_msgs_py.robot import REGULATOR_NAMES

#: A reading within this fraction of its setpoint, or within ABS_TOLERANCE_PA, is on target.
REL_TOLERANCE = 0.10
ABS_TOLERANCE_PA = 0.02 * PA_PER_MPA
#: Beyond the regulator's settling time, how long a reading may stay off before it is a fault.
GRACE_S = 1.0


def tolerance_pa(setpoint_pa: float) -> float:
    """How far a reading may be from `setpoint_pa` and still count as on target."""
    return max(REL_TOLERANCE * abs(setpoint_pa), ABS_TOLERANCE_PA)


@dataclass(frozen=True)
class PressureFault:
    """One regulator whose reading has stayed off its setpoint too long."""

    regulator: str
    setpoint_pa: float
    measured_pa: float
    off_for_s: float

    @property
    def vented(self) -> bool:
        return self.setpoint_pa == 0.0

    def describe(self) -> str:
        """One line naming the regulator, the setpoint and the reading, in MPa."""
        if self.measured_pa < -ABS_TOLERANCE_PA:  # below the monitor's range: no signal at all
            reading = f"reads {self.measured_pa / PA_PER_MPA:.3f} MPa"
            return (f"{self.regulator} {reading}, below its monitor's range, setpoint "
                    f"{self.setpoint_pa / PA_PER_MPA:.3f} MPa, for {self.off_for_s:.1f} s: "
                    "no monitor signal (regulator unplugged or unpowered?)")
        # a hair below 0 is the ADC's step at the monitor's 1 V: show it as the 0 it is
        reading = f"reads {max(0.0, self.measured_pa) / PA_PER_MPA:.3f} MPa"
        if self.vented:
            return (f"{self.regulator} {reading} while vented (setpoint 0) for "
                    f"{self.off_for_s:.1f} s: stuck regulator or blocked exhaust?")
        return (f"{self.regulator} {reading}, setpoint {self.setpoint_pa / PA_PER_MPA:.3f} MPa, "
                f"for {self.off_for_s:.1f} s: supply lost, leak or regulator unplugged?")


@dataclass
class _Track:
    setpoint_pa: float | None = None
    setpoint_since: float = 0.0
    off_since: float | None = None


class PressureMonitor:
    """Tracks each regulator's setpoint and reading; `update` returns the current faults."""

    def __init__(self, settling_time_s: float, names: Sequence[str] = REGULATOR_NAMES,
                 grace_s: float = GRACE_S) -> None:
        if not settling_time_s >= 0.0:
            raise ValueError(f"settling_time_s = {settling_time_s!r}; allowed: >= 0 s")
        self.names = tuple(names)
        #: A reading off its setpoint for longer than this is a fault.
        self.allowed_s = settling_time_s + grace_s
        self._tracks = [_Track() for _ in self.names]
        self.faults: tuple[PressureFault, ...] = ()

    def update(self, t: float, setpoints_pa: Sequence[float],
               measured_pa: Sequence[float]) -> tuple[PressureFault, ...]:
        """Take one status at time `t`; the faults now (also kept in `self.faults`)."""
        if len(setpoints_pa) != len(self.names) or len(measured_pa) != len(self.names):
            raise ValueError(f"{len(setpoints_pa)} setpoints and {len(measured_pa)} readings; "
                             f"exactly {len(self.names)} of each")
        faults = []
        for name, track, sp, meas in zip(self.names, self._tracks, setpoints_pa, measured_pa,
                                         strict=True):
            if track.setpoint_pa != sp:
                track.setpoint_pa, track.setpoint_since = sp, t
            if abs(meas - sp) <= tolerance_pa(sp):
                track.off_since = None
                continue
            if track.off_since is None:
                track.off_since = t
            # off since it went off, or since the setpoint last moved, whichever is later
            off_for = t - max(track.off_since, track.setpoint_since)
            if off_for > self.allowed_s:
                faults.append(PressureFault(name, float(sp), float(meas), off_for))
        self.faults = tuple(faults)
        return self.faults

    def summary(self) -> str:
        """The faults in one line ("" when there is none)."""
        return "; ".join(f.describe() for f in self.faults)
