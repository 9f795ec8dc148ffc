<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>peakforce_ros</name>
  <version>0.1.0</version>
  <description>Plans robot-arm maneuvers that minimise the peak reaction force on the robot's base while avoiding obstacle boxes: a PlanManeuver service, a reaction-force checker and a fake arm.</description>
  <maintainer email="peakforce@example.org">peakforce_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- rosdep keys. ROS packages by name; system Python packages by their python3-* keys (rosdistro's
       rosdep/python.yaml); packages with no system package by pip keys: python3-mujoco-pip and
       python3-toppra-pip are rosdistro's, the others are defined in rosdep/peakforce_ros.yaml of this
       repository (add it to rosdep's sources, see README). test/test_package_manifest.py keeps this list
       and the imports of peakforce_ros/ and launch/ in step. -->
  <depend>rclpy</depend>
  <depend>peakforce_interfaces</depend>
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>rcl_interfaces</depend>
  <depend>ament_index_python</depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>coal</exec_depend>
  <exec_depend>python3-example-robot-data-pip</exec_depend>
  <exec_depend>python3-clarabel-pip</exec_depend>
  <exec_depend>python3-highspy-pip</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-ompl-pip</exec_depend>
  <exec_depend>python3-ruckig-pip</exec_depend>
  <exec_depend>python3-toppra-pip</exec_depend>
  <!-- launch/peakforce.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
