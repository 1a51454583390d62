"""How a solve thread paces pair jobs (the split) while a projector moves (Qt-free).

A split takes far longer than the 17 ms between two poses of a 60 Hz stream, so
"cancel the split in progress at every newer pose" never lets one finish while a
projector moves. :class:`SplitPacer` decides instead, from a moving average of the
split's own durations per scale:

- **moving or at rest**: a job is *moving* when its poses changed less than
  ``rest_s`` (pose time) after the previous change of the pair's poses; a pose
  after a pause, or a change of variant or options, is a change at rest;
- **the scale while moving** (:meth:`moving_scale`): the largest of the preview
  scale × ``step``^k (down to ``min_scale``) whose expected split time is within
  one frame of ``moving_fps`` (the smallest while nothing is measured), then one
  step down after a missed frame and one up while the larger scale fits with a
  margin, like the preview's ``refine_stray=False`` policy: a coarser frame that
  keeps up, the full quality when the pose rests;
- **cancelling** (:meth:`cancels`): a newer job cancels the running one only when
  that brings a frame sooner, never a split past ``near_done`` of its expected
  time; while moving, a running split is cancelled only when it is larger than the
  moving scale and the newer one is expected before its end (the split at rest
  quality when the motion starts); a split at the moving scale finishes and the
  newest pose waits, latest wins among waiting jobs;
- **at rest**: after ``rest_s`` without a newer job the thread solves the last
  poses again at the full preview scale (:attr:`rest_s`), and the full-resolution
  thread starts its pair job only then (``wait_for_rest``).

Durations are seconds of wall-clock time on the thread, scales are fractions of the
projector's resolution; the clock is ``time.monotonic`` unless a test passes its own.
"""

from __future__ import annotations

from dataclasses import replace

MOVING_FPS = 15.0  # issue 14: the split preview while a projector moves
# no newer pose for this long: the pose rests. Not a few 60 Hz periods: a pose source that is
# slower or starved (a busy UI thread delivered poses 0.2-0.3 s apart at load 8), or a user stepping
# a control, is a motion too, and taking each of its poses for a change at rest cancelled every split
REST_S = 0.5
NEAR_DONE = 0.5  # a split past this share of its expected time finishes: its frame comes first
SCALE_STEP = 0.8  # moving scales: the preview scale × 0.8^k (0.64× the pixels per step)
MIN_MOVING_SCALE = 0.0625  # 88 × 66 of a 1400 × 1050 projector: coarser shows no split worth seeing
AVERAGE_WEIGHT = 0.3  # weight of the newest duration in the moving average
STEP_UP_MARGIN = 0.8  # step up a scale only when the larger one is expected within 80 % of a frame
FASTER = 0.9  # a smaller scale is worth its coarser image only when its split takes < 90 % of the time


