"""Bringup: start the gait with the simulation or the bridge, run for a time, report the speed.

main (the command line and the run), recorder (bringup's own node), report, plot and csv_file
(what a run leaves behind). The node processes it supervises are snake_control.stack's.
"""
