"""scripts/env.sh: each shell that sources it reserves its own ROS_DOMAIN_ID in 1..100 (ROS 2's safe 0..101),
with the lock files of ``reserve_domain_id``, and keeps it for the shell's life."""

import os
import pathlib
import subprocess

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
# Source env.sh, report the id, then hold it (and its lock) until stdin closes.
SHELL = 'unset ROS_DOMAIN_ID; source scripts/env.sh >&2 || exit 9; echo "$ROS_DOMAIN_ID $ROS_AUTOMATIC_DISCOVERY_RANGE"; read -r _'


def start_shell():
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    return subprocess.Popen(["bash", "-c", SHELL], cwd=REPO_ROOT, env=env, text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_concurrent_shells_get_different_reserved_ids_in_range():
    shells = [start_shell() for _ in range(3)]  # all sourcing at once, all alive together
    try:
        reports = [shell.stdout.readline().split() for shell in shells]
    finally:
        for shell in shells:
            shell.stdin.close()
            shell.wait(10)
    assert all(len(report) == 2 for report in reports), [shell.stderr.read() for shell in shells]
    ids = [int(report[0]) for report in reports]
    assert all(1 <= domain_id <= 100 for domain_id in ids), ids
    assert all(report[1] == "LOCALHOST" for report in reports)
    assert len(set(ids)) == len(ids), ids
    # this test run's own id (conftest, reserve_domain_id) is held too: no shell took it
    assert int(os.environ["ROS_DOMAIN_ID"]) not in ids, (os.environ["ROS_DOMAIN_ID"], ids)


def test_an_id_that_is_set_is_kept():
    env = dict(os.environ, ROS_DOMAIN_ID="42")
    out = subprocess.run(["bash", "-c", 'source scripts/env.sh && echo "$ROS_DOMAIN_ID"'], cwd=REPO_ROOT, env=env,
                         capture_output=True, text=True, timeout=30)
    assert out.stdout.split() == ["42"], out.stderr


def _lock_is_free(domain_id) -> bool:
    """True if ``domain_id``'s lock file (reserve_domain_id's) can be taken now (it is released at once)."""
    import fcntl

    from peakforce_ros.ros.node_processes import DOMAIN_LOCK_DIR

    DOMAIN_LOCK_DIR.mkdir(exist_ok=True)
    with open(DOMAIN_LOCK_DIR / f"{domain_id}.lock", "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False
        fcntl.flock(handle, fcntl.LOCK_UN)
        return True


def test_an_id_that_is_set_is_reserved_while_the_shell_lives():
    """A shell whose ROS_DOMAIN_ID was set (by hand) holds that id's lock, so a test run or benchmark
    started meanwhile (reserve_domain_id) never joins the domain of that shell's nodes."""
    domain_id = next(i for i in range(100, 0, -1) if _lock_is_free(i))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    env.pop("PEAKFORCE_DOMAIN_LOCK_FD", None)
    shell = subprocess.Popen(["bash", "-c", 'source scripts/env.sh >&2 || exit 9; echo "$ROS_DOMAIN_ID"; read -r _'],
                             cwd=REPO_ROOT, env=env, text=True, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE)
    try:
        assert shell.stdout.readline().split() == [str(domain_id)], shell.stderr.read()
        assert not _lock_is_free(domain_id), f"domain {domain_id} is not reserved while the shell lives"
    finally:
        shell.stdin.close()
        shell.wait(10)
    assert _lock_is_free(domain_id), f"domain {domain_id} is still reserved after the shell ended"


def test_a_set_id_that_another_holds_is_kept_with_a_warning():
    """This test run's own id (held by conftest) set in a shell: kept, with a warning naming it."""
    own = os.environ["ROS_DOMAIN_ID"]
    env = dict(os.environ, ROS_DOMAIN_ID=own)
    env.pop("PEAKFORCE_DOMAIN_LOCK_FD", None)
    out = subprocess.run(["bash", "-c", 'source scripts/env.sh && echo "$ROS_DOMAIN_ID"'], cwd=REPO_ROOT, env=env,
                         capture_output=True, text=True, timeout=30)
    assert out.stdout.split() == [own], out.stderr
    assert f"ROS_DOMAIN_ID {own} is reserved by another" in out.stderr, out.stderr
