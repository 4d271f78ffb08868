"""The report of a Monte Carlo run, from its results directory alone: ``summary.md`` and ``figures/``.

- percentiles 1, 5, 50, 95, 99 of every numeric metric over every row (realisation and workload item),
  with the count of finite values (NaN: not identifiable, see :mod:`.metrics`), and the worst statuses;
- Spearman's rank correlation of every metric with every drawn parameter (rows where both are finite),
  and per metric the drawn parameter that explains it best (|rho| >= EXPLAINS_RHO);
- with a sensor clock, each timing figure configured (the value, or its draw) and measured (percentiles, and
  of measured minus configured row by row);
- the spec (its hash, the draws, the workload), the software versions and the wall time of each session;
- figures (matplotlib, Agg): histograms of each axis' metrics; each metric against each drawn parameter
  where their rank correlation is worth showing (|rho| >= EXPLAINS_RHO); and per workload item the first
  realisation's measured rate against the true rate, with its error, in time.

Written atomically (a temporary directory beside, then moved into place). No ROS imports.
"""
from __future__ import annotations

import csv
import io
import math
import os
import pathlib
import shutil

import numpy as np

from .. import files
from ..errors import ResultsError
from . import metrics, pattern_metrics, store

PERCENTILES = (1, 5, 50, 95, 99)
EXPLAINS_RHO = 0.3
"""A drawn parameter is named as explaining a metric when their rank correlation reaches this."""
MAX_RESULTS_BYTES = 4 * 1024**3


def read_results(directory: pathlib.Path):
    """(spec.json, run.json sessions, {column: list of text values}) of a results directory."""
    spec = store.read_spec(directory / store.SPEC_NAME) if (directory / store.SPEC_NAME).exists() else None
    path = directory / store.RESULTS_NAME
    if spec is None or not path.exists():
        msg = f'{directory} holds no finished ringgyro_mc run (no {store.SPEC_NAME} or {store.RESULTS_NAME})'
        raise ResultsError(msg)
    sessions = store.read_sessions(directory / store.RUNS_NAME)
    text = files.read_text(path, 'results', MAX_RESULTS_BYTES)
    table = list(csv.reader(io.StringIO(text, newline='')))
    if not table or table[0] != spec.get('columns'):
        msg = f'{path} does not have the columns {store.SPEC_NAME} names; run ringgyro_mc run again'
        raise ResultsError(msg)
    header = table[0]
    columns = {name: [row[i] for row in table[1:]] for i, name in enumerate(header)}
    return spec, sessions, columns


def _floats(values) -> np.ndarray:
    out = np.empty(len(values))
    for i, v in enumerate(values):
        try:
            out[i] = float(v)
        except ValueError:
            out[i] = math.nan
    return out


def ranks(v) -> np.ndarray:
    """Ranks 1 .. n of ``v``, ties given their mean rank."""
    v = np.asarray(v, dtype=float)
    order = np.argsort(v, kind='stable')
    sorted_v = v[order]
    starts = np.flatnonzero(np.concatenate([[True], sorted_v[1:] != sorted_v[:-1]]))
    ends = np.concatenate([starts[1:], [len(v)]])
    mean_rank = (starts + ends + 1) / 2.0            # ranks start .. end - 1, counted from 1
    out = np.empty(len(v))
    out[order] = np.repeat(mean_rank, ends - starts)
    return out


def spearman(x, y) -> float:
    """Spearman's rank correlation (Pearson's of the ranks) over the pairs where both are finite; NaN with
    fewer than 3 such pairs or a constant side."""
    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3 or np.ptp(x[keep]) == 0.0 or np.ptp(y[keep]) == 0.0:
        return math.nan
    rx, ry = ranks(x[keep]), ranks(y[keep])
    rx -= rx.mean()
    ry -= ry.mean()
    return float(np.dot(rx, ry) / math.sqrt(np.dot(rx, rx) * np.dot(ry, ry)))


def _g(v: float) -> str:
    return 'nan' if not math.isfinite(v) else f'{v:.4g}'


