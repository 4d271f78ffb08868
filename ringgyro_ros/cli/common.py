"""What every command-line tool here shares: argument errors as one line, the parameter
file plus overrides, SIGTERM treated like Ctrl-C, and one error/exit-code policy:
0 ok, 1 a ring faulted (tool-specific), 2 a usage or input error, 130 interrupted."""
from __future__ import annotations

import argparse
import signal
import sys

from .. import config as cfg
from ..errors import RinggyroError


class CliError(RinggyroError):
    """A usage error of a command line."""


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error raises CliError (printed as one line by run_main)."""

    def error(self, message):
        raise CliError(message)


def resolved_values(args) -> dict:
    """Parameters from ``--params-file``, then ``--param NAME:=VALUE``, then ``--fidelity``."""
    flat = cfg.load_params_file(args.params_file) if getattr(args, 'params_file', None) else {}
    overrides = [cfg.parse_override(text) for text in getattr(args, 'param', [])]
    if getattr(args, 'fidelity', None):
        overrides.append(('fidelity', args.fidelity))
    return cfg.resolve(flat, overrides)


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
