"""ringgyro_sim: the virtual gyroscope offline, on a body-rate profile (with a specific force and an
ambient temperature where a CSV profile has them: :mod:`ringgyro_ros.formats.csv_profiles`), to CSV.

    ringgyro_sim --params-file config/ringgyro.yaml [--param NAME:=VALUE ...]
                 --profile SPEC --duration SECONDS [--out FILE.csv]
                 [--bag DIR [--storage mcap|sqlite3] [--truth-topic NAME] [--force]]
                 [--fidelity carrier|envelope] [--raw FILE]

No ROS graph is involved. The CSV has one row per output sample that the sensor's clock keeps
(``timing.*``: lost samples have no row), ``t_s`` its stamp; every column is named with its unit.
Where the clock is not the identity a ``sample_time_s`` column after ``t_s`` gives the true
sampling instant (at the defaults it would equal ``t_s`` and the file is as without a clock).
Files are written through :class:`ringgyro_ros.files.AtomicOutput`: a
temporary name moved into place when complete, so an interrupted or failed run (a full disk
included) never leaves a file that looks finished; a character device or FIFO is written
straight through and never replaced. A run whose output would not fit the free space is
refused after its first chunk.

``--bag DIR`` (with or without ``--out``) writes the same kept samples as a rosbag2, as
``ringgyro_bag convert`` writes its output (:class:`ringgyro_ros.bag.convert.BagOutput`,
:class:`ringgyro_ros.bag.bagio.AtomicBagWriter`: atomic, an existing DIR refused without ``--force``):
``/imu/data_raw``, ``/ring_state`` and the truth topic (``--truth-topic``, default
:data:`DEFAULT_TRUTH_TOPIC`), the profile's body rate at each kept sample's true sampling instant.
The bag's epoch is :data:`BAG_EPOCH_S` (the largest stamp offset, so every stamp is positive): a
message's stamp is BAG_EPOCH_S plus the CSV's ``t_s``, a truth message's the epoch plus the instant.
"""
from __future__ import annotations

import argparse
import math
import os
import pathlib
import sys
import time

import numpy as np

from .. import files, kernel
from .. import parameters as cfg
from ..formats.csv_profiles import parse_profile
from ..formats.display import rates_header, rates_row
from ..physics.inputs import AMBIENT
from ..physics.profiles import MAX_DURATION_S
from ..physics.quantities import TEMPERATURE
from ..physics.samples import Status, csv_columns, csv_fields
from ..physics.sensor import GyroSensor
from ..physics.timing import STAMP_OFFSET_MAX_S
from .common import CliError, Parser, Progress, resolved_values, run_main

PROG = 'ringgyro_sim'
DEFAULT_TRUTH_TOPIC = '/imu/truth'
"""The --bag truth topic without --truth-topic."""
BAG_EPOCH_S = STAMP_OFFSET_MAX_S
"""The --bag stamps' origin [s of bag time]: the sensor's start, late enough that a negative
timing.stamp_offset_s gives no stamp before 0."""


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog=PROG, description='Simulate the ring gyroscope offline on a body-rate profile.')
    p.add_argument('--params-file', type=pathlib.Path,
                   help='ROS 2 parameters file of the node ring_gyro (e.g. config/ringgyro.yaml)')
    p.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                   help='override one parameter (repeatable), value in YAML syntax')
    p.add_argument('--profile', required=True,
                   help='const:W | sine:AMP:FREQ_HZ[:OFFSET] | step:T:W | demo (rad/s) | FILE.csv: t,wx,wy,wz '
                        '[s, rad/s], optionally ax,ay,az (specific force, m/s^2) and temperature_k (K), a header '
                        'naming the columns (docs/inputs.md)')
    p.add_argument('--duration', type=float, help='simulated time [s] (required unless --live)')
    p.add_argument('--out', type=pathlib.Path, help='output CSV, one row per output sample')
    p.add_argument('--bag', type=pathlib.Path, metavar='DIR',
                   help='also (or instead of --out) write a rosbag2: /imu/data_raw, /ring_state and the truth topic')
    p.add_argument('--storage', choices=['mcap', 'sqlite3'], default=None, help='--bag storage (default mcap)')
    p.add_argument('--truth-topic', metavar='NAME', default=None,
                   help="--bag topic of the true body rate at each sample's true sampling instant "
                        f'(geometry_msgs/Vector3Stamped [rad/s]; default {DEFAULT_TRUTH_TOPIC})')
    p.add_argument('--force', action='store_true', help='replace an existing --bag directory')
    p.add_argument('--live', action='store_true',
                   help='run paced to the wall clock and print true vs measured rate until Ctrl-C')
    p.add_argument('--fidelity', choices=['carrier', 'envelope'], default=None,
                   help='integration fidelity (default: the parameter "fidelity")')
    p.add_argument('--raw', type=pathlib.Path, help='also write every integrator step (t, A, A\', B, B\') here')
    p.add_argument('--quiet', action='store_true', help='no summary or progress on stderr (warnings still)')
    return p


