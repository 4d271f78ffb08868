"""The Monte Carlo runner: realisations in batches on Dask distributed, results kept as they finish.

:func:`run` reads the workload once (:mod:`.workload`), opens the results directory (:mod:`.store`:
refused if it holds another spec's results), finds what is missing, and sends it to the workers in
batches, each one task (:func:`.simulate.run_batch`: one RingBatch of all its rings). Each finished
batch is committed to its own file before the next is awaited, so an interruption (Ctrl-C, a killed
worker, a lost node) loses no finished realisation and a rerun completes only what is missing. The
cluster is a ``distributed.LocalCluster`` on this machine (processes on 127.0.0.1, one thread each, mutual
TLS with a certificate made for the run, no dashboard unless asked) or an existing scheduler by address
(tcp://, or tls:// with Dask's configured certificates): the same code either way. A spec whose one
realisation would keep more than MAX_BATCH_BYTES of samples is refused before anything is written.
When all is done, realisations.csv is written atomically and the report drawn (:mod:`.report`).

Batches: :func:`batch_size` realisations per task, about TASKS_PER_WORKER tasks per worker (balance and
progress), bounded by MAX_BATCH_RINGS rings and MAX_BATCH_BYTES of kept samples. Results do not depend
on it, nor on the number of workers or the order tasks finish in (:mod:`.simulate`). No ROS imports.
"""
from __future__ import annotations

import contextlib
import datetime
import hashlib
import json
import logging
import math
import os
import pathlib
import platform
import time

from .. import files
from ..errors import ClusterError, ConfigError, FileError, ResultsError
from . import outputs, report, simulate, store, workload
from . import spec as spec_mod

TASKS_PER_WORKER = 4
MAX_BATCH_RINGS = 512
"""The most rings one task steps (RingBatch's buffers grow with it; beyond a few hundred the kernel call
gains nothing)."""
MAX_BATCH_BYTES = 1024**3
"""The most sample memory a task keeps for its figures [bytes] (about 30 bytes per ring and sample)."""
BYTES_PER_RING_SAMPLE = 30
CONNECT_TIMEOUT_S = 10.0
LOOPBACK = '127.0.0.1'
WORKER_WAIT_S = 60.0


