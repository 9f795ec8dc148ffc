"""Start one robot description and the planner, the reaction checker and the fake arm that share it.

For a machine with a full ROS 2 Jazzy install (launch, launch_ros, robot_state_publisher):
    ros2 launch peakforce_ros peakforce.launch.py [urdf:=/path/to/robot.urdf]
robot_state_publisher publishes the URDF (default: the paper's two-link arm) on /robot_description
(transient local); the three nodes take their robot from there (robot_description_from_topic).
Parameter files: share/peakforce_ros/config/{planner,checker,fake_arm}.yaml. The checker and the
fake arm subscribe the topics under their default names (the planner executes on, and the fake arm
listens to, the topic of the parameter controller_topic), so nothing is remapped.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import Command, LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    config = PathJoinSubstitution([FindPackageShare("peakforce_ros"), "config"])
    return LaunchDescription([
        DeclareLaunchArgument(
            "urdf", default_value=PathJoinSubstitution([config, "urdf", "two_link.urdf"]),
            description="URDF file of the robot, published on /robot_description",
        ),
        Node(
            package="robot_state_publisher",
            executable="robot_state_publisher",
            name="robot_state_publisher",
            parameters=[{"robot_description": ParameterValue(Command(["cat ", LaunchConfiguration("urdf")]), value_type=str)}],
            output="screen",
        ),
        Node(
            package="peakforce_ros",
            executable="planner_node",
            name="peakforce_planner",
            parameters=[PathJoinSubstitution([config, "planner.yaml"]), {"robot_description_from_topic": True}],
            output="screen",
        ),
        Node(
            package="peakforce_ros",
            executable="checker_node",
            name="reaction_checker",
            parameters=[PathJoinSubstitution([config, "checker.yaml"]), {"robot_description_from_topic": True}],
            output="screen",
        ),
        Node(
            package="peakforce_ros",
            executable="fake_arm",
            name="fake_arm",
            parameters=[PathJoinSubstitution([config, "fake_arm.yaml"]), {"robot_description_from_topic": True}],
            output="screen",
        ),
    ])