def _block_text(times, blocks, per_sensor: bool = False) -> bytes:
    """CSV lines of one advance's samples (columns of :func:`ringgyro_ros.physics.samples.csv_columns`):
    ``times`` the stamps, ``per_sensor`` with the per-sensor fields (the first ring's values)."""
    fields = csv_fields()
    shared = csv_fields(True) if per_sensor else []
    first = 1 + len(shared)
    values = np.empty((len(times), first + len(fields) * len(blocks)))
    values[:, 0] = times
    for k, f in enumerate(shared):
        values[:, 1 + k] = blocks[0].values(f.name)
    for j, b in enumerate(blocks):
        for k, f in enumerate(fields):
            values[:, first + len(fields) * j + k] = b.values(f.name)
    formats = [kernel.FMT_FIXED9] + [f.csv_format for f in shared] + [f.csv_format for f in fields] * len(blocks)
    return kernel.format_rows(values, formats, STATUS_TABLE)


STATUS_TABLE = tuple(s.label for s in Status)


def _sensor(args):
    config = cfg.sensor_config(resolved_values(args))
    profile = parse_profile(args.profile)
    return config, profile, GyroSensor(config, profile(0.0))


LIVE_PRINT_PERIOD_S = 0.25


def run_live(args) -> None:
    """Paced run: integrate to the wall clock, print true vs measured rate per axis."""
    config, profile, sensor = _sensor(args)
    # (the paced loop passes a profile's force and temperature at each call's end; no other column)
    others = [AMBIENT[k].csv_columns[0] for k in getattr(profile.at, 'ambient_keys', ()) if k != TEMPERATURE.body_arg]
    if others:
        msg = f'--live takes a profile\'s force and temperature columns, not {", ".join(others)}: run without --live'
        raise CliError(msg)
    print(f'{"t [s]":>8}  {rates_header(config.axes)}    ({profile.description}; Ctrl-C to stop)', flush=True)
    start = time.monotonic()
    next_print = 0.0
    while args.duration is None or sensor.t_s < args.duration:
        time.sleep(0.01)
        t = time.monotonic() - start
        if args.duration is not None:
            t = min(t, args.duration)
        samples = sensor.advance_to(t, profile(t), force_m_s2=_force_at(profile, t),
                                    temperature_k=_temperature_at(profile, t))
        if samples and samples[-1].t_s >= next_print:
            s = samples[-1]
            print(f'{s.t_s:8.2f}  {rates_row(s.rings)}', flush=True)
            next_print = s.t_s + LIVE_PRINT_PERIOD_S


def _force_at(profile, t_s: float):
    """A CSV profile's specific force at ``t_s`` [m/s^2]; None (the sensor's own: gravity) without one."""
    return profile.force_at(t_s) if hasattr(profile, 'force_at') else None


def _temperature_at(profile, t_s: float):
    """A CSV profile's ambient temperature at ``t_s`` [K]; None (``temperature.k``) without one."""
    return profile.temperature_at(t_s) if hasattr(profile, 'temperature_at') else None


LONG_RUN_S = 30.0
"""A run expected to take longer than this [s of wall time] says so, with its disk use, when it starts."""


