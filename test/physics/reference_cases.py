"""Reference runs of the sensor, recorded from main before the physics core was redesigned (issue 13).

Each case is a noise-free (or seeded) run of :class:`GyroSensor` on a profile, driven exactly as
``ringgyro_sim`` drives it (one ``advance_blocks`` call per chunk with the profile as rate function),
optionally with drive and output-rate changes part-way. ``test_reference_outputs.py`` replays every case
and holds the redesigned code to the recorded samples: the redesign must not change what the sensor
computes. The recordings are regression anchors for a refactoring, not physics checks (those compare
with independent figures elsewhere in test/physics).

The cases of LATER were recorded after the redesign, on the commit the data's ``commit/<case>`` names,
once checked against an independent reference integration (each entry says against what): the
recording from before was wrong there.

Run ``scripts/env python test/physics/reference_cases.py [CASE...]`` only to record anew, and only on a
commit whose outputs are known good (the data's ``commit`` says which made them; named cases are
recorded again on that same commit, the others kept; a case of LATER on the commit it names).
"""
from __future__ import annotations

import math
import pathlib
import subprocess
import sys

import numpy as np

DATA = pathlib.Path(__file__).resolve().parent / 'data' / 'reference_outputs.npz'
CSV_PROFILE = DATA.parent / 'profile_1ms_3axis.csv'
"""Three axes of sines and ramps, knots every 1 ms, a 0.6 rad/s ramp of y in the millisecond before
t = 2 s (the first 2 s of /work/shared/reference/profile.csv)."""

NOISE_OFF = [('noise.enabled', False)]
OPEN = [('drive.mode', 'open_loop'), ('sense.mode', 'open_loop')]
IMPERFECT = [('imperfection.frequency_split_hz', 0.3), ('imperfection.stiffness_axis_deg', 10.0),
             ('imperfection.damping_split_per_s', 0.5), ('imperfection.damping_axis_deg', 30.0),
             ('imperfection.demodulator_phase_error_rad', 0.01), ('temperature.k', 320.0),
             ('temperature.bias_coefficient_rad_s_per_k', 1e-4),
             ('temperature.scale_factor_coefficient_per_k', 2e-4),
             ('output.lowpass_hz', 50.0), ('output.lsb_rad_s', 1e-4)]

ELECTRONICS_NOISE = [('noise.seed', 7), ('noise.bias_instability_rad_s', 1e-4),
                     ('noise.rate_random_walk_rad_s2_rthz', 1e-4), ('noise.thermomechanical', False),
                     ('noise.pickoff_density_m_rthz', 0.0), ('axes', ['x', 'z'])]
"""The seeded cases: the electronics' noise, drawn in Python (numpy streams of the seed). The kernel's
thermomechanical and loop pickoff noise are not held here: its normal deviates changed to the ziggurat
(issue 14; test/kernel/test_rng.py holds those to an independent twin and to the distribution), and
the seeded cases were recorded again from the same commit with them off."""

# name: (fidelity, overrides, profile, duration [s], chunk [s], events [(t, kind, value)])
CASES = {
    'carrier_closed_demo': ('carrier', NOISE_OFF, 'demo', 1.2, 0.5, []),
    'carrier_open_sine': ('carrier', NOISE_OFF + OPEN, 'sine:0.5:2.0:0.1', 0.8, 0.5, []),
    'carrier_from_rest': ('carrier', NOISE_OFF + [('start.steady_state', False), ('axes', ['z'])],
                          'const:0.5', 0.6, 0.5, []),
    'carrier_imperfect_step': ('carrier', NOISE_OFF + IMPERFECT + [('axes', ['x', 'z'])],
                               'step:0.3:1.0', 0.8, 0.5, []),
    'carrier_drive_change': ('carrier', NOISE_OFF + [('axes', ['z'])], 'const:0.3', 0.8, 0.1,
                             [(0.3, 'v_dc', 8.0), (0.5, 'output_rate', 500.0)]),
    'carrier_open_drive_change': ('carrier', NOISE_OFF + OPEN + [('axes', ['y'])], 'const:0.3', 0.6, 0.1,
                                  [(0.2, 'v_ac', 0.05)]),
    'carrier_noise_seeded': ('carrier', ELECTRONICS_NOISE, 'sine:0.2:1.0', 0.5, 0.5, []),
    'carrier_pull_in': ('carrier', NOISE_OFF + OPEN + [('axes', ['z']), ('drive.v_dc', 450.0)],
                        'const:0.1', 0.2, 0.1, []),
    'carrier_csv_profile': ('carrier', NOISE_OFF, str(CSV_PROFILE), 2.0, 0.5, []),
    'envelope_closed_demo': ('envelope', NOISE_OFF, 'demo', 12.0, 10.0, []),
    'envelope_open_sine': ('envelope', NOISE_OFF + OPEN, 'sine:0.5:2.0:0.1', 6.0, 10.0, []),
    'envelope_from_rest': ('envelope', NOISE_OFF + [('start.steady_state', False), ('axes', ['z'])],
                           'const:0.5', 1.0, 10.0, []),
    'envelope_imperfect_step': ('envelope', NOISE_OFF + IMPERFECT + [('axes', ['x', 'z'])],
                                'step:0.3:1.0', 3.0, 10.0, []),
    'envelope_drive_change': ('envelope', NOISE_OFF + [('axes', ['z'])], 'const:0.3', 2.0, 0.1,
                              [(0.3, 'v_dc', 8.0), (0.5, 'output_rate', 500.0), (1.0, 'frequency', 38880.0)]),
    'envelope_open_drive_change': ('envelope', NOISE_OFF + OPEN + [('axes', ['y'])], 'const:0.3', 1.5, 0.1,
                                   [(0.2, 'v_ac', 0.05)]),
    'envelope_noise_seeded': ('envelope', ELECTRONICS_NOISE, 'sine:0.2:1.0', 4.0, 10.0, []),
    'envelope_pull_in': ('envelope', NOISE_OFF + OPEN + [('axes', ['z']), ('drive.v_dc', 450.0)],
                         'const:0.1', 0.5, 0.1, []),
}

