# impedance_controller: Cartesian compliance law (Eq. 9-10), the paper's gains (Sec. 5).
impedance_controller:
  ros__parameters:
    use_sim_time: true
    input_synchronization: exact   # exact: lockstep (inputs stamped k) | latest: realtime (latest inputs)
    stiffness: [3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0]   # K_x: N/m, N m/rad
    damping: [30.0, 30.0, 30.0, 3.5, 3.5, 3.5]                 # D_x: N s/m, N m s/rad
