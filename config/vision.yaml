# vision: ArUco board -> task path in the base frame, visual feedback (paper Sec. 4.2, Fig. 7).
vision:
  ros__parameters:
    use_sim_time: true
    calibration: ""                # calibration YAML written by the calibrator ("" = none: no path)
    tasks_file: tasks.yaml         # task shapes, sizes and centre in the board frame
    task: ""                       # set at run time (the operator): semicircle | s | triangle | ""
    repetitions: 1
    task_start: 0.0                # sim s: the path's header stamp (where the trajectory generator starts it)
    # The physical board (not its pose): cv2.aruco.GridBoard
    board_dictionary: DICT_4X4_50
    board_markers: [5, 7]
    marker_length: 0.03            # m
    marker_separation: 0.006       # m
    # Gate and stability
    max_reprojection_error: 1.0    # px RMS (measured 0.22-0.31 px with the whole board visible)
    min_markers: 6
    stable_count: 5                # consecutive consistent estimates (1/6 s of sim time at 30 Hz)
    consistency_distance: 0.001    # m
    consistency_angle: 0.0035      # rad (0.2 deg)
    move_distance: 0.002           # m: republish the path when the board moved further
    move_angle: 0.0087             # rad (0.5 deg)
    # Visual feedback
    publish_feedback: true
    trail_period: 0.01             # sim s between trail points
    trail_length: 3000
    niceness: 10                   # nice value of the process: detection yields the CPU to the control processes
