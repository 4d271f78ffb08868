"""ringgyro_analyze: the paper's section 4 results (Figs. 4-13) as figures and data.

    ringgyro_analyze SUBCOMMAND [--params-file F] [--param NAME:=VALUE ...] [--out DIR]

Subcommands: frequencies, amplitude-ratio, time-response, phase, poincare, and
reproduce (all of them plus DIR/report.md). Each writes PNG figures (labelled axes with
units, titles naming the model) and the CSV data behind them into DIR. Files are written
to a temporary directory inside DIR and moved into place when the subcommand completes.
allan, match, bode and linearity: the sensor's noise and response; datasheet: the standard
tests of IEEE Std 952 / 1431 on the configured sensor, DIR/datasheet.md and DIR/datasheet.csv
(quantity,axis,measured,expected,unit,sigma) with figures (docs/datasheet.md). allan and datasheet also
write Kalibr's DIR/imu.yaml (the configured model's closed forms; not with allan --input: a recording's
model is unknown) and DIR/imu_measured.yaml (the Allan fit) (docs/timing.md). whole-angle: the configured
ring run in sense.mode whole_angle (set here), its drift against the pattern angle over one turn and its
dead zone, DIR/angle_drift.csv (pattern_angle_deg,drift_rad_s,expected_drift_rad_s), DIR/lock_in.csv
(input_rate_rad_s,measured_rate_rad_s) and their figures, beside the closed forms (docs/whole_angle.md).
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import pathlib
import re
import shutil
import sys
import time

import numpy as np

from .. import files
from .. import parameters as cfg
from ..analysis import run
from ..physics.drive_modes import OpenLoopDrive
from ..physics.samples import IMU_TOPIC
from ..physics.sense_modes.open_loop import OpenLoopSense
from ..physics.sense_modes.whole_angle import WholeAngleSense
from .common import CliError, Parser, resolved_values, run_main
from .common import Progress as Bar

PROG = 'ringgyro_analyze'
DEFAULT_TOPIC = '/' + IMU_TOPIC
"""allan --input's Imu topic in a bag when --topic is not given."""
SUBCOMMANDS = ('frequencies', 'amplitude-ratio', 'time-response', 'phase', 'poincare', 'reproduce', 'allan', 'match',
               'bode', 'linearity', 'datasheet', 'whole-angle')


def build_parser():
    p = Parser(prog=PROG, description="Reproduce the paper's section 4 results from the model; "
               'allan: the noise figures of the sensor (IEEE Std 952); datasheet: the standard tests '
               '(IEEE Std 952 / 1431) of the configured sensor.')
    p.add_argument('command', choices=SUBCOMMANDS)
    p.add_argument('--params-file', type=pathlib.Path, help='ROS 2 parameters file of ring_gyro')
    p.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE', help='override a parameter')
    p.add_argument('--out', type=pathlib.Path, default=pathlib.Path('.'),
                   help='output directory (created; default: the current directory)')
    a = p.add_argument_group('allan')
    a.add_argument('--duration', type=float, default=600.0,
                   help='allan: simulated static time after 1 s of settling [s] (default 600)')
    a.add_argument('--fidelity', dest='allan_fidelity', choices=['carrier', 'envelope'], default=None,
                   help='allan: fidelity of the static simulation (default envelope: 10 min in under a second); '
                   'datasheet: of every test but the vibration test, which runs the carrier (default: the '
                   'configured fidelity); whole-angle: of its runs (default envelope: its slow slips in seconds)')
    a.add_argument('--input', type=pathlib.Path,
                   help='allan: analyse this ringgyro_sim CSV or rosbag2 directory instead of simulating')
    a.add_argument('--topic', help=f'allan: the Imu topic in --input bag (default {DEFAULT_TOPIC})')
    m = p.add_argument_group('match')
    m.add_argument('--arw', type=float, help='match: target angle random walk [deg/sqrt(h)]')
    m.add_argument('--bias-instability', type=float, help='match: target bias instability [deg/h]')
    m.add_argument('--rrw', type=float, default=0.0, help='match: target rate random walk [deg/h/sqrt(h)] (0: none)')
    m.add_argument('--output', type=pathlib.Path, help='match: the parameters file to write (the input ones + noise)')
    d = p.add_argument_group('datasheet (sizes of the tests; docs/datasheet.md)')
    d.add_argument('--quick', action='store_true',
                   help='datasheet: small runs (about 6 s with --fidelity envelope, 1 min carrier)')
    for flag, kind, what in DATASHEET_OPTIONS:
        d.add_argument(flag, type=kind, default=None, help=f'datasheet: {what}')
    return p


