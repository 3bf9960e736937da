# operator: the simulated medical operator and experiment sequencer.
operator:
  ros__parameters:
    use_sim_time: true
    experiment: experiment2_short    # config/experiments/<name>.yaml
    service_timeout: 10.0            # wall s
