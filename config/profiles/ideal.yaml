# The plant equals the controllers' model: no friction, exact sensing.
name: ideal
plant:
  mass_scale: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
  joint_coulomb_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  joint_viscous_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
sensing:
  torque_noise_std: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  external_torque_bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  position_noise_std: 0.0
  seed: 0
