"""The Allan deviation of a record with a sensor clock: lost samples, jittered stamps, a clock error.

- a record is placed on the grid of its true sampling instants (ringgyro_sim's ``sample_time_s``), a lost sample
  a grid point without one, and only whole clusters are averaged: a lossy, jittered record of the white noise
  through the sense mode reads its closed form (``sense.allan_variance``) within the estimate's scatter, where
  reading its kept samples as a uniform stream misses it;
- without losses the estimate is the overlapping one, bit for bit;
- stamps that are not on a fixed-rate grid (jitter, an off-grid gap) are refused in one line.
"""
import csv
import math
import pathlib
import subprocess

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix

from ringgyro_ros.analysis import allan
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.sensor import GyroSensor

RATE_HZ = 200.0
DROP_P = 0.3
CLOCK = [('sense.mode', 'open_loop'), ('timing.drop_probability', DROP_P),
         ('timing.drop_burst_mean', 1.0 / (1.0 - DROP_P)),          # independent losses: a = p
         ('timing.stamp_jitter_s', 5e-4), ('timing.clock_error_ppm', 300.0)]


def tool(name, *args, cwd):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / name
    return subprocess.run([str(exe), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300)


def param_args(pairs):
    return [a for name, value in pairs for a in ('--param', f'{name}:={value}')]


def test_a_lossy_jittered_record_reads_its_closed_form_where_a_uniform_stream_misses(tmp_path):
    """200 s at rest, open loop, 30 % of the samples lost independently, 0.5 ms stamp jitter, 300 ppm clock
    error. Tolerance: three times the estimate's relative scatter, 1 / sqrt(2 (terms / m)) (IEEE 952 Annex C
    with the whole terms for the lossless record's n - 2m: (n - 2m)(1 - p)^2m expected of them), at least 5 %
    (test_sense_modes' rule for a lossless record)."""
    duration = 200.0
    res = tool('ringgyro_sim', '--profile', 'const:0', '--duration', duration, '--fidelity', 'envelope',
               '--param', 'axes:=[z]', '--param', 'noise.seed:=3', *param_args(CLOCK), '--out', 'run.csv', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    res = tool('ringgyro_analyze', 'allan', '--input', 'run.csv', '--out', 'a', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert 'samples lost' in res.stderr
    with open(tmp_path / 'a' / 'allan.csv', newline='') as f:
        rows = [(float(r['tau_s']), float(r['sigma_z_rad_s'])) for r in csv.DictReader(f)]
    taus, sigma = np.array(rows).T
    ring = GyroSensor(sensor_config(resolve({}, [('axes', ['z']), *CLOCK]))).designs[0]
    closed = np.sqrt(ring.sense.allan_variance(ring, taus))
    rate = RATE_HZ * (1 + 300e-6)
    assert taus[0] == pytest.approx(1.0 / rate, rel=1e-9)       # the true interval, not the nominal 5 ms
    m = np.round(taus * rate)
    n = duration * rate
    terms = (n - 2 * m) * (1 - DROP_P) ** (2 * m)
    tolerance = np.maximum(0.05, 3.0 / np.sqrt(2.0 * terms / m))
    assert len(taus) >= 4 and taus[-1] >= 0.02
    assert np.all(np.abs(sigma / closed - 1.0) < tolerance), (sigma / closed, tolerance)
    # the kept samples read as a uniform 200 Hz stream: 25 % high at 5 ms, and beyond the tolerance
    with open(tmp_path / 'run.csv', newline='') as f:
        kept = np.array([float(r['est_rate_z_rad_s']) for r in csv.DictReader(f)])
    u_taus, uniform, _ = allan.overlapping_adev(kept, 1.0 / RATE_HZ, [0.005, 0.01, 0.015])
    u_closed = np.sqrt(ring.sense.allan_variance(ring, u_taus))
    assert np.all(np.abs(uniform / u_closed - 1.0) > tolerance[:3]), uniform / u_closed


def test_without_losses_the_estimate_is_the_overlapping_one_bit_for_bit():
    rng = np.random.default_rng(2)
    w = rng.standard_normal(5000)
    plain = allan.overlapping_adev(w, 0.01)
    masked = allan.overlapping_adev(w, 0.01, kept=np.ones(5000, dtype=bool))
    for a, b in zip(plain, masked):
        np.testing.assert_array_equal(a, b)


def test_only_whole_clusters_count():
    """The terms counted at each m are the starts k whose 2m samples are all kept (a direct count), and a lost
    sample's value is never read."""
    rng = np.random.default_rng(4)
    kept = rng.random(3000) > 0.05
    w = np.where(kept, rng.standard_normal(3000), np.nan)
    taus, sig, counts = allan.overlapping_adev(w, 1.0, [1, 3, 10, 30], kept=kept)
    for m, c in zip(np.round(taus).astype(int), counts):
        whole = sum(kept[k:k + 2 * m].all() for k in range(3000 - 2 * m + 1))
        assert c == whole
    assert np.all(np.isfinite(sig))


def test_a_simulated_lossy_run_is_on_its_true_grid():
    config = sensor_config(resolve({}, [('axes', ['z']), ('fidelity', 'envelope'), ('noise.seed', 6), *CLOCK]))
    tau0, data, sensor = allan.simulate_static(config, 20.0)
    z = data['z']
    assert tau0 == 1.0 / sensor.sample_rate_hz and sensor.sample_rate_hz == pytest.approx(RATE_HZ * (1 + 3e-4))
    assert math.isclose(np.isnan(z).mean(), DROP_P, abs_tol=0.03)
    assert np.isfinite(z[0]) and np.isfinite(z[-1])
    lossless = sensor_config(resolve({}, [('axes', ['z']), ('fidelity', 'envelope'), ('noise.seed', 6)]))
    tau0, data, _ = allan.simulate_static(lossless, 20.0)
    assert tau0 == 1.0 / RATE_HZ and not np.isnan(data['z']).any()


def write_csv(path, times):
    path.write_text('t_s,est_rate_z_rad_s\n' + ''.join(f'{t:.9f},{0.001 * (-1) ** k}\n' for k, t in enumerate(times)))


def test_a_gap_of_whole_samples_is_lost_samples_and_off_grid_stamps_are_refused(tmp_path):
    times = [0.005 * k for k in range(1, 3001)]
    write_csv(tmp_path / 'lost.csv', times[:1500] + times[1510:])          # 10 samples lost in 15 s
    tau0, data = allan.read_csv(tmp_path / 'lost.csv')
    assert tau0 == pytest.approx(0.005, rel=1e-9) and len(data['z']) == 3000
    assert np.flatnonzero(np.isnan(data['z'])).tolist() == list(range(1500, 1510))
    rng = np.random.default_rng(1)
    write_csv(tmp_path / 'jitter.csv', [t + 2e-4 * rng.standard_normal() for t in times])
    with pytest.raises(ValueError) as err:
        allan.read_csv(tmp_path / 'jitter.csv')
    text = str(err.value)
    assert '\n' not in text and 'not uniformly spaced' in text and 'sample_time_s' in text
