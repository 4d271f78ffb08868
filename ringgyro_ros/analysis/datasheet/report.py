"""The datasheet's report: datasheet.md (a summary in a datasheet's units, then each test's table), datasheet.csv
(one row per figure, SI, with its 1-sigma) and the figures."""
from __future__ import annotations

import math

from .. import kalibr
from .harness import Durations, G

CSV_COLUMNS = ('quantity', 'axis', 'measured', 'expected', 'unit', 'sigma')
"""datasheet.csv's columns (SI): ``sigma`` is the measurement's 1-sigma uncertainty, empty where it has none."""
FIGURES = {
    'allan': 'datasheet_allan.png',
    'rate_table': 'datasheet_rate_table.png',
    'temperature': 'datasheet_temperature.png',
    'vibration': 'datasheet_vibration.png',
    'bandwidth': 'datasheet_bandwidth.png',
}


def csv_text(results) -> str:
    """The CSV (:data:`CSV_COLUMNS`): one line per row, floats written to round-trip exactly, empty where there
    is none."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(CSV_COLUMNS)
    for result in results:
        for row in result.rows:
            w.writerow([row.quantity, row.axis, '' if row.measured is None else repr(float(row.measured)),
                        '' if row.expected is None else repr(float(row.expected)), row.unit,
                        '' if row.uncertainty is None else repr(float(row.uncertainty))])
    return buf.getvalue()


def _fmt(v, digits: int = 4) -> str:
    if v is None or not math.isfinite(v):
        return '–'
    return '0' if v == 0.0 else f'{v:.{digits}g}'


DEG = math.degrees(1.0)
SUMMARY = (
    # quantity, datasheet unit, factor from the SI value, how a matrix quantity is summarised per ring
    ('angle_random_walk', 'deg/sqrt(h)', DEG * 60.0, None),
    ('bias_instability', 'deg/h', DEG * 3600.0, None),
    ('rate_random_walk', 'deg/h/sqrt(h)', DEG * 3600.0 * 60.0, None),
    ('turn_on_bias_repeatability', 'deg/h (1 sigma)', DEG * 3600.0, None),
    ('bias', 'deg/h', DEG * 3600.0, None),
    ('scale_factor_error', 'ppm', 1e6, None),
    ('scale_factor_nonlinearity', 'ppm of full scale', 1e6, None),
    ('scale_factor_asymmetry', 'ppm', 1e6, None),
    ('cross_axis_sensitivity', '% (largest)', 100.0, 'largest'),
    ('g_sensitivity', 'deg/h/g (largest)', DEG * 3600.0 * G, 'largest'),
    ('g2_sensitivity', 'deg/h/g^2 (largest)', DEG * 3600.0 * G * G, 'largest'),
    ('vibration_rectification', 'deg/h/g^2 (largest)', DEG * 3600.0 * G * G, 'largest'),
    ('vibration_scale_factor_change', 'ppm (largest)', 1e6, 'largest'),
    ('bias_tempco', 'deg/h/K', DEG * 3600.0, None),
    ('bias_temperature_rate_coefficient', 'deg/h per K/s', DEG * 3600.0, None),
    ('scale_factor_tempco', 'ppm/K', 1e6, None),
    ('bandwidth', 'Hz', 1.0, None),
    ('group_delay', 'ms', 1e3, None),
    ('angular_gain', '-', 1.0, None),
    ('angle_dependent_bias_amplitude', 'deg/s', DEG, None),
    ('lock_in_threshold', 'deg/s', DEG, None),
)
"""The summary table: each figure in a datasheet's usual unit; for a matrix (axis "ij"), ring i's entry of
largest magnitude (and the expected value of the same entry); ± its 1σ where it has one. A figure no test gave
(the free pattern's, in a mode that holds the pattern still) is left out."""


def summary_lines(config, results) -> list:
    rows = [r for result in results for r in result.rows]
    axes = list(config.axes)
    lines = ['| figure | unit | ' + ' | '.join(f'{ax}: measured ± 1σ (expected)' for ax in axes) + ' |',
             '|---|---|' + '---|' * len(axes)]
    for quantity, unit, factor, mode in SUMMARY:
        if not any(r.quantity == quantity for r in rows):
            continue
        cells = []
        for ax in axes:
            mine = [r for r in rows if r.quantity == quantity and (r.axis == ax if mode is None else
                                                                    len(r.axis) == 2 and r.axis[0] == ax)]
            if not mine:
                cells.append('–')
                continue
            if mode == 'largest':
                measured = [r for r in mine if r.measured is not None]
                pick = max(measured, key=lambda r: abs(r.measured)) if measured else mine[0]
            else:
                pick = mine[0]
            m = None if pick.measured is None else pick.measured * factor
            e = None if pick.expected is None else pick.expected * factor
            s = None if pick.uncertainty is None or pick.measured is None else pick.uncertainty * factor
            where = f' [{pick.axis}]' if mode == 'largest' else ''
            sigma = f' ± {float(f"{s:.2g}"):g}' if s is not None and math.isfinite(s) else ''
            cells.append(f'{_fmt(m, 3)}{sigma} ({_fmt(e, 3)}){where}')
        lines.append(f'| {quantity.replace("_", " ")} | {unit} | ' + ' | '.join(cells) + ' |')
    return lines


def _sensor_lines(config, designs) -> list:
    ring = config.ring
    d0 = designs[0]
    loops = config.loops
    q = 0.5 / ring.damping_ratio if ring.damping_ratio > 0.0 else math.inf
    return [
        f'- rings on {", ".join(config.axes)}; {config.fidelity} fidelity (the vibration test: carrier); output '
        f'{config.output_rate_hz:g} Hz; range ±{math.degrees(config.range_rad_s):.4g} deg/s',
        f'- ring: r = {ring.radius_m * 1e6:.4g} µm, n = {ring.mode_number}, Q = {q:.4g}, '
        f'drive {d0.drive_omega_rad_s / (2.0 * math.pi):.6g} Hz at {d0.amplitude_set_m * 1e9:.3g} nm; support '
        f'{ring.translation_stiffness_n_m:g} N/m ({ring.support_frequency_hz / 1e3:.3g} kHz)',
        f'- loops: drive {loops.drive.describe(config)}, sense {loops.sense.describe(config)}',
        f'- temperature.k {config.temperature.k:g} K, reference {config.temperature.reference_k:g} K, die time '
        f'constant {config.temperature.time_constant_s:g} s',
        f'- noise {"on" if config.noise.enabled else "off"}, seed {config.noise.seed} (rerun with '
        f'`--param noise.seed:={config.noise.seed}` for the same datasheet)',
    ]


def markdown(config, results, d: Durations, command: str, designs) -> str:
    lines = [
        '# Datasheet of the simulated sensor',
        '',
        f'Produced by `{command}` (ringgyro; docs/datasheet.md says what each test does and where its expected '
        'value comes from).',
        '',
        *_sensor_lines(config, designs),
        '',
        'Every measured figure stands beside the expected one: the configured value, or the value the model\'s '
        'closed forms give for this configuration (docs/model.md). "–" where there is none; the note says why. '
        '1σ is the measurement\'s own uncertainty where it has one (the Allan estimate\'s scatter, the fit\'s '
        'standard error, the sampling of the starts; the scale factor\'s from its scatter over sub-windows). The '
        'runs a figure is a difference of share one seed, so their noise cancels in it (common random numbers); '
        'the Allan and turn-on tests measure the noise itself. Axis '
        '"ij" is ring i\'s output against an input along j.',
        '',
        '## Summary',
        '',
        *summary_lines(config, results),
        '',
        'The tests, each with its table in SI units (the CSV\'s), follow.',
        '',
    ]
    for result in results:
        lines += [f'## {result.title}', '', result.method + f' ({result.wall_s:.1f} s of computing.)', '',
                  '| quantity | axis | measured | expected | unit | measured − expected | 1σ | note |',
                  '|---|---|---|---|---|---|---|---|']
        for row in result.rows:
            diff = (row.measured - row.expected if row.measured is not None and row.expected is not None else None)
            note = row.note.replace('|', '/')
            lines.append(f'| {row.quantity} | {row.axis} | {_fmt(row.measured)} | {_fmt(row.expected)} | {row.unit} | '
                         f'{_fmt(diff, 2)} | {_fmt(row.uncertainty, 2)} | {note} |')
        lines.append('')
        name = FIGURES.get(result.key)
        if name and result.figure:
            lines += [f'![{result.title}]({name})', '']
    return '\n'.join(lines)


def write_figures(out, config, results) -> None:
    from .. import figures

    for result in results:
        f = result.figure
        if not f:
            continue
        path = out / FIGURES[result.key] if result.key in FIGURES else None
        if result.key == 'allan':
            figures.datasheet_allan(path, f['curves'], f'Static Allan deviation, {config.fidelity} fidelity, seed '
                                    f'{f["seed"]}: simulated and the configured noise')
        elif result.key == 'rate_table':
            figures.datasheet_rate_table(path, f['levels'], f['residuals'], f['full_scale'],
                                         'Rate table: residuals from the least-squares line (nonlinearity)')
        elif result.key == 'temperature':
            figures.datasheet_temperature(path, f, 'Temperature ramp: bias and scale factor against the die '
                                          'temperature')
        elif result.key == 'vibration':
            figures.datasheet_vibration(path, f, f'Vibration {f["amplitude"]:g} m/s² at {f["hz"]:g} Hz along each '
                                        'axis: rectified bias and scale factor (carrier)')
        elif result.key == 'bandwidth':
            figures.datasheet_bandwidth(path, f, 'Sine response of each ring\'s output (noise off)')


def write(out, config, results, d: Durations, command: str) -> list:
    """datasheet.md, datasheet.csv, the figures and Kalibr's imu.yaml (the closed forms) and imu_measured.yaml
    (the static test's Allan fit, where it has one) into directory ``out``; returns the names written."""
    from ...physics.design import design_ring

    designs = [design_ring(config.for_axis(ax), ax) for ax in config.axes]
    write_figures(out, config, results)
    (out / 'datasheet.csv').write_text(csv_text(results))
    (out / 'datasheet.md').write_text(markdown(config, results, d, command, designs) + '\n')
    allan = next((r.figure for r in results if r.key == 'allan' and r.figure), None)
    fits = {ax: curve[3] for ax, curve in allan['curves'].items()} if allan else {}
    kalibr.write_files(out, config.output_rate_hz, command, designs=designs, fits=fits or None,
                       duration_s=d.allan_s)
    return sorted(p.name for p in out.iterdir())
