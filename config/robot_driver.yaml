# robot_driver: the simulated LWR 4+ and its FRI-like controller box (docs/architecture.md, "Modes" and "Timing").
robot_driver:
  ros__parameters:
    profile: ideal                 # config/profiles/<name>.yaml: ideal | realistic
    synchronization: lockstep      # lockstep (reproducible) | realtime (wall clock, like FRI)
    control_rate: 500.0            # Hz; the paper's 500 Hz, 1000 Hz = FRI's maximum
    lockstep_inputs: [task_torque, nullspace_torque, operator_wrench]
    lockstep_timeout: 2.0          # wall s per cycle before an input counts as missed
    watchdog_cycles: 10            # missed cycles of a torque stream -> hold
    compensate_external_torque: true
    joint_limit_margin: 0.035      # rad
    manual_damping: [2.0, 2.0, 1.0, 1.0, 0.5, 0.2, 0.2]        # N m s/rad (hand-guiding feel; assumption)
    hold_stiffness: [600.0, 600.0, 300.0, 300.0, 150.0, 60.0, 60.0]
    hold_damping: [40.0, 40.0, 20.0, 20.0, 8.0, 3.0, 3.0]
    hold_brakes: true              # hold = the joint brakes (the LWR's safety stop); false = the joint impedance above
    # Initial configuration: tool pose + swivel angle (analytic IK), or initial_joint_positions (7 values).
    initial_joint_positions: [0.0]
    initial_tool_position: [-0.4502, 0.3633, 0.2081]  # 5 cm above the incision, along the Exp. 1 tool axis
    # The paper's X_Rd = (-2.95, 0.03, 0.36) rad turned about its own tool axis by -2.197 rad: the
    # same tool axis (the tool is axisymmetric; Eq. 5-6 leave the roll as it is), but joint A6 at
    # ~0 deg instead of 126 deg, which keeps psi = 0 +- 0.35 rad feasible along all three
    # Experiment 2 tasks (with the paper's roll the S task's feasible interval closes in on psi = 0).
    initial_tool_rpy: [3.0529, -0.1727, 2.5618]
    initial_swivel: 0.0
    initial_arm_configuration: [1, -1, 1]
    diagnostics_period: 0.1        # sim s
    max_sim_time: 0.0              # 0 = run until stopped
    use_sim_time: false            # the driver is the clock