LATER = {
    'carrier_csv_profile': 'the kernel with the profile\'s rows given directly as breakpoints and a '
                           'propagator grid 1000x finer: estimates within 1.1e-10 rad/s on x, y and z (the '
                           'recording from before: 2.0e-5, 3.4e-5 and 3.0e-7, its 1 ms input grid off the '
                           'knots)',
}
"""Cases recorded after the redesign, and what they were checked against."""

FIELDS = ('true_rate_rad_s', 'estimated_rate_rad_s', 'quadrature_rate_rad_s', 'drive_amplitude_m',
          'drive_phase_rad', 'sense_in_phase_m', 'sense_quadrature_m', 'drive_frequency_hz', 'drive_v_ac_v',
          'min_gap_m', 'status', 'drive_locked')


def run_case(name, extra=()):
    """Replay case ``name`` (with the overrides ``extra``): {'t': (n,), '<axis>.<field>': (n,), '<axis>.x': (n, 4)}."""
    from ringgyro_ros.formats.csv_profiles import parse_profile
    from ringgyro_ros.parameters import resolve, sensor_config
    from ringgyro_ros.physics.sensor import GyroSensor

    fidelity, overrides, spec, duration, chunk, events = CASES[name]
    config = sensor_config(resolve({}, [('fidelity', fidelity), *overrides, *extra]))
    profile = parse_profile(spec)
    sensor = GyroSensor(config, profile(0.0))
    out = {'t': []}
    ends = sorted({*np.arange(1, int(math.ceil(duration / chunk - 1e-9)) + 1) * chunk, *(e[0] for e in events)})
    ends = [min(t, duration) for t in ends]
    pending = list(events)
    for t_end in ends:
        times, blocks = sensor.advance_blocks(float(t_end), profile(t_end), None, profile.at)
        out['t'].append(times)
        for b in blocks:
            for field in FIELDS:
                out.setdefault(f'{b.axis}.{field}', []).append(np.asarray(getattr(b, field), dtype=float))
            out.setdefault(f'{b.axis}.x', []).append(b.x)
        while pending and pending[0][0] <= t_end + 1e-12:
            _, kind, value = pending.pop(0)
            if kind == 'output_rate':
                sensor.set_output_rate(value)
            else:
                sensor.set_drive(**{{'v_dc': 'v_dc_v', 'v_ac': 'v_ac_v', 'frequency': 'drive_frequency_hz'}[kind]:
                                    value})
    return {k: np.concatenate(v) for k, v in out.items()}


def record(names=None):
    """Record ``names`` (all cases by default; the others are kept as recorded, which must be from the
    same commit, or, for a case of LATER, from the commit it names)."""
    commit = subprocess.run(['git', 'rev-parse', 'HEAD'], capture_output=True, text=True,
                            cwd=DATA.parent).stdout.strip()
    arrays = {'commit': np.array(commit)}
    if names:
        with np.load(DATA) as old:
            later = [n for n in names if n in LATER]
            if str(old['commit']) != commit and len(later) < len(names):
                msg = f'{DATA} was recorded at {old["commit"]}, this is {commit}: record every case'
                raise SystemExit(msg)
            renewed = {f'commit/{name}' for name in later}
            arrays = {k: old[k] for k in old.files if k.split('/')[0] not in names and k not in renewed}
            for name in later:
                arrays[f'commit/{name}'] = np.array(commit)
    for name in names or CASES:
        for key, value in run_case(name).items():
            arrays[f'{name}/{key}'] = value
        print(name, len(arrays[f'{name}/t']), 'samples', file=sys.stderr)
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **arrays)


if __name__ == '__main__':
    record(sys.argv[1:])
