"""ringgyro_mc on a real Dask cluster: a ``dask scheduler`` and two ``dask worker`` processes started
here on loopback (ports picked here, every process bound to 127.0.0.1, started under scripts/env so the
workers import the package), the run sent with ``--scheduler`` (issue 16).

- every socket the cluster's processes listen on is bound to 127.0.0.1, the local cluster's too;

- the results are byte for byte the local cluster's;
- a worker killed (SIGKILL) while the run is under way loses nothing and changes nothing: the scheduler
  sends its batch to the other worker, and realisations.csv is again the local run's.
"""
import contextlib
import os
import pathlib
import signal
import socket
import subprocess
import time

import pytest
import yaml

from conftest import require
from ringgyro_ros.cli import mc as mc_cli

require('distributed', 'scripts/setup installs it (scripts/requirements.lock)')

ROOT = pathlib.Path(__file__).resolve().parents[2]
ENV = ROOT / 'scripts' / 'env'
SPEC = {'params_file': str(ROOT / 'config' / 'ringgyro.yaml'), 'params': {'fidelity': 'envelope', 'axes': ['z']},
        'realisations': 24, 'seed': 9,
        'draws': {'ring.damping_ratio': {'normal': {'mean': 1.0e-4, 'sd': 1.0e-5, 'truncate_sigma': 3}},
                  'imperfection.frequency_split_hz': {'uniform': [0.0, 0.2]}},
        'workload': {'profile': 'sine:0.5:1.0', 'duration_s': 60.0}}


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def wait_for(condition, timeout_s: float, what: str, poll_s: float = 0.01):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll_s)
    raise AssertionError(f'timed out after {timeout_s:g} s waiting for {what}')


@pytest.fixture
def cluster(tmp_path):
    """(scheduler address, worker processes); every process stopped, by its own process group, after."""
    port = free_port()
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    procs = []

    def start(name, *args):
        log = open(tmp_path / f'{name}.log', 'w')  # noqa: SIM115 - closed with the process below
        p = subprocess.Popen([str(ENV), 'dask', *args], stdout=log, stderr=subprocess.STDOUT, env=env,
                             start_new_session=True, cwd=tmp_path)
        procs.append((p, log))
        return p

    address = f'tcp://127.0.0.1:{port}'
    # --dashboard-address on loopback too: without it their HTTP servers listen on every interface
    scheduler = start('scheduler', 'scheduler', '--host', '127.0.0.1', '--port', str(port), '--dashboard-address',
                      '127.0.0.1:0')
    workers = [start(f'worker{k}', 'worker', address, '--host', '127.0.0.1', '--nthreads', '1', '--no-nanny',
                     '--dashboard-address', '127.0.0.1:0', '--name', f'w{k}', '--death-timeout', '60')
               for k in range(2)]
    try:
        client = wait_for(lambda: _connect(address), 60.0, 'the scheduler', poll_s=0.2)
        try:
            client.wait_for_workers(2, timeout=60)
        finally:
            client.close()
        assert_loopback_only([scheduler.pid] + [w.pid for w in workers])
        yield address, workers
    finally:
        for p, _ in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p, log in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait()
            log.close()


def assert_loopback_only(pids):
    """Every socket these processes listen on is bound to 127.0.0.1."""
    import psutil
    for pid in pids:
        sockets = psutil.Process(pid).net_connections(kind='inet')
        listening = [c.laddr for c in sockets if c.status == psutil.CONN_LISTEN]
        assert listening, pid
        assert all(addr.ip == '127.0.0.1' for addr in listening), (pid, listening)


def test_the_local_cluster_listens_on_loopback_only():
    from ringgyro_ros.mc import runner
    with runner.client_for(2, None) as client:
        pids = list(client.run(os.getpid).values())
        assert len(pids) == 2
        assert_loopback_only([os.getpid(), *pids])        # the scheduler runs in this process


def _connect(address):
    from distributed import Client
    try:
        return Client(address, timeout=2, set_as_default=False)
    except (OSError, TimeoutError):
        return None


def test_a_run_on_a_dask_cluster_equals_the_local_run_even_when_a_worker_is_killed(tmp_path, cluster):
    address, workers = cluster
    spec = tmp_path / 'spec.yaml'
    spec.write_text(yaml.safe_dump(SPEC, sort_keys=False))
    assert mc_cli.main(['run', str(spec), '--out', str(tmp_path / 'local'), '--workers', '2', '--quiet']) == 0
    local = (tmp_path / 'local' / 'realisations.csv').read_bytes()

    # the same spec on the cluster, 12 batches of 2; one worker killed once the first batch is in
    out = tmp_path / 'remote'
    run = subprocess.Popen([str(ENV), 'ringgyro_mc', 'run', str(spec), '--out', str(out), '--scheduler', address,
                            '--batch-size', '2', '--quiet'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, cwd=tmp_path)
    try:
        wait_for(lambda: (out / 'parts').is_dir() and any((out / 'parts').glob('batch-*.csv')), 120.0,
                 'the first finished batch')
        finished_before_kill = len(list((out / 'parts').glob('batch-*.csv')))
        os.killpg(workers[0].pid, signal.SIGKILL)
        _, err = run.communicate(timeout=300)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 0, err
    assert finished_before_kill < 12, 'the run ended before the worker was killed: nothing was tested'
    assert workers[0].wait(timeout=10) == -signal.SIGKILL
    assert (out / 'realisations.csv').read_bytes() == local
    assert len(list((out / 'parts').glob('batch-*.csv'))) == 12