DATASHEET_OPTIONS = (
    ('--allan-duration', float, 'the static Allan record [s] (default 600; quick 100)'),
    ('--average', float, 'averaging window of every rate-table level, tumble position, vibration run and '
     'turn-on start [s] (default 1; quick 0.25)'),
    ('--starts', int, 'starts of the turn-on test (default 32; quick 12)'),
    ('--temperature-span', float, 'the ramp runs from reference_k - span to reference_k + span [K] (default 20; '
     'quick 3)'),
    ('--temperature-rate', float, 'the ambient ramp rate [K/s] (default 0.5; quick 1)'),
    ('--vibration-hz', float, 'the vibration sine frequency [Hz] (default 200)'),
    ('--vibration-amplitude', float, 'the vibration sine amplitude [m/s^2] (default 49.03, 5 g)'),
)
DATASHEET_FIELDS = {'--allan-duration': 'allan_s', '--average': 'average_s', '--starts': 'starts',
                    '--temperature-span': 'temperature_span_k', '--temperature-rate': 'temperature_rate_k_s',
                    '--vibration-hz': 'vibration_hz', '--vibration-amplitude': 'vibration_m_s2'}


def _option_value(args, flag):
    return getattr(args, flag.lstrip('-').replace('-', '_'))


class Progress:
    """A one-line progress display on a terminal; silent otherwise."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.t0 = time.perf_counter()

    def stage(self, k, n, name):
        if self.enabled:
            print(f'\r[{k}/{n}] {name:<16} {time.perf_counter() - self.t0:6.1f} s', end='', file=sys.stderr,
                  flush=True)

    def sweep(self, done, total):
        if self.enabled:
            bar = '#' * int(30 * done / total)
            print(f'\r  amplitude-ratio [{bar:<30}] {done}/{total}', end='', file=sys.stderr, flush=True)

    def done(self):
        if self.enabled:
            print(file=sys.stderr)


STALE_PARTIAL = re.compile(r'\.partial-(?P<pid>\d+)')


@contextlib.contextmanager
def staged_output(out: pathlib.Path):
    """A hidden directory ``.partial-PID`` inside ``out`` to write into; its files are moved into
    ``out`` only when the block completes, and it is removed either way. A write error (disk
    full) is one line; nothing partial is left, nor ``out`` itself if it was created for this run.
    A ``.partial-PID`` of a killed run is removed first. A name in ``out`` that is not a regular
    file (a device, a link, a directory) is never replaced."""
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        files.remove_stale(out, STALE_PARTIAL)
        tmp = out / f'.partial-{os.getpid()}'
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
    except OSError as exc:
        msg = f'cannot write in {out}: {exc.strerror}'
        raise CliError(msg) from None
    try:
        try:
            yield tmp
            produced = sorted(tmp.iterdir())
            for f in produced:
                target = out / f.name
                if target.is_symlink() or (target.exists() and not target.is_file()):
                    msg = f'{target} exists and is not a regular file; refusing to replace it'
                    raise CliError(msg)
            for f in produced:
                os.replace(f, out / f.name)
        except OSError as exc:
            msg = f'cannot write in {out}: {exc.strerror or exc}'
            raise CliError(msg) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if created:
            with contextlib.suppress(OSError):
                out.rmdir()             # only if empty: nothing of anyone else's is removed
        raise
    shutil.rmtree(tmp, ignore_errors=True)


def run_allan(args, config, out: pathlib.Path) -> dict:
    """``allan``: simulate a static run (or read --input), write the Allan deviation, figures and Kalibr's
    imu.yaml (simulated only) and imu_measured.yaml."""
    from ..analysis import allan, kalibr

    analytic = None
    if args.topic is not None and args.input is None:
        msg = '--topic names the Imu topic of an --input bag; without --input allan simulates the sensor'
        raise CliError(msg)
    if args.input is None:
        if not (math.isfinite(args.duration) and args.duration >= 10.0):
            msg = f'--duration must be at least 10 s for an Allan deviation, got {args.duration!r}'
            raise CliError(msg)
        if not config.noise.enabled:
            msg = 'noise.enabled is false: a noise-free sensor has no Allan deviation'
            raise CliError(msg)
        samples = args.duration * config.output_rate_hz
        if samples > allan.MAX_SAMPLES:
            msg = (f'--duration {args.duration:g} s at {config.output_rate_hz:g} Hz is {samples:.3g} samples per axis; '
                   f'an Allan analysis here holds at most {allan.MAX_SAMPLES} '
                   f'(--duration up to {allan.MAX_SAMPLES / config.output_rate_hz:g} s at this output_rate_hz)')
            raise CliError(msg)
        config = dataclasses.replace(config, fidelity=args.allan_fidelity or 'envelope')
        bar = Bar(PROG, sys.stderr.isatty())
        try:
            tau0, data, sensor = allan.simulate_static(config, args.duration, progress=bar.update)
        finally:
            bar.done()
        ring = sensor.designs[0]
        thermal, pickoff = ring.angle_random_walk()
        taus = allan.tau_grid(len(next(iter(data.values()))), tau0)
        analytic = (taus, np.sqrt(ring.sense.allan_variance(ring, taus)))   # through the configured sense mode
        title = (f'Allan deviation, {args.duration:g} s static, {config.fidelity} fidelity, seed {sensor.seed}\n'
                 f'analytic ({ring.sense.describe(ring.config)}): thermomechanical N = {thermal:.3g}, pickoff '
                 f'{pickoff:.3g} rad/s/√Hz')
    else:
        try:
            if args.input.is_dir():
                tau0, data = allan.read_bag(args.input, args.topic or DEFAULT_TOPIC)
            else:
                tau0, data = allan.read_csv(args.input)
        except OSError as exc:                      # (the readers' own FileError passes: one line)
            msg = f'cannot read {args.input}: {exc.strerror}'
            raise CliError(msg) from None
        except ValueError as exc:
            raise CliError(str(exc)) from None
        title = f'Allan deviation of {args.input.name}'
        moving = allan.motion(tau0, data)
        if moving is not None:
            print(f'{PROG}: warning: {args.input} is not static: the {allan.STATIC_WINDOW_S:g} s means of its '
                  f'{moving[0]} rate span {moving[1]:.3g} rad/s (a static record\'s stay within '
                  f'{allan.STATIC_SPAN_RAD_S:g} rad/s); its Allan figures describe the motion, not the sensor',
                  file=sys.stderr)
    n_samples = len(next(iter(data.values()))) if data else 0
    lost = int(np.count_nonzero(np.isnan(next(iter(data.values()))))) if data else 0
    if lost:
        print(f'{PROG}: {lost} of {n_samples} samples lost: the Allan deviation averages the clusters they leave '
              f'whole, on the grid of the true sampling instants ({tau0:.9g} s)', file=sys.stderr)
    with staged_output(out) as tmp:
        try:
            fits = run.allan(tmp, tau0, data, analytic, title)
        except ValueError as exc:
            raise CliError(str(exc)) from None
        # Kalibr's files: the model's closed forms only of the simulated sensor (a recording's model is unknown)
        _, why = kalibr.write_files(tmp, 1.0 / tau0, title.replace('\n', ' '),
                                    designs=sensor.designs if args.input is None else None,
                                    fits=fits, duration_s=n_samples * tau0)
    if why:
        print(f'{PROG}: {why}', file=sys.stderr)
    for axis, f in fits.items():
        b = (f'B = {f.bias_instability_rad_s:.4g} rad/s ({f.bias_instability_deg_h:.4g} deg/h) at tau = '
             f'{f.tau_min_s:.3g} s' if math.isfinite(f.bias_instability_rad_s) else
             f'B: no floor up to tau = {f.tau_min_s:.3g} s (still falling; simulate longer)')
        k = (f'K = {f.rrw_rad_s2_rthz:.4g} rad/s/sqrt(s)' if math.isfinite(f.rrw_rad_s2_rthz) else
             'K: no +1/2 slope')
        print(f'{axis}: N = {f.arw_rad_s_rthz:.4g} rad/s/sqrt(Hz) ({f.arw_deg_rt_h:.4g} deg/sqrt(h)), {b}, {k}')
    return fits


def run_match(args, config) -> None:
    """``match``: choose the electronics noise for the targets and write a parameters file."""
    if args.arw is None or args.bias_instability is None or args.output is None:
        msg = 'match needs --arw DEG_PER_RT_H, --bias-instability DEG_PER_H and --output FILE.yaml'
        raise CliError(msg)
    directory = args.output.parent if str(args.output.parent) else pathlib.Path('.')
    if not directory.is_dir():
        msg = f'output directory {directory} does not exist'
        raise CliError(msg)
    output = files.AtomicOutput(args.output, 'parameters file')     # refused now, not after the long run
    if output.streamed:
        output.discard()
        msg = f'--output {args.output} is not a regular file; match writes a parameters file to be read back'
        raise CliError(msg)
    try:
        _match_into(args, config, output)
    finally:
        output.discard()


def _match_into(args, config, output) -> None:
    """The long part of ``match``, written into ``output`` (an open AtomicOutput)."""
    from ..analysis import match

    def report(i, m):
        print(f'  pass {i}: N = {m.arw_deg_rt_h:.4g} deg/sqrt(h), B = {m.bias_instability_deg_h:.4g} deg/h',
              file=sys.stderr)

    result = match.match(config, args.arw, args.bias_instability, args.rrw, progress=report)
    values = dict(resolved_values(args))
    values.update(result.values)
    m = result.measured
    header = (f'ringgyro_analyze match --arw {args.arw:g} --bias-instability {args.bias_instability:g} '
              f'--rrw {args.rrw:g}\n'
              f'measured on static simulations (envelope, seed 1): N = {m.arw_deg_rt_h:.4g} deg/sqrt(h) over '
              f'{match.ARW_RUN_S:g} s at {config.output_rate_hz:g} Hz, B = {m.bias_instability_deg_h:.4g} deg/h '
              f'over {result.duration_s:.0f} s at {match.VERIFY_RATE_HZ:g} Hz\n'
              f'thermomechanical floor of this ring: '
              f'{math.degrees(result.thermal_arw_rad_s_rthz) * 60:.4g} deg/sqrt(h)')
    text = cfg.params_file_text(values, header)
    output.write(text.encode())
    output.commit()
    print(f'N = {m.arw_deg_rt_h:.4g} deg/sqrt(h) (target {args.arw:g}), B = {m.bias_instability_deg_h:.4g} deg/h '
          f'(target {args.bias_instability:g}); noise.pickoff_density_m_rthz = '
          f'{result.values["noise.pickoff_density_m_rthz"]:.4g}, noise.bias_instability_rad_s = '
          f'{result.values["noise.bias_instability_rad_s"]:.4g}'
          + (f'; K = {math.degrees(m.rrw_rad_s2_rthz) * 3600 * 60:.4g} deg/h/sqrt(h) (target {args.rrw:g})'
             if args.rrw else '') + f' -> {args.output}')


def datasheet_command(args) -> str:
    """The command line that reproduces this datasheet (for its header)."""
    import shlex

    parts = [PROG, 'datasheet']
    if args.params_file:
        parts += ['--params-file', str(args.params_file)]
    for text in args.param:
        parts += ['--param', text]
    if args.allan_fidelity:
        parts += ['--fidelity', args.allan_fidelity]
    if args.quick:
        parts.append('--quick')
    for flag, _, _ in DATASHEET_OPTIONS:
        value = _option_value(args, flag)
        if value is not None:
            parts += [flag, f'{value:g}']
    return shlex.join(parts)


def run_datasheet(args, config, out: pathlib.Path) -> list:
    """``datasheet``: every standard test on the configured sensor; datasheet.md, datasheet.csv and figures
    moved into ``out`` when all is done."""
    from ..analysis import datasheet
    from ..errors import ConfigError

    if args.input is not None:
        msg = '--input belongs to the allan subcommand: datasheet simulates the configured sensor'
        raise CliError(msg)
    if args.allan_fidelity:
        config = dataclasses.replace(config, fidelity=args.allan_fidelity)
    changes = {DATASHEET_FIELDS[flag]: _option_value(args, flag) for flag, _, _ in DATASHEET_OPTIONS
               if _option_value(args, flag) is not None}
    sizes = datasheet.Durations.quick(**changes) if args.quick else datasheet.Durations(**changes)
    config = datasheet.prepared(config)
    try:
        sizes.validate(config)
    except ConfigError as exc:
        raise CliError(str(exc)) from None
    progress = Progress(sys.stderr.isatty())
    with staged_output(out) as tmp:
        results = datasheet.run(config, sizes, stage=progress.stage)
        progress.done()
        names = datasheet.write(tmp, config, results, sizes, datasheet_command(args))
    return names


def run_whole_angle(args, config, out: pathlib.Path) -> dict:
    """``whole-angle``: the configured z ring in sense.mode whole_angle (this verb's mode: :func:`_body` sets
    it), its drift against the pattern angle and its dead zone (:mod:`..analysis.whole_angle`), files moved into
    place when complete."""
    from ..analysis import whole_angle
    from ..errors import ConfigError

    if args.input is not None:
        msg = '--input belongs to the allan subcommand: whole-angle simulates the configured sensor'
        raise CliError(msg)
    try:
        ring = whole_angle.ring_config(config, 'z', args.allan_fidelity or WHOLE_ANGLE_FIDELITY)
    except ConfigError as exc:
        raise CliError(f'whole-angle: {exc}') from None
    progress = Progress(sys.stderr.isatty())
    try:
        with staged_output(out) as tmp:
            summary = whole_angle.write(tmp, ring, progress=lambda k, n: progress.stage(k, n, 'lock-in sweep'))
    finally:
        progress.done()
    print(f'drift: amplitude {summary["drift_amplitude_rad_s"]:.5g} rad/s at {summary["drift_axis_deg"]:.3f} deg '
          f'(closed form {summary["expected_drift_amplitude_rad_s"]:.5g} rad/s at '
          f'{summary["expected_drift_axis_deg"]:.3f} deg), turned at {summary["turn_rate_rad_s"]:.4g} rad/s')
    print(f'lock-in threshold: {summary["lock_in_threshold_rad_s"]:.5g} rad/s by Adler\'s law from the sweep '
          f'(closed form {summary["expected_lock_in_threshold_rad_s"]:.5g} rad/s)')
    print(f'{PROG}: whole-angle -> {out}', file=sys.stderr)
    return summary


WHOLE_ANGLE_FIDELITY = 'envelope'
"""whole-angle's runs without --fidelity: the slip periods near the threshold are tens of seconds."""


