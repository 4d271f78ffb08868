"""The one main() of every node here, in Jazzy's idiom.

``rclpy.init()`` (it returns None on Jazzy: no context manager), build the node, spin;
KeyboardInterrupt and ExternalShutdownException end it cleanly with exit code 0;
domain errors (bad parameters) print one line and exit 2; finally ``destroy_node()`` and
``rclpy.try_shutdown()``. A publish that fails because Ctrl-C already shut the context
down mid-callback, or a binding call whose argument conversion the KeyboardInterrupt broke
into (pybind11 reports it as a RuntimeError), is part of a clean exit, not an error.

- **Signals.** SIGINT and SIGTERM are reset first thing (a shell's ``&`` leaves SIGINT
  ignored in the child). During start-up (``rclpy.init`` and the node's construction) a
  SIGINT is only recorded: the node is built whole, then destroyed at once without
  spinning, so no half-built node is left for the middleware to tear down at interpreter
  exit; a SIGTERM during start-up ends the process at once (its default). Once the node is
  built, rclpy's handlers are installed: the first SIGINT ends the spin (rclpy's handler
  shuts the context down and chains to ours, which raises KeyboardInterrupt once), a
  SIGTERM shuts the context down (ExternalShutdownException). From then on, and once any
  shutdown has begun, SIGINT is ignored: a second Ctrl-C, or a launcher's repeated signal,
  arriving during the clean-up must not kill the process or leave a traceback.
- **Shutdown watchdog.** The clean-up (``destroy_node``: rcl_node_fini, the middleware's
  destroy_participant; ``try_shutdown``) has SHUTDOWN_TIMEOUT_S to finish. Past it a
  watchdog thread prints one line and ends the process with os._exit(SHUTDOWN_TIMEOUT_CODE),
  whatever the middleware is doing. A clean-up that loops in C while holding the GIL would
  starve that thread, so faulthandler's C-level timer (it needs no GIL) stands behind it,
  BACKSTOP_S later: it dumps the threads' stacks to stderr and exits with code 1. Neither
  covers the interpreter's own finalisation after spin_main has returned.
- **Readiness.** If the environment names a file in READY_FILE_ENV, the node touches it once
  it is built and its signal handlers are installed (``scripts/run`` starts the publishers
  that drive it only then).
- **Log files.** rcl writes a log file under its logging directory (``ROS_LOG_DIR``, else
  ``ROS_HOME/log``, else ``~/.ros/log``). Where that directory cannot be created or written
  (read-only file system, a path through a file), rclpy's set-up would fail; the node then
  says so in one line and logs to the console only (``--disable-external-lib-logs``).
"""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
import tempfile
import threading

import rclpy
import rclpy.logging
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions, install_signal_handlers

from ..errors import RinggyroError

NO_LOG_FILES = '--disable-external-lib-logs'
SHUTDOWN_TIMEOUT_S = 5.0
"""Longest the node's clean-up may take before the watchdog ends the process [s]."""
SHUTDOWN_TIMEOUT_CODE = 3
"""Exit code of a process whose clean-up the watchdog cut short."""
BACKSTOP_S = 2.0
"""Delay of faulthandler's exit after the watchdog's deadline [s] (a clean-up holding the GIL)."""
READY_FILE_ENV = 'RINGGYRO_READY_FILE'


class _StartUp:
    """SIGINT handler during start-up: records the signal; the caller stops once the node is built."""

    def __init__(self):
        self.stopped = False

    def __call__(self, signum, frame):
        self.stopped = True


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


class _Watchdog:
    """Ends the process if the clean-up outlives SHUTDOWN_TIMEOUT_S (module docstring)."""

    def __init__(self, prog: str, timeout_s: float = SHUTDOWN_TIMEOUT_S):
        self._done = threading.Event()
        self._prog = prog
        self._timeout_s = timeout_s
        faulthandler.dump_traceback_later(timeout_s + BACKSTOP_S, exit=True)
        threading.Thread(target=self._watch, name='shutdown-watchdog', daemon=True).start()

    def _watch(self) -> None:
        if not self._done.wait(self._timeout_s):
            os.write(2, (f'{self._prog}: error: the middleware\'s clean-up did not finish within '
                         f'{self._timeout_s:g} s; exiting without it\n').encode())
            os._exit(SHUTDOWN_TIMEOUT_CODE)

    def cancel(self) -> None:
        self._done.set()
        faulthandler.cancel_dump_traceback_later()


def _mark_ready(prog: str) -> None:
    path = os.environ.get(READY_FILE_ENV)
    if path:
        try:
            with open(path, 'a'):
                pass
        except OSError as exc:
            print(f'{prog}: warning: cannot write the readiness file {path}: {exc.strerror}', file=sys.stderr)


def spin_main(factory, prog: str, args=None) -> int:
    """Run the node built by ``factory()`` until shutdown; return the exit code.

    The process's main: it installs the signal handling above, and leaves SIGINT ignored for
    the rest of the process's exit.
    """
    start_up = _StartUp()
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, start_up)
    node = None
    code = 0
    try:
        try:
            rclpy.init(args=_log_file_args(prog, args), signal_handler_options=SignalHandlerOptions.NO)
        except _rclpy.RCLError as exc:
            print(f'{prog}: error: invalid ROS arguments: {str(exc).splitlines()[0]}', file=sys.stderr)
            return 2
        node = factory()
        signal.signal(signal.SIGINT, _first_sigint)
        install_signal_handlers(SignalHandlerOptions.ALL)
        if start_up.stopped:
            raise KeyboardInterrupt
        _mark_ready(prog)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RinggyroError, ParameterException) as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        code = 2
    except RuntimeError:
        # rcl's errors once Ctrl-C has shut the context down mid-callback, and pybind11's "Unable to convert
        # call argument" that the KeyboardInterrupt becomes when it is raised inside a binding's argument
        # conversion (a subscription's take_message under load): the signal's, a clean exit
        if rclpy.ok():
            raise
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)     # shutting down: a further Ctrl-C is harmless
        watchdog = _Watchdog(prog)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        watchdog.cancel()
    return code
