"""Per-input stream checks of the step assembler (stamps and steering plausibility).

Stamp order, bursts, stamps ahead, time jumps and steering glitches. Each check
either passes or raises ``StampRejected`` with a short reason code:

* ``stamp_not_increasing``: a stamp at or before the previous one of the same input
  (within ``max_step_dt``; further back is a time-jump candidate);
* ``too_close``: closer to the previous than ``min_interval_fraction`` of the input's
  nominal period (a burst, or a duplicate publisher);
* ``stamp_ahead``: ahead of the newest stamp of the other inputs (or of the node's
  clock) by more than ``future_tolerance`` (at least the ``sync_window``);
* ``time_jump_pending``: out of line by more than ``max_step_dt``; refused until
  ``jump_confirmations`` such stamps agree within ``max_step_dt`` (then the check
  asks its caller to restart timing);
* ``steer_implausible``: a steer angle moved from the last accepted one by more than
  ``max_steer_rate`` * (stamp difference) + ``steer_step_tolerance``; a run of such
  refusals longer than ``max_step_dt`` accepts the new level (a real step);
* ``frozen``: an IMU or wheel-force sample whose values (yaw rate and ay; Fx, Fy and
  Fz) are those of the input's samples for longer than ``frozen_time``: a stuck sensor,
  or a logger repeating its last value. A noisy sensor never repeats every field of a
  sample; a frozen one, left in, is followed by the filter as if the car held that
  force or yaw rate. Refused until a value changes.
"""

from __future__ import annotations

from msg_adapters.samples import SteeringSample
from vehicle_state_estimator.step_timing import (
    ALL_INPUTS,
    StampRejected,
    StreamSettings,
    TimingNs,
)


