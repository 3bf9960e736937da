# Realtime operation (docs/architecture.md, "Timing"): given after a node's own file, e.g.
#   scripts/robot_driver.sh --ros-args --params-file config/realtime.yaml
# it switches every node of the control graph at once. The driver steps on the wall clock like
# FRI; the controllers, the trajectory generator and the operator work on the newest state
# (stale ones are skipped, not queued) and nothing waits for anyone. Nodes ignore the keys they
# do not declare.
/**:
  ros__parameters:
    synchronization: realtime       # robot_driver (default lockstep)
    input_synchronization: latest   # trajectory_generator, impedance_controller, nullspace_controller, operator
    # SCHED_FIFO for the driver, the trajectory generator and both controllers (every thread of their
    # process), as ros2_control's loop; where the OS refuses it, one warning line and the normal scheduler.
    realtime_priority: 50
