"""What every command-line tool here shares: argument errors as one line, the parameter
file plus overrides, SIGTERM treated like Ctrl-C, and one error/exit-code policy:
0 ok, 1 a ring faulted (tool-specific), 2 a usage or input error, 130 interrupted."""
from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time

from .. import parameters as cfg
from ..errors import RinggyroError


class CliError(RinggyroError):
    """A usage error of a command line."""


class HelpFormatter(argparse.HelpFormatter):
    """argparse's help with each option's default shown, where it has one (not None, off or empty) and
    its help does not already name it."""

    def __init__(self, prog, indent_increment=2, max_help_position=24, width=None):
        if width is None:   # argparse would import shutil for this (3 ms of every start, with bz2 and lzma)
            width = terminal_columns() - 2
        super().__init__(prog, indent_increment, max_help_position, width)

    def _get_help_string(self, action):
        text = action.help or ''
        default = action.default
        if ('%(default)' in text or 'default' in text.lower() or default is None or default is False
                or default == [] or default == argparse.SUPPRESS or isinstance(action, argparse._HelpAction)):
            return text
        return f'{text} (default: %(default)s)'


def terminal_columns() -> int:
    """The terminal's width in columns as ``shutil.get_terminal_size`` gives it: ``COLUMNS`` if set, else
    standard output's terminal, else 80."""
    try:
        columns = int(os.environ['COLUMNS'])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns
        except (AttributeError, ValueError, OSError):
            columns = 0
    return columns if columns > 0 else 80


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error raises CliError (printed as one line by run_main), and the help
    shows the defaults (:class:`HelpFormatter`)."""

    def __init__(self, *args, formatter_class=HelpFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)

    def error(self, message):
        raise CliError(message)


def resolved_values(args) -> dict:
    """Parameters from ``--params-file``, then ``--param NAME:=VALUE``, then ``--fidelity``."""
    flat = cfg.load_params_file(args.params_file) if getattr(args, 'params_file', None) else {}
    overrides = [cfg.parse_override(text) for text in getattr(args, 'param', [])]
    if getattr(args, 'fidelity', None):
        overrides.append(('fidelity', args.fidelity))
    return cfg.resolve(flat, overrides)


class Progress:
    """A progress bar on stderr, redrawn at most twice a second: done and total [s], the speed
    against real time and the time still to go; silent unless ``enabled`` (a terminal)."""

    WIDTH = 30
    PERIOD_S = 0.5

    def __init__(self, prog: str, enabled: bool, what: str = 'simulated'):
        self.prog = prog
        self.enabled = enabled
        self.what = what
        self._last = -math.inf
        self._shown = False

    def update(self, done_s: float, total_s: float, wall_s: float) -> None:
        now = time.monotonic()
        if not self.enabled or (now - self._last < self.PERIOD_S and done_s < total_s):
            return
        self._last = now
        frac = min(1.0, done_s / total_s) if total_s > 0 else 1.0
        speed = done_s / wall_s if wall_s > 0 else math.inf
        eta = (total_s - done_s) / speed if speed > 0 else math.inf
        bar = '#' * int(frac * self.WIDTH)
        print(f'\r[{bar:<{self.WIDTH}}] {self._text(done_s, total_s, speed, eta)} ', end='', file=sys.stderr,
              flush=True)
        self._shown = True

    def _text(self, done, total, speed, eta) -> str:
        return f'{done:.1f} / {total:g} s {self.what}, {speed:.1f}x real time, {eta:.0f} s to go'

    def done(self) -> None:
        if self._shown:
            print(file=sys.stderr, flush=True)
            self._shown = False


class CountProgress(Progress):
    """The progress bar of a count of things (``what``, e.g. realisations): done and total, the rate per
    second and the time still to go."""

    def _text(self, done, total, speed, eta) -> str:
        left = f'{eta:.0f} s to go' if math.isfinite(eta) else 'time to go unknown'
        return f'{done:.0f} / {total:.0f} {self.what}, {speed:.3g}/s, {left}'


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run_main(prog: str, parser, body, argv=None, interrupted: str = 'no output written') -> int:
    """Parse ``argv`` and run ``body(args) -> exit code`` under the shared error policy."""
    signal.signal(signal.SIGTERM, _interrupt)   # clean up temporary files as on Ctrl-C
    try:
        return body(parser.parse_args(argv))
    except RinggyroError as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{prog}: interrupted; {interrupted}', file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into `head`
        return 0
