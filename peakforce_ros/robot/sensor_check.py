"""A force/torque sensor's base wrench against the planned profile of the same maneuver (numpy only).

The sensor (MuJoCo's in ``sim_arm``, or a real one under the base) reports the force the arm exerts on
the base at its own rate, stamped on its own clock; the plan gives the profile from the trajectory's
start. The controller starts the trajectory a little after it was sent, so the two are aligned first:
the measured samples are shifted in time by the offset (within ``max_shift``) that minimises the RMS
difference from the planned force, and then compared over the planned maneuver. The alignment is scored
on a fixed set of samples, every one that some searched offset maps into the maneuver, against the plan
held at its first and last values outside the maneuver (the arm at rest at its start and at its goal): an
offset cannot score better by pushing samples that match badly (a transient, a late start) out of the
maneuver. The figures:

- ``measured_peak_force``: the largest measured |F| within the maneuver (N);
- ``peak_error``: the largest |F_measured - F_planned| (vector difference, N) at the measured samples;
- ``rms_error``: its root mean square (N);
- ``coverage``: the fraction of the maneuver's duration that the measured samples cover: the samples
  within it times the sensor's nominal period (the median interval between its stamps), over the
  duration, capped at 1, so samples lost anywhere in the record lower it.

A record with a gap longer than ``MAX_GAP_PERIODS`` nominal periods between two samples within the
maneuver, or between the maneuver's start and its first sample or its last sample and its end, is
refused: a peak could hide in the gap (a rest-to-rest plan's peak is often at its start).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from peakforce_ros.errors import InvalidRequestError

#: Largest start delay (s) between the plan's start time and the sensor's record of it that is searched.
DEFAULT_MAX_SHIFT = 0.25
#: Step (s) of the coarse search for the delay; it is then refined to 1 % of this.
SHIFT_STEP = 0.002
#: Longest interval between two consecutive sensor samples within the maneuver, in nominal sample periods.
MAX_GAP_PERIODS = 5.0


@dataclass(frozen=True)
class SensorComparison:
    """The measured base force against the planned one over a maneuver (N, s); see the module docstring.

    ``shift``: the delay (s) by which the measurement lags the plan's start time; ``samples``: how many
    measured samples fell within the maneuver."""

    planned_peak_force: float
    measured_peak_force: float
    peak_error: float
    rms_error: float
    shift: float
    coverage: float
    samples: int

    @property
    def relative_peak_error(self) -> float:
        """|measured peak - planned peak| / planned peak (0 when both vanish, inf when only the plan does)."""
        if self.planned_peak_force > 1e-12:
            return abs(self.measured_peak_force - self.planned_peak_force) / self.planned_peak_force
        return 0.0 if self.measured_peak_force <= 1e-9 else math.inf

    @property
    def relative_rms_error(self) -> float:
        """RMS error over the planned peak."""
        return self.rms_error / self.planned_peak_force if self.planned_peak_force > 1e-12 else math.inf


def _planned_at(planned_t, planned_force, t) -> np.ndarray:
    return np.column_stack([np.interp(t, planned_t, planned_force[:, axis]) for axis in range(3)])


def best_shift(score, lowest: float, highest: float, step: float) -> float:
    """The shift (s) in [``lowest``, ``highest``] that minimises ``score(shift)``: the best of a grid of
    ``step`` (s), then refined to 1 % of the step around it."""
    shifts = np.arange(lowest, highest + step / 2, step)
    best = float(shifts[int(np.argmin([score(s) for s in shifts]))])
    fine = np.linspace(best - step, best + step, 201)
    return float(fine[int(np.argmin([score(s) for s in fine]))])


def compare_sensor_wrench(planned_t, planned_force, measured_t, measured_force, max_shift: float = DEFAULT_MAX_SHIFT,
                          bias=(0.0, 0.0, 0.0)) -> SensorComparison:
    """Compare a measured force record with the planned profile.

    ``planned_t`` (N,) s from the maneuver's start, ``planned_force`` (N, 3) N (base frame);
    ``measured_t`` (M,) s on the same time axis (the sensor stamps minus the plan's start time),
    ``measured_force`` (M, 3) N (base frame); ``max_shift`` (s): the largest start delay searched;
    ``bias`` (3,) N: subtracted from the measurement first (a sensor's tare). Raises
    InvalidRequestError for mismatched shapes, non-finite values, no measured sample in the maneuver or a
    gap of more than MAX_GAP_PERIODS sample periods between two samples within it (naming the gap and where).
    """
    planned_t = np.asarray(planned_t, dtype=float).reshape(-1)
    planned_force = np.asarray(planned_force, dtype=float).reshape(-1, 3)
    measured_t = np.asarray(measured_t, dtype=float).reshape(-1)
    measured_force = np.asarray(measured_force, dtype=float).reshape(-1, 3) - np.asarray(bias, dtype=float).reshape(3)
    if len(planned_t) < 2 or len(planned_t) != len(planned_force):
        raise InvalidRequestError(f"the planned profile needs >= 2 samples with one force each, got {len(planned_t)} times "
                                  f"and {len(planned_force)} forces")
    if len(measured_t) != len(measured_force):
        raise InvalidRequestError(f"{len(measured_t)} sensor stamps but {len(measured_force)} forces")
    for name, values in (("planned", planned_force), ("measured", measured_force), ("sensor stamps", measured_t)):
        if not np.all(np.isfinite(values)):
            raise InvalidRequestError(f"the {name} values are not all finite")
    if not (math.isfinite(max_shift) and max_shift >= 0.0):
        raise InvalidRequestError(f"max_shift must be finite and >= 0 s, got {max_shift!r}")
    start, end = float(planned_t[0]), float(planned_t[-1])
    order = np.argsort(measured_t, kind="stable")
    measured_t, measured_force = measured_t[order], measured_force[order]

    lowest = -SHIFT_STEP * 5
    scored = (measured_t >= start + lowest - SHIFT_STEP) & (measured_t <= end + max_shift + SHIFT_STEP)
    if not np.any(scored):
        raise InvalidRequestError(f"no sensor sample falls within the maneuver ({start:.3f} s to {end:.3f} s after its start)")
    scored_t, scored_force = measured_t[scored], measured_force[scored]

    def alignment_error(shift):  # mean squared difference (N^2) over the fixed scored samples
        difference = scored_force - _planned_at(planned_t, planned_force, scored_t - shift)
        return float(np.mean(np.sum(difference**2, axis=1)))

    best = best_shift(alignment_error, lowest, max_shift, SHIFT_STEP)
    inside = (measured_t - best >= start) & (measured_t - best <= end)
    if not np.any(inside):
        raise InvalidRequestError(f"no sensor sample falls within the maneuver ({start:.3f} s to {end:.3f} s after its start)")
    t = measured_t[inside] - best
    intervals = np.diff(measured_t)
    intervals = intervals[intervals > 0.0]
    period = float(np.median(intervals)) if len(intervals) else 0.0
    if period > 0.0:
        edges = np.concatenate(([start], t, [end]))
        gaps = np.diff(edges)
        widest = int(np.argmax(gaps))
        if gaps[widest] > MAX_GAP_PERIODS * period:
            raise InvalidRequestError(
                f"the sensor record has a gap of {1e3 * gaps[widest]:.1f} ms ({gaps[widest] / period:.1f} sample periods of "
                f"{1e3 * period:.3f} ms) from {edges[widest]:.4f} s to {edges[widest + 1]:.4f} s after the maneuver's start; "
                f"at most {MAX_GAP_PERIODS:g} periods are accepted")
    coverage = min(1.0, len(t) * period / (end - start)) if end > start else 1.0
    difference = measured_force[inside] - _planned_at(planned_t, planned_force, t)
    rms = float(np.sqrt(np.mean(np.sum(difference**2, axis=1))))
    return SensorComparison(
        planned_peak_force=float(np.linalg.norm(planned_force, axis=1).max()),
        measured_peak_force=float(np.linalg.norm(measured_force[inside], axis=1).max()),
        peak_error=float(np.linalg.norm(difference, axis=1).max()),
        rms_error=rms,
        shift=best,
        coverage=float(coverage),
        samples=int(np.count_nonzero(inside)),
    )