class _Budget:
    """After the first chunk, the run's disk use and wall time extrapolated to --duration: refused
    when an output's file system has not the room, announced when the run is long."""

    def __init__(self, outputs, duration_s: float, quiet: bool):
        self.outputs = outputs
        self.duration_s = duration_s
        self.quiet = quiet
        self.checked = False

    def check(self, t_s: float, wall_s: float) -> None:
        if self.checked or t_s <= 0.0:
            return
        self.checked = True
        scale = (self.duration_s - t_s) / t_s
        need = {}
        for f in self.outputs:
            if f.streamed:
                continue
            device = os.stat(f.tmp).st_dev
            free = files.free_bytes(f.tmp.parent)
            total, _, names = need.get(device, (0.0, free, []))
            need[device] = (total + f.written * scale, free, [*names, str(f.path)])
        for total, free, names in need.values():
            if free is not None and total > free:
                msg = (f'--duration {self.duration_s:g} s would write about {files.size_text(total)} more to '
                       f'{" and ".join(names)}, but {files.size_text(free)} are free there')
                raise CliError(msg)
        remaining_wall = wall_s * scale
        if remaining_wall > LONG_RUN_S and not self.quiet:
            disk = sum(f.written * (scale + 1.0) for f in self.outputs)
            print(f'{PROG}: {self.duration_s:g} s simulated will take about {_duration_text(remaining_wall)} and '
                  f'write about {files.size_text(disk)}', file=sys.stderr, flush=True)


def _duration_text(seconds: float) -> str:
    if seconds < 120.0:
        return f'{seconds:.0f} s'
    if seconds < 7200.0:
        return f'{seconds / 60.0:.0f} min'
    if seconds < 172800.0:
        return f'{seconds / 3600.0:.1f} h'
    return f'{seconds / 86400.0:.1f} days'


class _Output(files.AtomicOutput):
    """An atomic output that counts the bytes written (for the disk budget)."""

    def __init__(self, path, what):
        super().__init__(path, what)
        self.written = 0

    def write(self, data: bytes) -> None:
        super().write(data)
        self.written += len(data)


def run(args) -> dict:
    """Run the simulation described by parsed ``args``; return a summary dict."""
    if args.duration is None or (args.out is None and args.bag is None):
        msg = '--duration and --out or --bag are required (or use --live)'
        raise CliError(msg)
    if args.bag is None and (args.storage is not None or args.truth_topic is not None or args.force):
        msg = '--storage, --truth-topic and --force apply to --bag: give --bag DIR or leave them out'
        raise CliError(msg)
    if not (math.isfinite(args.duration) and 0.0 < args.duration <= MAX_DURATION_S):
        msg = (f'--duration must be a positive number of seconds up to {MAX_DURATION_S:.0f} (48.5 days), '
               f'got {args.duration!r}')
        raise CliError(msg)
    if args.raw is not None and args.out is not None and args.raw.resolve() == args.out.resolve():
        msg = '--raw and --out must be different files'
        raise CliError(msg)
    config, profile, sensor = _sensor(args)

    outputs = []
    bag = None
    progress = Progress(PROG, sys.stderr.isatty() and not args.quiet)
    try:
        if args.bag is not None:
            bag = _bag_output(args, sensor)
            outputs.append(_BagFile(bag.writer))
        out = None
        if args.out is not None:
            out = _Output(args.out, 'output')
            outputs.append(out)
            # the true sampling instants where the clock makes them differ from the stamps: at the identity
            # the file is as without a clock
            per_sensor = not config.timing.is_identity
            out.write((','.join(csv_columns(config.axes, per_sensor)) + '\n').encode())
        raw_sink = None
        if args.raw:
            raw = _Output(args.raw, 'raw output')
            outputs.append(raw)
            raw.write(b't_s,axis,a_m,a_dot_m_s,b_m,b_dot_m_s\n')

            def raw_sink(axis, steps):
                rows = np.column_stack([steps[:, 0], np.full(len(steps), AXIS_INDEX[axis]), steps[:, 1:5]])
                raw.write(kernel.format_rows(rows, RAW_FORMATS, AXIS_NAMES))

        budget = _Budget(outputs, args.duration, args.quiet)
        wall0 = time.perf_counter()
        count = 0
        worst = 0
        messages = set()
        for t_end in _advance_points(config, args.duration):
            times, blocks = sensor.advance_blocks(t_end, profile(t_end), raw_sink, profile.at)
            if len(times):
                if out is not None:
                    out.write(_block_text(times, blocks, per_sensor))
                if bag is not None:
                    bag.write_blocks(times, blocks, np.asarray(profile.at(blocks[0].t_s))[:3].T)   # the rate rows
                count += len(times)
                for b in blocks:
                    worst = max(worst, int(b.status.max()))
                    for kind in set(b.kind[b.status >= 2].tolist()):   # (np.unique imports numpy.ma)
                        messages.add(b.messages[int(kind)])
            wall = time.perf_counter() - wall0
            budget.check(t_end, wall)
            progress.update(t_end, args.duration, wall)
        wall = time.perf_counter() - wall0
        progress.done()
        for f in outputs:
            f.commit()
    except BaseException:
        progress.done()
        for f in outputs:
            f.discard()
        raise
    return {'samples': count, 'dropped': sensor.clock.dropped, 'wall_s': wall, 'sim_s': args.duration,
            'worst_status': worst,
            'messages': sorted(messages), 'rings': len(config.axes)}


