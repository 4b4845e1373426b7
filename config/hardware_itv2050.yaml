# Hardware profile (default): Arduino Uno R3, six 2-position 3-way solenoid valves, three
# SMC ITV2050-312L electro-pneumatic regulators. Loaded by snake_control.hardware_profile; the
# bridge's `hardware_profile` parameter selects another file.
#
# The ITV2050 regulates 0.005-0.9 MPa from a 0-10 V signal (linear: 0 V = 0 MPa, 10 V = 0.9 MPa),
# supply up to 1.0 MPa, monitor output 1-5 V: it covers the paper's 0.40-0.65 MPa.
serial:
  port: /dev/ttyACM0        # the Uno's USB serial; /dev/serial/by-id/... is stabler
  baud: 115200
  command_rate_hz: 50       # steady command stream, the firmware's heartbeat (watchdog 250 ms)
valves:
  # Arduino pins in the contract's order: tail_left, tail_right, middle_left, middle_right,
  # head_left, head_right. Read-only documentation: the firmware fixes them at compile time
  # (config.h, PORTD, D2-D7); editing this changes nothing on the board (a test checks they agree).
  pins: [2, 3, 4, 5, 6, 7]
regulator:
  model: SMC ITV2050-312L
  pins: [9, 10, 11]         # PWM pins tail, middle, head: read-only, fixed by firmware config.h
  pressure_range_mpa: [0.005, 0.9]   # settable range; 0 (vent) is always allowed
  full_scale_mpa: 0.9       # pressure at the top of the signal range
  signal_range_v: [0.0, 10.0]        # command input
  monitor_range_v: [1.0, 5.0]        # monitor output (V) for 0..full_scale_mpa, read on A0-A2
  # Delivered pressure after a setpoint step: a first-order lag of this time constant
  # (seconds; the virtual Uno simulates it), within the pressure monitor's band
  # (max(10 %, 0.02 MPa)) of the new setpoint after settling_time_s. /diagnostics warns when
  # a reading stays off for settling_time_s + 1 s. Measure both on the robot (valve_check).
  time_constant_s: 0.15
  settling_time_s: 0.6
  supply_max_mpa: 1.0
monitor_input:
  # The Uno's ADC reads the monitor outputs with its AVCC reference: count = V x 1024 / this.
  adc_reference_v: 5.0
output_stage:
  # PWM 0-5 V, RC low-pass, LM358 non-inverting amplifier at gain 2 on the 24 V rail.
  full_scale_v: 10.0
limits:
  # The most any chamber may get; the bridge refuses more. The firmware clamps at its own
  # compile-time SNAKE_MAX_PRESSURE_KPA (650, Makefile) whatever this says; if its clamp is below
  # this limit (READY max_signal), the bridge sends only the safe state (PROTOCOL.md).
  max_pressure_mpa: 0.65