def execute_one(command, config, out: pathlib.Path) -> dict:
    """``bode`` / ``linearity``: the sensor's response to rate (noise off), files moved into place
    when complete."""
    with staged_output(out) as tmp:
        result = (run.bode if command == 'bode' else run.linearity)(config, tmp)
    for key, value in result.items():
        print(f'{key}: {value:.6g}')
    return result


def execute(command, config, out: pathlib.Path, progress: Progress) -> dict:
    steps = {
        'frequencies': lambda d: run.frequencies(config, d),
        'amplitude-ratio': lambda d: run.amplitude_ratio(config, d, progress=progress.sweep),
        'time-response': lambda d: run.time_response(config, d),
        'phase': lambda d: run.phase(config, d),
        'poincare': lambda d: run.poincare(config, d),
    }
    names = list(steps) if command == 'reproduce' else [command]
    with staged_output(out) as tmp:
        results = {}
        for k, name in enumerate(names, start=1):
            progress.stage(k, len(names), name)
            results[name.replace('-', '_')] = steps[name](tmp)
        if command == 'reproduce':
            run.report(config, tmp, results)
        progress.done()
    return results


def _body(args) -> int:
    foreign = {'match': ('--arw', '--bias-instability', '--output')}
    if args.command != 'match' and (args.arw is not None or args.bias_instability is not None or args.output):
        msg = f'{", ".join(foreign["match"])} belong to the match subcommand, not {args.command}'
        raise CliError(msg)
    given = [flag for flag, _, _ in DATASHEET_OPTIONS if _option_value(args, flag) is not None]
    given += ['--quick'] if args.quick else []
    if args.command != 'datasheet' and given:
        msg = f'{", ".join(given)} belong to the datasheet subcommand, not {args.command}'
        raise CliError(msg)
    if args.allan_fidelity and args.command not in ('allan', 'datasheet', 'whole-angle'):
        msg = (f'--fidelity belongs to the allan, datasheet and whole-angle subcommands, not {args.command} '
               '(use --param fidelity:=...)')
        raise CliError(msg)
    values = resolved_values(args)
    if args.command == 'whole-angle':
        values = {**values, 'sense.mode': WholeAngleSense.name}    # the verb's mode (the pattern's own settings)
    config = cfg.sensor_config(values)
    if args.command == 'datasheet':
        names = run_datasheet(args, config, args.out)
        print(f'{PROG}: datasheet -> {args.out} ({", ".join(names)})', file=sys.stderr)
        return 0
    if args.command == 'allan':
        run_allan(args, config, args.out)
        print(f'{PROG}: allan -> {args.out}', file=sys.stderr)
        return 0
    if args.command == 'match':
        run_match(args, config)
        return 0
    if args.command == 'whole-angle':
        run_whole_angle(args, config, args.out)
        return 0
    if args.command in ('bode', 'linearity'):
        execute_one(args.command, config, args.out)
        return 0
    # the paper's figures are of its deterministic model, operated as it is (drive and sense open
    # loop, fixed drive frequencies): its reproduction runs noise-free and with the loops open
    loops = dataclasses.replace(config.loops, drive_mode=OpenLoopDrive.name, sense_mode=OpenLoopSense.name)
    config = dataclasses.replace(config, noise=dataclasses.replace(config.noise, enabled=False), loops=loops)
    execute(args.command, config, args.out, Progress(sys.stderr.isatty()))
    print(f'{PROG}: {args.command} -> {args.out}', file=sys.stderr)
    return 0


def main(argv=None) -> int:
    """Entry point of ``ringgyro_analyze``; 0 ok, 2 error."""
    return run_main(PROG, build_parser(), _body, argv, interrupted='nothing written')


if __name__ == '__main__':
    sys.exit(main())