def analyse(spec: dict, columns: dict) -> dict:
    """The numbers of the summary: per metric its percentiles, its finite count and its correlations."""
    axes = spec['identity']['parameters']['axes']
    drawn = spec['draw_columns']
    numeric = [c for c in metrics.columns(axes, clocked(spec)) + pattern_metrics.present(spec['columns'])
               if not c.startswith('worst_status_')]
    params = {c: _floats(columns[c]) for c in drawn}
    out = {}
    for name in numeric:
        v = _floats(columns[name])
        finite = v[np.isfinite(v)]
        pct = np.percentile(finite, PERCENTILES) if len(finite) else np.full(len(PERCENTILES), np.nan)
        rho = {p: spearman(v, x) for p, x in params.items()}
        best = max(rho, key=lambda p: abs(rho[p]) if math.isfinite(rho[p]) else -1.0, default=None)
        explains = best if best is not None and math.isfinite(rho[best]) and abs(rho[best]) >= EXPLAINS_RHO else None
        out[name] = {'values': v, 'finite': len(finite), 'percentiles': pct, 'rho': rho, 'explains': explains}
    return out


def clocked(spec: dict) -> bool:
    """Whether the run's realisations have a sensor clock (its figures are among the columns)."""
    return metrics.TIMING_METRICS[0][1] in spec['columns']


def clock_lines(spec: dict, columns: dict) -> list:
    """The summary's section on the sensor clock: each figure configured and measured."""
    ident = spec['identity']
    draws = {d['name']: d for d in ident['draws']}
    lines = ['', '## Sensor clock', '',
             'Each realisation\'s clock (docs/timing.md) as configured, and as its stamps show it against the true '
             'sampling instants (the datasheet\'s timing estimators: the least-squares line of the stamps on the '
             'instants, its residuals, the runs of lost samples); measured - configured row by row. '
             f'Percentiles {PERCENTILES[1]}, 50, {PERCENTILES[-2]}.', '',
             '| figure | configured | measured | measured - configured |', '|---|---|---|---|']
    for _key, column, param, _ in metrics.TIMING_METRICS:
        measured = _floats(columns[column])
        if param in draws:
            configured_text, configured = _draw_text(draws[param]), _floats(columns[param])
        else:
            value = float(ident['parameters'][param])
            configured_text, configured = f'`{param}` {value:g}', np.full(len(measured), value)
        cells = []
        for v in (measured, measured - configured):
            v = v[np.isfinite(v)]
            cells.append(' / '.join(_g(x) for x in np.percentile(v, (PERCENTILES[1], 50, PERCENTILES[-2])))
                         if len(v) else 'nan')
        lines.append(f'| `{column}` | {configured_text} | {cells[0]} | {cells[1]} |')
    return lines


