# camera: the simulated 720p webcam (paper Fig. 5), rendering its own copy of the world on sim time.
camera:
  ros__parameters:
    use_sim_time: true
    width: 1280                # px (scene.yaml camera)
    height: 720                # px
    rate_hz: 30.0              # frames per second of simulated time (the paper's 30 fps)
    occluder: none             # test hook: none | third | full (opaque plate over the board)
    frame_id: webcam_optical   # REP-104 optical frame
    diagnostics_period: 1.0    # sim s
    niceness: 10                   # nice value of the process: rendering yields the CPU to the control processes
