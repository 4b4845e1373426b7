# The camera tracking's setup (snake-track, the tracker node): docs/tracking.md.
# Every key is checked; an unknown one is refused. Lengths in m, the bed frame: x along the bed,
# y to its left, z up, its origin where you put it (here: the first bed marker's centre).
dictionary: DICT_4X4_50           # an OpenCV ArUco dictionary name
robot_markers: {head: 0, tail: 1} # marker ids on the robot (on its head and tail links)
robot_marker_size_m: 0.04         # printed side length of the robot's markers
robot_marker_height_m: 0.0        # marker centres above the sand (corrected with a calibration)
bed_markers:                      # id: [x_m, y_m], each marker's centre in the bed frame
  10: [0.0, 0.0]                  # at least four, not all on one line
  11: [1.2, 0.0]
  12: [1.2, 0.6]
  13: [0.0, 0.6]
bed_marker_size_m: 0.05           # printed side length of the bed's markers
camera: ""                        # optional calibration file (snake-track calibrate); empty: none
