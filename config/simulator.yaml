# simulator_node parameters (docs/interfaces.md, "Node parameters"); used by launch/demo.launch.py.
simulator_node:
  ros__parameters:
    scenario: open_area       # open_area, density, narrow_street
    seed: 0
    rate_hz: 10.0             # track rate, Hz of simulated time
    publish_clock: false      # true: drive /clock (run the rest with use_sim_time)
    real_time_factor: 1.0     # with publish_clock: simulated seconds per wall second
    ground_truth: true        # counterfactual effects on /crowd/causal_effects_gt every 0.4 s
    frame_id: map
    warmup: 30.0              # s simulated before the first tracks (past the layout's start-up transient)
