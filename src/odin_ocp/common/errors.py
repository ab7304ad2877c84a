"""Exception types shared by every stage of odin_ocp.

Every error a user can cause (a bad file, an infeasible problem, a solver that did
not converge) derives from :class:`OdinError`; the command line prints its message
as one line and exits non-zero.
"""


class OdinError(Exception):
    """Base class of every error odin_ocp reports to a user."""


class VehicleFileError(OdinError, ValueError):
    """A vehicle file is malformed: names the file, the field and what is wrong."""


class ScheduleError(OdinError, ValueError):
    """A thrust schedule is malformed or exceeds the vehicle's limits."""


class ThrusterTableError(OdinError, ValueError):
    """A thrust or voltage lies outside a thruster's voltage-to-thrust table."""


class RunFileError(OdinError, ValueError):
    """A run (measurement) file is malformed."""


class LogFileError(OdinError, ValueError):
    """A vehicle log (ROS bag, ArduSub log) cannot be read or does not fit its map: names the log
    and the topic or message."""


class MapFileError(OdinError, ValueError):
    """A log map file (which run column comes from which topic) is malformed: names the file and field."""


class ProblemFileError(OdinError, ValueError):
    """An optimal-control problem file is malformed."""


class SolverError(OdinError, RuntimeError):
    """A numerical solver failed (did not converge, infeasible problem)."""


class IdentifiabilityError(OdinError, ValueError):
    """An effect cannot be identified from the given runs."""


class OutputError(OdinError, ValueError):
    """An output path cannot be used: not a directory, not writable, or holding a user's files."""


class SizeError(OdinError, ValueError):
    """A job would make more samples than fit in memory (a huge duration, a tiny step)."""


class OdinWarning(UserWarning):
    """Something a user should look at that does not stop the work (a value far outside what
    is plausible); the command line prints it as one line ``odin-ocp CMD: warning: ...``."""