class _BagFile:
    """The --bag writer as one of the run's outputs (commit, discard, and the disk budget's figures)."""

    streamed = False

    def __init__(self, writer):
        self.writer = writer
        self.path = writer.out
        self.tmp = writer.tmp

    @property
    def written(self) -> int:
        return self.writer.written

    def commit(self) -> None:
        self.writer.commit()

    def discard(self) -> None:
        self.writer.discard()


def _bag_output(args, sensor):
    """The --bag writer (:class:`ringgyro_ros.bag.convert.BagOutput`) of a run of ``sensor``."""
    from ..bag import bagio
    from ..bag.convert import DEFAULT_STORAGE, BagOutput, Summary, truth_topic_name
    from ..session.sensor_session import SensorSession

    topic = truth_topic_name(DEFAULT_TRUTH_TOPIC if args.truth_topic is None else args.truth_topic)
    protect = [p for p in (args.out, args.raw, args.params_file) if p is not None]
    writer = bagio.AtomicBagWriter(args.bag, args.storage or DEFAULT_STORAGE, args.force, bagio.typestore(),
                                   protect=protect)
    session = SensorSession(resolved_values(args))     # the node's covariance rule, on this sensor's noise
    session.noise_variance = sensor.rate_variance()
    session.epoch_ns = round(BAG_EPOCH_S * 1e9)
    return BagOutput(writer, session.values['frame_id'], session.variance, session.stamps_ns, Summary(),
                     truth_topic=topic)


AXIS_NAMES = ('x', 'y', 'z')
AXIS_INDEX = {ax: i for i, ax in enumerate(AXIS_NAMES)}
RAW_FORMATS = [kernel.FMT_FIXED9, kernel.FMT_NAME] + [kernel.FMT_SIG9] * 4
CHUNK_S = {'carrier': 0.5, 'envelope': 10.0}
"""Simulated time per sensor call [s]: the profile is evaluated inside (every RK4 stage in the
envelope fidelity, every millisecond in the carrier), the output written per call."""


def _advance_points(config, duration_s: float):
    """Times the simulation advances to, every CHUNK_S of the fidelity."""
    step = CHUNK_S[config.fidelity]
    n = int(math.ceil(duration_s / step - 1e-9))
    for k in range(1, n + 1):
        yield min(k * step, duration_s)


def _body(args) -> int:
    if args.live:
        if args.out is not None or args.raw is not None:
            msg = '--live prints to the terminal and writes no file: leave out --out and --raw, or --live'
            raise CliError(msg)
        try:
            run_live(args)
        except KeyboardInterrupt:
            pass
        return 0
    summary = run(args)
    if not args.quiet:
        rtf = summary['sim_s'] / summary['wall_s'] if summary['wall_s'] > 0 else float('inf')
        lost = f' ({summary["dropped"]} lost: timing.drop_probability)' if summary['dropped'] else ''
        print(f'{PROG}: {summary["samples"]} samples{lost}, {summary["sim_s"]:g} s simulated in '
              f'{summary["wall_s"]:.2f} s ({rtf:.2f}x real time, {summary["rings"]} ring'
              f'{"s" if summary["rings"] != 1 else ""}) -> {" and ".join(str(p) for p in (args.out, args.bag) if p)}',
              file=sys.stderr)
    for message in summary['messages']:            # (warnings are not the summary: --quiet keeps them)
        print(f'{PROG}: warning: {message}', file=sys.stderr)
    return 1 if summary['worst_status'] >= 3 else 0


def main(argv=None) -> int:
    """Entry point of ``ringgyro_sim``; returns the exit code (0 ok, 1 sensor fault, 2 error)."""
    return run_main(PROG, build_parser(), _body, argv)


if __name__ == '__main__':
    sys.exit(main())
