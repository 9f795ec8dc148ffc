"""peakforce-compare: the planner against min-jerk, ruckig and TOPP-RA on the same maneuvers.

Prints, for every maneuver and method, the peak base force measured the same way for all
(RNEA at 1 kHz on the quintic interpolation of the method's samples), whether the motion is
collision-free (coal, 1 kHz), the duration and the planning time, then the ratios ours/peer.
Progress goes to stderr (tqdm) only when stderr is a terminal.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import math
import os
import platform
import shlex
import sys

from peakforce_ros.compare.harness import (METHODS, OURS, format_table, ours_over_peer, render_table, run_maneuver,
                                           target_verdicts)
from peakforce_ros.compare.maneuvers import default_maneuvers


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine_summary() -> str:
    """One line naming the machine and interpreter the numbers were measured on."""
    return (f"{_cpu_name()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def _finite_at_least(name: str, minimum: float, strict: bool = False):
    """An argparse type: a finite float >= ``minimum`` (> with ``strict``), else an error naming the value."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(value) or value < minimum or (strict and value == minimum):
            raise argparse.ArgumentTypeError(f"{name} must be finite and {'>' if strict else '>='} {minimum:g}, got {text!r}")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="peakforce-compare", description=__doc__.splitlines()[0])
    parser.add_argument("--maneuver", action="append", default=None,
                        help="only this maneuver (repeatable); default: all")
    parser.add_argument("--method", action="append", default=None, choices=METHODS,
                        help=f"only this method (repeatable; '{OURS}' is always run); default: all")
    parser.add_argument("--output-rate-hz", type=_finite_at_least("--output-rate-hz (Hz)", 1.0), default=None,
                        help="joint sample rate (Hz) of every method, the planner's output_rate_hz (default: "
                             "the planner's default, 100 Hz); the yardstick resamples at 1 kHz")
    parser.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    parser.add_argument("--jerk-limit", type=_finite_at_least("--jerk-limit (m/s^3)", 0.0, strict=True), default=None,
                        help="the planner's CM jerk limit (m/s^3) on every maneuver (default: none)")
    parser.add_argument("--no-physics", action="store_true",
                        help="skip the physics table (every motion tracked by the MuJoCo arm on a fixed, a compliant "
                             "and a floating base)")
    parser.add_argument("--figures", metavar="DIR", default=None,
                        help="write one figure per base mount (ours, min-jerk, TOPP-RA on --figure-maneuver) into DIR")
    parser.add_argument("--figure-maneuver", default="two_link (no box)", help="maneuver of the figures (default: %(default)s)")
    parser.add_argument("--list", action="store_true", help="list the maneuvers and exit")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    maneuvers = default_maneuvers()
    if args.list:
        for m in maneuvers:
            print(f"{m.name}: {m.robot.name}, {m.duration} s, {len(m.boxes)} box(es), source {m.source}")
        return 0
    if args.maneuver:
        known = {m.name for m in maneuvers}
        unknown = [name for name in args.maneuver if name not in known]
        if unknown:
            print(f"peakforce-compare: unknown maneuver(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}",
                  file=sys.stderr)
            return 2
        maneuvers = [m for m in maneuvers if m.name in args.maneuver]
    methods = METHODS if not args.method else tuple([OURS] + [m for m in METHODS if m in args.method and m != OURS])
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(maneuvers) * len(methods), file=sys.stderr, unit="run", leave=False)
    results = []
    for maneuver in maneuvers:
        def progress(method, maneuver=maneuver):
            if bar is not None:
                bar.set_description(f"{maneuver.name}: {method}")
                bar.update(1)

        options = maneuver.options
        if args.output_rate_hz is not None:
            options = dataclasses.replace(options, output_rate_hz=args.output_rate_hz)
        if args.jerk_limit is not None:
            options = dataclasses.replace(options, jerk_limit=args.jerk_limit)
        results += run_maneuver(maneuver, options=options, methods=methods, progress=progress)
    if bar is not None:
        bar.close()
    command = " ".join(["peakforce-compare"] + [shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)])
    print(f"# {command}")
    print(f"# {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}, {machine_summary()}")
    print(format_table(results, markdown=args.markdown))
    ratios = ours_over_peer(results)
    by_row = {(r.maneuver, r.method): r for r in results}
    if ratios:
        print()
        print("ours/peer (peak base force; < 1: ours lower):")
        for (maneuver, peer), ratio in ratios.items():
            change = (1.0 - ratio) * 100.0
            relation = f"{change:.1f} % below" if change >= 0.0 else f"{-change:.1f} % ABOVE"
            collides = "" if by_row[(maneuver, peer)].measurement.collision_free else "; the peer hits a box"
            print(f"  {maneuver:<26} {peer:<18} {ratio:.3f}  (ours {relation} the peer{collides})")
    print()
    print("targets (ours lowest among collision-free methods; >= 25 % below min-jerk without boxes):")
    for line in target_verdicts(results):
        print(f"  {line}")
    if not args.no_physics:
        print_physics(results, maneuvers, args)
    failed = [r for r in results if r.measurement is None]
    if failed:
        print()
        print("failed:")
        for r in failed:
            print(f"  {r.maneuver} / {r.method}: {r.error}")
    return 1 if any(r.method == OURS for r in failed) else 0


