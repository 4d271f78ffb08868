"""ringgyro_bag: recorded body rates in, simulated gyro out; bag info; play into a graph.

    ringgyro_bag convert IN OUT --topic TOPIC [--params-file F] [--param N:=V ...]
                         [--fidelity carrier|envelope] [--storage sqlite3|mcap] [--copy-input] [--force]
                         [--max-gap S] [--temperature-topic T] [--acceleration-topic A] [--truth-topic NAME]
    ringgyro_bag info IN
    ringgyro_bag play IN --topic TOPIC [--rate X] [--clock]

convert and info need no ROS graph (rosbags reads and writes the files); play publishes
into a live graph (where ``ros2 bag play`` is not installed). Errors print one line and
exit 2; OUT is written to a temporary directory and moved into place only when complete.
"""
from __future__ import annotations

import math
import pathlib
import sys

from ..physics.quantities import BAG_INPUTS, DEFAULT_MAX_GAP_S, QUANTITIES
from .common import CliError, Parser, resolved_values, run_main

PROG = 'ringgyro_bag'


def build_parser():
    p = Parser(prog=PROG, description='Rosbag2 pipeline of the ring gyroscope.')
    sub = p.add_subparsers(dest='command', required=True, parser_class=Parser)
    c = sub.add_parser('convert', help='simulate the gyro over recorded body rates')
    c.add_argument('input', type=pathlib.Path, help='input rosbag2 (directory)')
    c.add_argument('output', type=pathlib.Path, help='output rosbag2 (directory; must not exist without --force)')
    c.add_argument('--topic', required=True, help='body-rate topic (Vector3Stamped, TwistStamped, Imu, Odometry)')
    c.add_argument('--params-file', type=pathlib.Path, help='ROS 2 parameters file of ring_gyro')
    c.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE', help='override a parameter')
    c.add_argument('--fidelity', choices=['carrier', 'envelope'], default=None, help='integration fidelity')
    c.add_argument('--storage', choices=['sqlite3', 'mcap'], default=None,
                   help="output storage (default: the input's; mcap where that is unknown)")
    c.add_argument('--copy-input', action='store_true', help='copy the input topic into the output bag')
    c.add_argument('--force', action='store_true', help='replace an existing output')
    c.add_argument('--max-gap', type=float, default=None, metavar='S',
                   help=f'longest gap between input messages converted [s] (default {DEFAULT_MAX_GAP_S:g}); '
                        'a longer one is refused')
    for q in BAG_INPUTS:
        c.add_argument(q.bag_option, metavar=q.bag_metavar, help=q.bag_help)
    c.add_argument('--truth-topic', metavar='NAME',
                   help="also write the recording's body rate at each sample's true sampling instant on this topic "
                        '(geometry_msgs/Vector3Stamped [rad/s], stamped with the instant)')
    c.add_argument('--quiet', action='store_true', help='no progress bar or summary')
    i = sub.add_parser('info', help='topics, types, counts and duration of a bag')
    i.add_argument('input', type=pathlib.Path)
    pl = sub.add_parser('play', help='publish recorded body rates into a live graph on their timeline')
    pl.add_argument('input', type=pathlib.Path)
    pl.add_argument('--topic', required=True, help='topic to play (published under the same name)')
    pl.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    pl.add_argument('--clock', action='store_true', help='also publish /clock from the recording')
    return p


def _progress(done_s, total_s, wall_s):
    width = 30
    frac = min(1.0, done_s / total_s) if total_s > 0 else 1.0
    bar = '#' * int(frac * width)
    speed = done_s / wall_s if wall_s > 0 else math.inf
    print(f'\r[{bar:<{width}}] {done_s:8.1f} / {total_s:.1f} s recorded  {speed:6.1f}x', end='', file=sys.stderr,
          flush=True)


def _convert(args) -> int:
    from ..bag.convert import convert, status_name

    max_gap = DEFAULT_MAX_GAP_S if args.max_gap is None else args.max_gap
    if not (math.isfinite(max_gap) and max_gap > 0.0):
        msg = f'--max-gap must be a positive number of seconds, got {max_gap!r}'
        raise CliError(msg)
    values = resolved_values(args)
    show = not args.quiet and sys.stderr.isatty()
    summary = convert(args.input, args.output, args.topic, values, args.storage, args.copy_input, args.force,
                      _progress if show else None, max_gap_s=max_gap, truth_topic=args.truth_topic,
                      input_topics={q.role: getattr(args, q.bag_dest) for q in BAG_INPUTS})
    if show:
        print(file=sys.stderr)
    if not args.quiet:
        print(f'{PROG}: {summary.messages_in} messages in, {summary.samples_out} samples out, '
              f'{summary.recorded_s:.3f} s recorded in {summary.wall_s:.2f} s ({summary.speedup:.1f}x real time), '
              f'worst ring status {status_name(summary.worst_status)} -> {args.output}', file=sys.stderr)
        if summary.samples_dropped:
            print(f'{PROG}: {summary.samples_dropped} samples lost by the sensor (timing.drop_probability)',
                  file=sys.stderr)
        # the quantities beside the rate that took part: messages of them came in, or their topic was named
        counts = [(summary.inputs_in.get(q.role, 0), q.counted) for q in QUANTITIES if q in BAG_INPUTS
                  and (summary.inputs_in.get(q.role, 0) or getattr(args, q.bag_dest, None))]
        if any(n for n, _ in counts):
            print(f'{PROG}: {" and ".join(f"{n} {what}" for n, what in counts)} in', file=sys.stderr)
        if summary.refused_nonfinite or summary.refused_out_of_order or summary.refused_frame:
            frame = f', {summary.refused_frame} of another frame than input.frame_id' if summary.refused_frame else ''
            print(f'{PROG}: warning: refused {summary.refused_nonfinite} non-finite and '
                  f'{summary.refused_out_of_order} out-of-order messages{frame}', file=sys.stderr)
        for w in sorted(summary.warnings):
            print(f'{PROG}: warning: {w}', file=sys.stderr)
    return 1 if summary.worst_status >= 3 else 0


def _info(args) -> int:
    from ..bag.bagio import info_lines

    print('\n'.join(info_lines(args.input)))
    return 0


def _play(args) -> int:
    if not (math.isfinite(args.rate) and args.rate > 0):
        msg = f'--rate must be > 0, got {args.rate!r}'
        raise CliError(msg)
    try:
        from ..ros.bag_player import play  # rclpy's import takes a second: an interrupt may come in it

        return play(args.input, args.topic, args.rate, args.clock)
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; no message published', file=sys.stderr)
        return 130


def main(argv=None) -> int:
    """Entry point of ``ringgyro_bag``; 0 ok, 1 a ring faulted (pull-in), 2 error."""
    commands = {'convert': _convert, 'info': _info, 'play': _play}
    return run_main(PROG, build_parser(), lambda args: commands[args.command](args), argv)


if __name__ == '__main__':
    sys.exit(main())