def spec_hash(spec, items) -> str:
    """The run's identity: the spec's (:meth:`.spec.Spec.identity`) and what each workload item feeds the
    sensor (its digest)."""
    text = json.dumps({'identity': spec.identity(), 'items': [it.digest for it in items]}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def reload(out_dir) -> tuple:
    """The run in ``out_dir`` again, for its report's series figures: ((spec, workload items), '') from the
    spec file its spec.json names, or (None, why not) when that file has gone, no longer loads or has
    changed since the run (its hash)."""
    meta = store.read_json(pathlib.Path(out_dir) / store.SPEC_NAME)
    path = meta.get('spec_path') if isinstance(meta, dict) else None
    if not path:
        return None, f'{store.SPEC_NAME} names no spec file'
    try:
        spec = spec_mod.load(path)
        items = workload.prepare(spec)
    except (ConfigError, FileError) as exc:
        return None, f'the spec {path} no longer loads ({exc})'
    if spec_hash(spec, items) != meta.get('hash'):
        return None, f'the spec {path} or its workload has changed since the run'
    return (spec, items), ''


def realisation_bytes(spec, items) -> float:
    """The sample memory one realisation keeps over the longest workload item [bytes]."""
    samples = max(it.duration_s for it in items) * spec.values['output_rate_hz'] + 1
    return BYTES_PER_RING_SAMPLE * len(spec.axes) * samples


def check_memory(spec, items) -> None:
    """ConfigError unless one realisation's samples fit in MAX_BATCH_BYTES (a batch holds at least one)."""
    need = realisation_bytes(spec, items)
    if need > MAX_BATCH_BYTES:
        longest = max(it.duration_s for it in items)
        msg = (f'spec {spec.path}: one realisation would keep {files.size_text(need)} of samples ({longest:g} s at '
               f'output_rate_hz {spec.values["output_rate_hz"]:g} on {len(spec.axes)} ring(s), about '
               f'{BYTES_PER_RING_SAMPLE} B per ring and sample), more than the {files.size_text(MAX_BATCH_BYTES)} '
               'a task may keep: shorten the workload or lower output_rate_hz')
        raise ConfigError(msg)


def batch_size(spec, items, runs: int, workers: int) -> int:
    """Realisations per task (module docstring)."""
    rings = len(spec.axes)
    samples = max(it.duration_s for it in items) * spec.values['output_rate_hz'] + 1
    by_memory = int(MAX_BATCH_BYTES // (BYTES_PER_RING_SAMPLE * rings * samples))
    wanted = math.ceil(runs / (TASKS_PER_WORKER * max(1, workers)))
    return max(1, min(wanted, MAX_BATCH_RINGS // rings, by_memory))


def versions() -> dict:
    import dask
    import distributed
    import numpy

    out = {'python': platform.python_version(), 'numpy': numpy.__version__, 'dask': dask.__version__,
           'distributed': distributed.__version__}
    from importlib.metadata import PackageNotFoundError, version
    try:
        out['ringgyro_ros'] = version('ringgyro_ros')
    except PackageNotFoundError:      # run from a source tree
        out['ringgyro_ros'] = 'source tree'
    return out


SCHEMES = ('tcp', 'tls')
"""The transports a --scheduler address may name (none: tcp)."""
CERT_DAYS = 2
"""Validity of the local cluster's temporary certificate [days]."""
OPENSSL_TIMEOUT_S = 60.0


def scheduler_security(scheduler: str):
    """The ``distributed.Security`` for the address ``scheduler`` (``tcp://HOST:PORT``, ``tls://HOST:PORT`` or
    ``HOST:PORT``): None for tcp; for tls, the certificates of Dask's configuration
    (``distributed.comm.tls.ca-file`` and ``distributed.comm.tls.client.cert``/``.key``, docs/montecarlo.md).
    ClusterError, before any connection is tried, for an empty address, another scheme or tls without them."""
    from distributed.security import Security

    address = scheduler.strip()
    if not address:
        msg = '--scheduler needs an address (tcp://HOST:PORT or tls://HOST:PORT); without it the local cluster runs'
        raise ClusterError(msg)
    scheme, sep, rest = address.partition('://')
    if not sep:
        scheme, rest = 'tcp', address
    if scheme not in SCHEMES:
        msg = (f'--scheduler {scheduler}: the scheme {scheme!r} cannot be used; give tcp://HOST:PORT or '
               'tls://HOST:PORT')
        raise ClusterError(msg)
    if not rest or rest.startswith(':'):
        msg = f'--scheduler {scheduler}: no host; give {scheme}://HOST:PORT'
        raise ClusterError(msg)
    if scheme == 'tcp':
        return None
    security = Security()
    missing = [key for key, value in (('distributed.comm.tls.ca-file', security.tls_ca_file),
                                      ('distributed.comm.tls.client.cert', security.tls_client_cert))
               if not value]
    if missing:
        verb = 'is' if len(missing) == 1 else 'are'
        msg = (f'--scheduler {scheduler}: tls needs certificates in Dask\'s configuration, and '
               f'{" and ".join(missing)} {verb} not set (docs/montecarlo.md, "A TLS cluster")')
        raise ClusterError(msg)
    return security


def local_security():
    """Mutual TLS for the local cluster: one temporary self-signed certificate (made by ``openssl``, kept in
    memory only), the CA and the certificate of the scheduler, the workers and this client alike. A process
    that does not hold its key cannot connect."""
    import shutil
    import subprocess
    import tempfile

    from distributed.security import Security

    openssl = shutil.which('openssl')
    if openssl is None:
        msg = ('the local cluster needs openssl (to make its temporary TLS certificate); install it '
               '(apt-get install openssl)')
        raise ClusterError(msg)
    with tempfile.TemporaryDirectory(prefix='ringgyro_mc_tls_') as tmp:
        key, cert = os.path.join(tmp, 'key.pem'), os.path.join(tmp, 'cert.pem')
        try:
            done = subprocess.run([openssl, 'req', '-x509', '-newkey', 'ec', '-pkeyopt', 'ec_paramgen_curve:prime256v1',
                                   '-nodes', '-keyout', key, '-out', cert, '-days', str(CERT_DAYS), '-subj',
                                   '/CN=ringgyro_mc local cluster', '-addext', f'subjectAltName=IP:{LOOPBACK}'],
                                  capture_output=True, text=True, timeout=OPENSSL_TIMEOUT_S, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            msg = f'cannot make the local cluster\'s TLS certificate with {openssl}: {_first_line(exc)}'
            raise ClusterError(msg) from None
        if done.returncode != 0:
            msg = f'cannot make the local cluster\'s TLS certificate with {openssl}: {_first_line(done.stderr)}'
            raise ClusterError(msg)
        with open(cert, encoding='ascii') as f:
            cert_pem = f.read()
        with open(key, encoding='ascii') as f:
            key_pem = f.read()
    pem = {'tls_ca_file': cert_pem}
    for role in ('client', 'scheduler', 'worker'):
        pem[f'tls_{role}_cert'] = cert_pem
        pem[f'tls_{role}_key'] = key_pem
    return Security(require_encryption=True, **pem)


@contextlib.contextmanager
def client_for(workers: int | None, scheduler: str | None, dashboard: bool = False, quiet: bool = False):
    """A distributed Client: on ``scheduler`` (an address, :func:`scheduler_security`), or on a LocalCluster
    of ``workers`` processes on 127.0.0.1 (default: one per core) with mutual TLS (:func:`local_security`),
    with Dask's dashboard only if ``dashboard`` (on 127.0.0.1, its address logged). ``quiet``: the cluster's
    processes log only critical errors (a stray connection to one of its ports is an error there, not the
    run's). The client's own log of a lost scheduler (its reconnection's traceback) is silenced: the run
    reports the loss in one line (:func:`_run_tasks`). Closed, with its cluster, on leaving."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        security = scheduler_security(scheduler)
        with _client_logs_quiet():
            try:
                client = Client(scheduler.strip(), timeout=CONNECT_TIMEOUT_S, set_as_default=False,
                                security=security)
            except (OSError, TimeoutError) as exc:
                msg = f'cannot reach the Dask scheduler at {scheduler}: {_first_line(exc)}'
                raise ClusterError(msg) from None
            try:
                try:
                    client.wait_for_workers(1, timeout=WORKER_WAIT_S)
                except TimeoutError:
                    msg = f'the Dask scheduler at {scheduler} has no worker (waited {WORKER_WAIT_S:g} s)'
                    raise ClusterError(msg) from None
                yield client
            finally:
                _close(client)
        return
    if dashboard:
        try:
            import bokeh  # noqa: F401
        except ImportError:
            msg = "--dashboard needs the bokeh package, which is not installed (Dask's dashboard is drawn with it)"
            raise ClusterError(msg) from None
    import dask

    n = workers or os.cpu_count() or 1
    # every server on loopback: the scheduler, the workers, and their HTTP endpoints (which would
    # otherwise take port 8787 on every interface); the dashboard's pages only when asked, and without it no
    # HTTP route at all (the scheduler's and workers' /info and /json pages answer anyone, without TLS)
    routes = {} if dashboard else {'distributed.scheduler.http.routes': [], 'distributed.worker.http.routes': []}
    with dask.config.set(routes):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host=LOOPBACK, protocol='tls://',
                               security=local_security(), dashboard_address=f'{LOOPBACK}:0',
                               scheduler_kwargs={'dashboard': dashboard},
                               silence_logs=logging.CRITICAL if quiet else logging.ERROR)
    try:
        with _client_logs_quiet():
            client = Client(cluster, set_as_default=False)
            try:
                yield client
            finally:
                _close(client)
    finally:
        cluster.close()


CLIENT_LOGGERS = ('distributed.client', 'distributed.batched', 'distributed.core', 'distributed.comm')
"""The client side's loggers that report a lost scheduler with a traceback (the client's reconnection; the
batched stream's "Batched Comm Closed", logged at INFO with its exception, under the run's one line)."""


@contextlib.contextmanager
def _client_logs_quiet():
    loggers = [logging.getLogger(name) for name in CLIENT_LOGGERS]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)


CLOSE_TIMEOUT_S = 5.0


def _close(client) -> None:
    """Close ``client`` within CLOSE_TIMEOUT_S, also when its scheduler is gone."""
    with contextlib.suppress(OSError, TimeoutError):
        client.close(timeout=CLOSE_TIMEOUT_S)


def _first_line(exc) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _workers(client) -> int:
    return max(1, sum(client.nthreads().values()))


def run(spec, out_dir, workers: int | None = None, scheduler: str | None = None, force: bool = False,
        keep_outputs: bool = False, batch: int | None = None, progress=None, log=None, dashboard: bool = False,
        quiet: bool = False) -> dict:
    """Run (or complete) the Monte Carlo of ``spec`` in ``out_dir``.

    Parameters
    ----------
    workers : int, optional
        Processes of the local cluster (default: one per core); not used with ``scheduler``.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port`` or ``tls://host:port``,
        :func:`scheduler_security`).
    force : bool
        Discard the results already in ``out_dir`` (another spec's included) and start afresh.
    keep_outputs : bool
        Also write each realisation's Imu stream (:mod:`.outputs`).
    batch : int, optional
        Realisations per task (default :func:`batch_size`).
    progress : callable, optional
        ``progress(done, total, wall_s)`` in realisation runs, after each finished batch.
    log : callable, optional
        ``log(text)``: notes for the user (what is already done, bag warnings, the dashboard's address).
    dashboard : bool
        Start Dask's dashboard on the local cluster (on 127.0.0.1; its address is logged).
    quiet : bool
        The local cluster's processes log only critical errors.

    Returns
    -------
    dict
        ``runs`` done now, ``already`` done before, ``rows`` in realisations.csv, ``wall_s`` (all of it),
        ``run_s`` (without the report), ``workers``, ``summary`` (the path of summary.md), ``cluster_start_s``,
        ``tasks_s`` (the tasks' time by phase, summed over tasks: setup, advance, metrics).
    """
    log = log or (lambda text: None)
    wall0 = time.perf_counter()
    started = datetime.datetime.now(datetime.UTC).isoformat(timespec='seconds')
    items = workload.prepare(spec)
    check_memory(spec, items)
    for it in items:
        for note in it.notes:
            log(note)
    h = spec_hash(spec, items)
    columns = simulate.columns(spec)
    meta = {'format': 1, 'spec_path': str(spec.path), 'identity': spec.identity(), 'realisations': spec.realisations,
            'draw_columns': spec.draw_columns(), 'items': [it.label for it in items]}
    results = store.Store.open(out_dir, h, meta, columns, force)
    session = {'runs': 0, 'tasks_s': {}, 'cluster_start_s': 0.0}
    n_workers = 0
    complete = False
    try:
        done = results.rows()
        todo = {it.index: [i for i in range(spec.realisations) if (it.index, i) not in done] for it in items}
        total = sum(len(v) for v in todo.values())
        already = len(items) * spec.realisations - total
        if already:
            log(f'{already} of {len(items) * spec.realisations} realisation runs already done in {out_dir}; '
                f'running the {total} missing')
        if total:
            t_cluster = time.perf_counter()
            with client_for(workers, scheduler, dashboard, quiet) as client:
                session['cluster_start_s'] = time.perf_counter() - t_cluster
                if dashboard and scheduler is None:
                    log(f'Dask dashboard at {client.dashboard_link}')
                n_workers = _workers(client)
                size = batch or batch_size(spec, items, total, n_workers)
                _run_tasks(client, spec, items, todo, size, keep_outputs, results, progress, wall0, session)
        rows = results.finish(spec.realisations, len(items))
        complete = True
    finally:
        if not complete and not session['runs'] and results.created:
            results.remove()           # a refusal (no scheduler, ...) or an interruption before any result
        else:
            wall = time.perf_counter() - wall0
            with contextlib.suppress(FileError, ResultsError):   # the session log must not hide an error
                store.append_session(results.dir, {
                    'started': started, 'wall_s': round(wall, 3), 'runs': session['runs'], 'workers': n_workers,
                    'scheduler': scheduler or '', 'cluster_start_s': round(session['cluster_start_s'], 3),
                    'tasks_s': {k: round(v, 3) for k, v in session['tasks_s'].items()}, 'versions': versions()})
            results.close()
    simulated_s = time.perf_counter() - wall0
    summary = report.write(out_dir, (spec, items))
    return {'runs': session['runs'], 'already': already, 'rows': rows, 'wall_s': time.perf_counter() - wall0,
            'run_s': simulated_s, 'workers': n_workers, 'summary': summary,
            'cluster_start_s': session['cluster_start_s'], 'tasks_s': dict(session['tasks_s'])}


def _run_tasks(client, spec, items, todo, size, keep_outputs, results, progress, wall0, session) -> None:
    """Submit the missing runs ``todo`` ({item: [realisation]}) in batches of ``size`` and commit each result
    as it comes; ``session['runs']`` counts the committed ones (also when interrupted)."""
    from distributed import as_completed
    from distributed.client import FutureCancelledError
    from distributed.comm.core import CommClosedError
    from distributed.scheduler import KilledWorker

    spec_f = client.scatter(spec, broadcast=True, hash=False)
    item_f = {it.index: client.scatter(it, broadcast=True, hash=False) for it in items}
    futures = []
    for k, indices in todo.items():
        for start in range(0, len(indices), size):
            chunk = indices[start:start + size]
            futures.append(client.submit(simulate.run_batch, spec_f, item_f[k], chunk, keep_outputs, pure=False))
    total = sum(len(v) for v in todo.values())
    done = 0
    out_dir = results.dir / store.OUTPUTS
    if progress is not None:
        progress(0, total, time.perf_counter() - wall0)
    try:
        for fut in as_completed(futures, loop=client.loop):
            try:
                res = fut.result()
            except KilledWorker as exc:
                msg = (f'a worker died running a batch, {exc.args[1] if len(exc.args) > 1 else ""} (out of memory?); '
                       'finished realisations are kept: run again to continue')
                raise ClusterError(' '.join(msg.split())) from None
            except (FutureCancelledError, CommClosedError):
                msg = ('the connection to the Dask scheduler was lost (was it stopped?); finished realisations are '
                       'kept: run again to continue')
                raise ClusterError(msg) from None
            except ImportError as exc:
                msg = (f'a worker cannot run ringgyro_mc tasks ({_first_line(exc)}): start the workers in the '
                       'ringgyro environment (scripts/env dask worker ...)')
                raise ClusterError(msg) from None
            if keep_outputs and res.outputs:
                out_dir.mkdir(exist_ok=True)
                item = items[res.item]
                for index, output in res.outputs.items():
                    outputs.write_imu_bag(outputs.bag_path(out_dir, index, res.item, len(items)), item, spec.axes,
                                          output, spec.values)
            results.write_part(res.item, res.indices, res.rows)
            done += len(res.indices)
            session['runs'] = done
            for phase, seconds in res.phases.items():
                session['tasks_s'][phase] = session['tasks_s'].get(phase, 0.0) + seconds
            if progress is not None:
                progress(done, total, time.perf_counter() - wall0)
    finally:
        for fut in futures:
            if not fut.done():
                fut.cancel()
