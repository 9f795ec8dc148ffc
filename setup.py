"""ament_python package peakforce_ros: planner service, reaction checker, fake arm, CLI tools."""

from glob import glob

from setuptools import find_packages, setup

package_name = "peakforce_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/urdf", glob("config/urdf/*.urdf")),
        ("share/" + package_name + "/config/scenarios", glob("config/scenarios/*.yaml")),
        ("share/" + package_name + "/config/joint_limits", glob("config/joint_limits/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    package_data={package_name: ["data/*"]},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="peakforce_ros developers",
    maintainer_email="peakforce@example.org",
    description="Plan robot-arm maneuvers that minimise the peak reaction force on the base.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "planner_node = peakforce_ros.ros.planner_node:main",
            "checker_node = peakforce_ros.ros.checker_node:main",
            "fake_arm = peakforce_ros.ros.fake_arm:main",
            "sim_arm = peakforce_ros.ros.sim_arm:main",
            "peakforce-plan = peakforce_ros.cli.plan:main",
            "peakforce-bench = peakforce_ros.bench.planner:main",
            "peakforce-compare = peakforce_ros.cli.compare:main",
            "peakforce-bench-pipeline = peakforce_ros.bench.pipeline:main",
            "peakforce-bench-service = peakforce_ros.bench.service:main",
            "peakforce-bench-physics = peakforce_ros.bench.physics:main",
            "peakforce-bench-random = peakforce_ros.bench.random_maneuvers:main",
            "peakforce-bench-idle = peakforce_ros.bench.idle:main",
            "peakforce-bench-retiming = peakforce_ros.bench.retiming:main",
            "peakforce-bench-minimum-time = peakforce_ros.bench.minimum_time:main",
        ],
    },
)
