"""`make demo`: placeholder until the planner service lands. Prints nothing that was not computed."""

import sys


def main() -> int:
    print("peakforce_ros demo: the planner service is not implemented yet; nothing was planned.")
    return 1


if __name__ == "__main__":
    sys.exit(main())
