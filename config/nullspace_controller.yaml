# nullspace_controller: swivel-angle null-space compliance (Eq. 11-14), the paper's gains (Sec. 5).
nullspace_controller:
  ros__parameters:
    use_sim_time: true
    input_synchronization: exact   # exact: lockstep (inputs stamped k) | latest: realtime (latest inputs)
    swivel_min: -0.6            # psi_min_f (rad)
    swivel_max: 0.6             # psi_max_f (rad)
    k_psi: 150.0                # N/rad
    d_psi: 5.0                  # N s/rad
    # Extension (not in the paper, whose Eq. 14 is 0 between the limits): the simulated arm has
    # no KUKA-internal damping and little friction, so an undamped null space keeps swinging.
    d_psi_free: 50.0            # N s/rad
    compliance_enabled: true
    use_feasible_range: true
    # rad kept between the working and the feasible limits; larger than the expected overshoot
    # beyond a working limit (a 20 N push against k_psi = 150 N/rad: ~0.13 rad), so that a push
    # past psi_max_f does not reach a joint limit where the feasible range is narrow.
    feasible_margin: 0.25
    # sim s between computations of the feasible swivel range (0 = every cycle): it moves with the
    # wrist pose, slowly, and costs as much as the rest of the cycle (bounded by a test).
    feasible_period: 0.02
