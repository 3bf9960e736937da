# A 16 s variant of Experiment 1 for tests and --short runs.
name: experiment1_short
description: fixed tool pose, one push each way, compliance off at 8 s
task_source: operator
hand_damping: 40.0
path_delay: 0.2
intervals:
  - {label: "compliance on (t < 8 s)", from: 0.0, to: 8.0}
  - {label: "compliance off (t > 8 s)", from: 8.0, to: 16.0}
timeline:
  - {at: 0.0, action: set_parameter, node: nullspace_controller, name: swivel_min, value: -0.35}
  - {at: 0.0, action: set_parameter, node: nullspace_controller, name: swivel_max, value: 0.35}
  - {at: 0.0, action: target, position: [-0.46, 0.38, 0.11]}
  - {at: 2.0, action: push, direction: +psi, force: 20.0, duration: 5.0, ramp: 0.5}
  - {at: 8.0, action: set_parameter, node: nullspace_controller, name: compliance_enabled, value: false}
  - {at: 9.0, action: push, direction: +psi, force: 15.0, duration: 3.0, ramp: 0.5}
  - {at: 16.0, action: end}
