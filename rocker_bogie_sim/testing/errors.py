"""The two ways the harness fails a test: bad use, and a bounded wait that ran out."""

from __future__ import annotations

from ..errors import RockerBogieError

__all__ = ["HarnessError", "WaitTimeout"]


class HarnessError(RockerBogieError, ValueError):
    """The harness was asked for something it cannot do: an unknown terrain, vehicle or event
    name, an argument out of range, a simulator that would not start. The message names the
    argument, its value and what is allowed."""


class WaitTimeout(AssertionError):
    """A bounded wait ended without what it waited for. An AssertionError, so pytest reports a
    failed test; the message names what was awaited, for how long (simulated or wall seconds)
    and what was seen instead."""