def print_physics(results, maneuvers, args) -> None:
    """Track every method's motion in MuJoCo on the three mounts; print the table and the verdicts;
    with ``--figures`` write one figure per mount."""
    from peakforce_ros.compare.physics import (COMPLIANT_MOUNT, FLOATING_MOUNT, measure_physics, mount_figure_series,
                                               physics_rows, physics_verdicts)

    by_name = {m.name: m for m in maneuvers}
    figure_methods = (OURS, "min-jerk", "toppra")
    physics = {}
    for r in results:
        if r.trajectory is not None:
            keep = args.figures is not None and r.maneuver == args.figure_maneuver and r.method in figure_methods
            physics[(r.maneuver, r.method)] = measure_physics(by_name[r.maneuver], r.trajectory, keep_records=keep)
    header, rows = physics_rows(results, physics, OURS)
    print()
    print("physics (MuJoCo, computed torque at 1 kHz): fixed mount = F/T sensor under the base; compliant mount = "
          f"{COMPLIANT_MOUNT.mass:g} kg platform on springs {COMPLIANT_MOUNT.stiffness[0]:g} N/m, "
          f"{COMPLIANT_MOUNT.stiffness[3]:g} N m/rad, dampers {COMPLIANT_MOUNT.damping[0]:g}; floating mount = free "
          f"{FLOATING_MOUNT.mass:g} kg platform; residual vibration over the 2 s after the motion:")
    print(render_table(header, rows, args.markdown))
    print()
    print("physics targets (fixed: ours lowest sensor peak among collision-free methods; compliant, no boxes: "
          "ours smallest peak deflection):")
    for line in physics_verdicts(results, physics, OURS):
        print(f"  {line}")
    if args.figures is not None:
        from peakforce_ros.viz.mounts import plot_mount_series

        os.makedirs(args.figures, exist_ok=True)
        series = mount_figure_series(physics, args.figure_maneuver, figure_methods)
        labels = {"fixed": ("|F| on the base, F/T sensor (N)", "fixed mount: base force"),
                  "compliant": ("|deflection| of the base origin (mm)", "compliant mount: base deflection"),
                  "floating": ("|acceleration| of the platform (m/s^2)", "floating mount: platform acceleration")}
        end = by_name[args.figure_maneuver].duration if args.figure_maneuver in by_name else None
        for mount, (ylabel, title) in labels.items():
            if series[mount]:
                path = os.path.join(args.figures, f"physics_{mount}.png")
                plot_mount_series(series[mount], path, ylabel, f"{args.figure_maneuver}, {title}", end)
                print(f"  figure: {path}")


if __name__ == "__main__":
    sys.exit(main())
