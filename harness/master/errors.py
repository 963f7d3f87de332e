"""The master's own error."""
from __future__ import annotations

from harness.errors import UserError


class MasterError(UserError):
    """The run cannot go on (a loop that does not converge, a failed steady state ...)."""


class RunTimeoutError(MasterError):
    """The run took longer than `run_timeout` (wall clock); `cosim run` exits with 4."""

    exit_status = 4
