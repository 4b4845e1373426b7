"""Bringup: start the gait with the simulation or the bridge, run for a time, report the speed."""
