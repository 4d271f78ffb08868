"""The one main() of every node here, in Jazzy's idiom.

``rclpy.init()`` (it returns None on Jazzy: no context manager), build the node, spin;
KeyboardInterrupt and ExternalShutdownException end it cleanly with exit code 0;
domain errors (bad parameters) print one line and exit 2; finally ``destroy_node()`` and
``rclpy.try_shutdown()``. A publish that fails because Ctrl-C already shut the context
down mid-callback is part of a clean exit, not an error.

- **Signals.** The first SIGINT ends the spin (rclpy's handler shuts the context down and
  chains to ours, which raises KeyboardInterrupt once). From then on, and once any
  shutdown has begun, SIGINT is ignored: a second Ctrl-C, or a launcher's repeated signal,
  arriving during the clean-up must not kill the process or leave a traceback.
- **Log files.** rcl writes a log file under its logging directory (``ROS_LOG_DIR``, else
  ``ROS_HOME/log``, else ``~/.ros/log``). Where that directory cannot be created or written
  (read-only file system, a path through a file), rclpy's set-up would fail; the node then
  says so in one line and logs to the console only (``--disable-external-lib-logs``).
"""
from __future__ import annotations

import signal
import sys
import tempfile

import rclpy
import rclpy.logging
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from ..errors import RinggyroError

NO_LOG_FILES = '--disable-external-lib-logs'


def _first_sigint(signum, frame):
    """SIGINT handler: interrupt once; every later SIGINT is ignored by the kernel."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def _log_file_args(prog: str, args):
    """``args`` (None: sys.argv), with file logging disabled where the log directory is unusable."""
    argv = list(sys.argv if args is None else args)
    if NO_LOG_FILES in argv:
        return argv
    directory = rclpy.logging.get_logging_directory()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as exc:
        print(f'{prog}: warning: cannot write log files in {directory} ({exc.strerror}); logging to the console '
              'only', file=sys.stderr)
        return [*argv, '--ros-args', NO_LOG_FILES]
    return argv


def spin_main(factory, prog: str, args=None) -> int:
    """Run the node built by ``factory()`` until shutdown; return the exit code.

    The process's main: it installs the SIGINT handling above, and leaves SIGINT ignored for
    the rest of the process's exit.
    """
    signal.signal(signal.SIGINT, _first_sigint)
    node = None
    code = 0
    try:
        try:
            rclpy.init(args=_log_file_args(prog, args))
        except _rclpy.RCLError as exc:
            print(f'{prog}: error: invalid ROS arguments: {str(exc).splitlines()[0]}', file=sys.stderr)
            return 2
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RinggyroError, ParameterException) as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        code = 2
    except _rclpy.RCLError:
        if rclpy.ok():
            raise
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)     # shutting down: a further Ctrl-C is harmless
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
