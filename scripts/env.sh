# Environment for running peakforce_ros from this checkout (bash): source scripts/env.sh
# Puts .venv first on PATH, sources the colcon install space and keeps DDS on loopback.
# ROS_DOMAIN_ID is kept if already set, otherwise one is derived from the shell's PID.
_pf_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$_pf_root/install/setup.bash" ]; then
  echo "peakforce_ros: $_pf_root/install/setup.bash is missing; run 'make setup' first" >&2
  return 1 2>/dev/null || exit 1
fi
export VIRTUAL_ENV="$_pf_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# shellcheck disable=SC1091
source "$_pf_root/install/setup.bash"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 100 ))}"
unset _pf_root
