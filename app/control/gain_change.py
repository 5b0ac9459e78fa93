"""Applying a gain change to a running loop without upsetting it.

Why a plain ``set_gains`` is not safe: an observer's state was shaped by its *old* gains. At
h = 1 the DHGO hardly tracks (its angle error e₁ is several radians in wind); switch to h = 30
with that state and the correction (2h, h²)·e₁ and Ω = c·h²·|e| act on an innovation that is
huge for the new gain: δ̂ swings by hundreds of rad/s² and the compensation (−δ̂) flips the
vehicle (measured: obs_h 1 → 30 in flight gave roll −82°).

The remedy for observer gains, in two generic pieces any observer can use:

1. ``reinitialise`` the observer on the measured state at the first tick with the new gains:
   its state estimate is set to the measurement (zero innovation, so nothing is amplified by
   the new gain) and its disturbance estimate δ̂ is carried over (no step in what is cancelled).
2. ``CompensationBlend``: what the controller cancels fades linearly, over the new gain's
   settling time ``settling_time_s(h)``, from the value it had at the change to the new
   observer's estimate. While it fades the loop is "settling" (shown to the operator).

Controller gains (angle, rate, integral, position, tilt limit) do not step either: ``GainSlew``
takes them linearly to the new values over CONTROLLER_SLEW_S (a stiffer gain applied at once to
the error a softer one left multiplies that error).

The firmware runs the blend and the slew in its compiled tick (``app.control.kernels.fades``);
``CompensationBlend`` and ``GainSlew`` here are stand-alone handles on the same kernels' steps
(``lerp``, ``advance_fraction``) for any number of named values.

How often changes are applied at all: ``GainChangeGovernor`` (at the end of this module).
"""
from __future__ import annotations

import math
import threading
import time
from typing import Mapping, Protocol, Sequence

from app.control.kernels.fades import advance_fraction, lerp

# the observer's error dynamics have their poles at about −h (double for the DHGO, triple for
# the ESO): this many time constants 1/h let the new estimate settle before it is fully trusted
SETTLING_TIME_CONSTANTS = 5.0
MIN_SETTLING_S = 0.3  # even at h = 60: a fade-in, not a step
MAX_SETTLING_S = 5.0  # h = 1


class ReinitialisableObserver(Protocol):
    estimate: float

    def reset(self, angle_rad: float, rate_rad_s: float, estimate: float = 0.0) -> None: ...


def settling_time_s(h: float) -> float:
    """How long (s) a freshly re-initialised observer of high gain h (1/s) needs before its
    estimate is trusted in full."""
    return min(MAX_SETTLING_S, max(MIN_SETTLING_S, SETTLING_TIME_CONSTANTS / h))


def reinitialise(observer: ReinitialisableObserver, measured_angle_rad: float, measured_rate_rad_s: float) -> None:
    """Put the observer's state on the measurement and keep its δ̂: the state a gain change
    must start from (innovation zero, estimate continuous)."""
    observer.reset(measured_angle_rad, measured_rate_rad_s, observer.estimate)


class CompensationBlend:
    """After a gain change, the estimate the controller cancels goes linearly, over
    ``duration_s``, from what it cancelled at the change (``start``) to the live estimate.
    Any number of axes; idle (passes the live estimate through) when not settling."""

    def __init__(self) -> None:
        self.cancel()

    def cancel(self) -> None:
        self.weight = 1.0  # of the live estimate
        self.duration_s = 0.0
        self._from: tuple[float, ...] = ()

    @property
    def settling(self) -> bool:
        return self.weight < 1.0

    def start(self, applied_now: Sequence[float], duration_s: float) -> None:
        """Begin a fade from ``applied_now`` (what the controller cancels right now, so a change
        during a fade starts from the fade's current value: continuous)."""
        if not duration_s > 0.0:
            raise ValueError(f"duration_s must be positive, got {duration_s!r}")
        self._from = tuple(float(x) for x in applied_now)
        self.duration_s = float(duration_s)
        self.weight = 0.0

    def apply(self, estimate: Sequence[float], dt_s: float) -> tuple[float, ...]:
        """Advance the fade by dt_s and return the estimate to cancel this tick."""
        if not self.settling:
            return tuple(estimate)
        self.weight = advance_fraction(self.weight, dt_s, self.duration_s)
        w = self.weight
        return tuple(lerp(f, float(e), w) for f, e in zip(self._from, estimate))


# measured in the demo wind, a soft PID baseline (rate_kd 15, rate_ki 0) stiffened to att_kp 12 and
# rate_ki 150: from att_kp 4, 29.9° of tilt stepped, 19.1° slewed over 1 s (from att_kp 2: 35.8°, 28.8°)
CONTROLLER_SLEW_S = 1.0


class GainSlew:
    """Controller gains that go linearly from their value at a change to the new one over
    ``duration_s`` (a change during a slew starts from the slew's current value)."""

    def __init__(self, gains: Mapping[str, float]) -> None:
        self._from = dict(gains)
        self._to = dict(gains)
        self.duration_s = 1.0
        self.fraction = 1.0  # of the way from ``_from`` to ``_to``

    @property
    def slewing(self) -> bool:
        return self.fraction < 1.0

    def current(self) -> dict[str, float]:
        f = self.fraction
        return {k: lerp(v, self._to[k], f) for k, v in self._from.items()}

    def start(self, target: Mapping[str, float], duration_s: float) -> None:
        if not duration_s > 0.0:
            raise ValueError(f"duration_s must be positive, got {duration_s!r}")
        self._from = self.current()
        self._to = {k: float(target[k]) for k in self._from}
        self.duration_s = float(duration_s)
        self.fraction = 0.0 if self._from != self._to else 1.0

    def step(self, dt_s: float) -> dict[str, float]:
        """Advance by dt_s; the gains to use this tick."""
        if self.slewing:
            self.fraction = advance_fraction(self.fraction, dt_s, self.duration_s)
        return self.current()