def summary_text(spec: dict, sessions: list, columns: dict, stats: dict, series_names=(), note: str = '') -> str:
    ident = spec['identity']
    axes = ident['parameters']['axes']
    rows = len(columns['realisation'])
    refused = sum(1 for r in columns['refused'] if r)
    lines = ['# ringgyro_mc summary', '',
             f'- spec: `{spec.get("spec_path", "?")}`, hash `{spec["hash"]}`',
             f'- realisations: {spec["realisations"]}, root seed {ident["seed"]}; rows (realisation x workload '
             f'item): {rows}; refused configurations: {refused}',
             f'- sensor: axes {", ".join(axes)}, fidelity {ident["parameters"]["fidelity"]}, drive '
             f'{ident["parameters"]["drive.mode"]}, sense {ident["parameters"]["sense.mode"]}, output '
             f'{ident["parameters"]["output_rate_hz"]:g} Hz']
    w = ident['workload']
    if 'profile' in w:
        lines.append(f'- workload: profile `{w["profile"]}` for {w["duration_s"]:g} s')
    else:
        lines.append(f'- workload: {len(w["bags"])} bag(s), topic `{w["topic"]}`: ' +
                     ', '.join(f'`{b}`' for b in w['bags']))
    lines.append('- draws: ' + ('; '.join(_draw_text(d) for d in ident['draws']) or 'none'))
    total = sum(s.get('wall_s', 0.0) for s in sessions)
    lines.append(f'- wall time: {total:.1f} s in {len(sessions)} session(s) (' +
                 '; '.join(f'{s.get("runs", 0)} runs in {s.get("wall_s", 0.0):.1f} s on {s.get("workers", "?")} '
                           f'workers{" at " + s["scheduler"] if s.get("scheduler") else ""}' for s in sessions) + ')')
    if sessions and sessions[-1].get('versions'):
        lines.append('- versions: ' + ', '.join(f'{k} {v}' for k, v in sessions[-1]['versions'].items()))
    lines += ['', '## Percentiles', '', 'Over every row; n is the number of finite values (NaN: not '
              'identifiable, e.g. the scale factor of an axis whose true rate is constant). Errors, bias and scale '
              'factor are against what an ideal sensor of each ring\'s own response (its sense mode and the '
              'output interval) reads of the true rate, so that its bandwidth acting on a moving input is not '
              'read as an error of the sensor.', '',
              '| metric | n | ' + ' | '.join(f'P{p}' for p in PERCENTILES) + ' |',
              '|---|---|' + '---|' * len(PERCENTILES)]
    for name, s in stats.items():
        lines.append(f'| {name} | {s["finite"]} | ' + ' | '.join(_g(v) for v in s['percentiles']) + ' |')
    lines += ['', '## Worst status', '', 'Rows per worst status of any sample (refused: the drawn configuration was '
              'refused, its reason in the refused column).', '',
              '| axis | ' + ' | '.join(s or 'refused' for s in STATUS_ORDER) + ' |',
              '|---|' + '---|' * len(STATUS_ORDER)]
    for axis in axes:
        col = columns[f'worst_status_{axis}']
        lines.append(f'| {axis} | ' + ' | '.join(str(col.count(s)) for s in STATUS_ORDER) + ' |')
    if clocked(spec):
        lines += clock_lines(spec, columns)
    drawn = spec['draw_columns']
    if drawn:
        lines += ['', '## What explains each metric', '',
                  f"Spearman's rank correlation rho of each metric with each drawn parameter; 'explained by' names "
                  f'the one with the largest |rho| when it is at least {EXPLAINS_RHO:g}.', '',
                  '| metric | explained by | ' + ' | '.join(f'`{c}`' for c in drawn) + ' |',
                  '|---|---|' + '---|' * len(drawn)]
        for name, s in stats.items():
            lines.append(f'| {name} | {s["explains"] or "-"} | ' + ' | '.join(
                'nan' if not math.isfinite(s['rho'][c]) else f'{s["rho"][c]:+.2f}' for c in drawn) + ' |')
    lines += ['', '## Figures', '', *(f'- `figures/{name}`' for name in figure_names(spec)),
              *(f'- `figures/{name}`: realisation 0 in time: the true rate, the ideal sensor\'s reading, the '
                'measured rate and its error' for name in series_names)]
    if note:
        lines.append(f'- no series figures: {note}')
    lines.append('')
    return '\n'.join(lines)


STATUS_ORDER = ('ok', 'settling', 'saturated', 'pull_in', 'nonfinite', '')


def _draw_text(d: dict) -> str:
    axis = ' per axis' if d['per_axis'] else ''
    if 'uniform' in d:
        return f'`{d["name"]}`{axis} uniform [{d["uniform"][0]:g}, {d["uniform"][1]:g}]'
    n = d['normal']
    cut = f', truncated at {n["truncate_sigma"]:g} sd' if n['truncate_sigma'] is not None else ''
    return f'`{d["name"]}`{axis} normal (mean {n["mean"]:g}, sd {n["sd"]:g}{cut})'


def _safe(name: str) -> str:
    return ''.join(ch if ch.isalnum() or ch in '._-' else '_' for ch in name).strip('_')


def figure_names(spec: dict) -> list:
    axes = spec['identity']['parameters']['axes']
    names = [f'histograms_{axis}.png' for axis in axes]
    if 'z' in axes:
        names.append('histogram_heading_drift_deg.png')
    return names + [f'vs_{_safe(c)}.png' for c in spec['draw_columns']]


UNITS = (('_rad_s', 'rad/s'), ('_deg', 'deg'), ('_s', 's'), ('scale_factor_error', '1'), ('ok_fraction', '1'),
         ('damping_ratio', '1'), ('_hz', 'Hz'), ('_per_s', '1/s'), ('_m', 'm'), ('_v', 'V'), ('_k', 'K'),
         ('_ppm', 'ppm'))
"""A column's unit from its name's suffix (the project's names carry their units; '1': dimensionless), for
axis labels."""


def unit_of(name: str) -> str:
    """The unit of metric or parameter ``name`` (its SI suffix; ``[x]`` axis tags ignored), or ''."""
    base = name.split('[')[0]
    if base[-2:] in ('_x', '_y', '_z'):
        base = base[:-2]             # a per-axis metric without a unit suffix: scale_factor_error_z, ...
    for suffix, unit in sorted(UNITS, key=lambda u: -len(u[0])):
        if base.endswith(suffix):
            return unit
    return ''


