# calibrator: touches board points with the tool tip (manual mode) and writes the calibration.
# Run with the driver's lockstep_inputs including operator_wrench (it answers every cycle).
calibrator:
  ros__parameters:
    use_sim_time: true
    output: calibration.yaml       # relative to the working directory; the run folder in practice
    touch_points: [0.0]            # board-frame x y z triples (m); [0.0] = the 4 outer board corners
    board_dictionary: DICT_4X4_50
    board_markers: [5, 7]
    marker_length: 0.03            # m
    marker_separation: 0.006       # m
    detection_frames: 5            # averaged detections of the board (camera view)
    detection_consistency: 0.001   # m
    detection_timeout: 5.0         # sim s
    max_reprojection_error: 1.0    # px RMS
    min_markers: 6
    approach_height: 0.03          # m above each point before descending onto it
    tolerance: 0.0001              # m: tip on the point
    speed_tolerance: 0.0005        # m/s: tip at rest
    settle_time: 0.2               # sim s
    record_time: 0.1               # sim s of forward kinematics averaged per point
    point_timeout: 20.0            # sim s per point
    hand_max_force: 10.0           # N
    max_residual: 0.001            # m: larger registration residuals fail the calibration
    timeout: 300.0                 # wall s
