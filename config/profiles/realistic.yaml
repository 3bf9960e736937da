# A plant that differs from the controllers' model, and imperfect sensing.
# Every number is an assumption (no identified LWR 4+ data were available); the orders of
# magnitude follow published LWR experience: link masses of the CAD-free box model off by
# a few percent, residual joint friction under KUKA's torque control below ~1 N m, joint
# torque sensors with ~0.1 N m noise and ~0.1-0.3 N m offset.
name: realistic
plant:
  # Plant link masses (and inertias) relative to the URDF used by the controllers and the
  # driver's compensation (C_hat, g_hat): assumption, +-4 %.
  mass_scale: [1.03, 0.97, 1.04, 0.96, 1.03, 0.98, 1.02]
  # MuJoCo frictionloss (N m): assumption.
  joint_coulomb_friction: [0.4, 0.4, 0.25, 0.25, 0.15, 0.08, 0.08]
  # MuJoCo joint damping (N m s/rad): assumption.
  joint_viscous_friction: [0.3, 0.3, 0.2, 0.2, 0.1, 0.05, 0.05]
sensing:
  # White noise on the measured joint torques and the external-torque estimate (N m): assumption.
  torque_noise_std: [0.1, 0.1, 0.08, 0.08, 0.05, 0.03, 0.03]
  # Constant offset of the external-torque estimate (N m): assumption.
  external_torque_bias: [0.15, -0.2, 0.1, 0.12, -0.06, 0.04, -0.03]
  # Encoder noise (rad): assumption, the LWR's resolution is far finer.
  position_noise_std: 1.0e-6
  seed: 7