def _label(name: str) -> str:
    unit = unit_of(name)
    return f'{name} [{unit}]' if unit else name


def _ticks(ax) -> None:
    """Few ticks, with a shared exponent, so that labels of small numbers do not run into each other."""
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(4))
    ax.yaxis.set_major_locator(MaxNLocator(4))
    for axis in (ax.xaxis, ax.yaxis):
        formatter = axis.get_major_formatter()
        if hasattr(formatter, 'set_powerlimits'):
            formatter.set_powerlimits((-2, 3))
        axis.get_offset_text().set_fontsize(6)
    ax.tick_params(labelsize=6)


def shown_pairs(spec: dict, stats: dict) -> dict:
    """{drawn column: [metrics]} whose scatter is worth a panel: the metric varies and |rho| >= EXPLAINS_RHO."""
    out = {}
    for c in spec['draw_columns']:
        out[c] = [n for n in stats if _varies(stats[n]['values']) and math.isfinite(stats[n]['rho'][c])
                  and abs(stats[n]['rho'][c]) >= EXPLAINS_RHO]
    return out


def figures(directory: pathlib.Path, spec: dict, columns: dict, stats: dict) -> None:
    from ..analysis import figures as af

    plt = af.plt
    axes = spec['identity']['parameters']['axes']
    for axis in axes:
        names = [t.format(axis=axis) for key, t, _ in metrics.RING_METRICS if key != 'worst_status']
        _hist_grid(plt, directory / f'histograms_{axis}.png', names, stats, f'{axis} ring')
    if 'z' in axes:
        _hist_grid(plt, directory / 'histogram_heading_drift_deg.png', [metrics.HEADING[0]], stats, 'heading')
    for c, names in shown_pairs(spec, stats).items():
        x = _floats(columns[c])
        fig, panels = _panels(plt, names or [''], min(4, max(1, len(names))))
        for name, ax in panels:
            if not name:
                ax.text(0.5, 0.5, f'no metric follows {c}\n(every |rho| < {EXPLAINS_RHO:g})', ha='center',
                        va='center', transform=ax.transAxes, fontsize=9)
                ax.set_axis_off()
                continue
            ax.plot(x, stats[name]['values'], '.', ms=3, alpha=0.6)
            ax.set_title(f'{name}, rho {stats[name]["rho"][c]:+.2f}', fontsize=7)
            ax.set_xlabel(_label(c), fontsize=7)
            ax.set_ylabel(f'[{unit_of(name)}]' if unit_of(name) else '', fontsize=6)
            _ticks(ax)
            ax.grid(alpha=0.3)
        fig.suptitle(f'metrics against {c} ({len(x)} rows; those with |rho| >= {EXPLAINS_RHO:g})', fontsize=9)
        _save(plt, fig, directory / f'vs_{_safe(c)}.png')


SERIES_POINTS = 4000
"""At most this many points per line of a series figure (every k-th sample)."""


def series_figure(path: pathlib.Path, item, axes, output) -> None:
    """The measured rate beside the true rate on each axis, and the error, of one realisation over one
    workload item (``output``: a :class:`.simulate.Output`)."""
    from ..analysis import figures as af

    plt = af.plt
    t = np.asarray(output.times_s)
    step = max(1, math.ceil(len(t) / SERIES_POINTS))
    fig, grid = plt.subplots(2, len(axes), figsize=(4.2 * len(axes), 5.0), squeeze=False, sharex=True)
    for j, axis in enumerate(axes):
        true, est = output.true_rad_s[j][::step], output.estimated_rad_s[j][::step]
        ideal = output.ideal_rad_s[j][::step]
        top, bottom = grid[0][j], grid[1][j]
        top.plot(t[::step], true, color='0.4', lw=1.2, label='true')
        top.plot(t[::step], ideal, color='tab:orange', lw=0.8, ls='--', label='ideal sensor (its response)')
        top.plot(t[::step], est, color='tab:blue', lw=0.6, label='measured')
        top.set_title(f'{axis} ring', fontsize=8)
        top.set_ylabel('rate [rad/s]', fontsize=7)
        top.legend(fontsize=6, loc='upper right')
        bottom.plot(t[::step], est - ideal, color='tab:red', lw=0.6)
        bottom.set_ylabel('measured - ideal [rad/s]', fontsize=7)
        bottom.set_xlabel('time since the start [s]', fontsize=7)
        for ax in (top, bottom):
            _ticks(ax)
            ax.grid(alpha=0.3)
    fig.suptitle(f'realisation 0 over {item.label}', fontsize=9)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.1, top=0.88, wspace=0.35, hspace=0.25)
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)


