# rosdep keys of peakforce_ros's Python dependencies that neither rosdistro's rosdep/python.yaml
# nor a system package provides; they install from PyPI (pip), at the versions of requirements.txt.
# Use: echo "yaml file://$PWD/rosdep/peakforce_ros.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-peakforce_ros.list
#      rosdep update && rosdep install --from-paths . --ignore-src -y
python3-clarabel-pip:
  debian:
    pip:
      packages: [clarabel]
  ubuntu:
    pip:
      packages: [clarabel]
python3-example-robot-data-pip:
  debian:
    pip:
      packages: [example-robot-data, example-robot-data-loaders]
  ubuntu:
    pip:
      packages: [example-robot-data, example-robot-data-loaders]
python3-highspy-pip:
  debian:
    pip:
      packages: [highspy]
  ubuntu:
    pip:
      packages: [highspy]
python3-ompl-pip:
  debian:
    pip:
      packages: [ompl]
  ubuntu:
    pip:
      packages: [ompl]
python3-ruckig-pip:
  debian:
    pip:
      packages: [ruckig]
  ubuntu:
    pip:
      packages: [ruckig]