# -- how often changes reach the firmware ------------------------------------------------------
# Each applied change restarts the slew and, for an observer gain, re-initialises the observers and
# the compensation fade; a client sending changes as fast as it can (a dragged slider, a script)
# would do that every tick. At most one change per GAIN_CHANGE_INTERVAL_S (simulated time) is
# applied; what arrives sooner waits and is merged (the latest value of each gain wins).
GAIN_CHANGE_INTERVAL_S = 0.1


class GainChangeBatch:
    """Changes waiting for their turn: merged, applied together; ``done`` set once applied (or
    ``error`` set if the merged set was refused)."""

    def __init__(self, changes: Mapping[str, object]) -> None:
        self.changes = dict(changes)
        self.done = threading.Event()
        self.error: BaseException | None = None
        self.result: object = None  # what applying it returned (WallClockGainPacer's callers get it)
        self.callers = 1


class GainChangeGovernor:
    """Paces gain changes (see GAIN_CHANGE_INTERVAL_S). ``offer`` → ``("applied", None)``: apply
    now; ``("queued" | "merged", batch)``: wait for ``batch.done``. ``due(now)`` hands the loop the
    batch whose turn has come."""

    def __init__(self, interval_s: float = GAIN_CHANGE_INTERVAL_S) -> None:
        self.interval_s = interval_s
        self.applied_at_s = -math.inf
        self.batch: GainChangeBatch | None = None

    def offer(self, changes: Mapping[str, object], now_s: float) -> tuple[str, GainChangeBatch | None]:
        if self.batch is None and now_s - self.applied_at_s >= self.interval_s:
            self.applied_at_s = now_s
            return "applied", None
        if self.batch is None:
            self.batch = GainChangeBatch(changes)
            return "queued", self.batch
        self.batch.changes.update(changes)
        self.batch.callers += 1
        return "merged", self.batch

    def due(self, now_s: float) -> GainChangeBatch | None:
        if self.batch is None or now_s - self.applied_at_s < self.interval_s:
            return None
        batch, self.batch = self.batch, None
        self.applied_at_s = now_s
        return batch

    def restart(self) -> None:
        """The flight time began again (a reset): the next change may apply at once."""
        self.applied_at_s = -math.inf


class WallClockGainPacer:
    """The GainChangeGovernor for a source whose changes are applied in the caller's thread, not
    in a loop of its own (a MAVLink vehicle: each change is PARAM_SETs confirmed by the vehicle),
    on the wall clock. ``set(changes)`` applies ``changes`` with ``apply`` at once, or waits for
    its turn (merged with what else arrives meanwhile; the caller whose batch is due applies it
    for all) and returns what ``apply`` returned, or raises what it raised. One change is sent
    at a time. ``take_outcome()`` then says applied / queued / merged, as for the simulator."""

    def __init__(self, apply, interval_s: float = GAIN_CHANGE_INTERVAL_S, clock=time.monotonic,
                 timeout_s: float = 30.0) -> None:
        self._apply = apply
        self._clock = clock
        self.timeout_s = timeout_s
        self.governor = GainChangeGovernor(interval_s)
        self._lock = threading.Lock()  # the governor's state
        self._sending = threading.Lock()  # one change on its way at a time

    def set(self, changes: Mapping[str, object]):
        t0 = self._clock()
        with self._lock:
            kind, batch = self.governor.offer(changes, t0)
        if batch is None:
            with self._sending:
                result = self._apply(dict(changes))
            note_outcome(kind, self._clock() - t0)
            return result
        deadline = t0 + self.timeout_s
        while not batch.done.is_set():
            with self._lock:
                due = self.governor.due(self._clock())
            if due is not None:  # this caller applies the merged batch for everyone waiting on it
                self._run(due)
                continue
            wait_s = self.governor.applied_at_s + self.governor.interval_s - self._clock()
            if self._clock() > deadline:
                raise TimeoutError("the gain change waited too long for its turn")
            batch.done.wait(min(max(wait_s, 0.001), 0.05))
        if batch.error is not None:
            raise batch.error
        note_outcome(kind, self._clock() - t0)
        return batch.result

    def _run(self, batch: GainChangeBatch) -> None:
        try:
            with self._sending:
                batch.result = self._apply(dict(batch.changes))
        except Exception as exc:  # the merged set refused (handed to every caller it holds)
            batch.error = exc
        finally:
            batch.done.set()


_outcome = threading.local()


def note_outcome(kind: str, waited_s: float) -> None:
    """Record, for the calling thread, how its last gain change went (the API reports it)."""
    _outcome.value = (kind, waited_s)


def take_outcome() -> tuple[str, float] | None:
    """(``"applied"`` | ``"queued"`` | ``"merged"``, seconds waited) of this thread's last change
    since the last call (None: none noted, e.g. a source that does not pace its changes)."""
    value = getattr(_outcome, "value", None)
    _outcome.value = None
    return value