def series(directory: pathlib.Path, spec_obj, items) -> list:
    """Draw each workload item's series figure of realisation 0 (run again: a realisation's output depends only
    on the spec and its index) into ``directory``; returns the names written."""
    from . import simulate

    names = []
    for item in items:
        result = simulate.run_batch(spec_obj, item, [0], keep_outputs=True)
        if not result.outputs:
            continue               # realisation 0 was refused: its reason is in realisations.csv
        name = f'series_w{item.index}.png'
        series_figure(directory / name, item, list(spec_obj.axes), result.outputs[0])
        names.append(name)
    return names


def _varies(v) -> bool:
    v = v[np.isfinite(v)]
    return len(v) > 1 and np.ptp(v) > 0.0


def _panels(plt, names, ncol: int):
    """A figure of one panel per name, ``ncol`` to a row: (figure, [(name, axes)]); the spare panels hidden."""
    nrow = max(1, math.ceil(len(names) / ncol))
    fig, grid = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.5 * nrow), squeeze=False)
    axes = list(grid.flat)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    return fig, list(zip(names, axes))


def _hist_grid(plt, path, names, stats, title) -> None:
    if len(names) == 1:
        fig, grid = plt.subplots(1, 1, figsize=(5.0, 3.6), squeeze=False)
        panels = [(names[0], grid[0][0])]
    else:
        fig, panels = _panels(plt, names, min(4, len(names)))
    for name, ax in panels:
        v = stats[name]['values']
        v = v[np.isfinite(v)]
        if len(v) and np.ptp(v) > 0:
            ax.hist(v, bins=min(50, max(5, int(math.sqrt(len(v))))), color='tab:blue', alpha=0.8)
        elif len(v):
            ax.text(0.5, 0.5, f'every row: {v[0]:.6g}', ha='center', va='center', transform=ax.transAxes,
                    fontsize=7)
        else:
            ax.text(0.5, 0.5, 'no finite values', ha='center', va='center', transform=ax.transAxes, fontsize=7)
        ax.set_title(name, fontsize=7)
        ax.set_xlabel(f'[{unit_of(name)}]' if unit_of(name) else '', fontsize=6)
        _ticks(ax)
        ax.set_ylabel('rows', fontsize=6)
        ax.grid(alpha=0.3)
    fig.suptitle(f'{title}: histograms over {len(stats[names[0]]["values"])} rows', fontsize=9)
    _save(plt, fig, path)


FIGURE_DPI = 80


def _save(plt, fig, path) -> None:
    # a fixed layout: tight_layout draws every figure twice (the report's time was mostly that)
    single = len(fig.axes) == 1
    fig.subplots_adjust(left=0.14 if single else 0.06, right=0.96 if single else 0.98, bottom=0.15 if single else 0.1,
                        top=0.86, wspace=0.4, hspace=0.9)
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)


def write(directory, run=None, note: str = '') -> pathlib.Path:
    """Write ``summary.md`` and ``figures/`` of the results in ``directory``; returns summary.md.

    ``run``: (the run's :class:`.spec.Spec`, its workload items), for the series figures, which run
    realisation 0 again; None leaves them out, with ``note`` (why) in the summary."""
    directory = pathlib.Path(directory)
    spec, sessions, columns = read_results(directory)
    stats = analyse(spec, columns)
    tmp = directory / f'.report.{os.getpid()}.tmp'
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        (tmp / 'figures').mkdir(parents=True)
        figures(tmp / 'figures', spec, columns, stats)
        extra = series(tmp / 'figures', *run) if run is not None else []
        (tmp / 'summary.md').write_text(summary_text(spec, sessions, columns, stats, extra, note))
        final = directory / 'figures'
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp / 'figures', final)
        os.replace(tmp / 'summary.md', directory / 'summary.md')
    except OSError as exc:
        msg = f'cannot write the report in {directory}: {exc.strerror or exc}'
        raise ResultsError(msg) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return directory / 'summary.md'