class SplitPacer:
    """Durations, moving scale and cancelling rules of one solve thread's pair jobs.

    ``moving_scales``: solve moving jobs at :meth:`moving_scale` (the split thread);
    ``wait_for_rest``: start a pair job only once its poses rest (the full-resolution
    thread). Not thread-safe: the solve thread calls it under its own lock.
    """

    def __init__(
        self,
        moving_scales: bool = True,
        wait_for_rest: bool = False,
        moving_fps: float = MOVING_FPS,
        rest_s: float = REST_S,
        near_done: float = NEAR_DONE,
        step: float = SCALE_STEP,
        min_scale: float = MIN_MOVING_SCALE,
    ):
        self.moving_scales = moving_scales
        self.wait_for_rest = wait_for_rest
        self.frame_s = 1.0 / moving_fps
        self.rest_s = rest_s
        self.near_done = near_done
        self.step = step
        self.min_scale = min_scale
        self._durations: dict[float, float] = {}  # scale → moving average of the split's seconds
        self._stamps: dict = {}  # pair → (pose stamps, newest stamp) of its newest job
        self._moving_scale: dict[float, float] = {}  # preview scale → the moving scale in use

    @classmethod
    def for_kind(cls, kind: str) -> SplitPacer:
        """The split thread's pacer (moving scales) or the full-resolution thread's (at rest only)."""
        return cls(moving_scales=kind == "split", wait_for_rest=kind == "full")

    def note(self, job) -> bool:
        """Record a submitted pair job's poses; whether it is moving (see the module docstring)."""
        stamps = tuple(sorted(job.pose_stamps.items()))
        newest = max(job.pose_stamps.values())
        previous = self._stamps.get(job.key)
        self._stamps[job.key] = (stamps, newest)
        return previous is not None and stamps != previous[0] and 0 <= newest - previous[1] < self.rest_s

    def record(self, scale: float, seconds: float) -> None:
        """A finished split at ``scale`` took ``seconds``: update its moving average and the moving scale."""
        old = self._durations.get(scale)
        self._durations[scale] = seconds if old is None else old + AVERAGE_WEIGHT * (seconds - old)
        for base, current in self._moving_scale.items():
            if current == scale:
                self._moving_scale[base] = self._adjust(base, current)

    def expected(self, scale: float) -> float | None:
        """Expected seconds of a split at ``scale``: its moving average, else the nearest measured
        scale's scaled by the pixel count (∝ scale²); None before any split finished."""
        if scale in self._durations:
            return self._durations[scale]
        if not self._durations:
            return None
        nearest = min(self._durations, key=lambda s: abs(s - scale))
        return self._durations[nearest] * (scale / nearest) ** 2

    def scales(self, base: float) -> list[float]:
        """The moving scales below ``base``: ``base`` × step^k, largest first, down to ``min_scale``."""
        out = [base]
        while out[-1] * self.step >= self.min_scale - 1e-12:
            out.append(round(out[-1] * self.step, 6))
        return out

    def moving_scale(self, base: float) -> float:
        """The scale a moving job of preview scale ``base`` is solved at (``base`` itself when
        the thread has no moving scales or the split keeps up at full preview scale)."""
        if not self.moving_scales:
            return base
        if base not in self._moving_scale:  # the first moving job: the largest expected within a frame
            ladder = self.scales(base)
            fits = [s for s in ladder if self.expected(s) is not None and self.expected(s) <= self.frame_s]
            self._moving_scale[base] = fits[0] if fits else ladder[-1]  # unmeasured: start coarse, step up
        return self._moving_scale[base]

    def _adjust(self, base: float, current: float) -> float:
        """One step down when the split at ``current`` misses a frame (unless the smaller scale is
        known to be no faster: a split has fixed costs besides its pixels), one step up when the
        larger scale is expected well within a frame or known to be no slower. The margins make
        the two rules exclusive, so the scale settles instead of flipping between two."""
        ladder = self.scales(base)
        i = ladder.index(current) if current in ladder else len(ladder) - 1
        now = self._durations[current]
        if now > self.frame_s and i + 1 < len(ladder):
            smaller = self._durations.get(ladder[i + 1])
            if smaller is None or smaller < FASTER * now:
                return ladder[i + 1]
        if i > 0:
            larger = self._durations.get(ladder[i - 1])
            if self.expected(ladder[i - 1]) <= STEP_UP_MARGIN * self.frame_s or (
                larger is not None and FASTER * larger <= now
            ):
                return ladder[i - 1]
        return current

    def cancels(self, running, elapsed: float, newer_moving: bool) -> bool:
        """Whether a newer job of ``running``'s pair should cancel it after ``elapsed`` seconds.

        Never past ``near_done`` of its expected time. A change at rest, and any newer pose of a
        full-resolution split, cancel it as before (stale, and seconds to go). While moving, only
        a split larger than the moving scale is cancelled, and only when the newer one is expected
        to finish before it (or nothing says otherwise); a split at the moving scale finishes and
        the newest pose waits instead, so a 60 Hz stream never starves the split.
        """
        expected = self.expected(running.scale)
        if expected is not None and elapsed >= self.near_done * expected:
            return False
        if not newer_moving or self.wait_for_rest:
            return True
        newer_scale = self.moving_scale(running.reduced_from or running.scale)
        if running.scale <= newer_scale:
            return False
        newer = self.expected(newer_scale)
        return expected is None or newer is None or expected - elapsed > newer

    def solving(self, job, moving: bool):
        """The job as the thread solves it: while moving at the moving scale (its preview scale
        kept in ``reduced_from``), else as it is."""
        if not moving:
            return job
        scale = self.moving_scale(job.scale)
        return job if scale >= job.scale else replace(job, scale=scale, reduced_from=job.scale)

    def at_rest(self, job):
        """A moving job's poses solved again at its preview scale (the job itself if it was not reduced)."""
        return job if job.reduced_from is None else replace(job, scale=job.reduced_from, reduced_from=None)
