"""Input frame_id checks of the node: each input's header.frame_id against its frames.* parameter.

A message in another frame is used as if it were in the expected one (its values are
not transformed); it is counted per input, warned about once per input, and the
diagnostics judge the count over their window (WARN while mismatches arrive, OK again
once the inputs carry the expected frames).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from vehicle_state_estimator.diagnostics import OK, WARN
from vehicle_state_estimator.parameters import FRAME_PARAMETERS, Configuration, expected_frames


class FrameChecks:
    """Counts input messages in an unexpected frame and gives their diagnostics status."""

    def __init__(self, config: Configuration, window: int, warn: Callable[[str], None]) -> None:
        """Check the frames of ``config``; judge counts over ``window`` diagnostics messages.

        Args:
            config: the configuration (its frames.* parameters).
            window: diagnostics messages a count is judged over.
            warn: called with the line of the first mismatch of each input.
        """
        self.expected = expected_frames(config)
        self.mismatches: dict[str, int] = {}
        """Input name -> messages whose header.frame_id differs from its frames.* parameter."""
        self._totals: deque[int] = deque([0], maxlen=window + 1)
        """Sum of ``mismatches`` at each diagnostics message of the window."""
        self._warn = warn

    def reconfigure(self, config: Configuration) -> None:
        """Check against the frames of ``config`` from now on (counts are kept)."""
        self.expected = expected_frames(config)

    def mismatch(self, name: str, frame_id: str, expected: str, topic: str) -> None:
        """Count a message of input ``name`` (on ``topic``) in frame ``frame_id``, not ``expected``.

        The caller compares (``expected[name]``) on its per-message path.
        """
        count = self.mismatches.get(name, 0) + 1
        self.mismatches[name] = count
        if count == 1:
            self._warn(
                f"{topic}: frame_id {frame_id!r}, expected {expected!r} "
                f"({FRAME_PARAMETERS[name]}); used as if it were {expected!r}, further ones "
                "counted in the diagnostics"
            )

    def status(self, name: str, hardware_id: str) -> tuple[int, str, str, str, dict[str, str]]:
        """The diagnostics status ``(level, name, message, hardware_id, values)`` of the window.

        Called once per diagnostics message: it also moves the window on.
        """
        total = sum(self.mismatches.values())
        mismatched = total - self._totals[0]
        self._totals.append(total)
        return (
            WARN if mismatched else OK,
            f"{name}: frames",
            f"{mismatched} input message(s) in an unexpected frame within the window"
            if mismatched
            else "ok",
            hardware_id,
            {
                **{f"expected.{input_name}": frame for input_name, frame in self.expected.items()},
                **{
                    f"mismatches.{input_name}": str(count)
                    for input_name, count in self.mismatches.items()
                },
            },
        )
