# Hardware profile for the SMC ITV2010-312L, the model the paper names. In SMC's code the digit
# after "ITV20" is the pressure range: "1" is 0.005-0.1 MPa with at most 0.2 MPa supply, so this
# regulator cannot give the paper's 0.40-0.65 MPa; with this profile the bridge refuses any
# setpoint above 0.1 MPa. Build the matching firmware with `make -C firmware REGULATOR=itv2010`.
serial:
  port: /dev/ttyACM0
  baud: 115200
  command_rate_hz: 50
valves:
  pins: [2, 3, 4, 5, 6, 7]  # read-only: fixed by the firmware (config.h)
regulator:
  model: SMC ITV2010-312L
  pins: [9, 10, 11]         # read-only: fixed by the firmware (config.h)
  pressure_range_mpa: [0.005, 0.1]
  full_scale_mpa: 0.1
  signal_range_v: [0.0, 10.0]
  monitor_range_v: [1.0, 5.0]        # monitor output (V) for 0..full_scale_mpa, read on A0-A2
  time_constant_s: 0.15              # first-order lag of the delivered pressure
  settling_time_s: 0.6               # into the pressure monitor's band after a step
  supply_max_mpa: 0.2
monitor_input:
  # The Uno's ADC reads the monitor outputs with its AVCC reference: count = V x 1024 / this.
  adc_reference_v: 5.0
output_stage:
  full_scale_v: 10.0
limits:
  max_pressure_mpa: 0.1     # = the REGULATOR=itv2010 build's MAX_PRESSURE_KPA (Makefile)
