"""Start the planner, the reaction checker and the fake arm with their parameter files.

For a machine with a full ROS 2 Jazzy install (launch and launch_ros):
    ros2 launch peakforce_ros peakforce.launch.py
Parameter files: share/peakforce_ros/config/{planner,checker,fake_arm}.yaml. The checker and the
fake arm listen to the planner's topics; the remappings below name them explicitly.
"""

from launch import LaunchDescription
from launch.substitutions import PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    config = PathJoinSubstitution([FindPackageShare("peakforce_ros"), "config"])
    return LaunchDescription([
        Node(
            package="peakforce_ros",
            executable="planner_node",
            name="peakforce_planner",
            parameters=[PathJoinSubstitution([config, "planner.yaml"])],
            output="screen",
        ),
        Node(
            package="peakforce_ros",
            executable="checker_node",
            name="reaction_checker",
            parameters=[PathJoinSubstitution([config, "checker.yaml"])],
            remappings=[
                ("/peakforce_planner/trajectory", "/peakforce_planner/trajectory"),
                ("/peakforce_planner/base_wrench_profile", "/peakforce_planner/base_wrench_profile"),
            ],
            output="screen",
        ),
        Node(
            package="peakforce_ros",
            executable="fake_arm",
            name="fake_arm",
            parameters=[PathJoinSubstitution([config, "fake_arm.yaml"])],
            remappings=[("/peakforce_planner/trajectory", "/peakforce_planner/trajectory")],
            output="screen",
        ),
    ])
