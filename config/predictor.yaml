# predictor_node parameters (docs/interfaces.md, "Node parameters"); used by launch/demo.launch.py.
predictor_node:
  ros__parameters:
    model: synthetic_effect_head  # a path, or the name of a shipped model (models/, installed: share/)
    input: pointcloud2        # pointcloud2, markerarray, posearray
    robot_odom_topic: ""      # nav_msgs/Odometry of the robot; empty for none
    frame_id: map
    effects: true             # estimate every neighbour's causal effect
    effect_estimator: model   # model (its effect head if it has one), removal (the paper's), head
    threads: 1                # torch intra-op threads of the forecast worker and of the effects process
    max_gap: 1.0              # s, longest gap interpolated inside a track
    forget_after: 2.0         # s, a track unseen this long starts afresh
    max_agents: 100           # a larger frame keeps the agents nearest the robot (or the frame's median)
    max_effect_agents: 40     # the effects pass runs on at most this many agents, nearest the same centre
    max_coordinate: 10000.0   # m, a frame with |x| or |y| beyond this is rejected
