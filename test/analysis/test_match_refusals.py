"""ringgyro_analyze match and allan refusals from the hostile run (issue 25 F): targets that overflowed
or could not be verified, an --output checked only after the long run, --topic without --input, a FIFO
as --input. Each one line, at once, nothing written."""
import os
import pathlib
import subprocess
import time

import pytest
from ament_index_python.packages import get_package_prefix

from ringgyro_ros.analysis import match
from ringgyro_ros.cli import analyze


def tool(*args, cwd, timeout=120):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_analyze'
    return subprocess.run([str(exe), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def one_line(res):
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert res.returncode == 2 and len(lines) == 1 and 'Traceback' not in res.stderr, res.stderr
    return lines[0]


@pytest.mark.parametrize('targets, says', [
    (('--arw', '5', '--bias-instability', '1e-300'), 'tau = inf s'),            # was an OverflowError
    (('--arw', '1e300', '--bias-instability', '1e300', '--rrw', '1e300'),
     'above its largest value 1e-06'),                                           # was an OverflowError
    (('--arw', '5', '--bias-instability', '1e300'), 'needs noise.bias_instability_rad_s'),
    (('--arw', '5', '--bias-instability', '1'), 'tau = 2.04e+05 s'),            # was more than 300 s of passes
])
def test_match_refuses_targets_it_cannot_reach_or_verify_at_once(tmp_path, targets, says):
    res = tool('match', *targets, '--output', 'x.yaml', cwd=tmp_path)
    assert says in one_line(res), res.stderr
    assert not (tmp_path / 'x.yaml').exists()


def test_the_tactical_preset_s_targets_are_still_accepted():
    """--arw 0.12 --bias-instability 1 (config/presets/tactical.yaml): tau* = 118 s, 1470 of them in the
    48 h verification run, above MIN_FLOOR_CLUSTERS."""
    tau_star = (match.arw_rad(0.12) / (0.664 * match.bias_rad(1.0))) ** 2
    assert 100.0 < tau_star < match.MAX_VERIFY_S / match.MIN_FLOOR_CLUSTERS


@pytest.mark.parametrize('output', ['.', '/dev/null'])
def test_match_checks_its_output_before_the_long_run(tmp_path, monkeypatch, capsys, output):
    def long_run(*args, **kwargs):
        raise AssertionError('match ran before its --output was checked')
    monkeypatch.setattr(match, 'match', long_run)
    code = analyze.main(['match', '--arw', '5', '--bias-instability', '10', '--output', output])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert output in err and 'Traceback' not in err


def test_allan_topic_without_input_is_refused(tmp_path):
    assert '--topic names the Imu topic of an --input bag' in one_line(tool('allan', '--topic', '/imu0', cwd=tmp_path))
    assert not any(tmp_path.iterdir())


def test_allan_input_from_a_fifo_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / 'fifo.csv')
    t0 = time.monotonic()
    res = tool('allan', '--input', 'fifo.csv', '--out', 'a', cwd=tmp_path, timeout=60)
    assert 'is a FIFO, not a regular file' in one_line(res), res.stderr
    assert time.monotonic() - t0 < 60
    assert not (tmp_path / 'a').exists()
