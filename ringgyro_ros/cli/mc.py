"""ringgyro_mc: Monte Carlo over manufactured gyros, on Dask distributed.

    ringgyro_mc run SPEC.yaml --out DIR [--workers N | --scheduler ADDRESS] [--force] [--keep-outputs]
                                        [--batch-size N] [--dashboard] [--quiet]
    ringgyro_mc report DIR

``run`` draws ``realisations`` sensors from the spec (:mod:`ringgyro_ros.mc.spec`), runs them over its
workload in batches on a local cluster (one worker process per core by default) or an existing
scheduler, and writes DIR/realisations.csv, DIR/summary.md and DIR/figures/. It is resumable: run it
again after an interruption and it completes only what is missing. ``report`` draws the summary and
figures again from DIR. The library does the work (:mod:`ringgyro_ros.mc`); this module only translates.
"""
from __future__ import annotations

import pathlib
import sys

from ..mc import report, runner, spec
from .common import CliError, CountProgress, Parser, run_main

PROG = 'ringgyro_mc'


def build_parser() -> Parser:
    p = Parser(prog=PROG, description='Monte Carlo over manufactured ring gyros (Dask distributed).')
    sub = p.add_subparsers(dest='command', required=True, metavar='{run,report}')
    r = sub.add_parser('run', help='run (or complete) the Monte Carlo of a spec')
    r.add_argument('spec', type=pathlib.Path, help='SPEC.yaml (docs/montecarlo.md)')
    r.add_argument('--out', type=pathlib.Path, required=True, help='results directory (created; resumable)')
    r.add_argument('--workers', type=int, help='worker processes of the local cluster (default: one per core)')
    r.add_argument('--scheduler', help='address of an existing Dask scheduler instead (tcp://HOST:PORT, or '
                   'tls://HOST:PORT with the certificates of Dask\'s configuration: docs/montecarlo.md)')
    r.add_argument('--dashboard', action='store_true',
                   help='start Dask\'s dashboard on the local cluster (on 127.0.0.1; its address is printed)')
    r.add_argument('--force', action='store_true', help='discard the results in --out (another spec\'s too) first')
    r.add_argument('--keep-outputs', action='store_true',
                   help='also write each realisation\'s Imu stream as a rosbag2 (mcap) in DIR/outputs/')
    r.add_argument('--batch-size', type=int, help='realisations per task (default: about 4 tasks per worker)')
    r.add_argument('--quiet', action='store_true', help='no progress bar or summary line')
    s = sub.add_parser('report', help='draw summary.md and the figures again from a results directory')
    s.add_argument('dir', type=pathlib.Path, help='the results directory of a run')
    return p


def _run(args) -> int:
    if args.scheduler is not None:
        runner.scheduler_security(args.scheduler)       # refuse an unusable address before anything else
    if args.workers is not None and args.scheduler is not None:
        msg = '--workers sets up the local cluster; with --scheduler the cluster has its own workers'
        raise CliError(msg)
    if args.dashboard and args.scheduler is not None:
        msg = '--dashboard starts the local cluster\'s; a --scheduler has its own'
        raise CliError(msg)
    if args.workers is not None and not 1 <= args.workers <= 1024:
        msg = f'--workers must be from 1 to 1024, got {args.workers}'
        raise CliError(msg)
    if args.batch_size is not None and args.batch_size < 1:
        msg = f'--batch-size must be >= 1, got {args.batch_size}'
        raise CliError(msg)
    s = spec.load(args.spec)
    items = 'realisation runs' if s.workload.kind == 'bags' and len(s.workload.bags) > 1 else 'realisations'
    bar = CountProgress(PROG, sys.stderr.isatty() and not args.quiet, items)

    def log(text):
        if not args.quiet:
            bar.done()
            print(f'{PROG}: {text}', file=sys.stderr, flush=True)

    try:
        out = runner.run(s, args.out, workers=args.workers, scheduler=args.scheduler, force=args.force,
                         keep_outputs=args.keep_outputs, batch=args.batch_size, progress=bar.update, log=log,
                         dashboard=args.dashboard, quiet=args.quiet)
    finally:
        bar.done()
    if not args.quiet:
        where = f'at {args.scheduler}' if args.scheduler else 'local'
        plural = 's' if out['workers'] != 1 else ''
        ran = f'{out["runs"]} run now on {out["workers"]} {where} worker{plural}' if out['runs'] else 'none left to run'
        print(f'{PROG}: {out["rows"]} rows ({ran}) in {out["wall_s"]:.1f} s -> {args.out / "realisations.csv"}, '
              f'{out["summary"]}', file=sys.stderr)
    return 0


def _report(args) -> int:
    run, note = runner.reload(args.dir) if (args.dir / 'spec.json').exists() else (None, '')
    path = report.write(args.dir, run, note)
    print(f'{PROG}: {path}', file=sys.stderr)
    return 0


def _body(args) -> int:
    return _run(args) if args.command == 'run' else _report(args)


def main(argv=None) -> int:
    """Entry point of ``ringgyro_mc``; returns the exit code (0 ok, 2 error, 130 interrupted)."""
    return run_main(PROG, build_parser(), _body, argv,
                    interrupted='finished realisations are kept; run the same command again to complete the rest')


if __name__ == '__main__':
    sys.exit(main())
