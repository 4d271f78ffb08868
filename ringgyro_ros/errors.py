"""Domain errors of ringgyro, in one place.

Library code raises these with a complete one-line message; command-line tools print
the message and exit non-zero, the node refuses the parameter with it.
"""


class RinggyroError(Exception):
    """Base class of every error ringgyro raises on purpose."""


class ConfigError(RinggyroError):
    """A parameter, parameter file or parameter combination is invalid or unsafe."""


class ProfileError(RinggyroError):
    """A body-rate profile specification or profile file cannot be used."""


class BagError(RinggyroError):
    """A rosbag2 input or output cannot be used (missing, corrupt, wrong topic or type)."""


class FileError(RinggyroError):
    """A user's file cannot be read or written safely: too large, not text, too deeply nested, the
    disk full, or not a regular file where one would be replaced."""


class ClusterError(RinggyroError):
    """A Dask cluster cannot be reached or used: no scheduler at the address, no worker, a worker that
    cannot run the package's tasks, or one that died too often."""


class ResultsError(RinggyroError):
    """A Monte Carlo results directory cannot be used: another spec's results, another run using it,
    or not a results directory at all."""