class StreamChecks:
    """The stream checks of one assembler, with their state.

    The state: the time-jump candidates and the last plausible steering sample.
    ``last_stamp`` is the assembler's input -> newest accepted stamp (ns) mapping, read
    (never written) here; ``events`` receives ``("time_jump", detail)`` when a jump is
    confirmed.
    """

    def __init__(
        self,
        ns: TimingNs,
        streams: StreamSettings,
        last_stamp: dict[str, int],
        events: list[tuple[str, str]],
    ) -> None:
        self.configure(ns, streams)
        self._last_stamp = last_stamp
        self._events = events
        self._jump: list[int] = []  # agreeing out-of-line stamps (a time jump candidate)
        self._jump_expiry = 0
        self._steer_ok: SteeringSample | None = None  # last steering sample accepted
        self._steer_refused_since: int | None = None  # stamp of the first refusal of a run
        self._same: dict[str, tuple[tuple[float | None, ...], int]] = {}
        """Input -> (its latest values, stamp of the first sample with them)."""

    def configure(self, ns: TimingNs, streams: StreamSettings) -> None:
        """Put new durations and stream settings in force (the state is kept)."""
        self._ns = ns
        self._streams = streams

    def reset(self) -> None:
        """Forget the jump candidates and the last plausible steering sample."""
        self._jump.clear()
        self._steer_ok = None
        self._steer_refused_since = None
        self._same.clear()

    def check_frozen(self, name: str, values: tuple[float | None, ...], stamp: int) -> None:
        """Refuse a sample whose values have not changed for longer than ``frozen_time``.

        ``values``: the sample's fields, an absent one (NaN) as None
        (``step_assembler.frozen_values``).

        Raises:
            StampRejected: ``frozen``; the caller marks the input refused at the
                sample's stamp (its values, not its stamp, are wrong).
        """
        same = self._same.get(name)
        if same is None or same[0] != values or stamp < same[1]:
            self._same[name] = (values, stamp)
            return
        held = stamp - same[1]
        if held > self._ns.frozen:
            raise StampRejected(
                "frozen",
                f"the same values {values} for {held * 1e-9:.3f} s (a stuck sensor or logger)",
            )

    def check_stamp(
        self, name: str, stamp: int, previous: int | None, newest: int, now_ns: int
    ) -> bool:
        """Check ``stamp`` of input ``name`` (previous stamp of the input, newest of all).

        Returns:
            True when the stamp confirms a time jump: the caller restarts timing (and
            then accepts the sample).

        Raises:
            StampRejected: the stamp does not fit the stream.
        """
        ns = self._ns
        if previous is not None and stamp <= previous:
            if stamp >= previous - ns.max_step_dt:
                raise StampRejected(
                    "stamp_not_increasing",
                    f"{name} stamp {stamp} ns is not after the previous {previous} ns",
                )
            return self._jump_candidate(name, stamp, previous, newest, "back", True)
        if stamp > newest + ns.ahead and newest >= 0:
            return self._check_ahead(name, stamp, newest, now_ns)
        if now_ns > 0 and stamp > now_ns + ns.ahead:
            raise StampRejected(
                "stamp_ahead",
                f"{name} stamp is {(stamp - now_ns) * 1e-9:.3f} s ahead of the clock",
            )
        if previous is not None and stamp - previous < ns.min_interval[name]:
            raise StampRejected(
                "too_close",
                f"{name} stamp {(stamp - previous) * 1e-6:.4f} ms after the previous, below "
                f"{ns.min_interval[name] * 1e-6:.4f} ms",
            )
        return False

    def check_steering(self, sample: SteeringSample) -> None:
        """Steering plausibility (module docstring).

        Raises:
            StampRejected: ``steer_implausible``; the caller marks the input refused at
                the sample's stamp (its values, not its stamp, are wrong).
        """
        ok = self._steer_ok
        stamp = sample.stamp_ns
        if ok is not None and stamp > ok.stamp_ns:
            streams = self._streams
            allowed = (
                streams.max_steer_rate * (stamp - ok.stamp_ns) * 1e-9 + streams.steer_step_tolerance
            )
            a0, a1, a2, a3 = sample.angles
            b0, b1, b2, b3 = ok.angles
            moved = max(abs(a0 - b0), abs(a1 - b1), abs(a2 - b2), abs(a3 - b3))
            if moved > allowed:
                since = self._steer_refused_since
                if since is None:
                    self._steer_refused_since = since = stamp
                if stamp - since <= self._ns.max_step_dt:
                    raise StampRejected(
                        "steer_implausible",
                        f"steer angle moved {moved:.4f} rad in {(stamp - ok.stamp_ns) * 1e-3:.0f} "
                        f"us (at most {allowed:.4f} rad plausible)",
                    )
        self._steer_ok = sample
        self._steer_refused_since = None

    def _check_ahead(self, name: str, stamp: int, newest: int, now_ns: int) -> bool:
        """``stamp`` is ahead of every accepted stamp by more than the tolerance."""
        ns = self._ns
        if now_ns > 0 and abs(stamp - now_ns) <= ns.ahead:
            return False  # on time by the clock (which stamps follow): the others are late
        get = self._last_stamp.get
        reference = max(get(other, -1) for other in ALL_INPUTS if other != name)
        if reference < 0:
            if now_ns <= 0:
                return False  # no other input yet: nothing to be ahead of
            reference = now_ns
        restart = stamp - reference > ns.max_step_dt
        return self._jump_candidate(name, stamp, reference, newest, "ahead", restart)

    def _jump_candidate(
        self, name: str, stamp: int, reference: int, newest: int, direction: str, restart: bool
    ) -> bool:
        """A stamp out of line: refuse it, or accept it when agreeing stamps confirm it.

        A confirmed jump beyond ``max_step_dt`` restarts timing (returns True, after
        adding the event); a smaller one (every input silent for a moment, then
        resuming) is simply accepted.
        """
        ns = self._ns
        jump = self._jump
        if jump and (abs(stamp - jump[-1]) > ns.max_step_dt or newest > self._jump_expiry):
            jump.clear()
        jump.append(stamp)
        if len(jump) == 1:
            self._jump_expiry = newest + ns.max_step_dt
        offset = (stamp - reference) * 1e-9
        needed = self._streams.jump_confirmations
        if len(jump) < needed:
            if restart:
                raise StampRejected(
                    "time_jump_pending",
                    f"{name} stamp {offset:+.3f} s out of line; refused unless {needed} "
                    "agreeing stamps confirm a time jump",
                )
            raise StampRejected(
                "stamp_ahead", f"{name} stamp is {offset:.3f} s ahead of the other inputs"
            )
        jump.clear()
        if restart:
            self._events.append(
                (
                    "time_jump",
                    f"time jumped {offset:+.3f} s ({direction}; {needed} agreeing stamps, "
                    f"the last of {name}): timing restarted, filter re-initialised",
                )
            )
        return restart
