"""A one-joint test robot: a 2 kg carriage on a prismatic joint along the base x axis."""

from peakforce_ros.robot import RobotModel

SLIDER_MASS = 2.0
SLIDER_URDF = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <joint name="slide" type="prismatic">
    <parent link="base"/><child link="carriage"/>
    <axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="100" velocity="{velocity}"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0 0 0"/><mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
</robot>
"""


def slider(velocity=5.0) -> RobotModel:
    """The slider with a velocity limit of ``velocity`` m/s (position limits +-10 m)."""
    return RobotModel.from_urdf_string(SLIDER_URDF.format(velocity=velocity), name="slider")
