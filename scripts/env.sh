# Environment for running peakforce_ros from this checkout (bash): source scripts/env.sh
# Puts .venv first on PATH, sources the colcon install space and keeps DDS on loopback.
# ROS_DOMAIN_ID is kept if already set; otherwise this shell reserves a free one in 1..100 (inside the
# 0..101 that ROS 2 documents as safe on Linux) with an exclusive lock on
# ${TMPDIR:-/tmp}/peakforce_ros_domains/<id>.lock, the lock files that the tests, the fuzz script and the
# benchmarks take (peakforce_ros.ros.node_processes.reserve_domain_id). The lock is held on a file
# descriptor of this shell (PEAKFORCE_DOMAIN_LOCK_FD) until it exits, so two shells never share an id.
# An id that was set is locked the same way (a warning if another shell or test run holds it), so that a
# test run started meanwhile never picks the domain this shell's nodes use.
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
_pf_locks="${TMPDIR:-/tmp}/peakforce_ros_domains"
if [[ "${ROS_DOMAIN_ID:-}" =~ ^[0-9]+$ ]] && [ -z "${PEAKFORCE_DOMAIN_LOCK_FD:-}" ]; then
  mkdir -p "$_pf_locks"
  exec {_pf_fd}>>"$_pf_locks/$ROS_DOMAIN_ID.lock"
  if flock -n "$_pf_fd"; then
    export PEAKFORCE_DOMAIN_LOCK_FD="$_pf_fd"
  else
    exec {_pf_fd}>&-
    echo "peakforce_ros: ROS_DOMAIN_ID $ROS_DOMAIN_ID is reserved by another shell, test run or benchmark" \
      "(lock $_pf_locks/$ROS_DOMAIN_ID.lock): their nodes and yours would share one DDS domain" >&2
  fi
  unset _pf_fd
fi
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  mkdir -p "$_pf_locks"
  for _pf_i in $(seq 0 99); do
    _pf_id=$(( ($$ + 37 * _pf_i) % 100 + 1 ))  # 37 is prime to 100: every id once, in a per-shell order
    exec {_pf_fd}>>"$_pf_locks/$_pf_id.lock"
    if flock -n "$_pf_fd"; then
      export ROS_DOMAIN_ID="$_pf_id" PEAKFORCE_DOMAIN_LOCK_FD="$_pf_fd"
      break
    fi
    exec {_pf_fd}>&-
  done
  if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    echo "peakforce_ros: no free ROS_DOMAIN_ID in 1..100 (locks under $_pf_locks); set ROS_DOMAIN_ID yourself" >&2
  fi
  unset _pf_i _pf_id _pf_fd
fi
unset _pf_locks
unset _pf_root
