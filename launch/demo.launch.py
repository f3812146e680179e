"""The demo on a full ROS 2 install: simulator, predictor and RViz, DDS kept on loopback.

    ros2 launch causal_predict_ros demo.launch.py [rviz:=false] [scenario:=density]

Without ROS's launch tools the same runs as `causal-predict demo` (which also scores the run).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    share = FindPackageShare("causal_predict_ros")
    config = lambda name: PathJoinSubstitution([share, "config", name])  # noqa: E731
    return LaunchDescription([
        DeclareLaunchArgument("rviz", default_value="true", description="start RViz with config/crowd.rviz"),
        DeclareLaunchArgument("scenario", default_value="open_area",
                              description="open_area, density or narrow_street"),
        SetEnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE", config("fastdds_loopback.xml")),
        SetEnvironmentVariable("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"),
        Node(package="causal_predict_ros", executable="simulator_node", name="simulator_node", output="screen",
             parameters=[config("simulator.yaml"), {"scenario": LaunchConfiguration("scenario")}]),
        Node(package="causal_predict_ros", executable="predictor_node", name="predictor_node", output="screen",
             parameters=[config("predictor.yaml")]),
        Node(package="rviz2", executable="rviz2", arguments=["-d", config("crowd.rviz")],
             condition=IfCondition(LaunchConfiguration("rviz"))),
    ])
