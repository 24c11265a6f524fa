"""The project's exception hierarchy.

Every error a user can cause derives from :class:`LfwError`, a ``ValueError``, so the
command line turns it into a message and exit code 2 instead of a traceback. The classes
take one message string, which keeps them picklable across joblib's process boundary.
"""


class LfwError(ValueError):
    """Base class of every error lfwbatch raises on bad input or usage."""


class MachineSheetError(LfwError):
    """A machine parameter sheet is malformed: names the key and what is allowed."""


class RecordingError(LfwError):
    """A recording cannot be read or breaks the data contract."""


class ChannelMapError(LfwError):
    """A channel map (TOML) is malformed or names an unknown unit."""


class SimulationError(LfwError):
    """A simulation failed numerically (NaN, inf, pressures out of range)."""


class LimitsError(LfwError):
    """A residual-limits database is missing, incompatible or cannot be built."""


class WriteError(LfwError):
    """A file could not be written (a full disk, permissions): the output folder's fault,
    not the input's."""


class Interrupted(BaseException):
    """A batch was stopped by a signal (SIGTERM, SIGINT): its workers are stopped and its
    temporary files removed; the command line exits with 128 + ``signum``. Not an
    ``Exception``, so no ``except Exception`` on the way swallows it."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    def __str__(self) -> str:
        import signal

        return f"stopped by {signal.Signals(self.signum).name}"
