"""ringgyro_mc against a hostile user (issue 25 F): the local cluster's credentials, unusable scheduler
addresses, damaged results files, a lost scheduler, a FIFO where a file is read, a realisation too large
to keep, seeds beyond int64, a full disk, a bag's gap; each a refusal in one line, nothing left behind."""
import asyncio
import contextlib
import errno
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import threading
import urllib.error
import urllib.request

import pytest
import yaml

from conftest import require
from ringgyro_ros import files
from ringgyro_ros.cli import mc as mc_cli
from ringgyro_ros.errors import BagError, FileError
from ringgyro_ros.mc import runner, spec, store, workload

require('distributed', 'scripts/setup installs it (scripts/requirements.lock)')
require('rosbags', 'pip install rosbags==0.11.9; scripts/setup installs it')
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / 'bag'))
from bagtools import write_bag  # noqa: E402
from test_mc_cluster import ENV, cluster, wait_for  # noqa: E402, F401 - the fixture, reused

ROOT = pathlib.Path(__file__).resolve().parents[2]
PARAMS = str(ROOT / 'config' / 'ringgyro.yaml')
SMALL = {'params_file': PARAMS, 'params': {'fidelity': 'envelope', 'axes': ['z']}, 'realisations': 2, 'seed': 4,
         'draws': {'ring.damping_ratio': {'uniform': [0.9e-4, 1.1e-4]}},
         'workload': {'profile': 'sine:0.5:1.0', 'duration_s': 2.0}}


def write_spec(path, tree):
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    return path


def mc(capsys, *args):
    code = mc_cli.main([str(a) for a in args])
    return code, capsys.readouterr().err


def one_line(err):
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'Traceback' not in err, err
    return lines[0]


# ---- the local cluster's security -----------------------------------------------------------------

async def _identity(address, security):
    from distributed.core import rpc
    args = security.get_connection_args('client') if security is not None else {}
    async with rpc(address, timeout=5, connection_args=args) as remote:
        return await remote.identity()


def _refused(address, security):
    from distributed.comm.core import CommClosedError
    try:
        asyncio.run(_identity(address, security))
    except (CommClosedError, OSError, TypeError, TimeoutError) as exc:   # TypeError: tls:// with no certificate
        return type(exc).__name__
    return None


def test_the_local_cluster_refuses_a_client_without_its_credentials_and_serves_no_dashboard():
    """The scheduler and the workers speak mutual TLS with a certificate made for this run: a process
    without its key cannot connect (it used to run os.getuid() on every worker); no dashboard pages."""
    with runner.client_for(1, None) as client:
        addresses = [client.scheduler.address, *client.scheduler_info()['workers']]
        assert all(a.startswith('tls://127.0.0.1:') for a in addresses), addresses
        assert asyncio.run(_identity(addresses[0], client.security))['type'] == 'Scheduler'   # the probe works
        for address in addresses:
            assert _refused(address, None), address                              # no certificate
            assert _refused(address.replace('tls://', 'tcp://'), None), address  # plain TCP
            assert _refused(address, runner.local_security()), address          # another certificate
        port = client.scheduler_info()['services']['dashboard']
        ports = [port, *(w['services'].get('dashboard') for w in client.scheduler_info()['workers'].values())]
        for p in [p for p in ports if p]:
            for page_path in ('/status', '/info/main/workers.html', '/json/identity.json', '/json/counts.json'):
                with pytest.raises(urllib.error.HTTPError) as page:
                    urllib.request.urlopen(f'http://127.0.0.1:{p}{page_path}', timeout=10)
                assert page.value.code == 404, (p, page_path)


@pytest.mark.parametrize('address, says', [
    ('foo://bar', "the scheme 'foo' cannot be used"),
    ('http://127.0.0.1:8786', "the scheme 'http' cannot be used"),
    ('inproc://x', "the scheme 'inproc' cannot be used"),
    ('tls://127.0.0.1:8786', 'tls needs certificates'),
    ('', '--scheduler needs an address'),
    ('tcp://', 'no host'),
])
def test_an_unusable_scheduler_address_is_refused_at_once_in_one_line(tmp_path, capsys, address, says):
    """These used to give about 55 lines and a 20 s wait in Client.__del__ ('' ran the local cluster)."""
    import dask
    s = write_spec(tmp_path / 'spec.yaml', SMALL)
    with dask.config.set({'distributed.comm.tls.ca-file': None, 'distributed.comm.tls.client.cert': None}):
        code, err = mc(capsys, 'run', s, '--out', tmp_path / 'out', '--scheduler', address)
    assert code == 2 and says in one_line(err), err
    assert not (tmp_path / 'out').exists()


def test_the_scheduler_killed_mid_run_is_one_line_and_keeps_the_finished_parts(tmp_path, cluster):  # noqa: F811
    address, _ = cluster
    s = write_spec(tmp_path / 'spec.yaml', {**SMALL, 'realisations': 24, 'workload': {'profile': 'sine:0.5:1.0',
                                                                                    'duration_s': 30.0}})
    out = tmp_path / 'out'
    run = subprocess.Popen([str(ENV), 'ringgyro_mc', 'run', str(s), '--out', str(out), '--scheduler', address,
                            '--batch-size', '1', '--quiet'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: (out / 'parts').is_dir() and any((out / 'parts').glob('batch-*.csv')), 120.0,
                 'the first finished batch')
        scheduler = next(p for p in __import__('psutil').process_iter(['cmdline'])
                         if p.info['cmdline'] and 'scheduler' in p.info['cmdline'] and '--port' in p.info['cmdline']
                         and address.rsplit(':', 1)[1] in p.info['cmdline'])
        scheduler.send_signal(signal.SIGKILL)
        _, err = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 2, err
    assert 'connection to the Dask scheduler was lost' in one_line(err), err
    assert any((out / 'parts').glob('batch-*.csv'))
    assert not (out / 'realisations.csv').exists()


def _listening_ports(pid):
    import psutil
    ports = set()
    try:
        procs = [psutil.Process(pid), *psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return ports
    for p in procs:
        with contextlib.suppress(psutil.NoSuchProcess):
            ports.update(c.laddr.port for c in p.net_connections('inet') if c.status == psutil.CONN_LISTEN)
    return ports


def test_a_stray_connection_to_the_cluster_prints_nothing_with_quiet(tmp_path):
    """Garbage, an HTTP request and a bogus TLS hello sent to every port the run's processes listen on
    (scheduler, worker, nanny, HTTP): the run still finishes, and --quiet prints nothing."""
    import socket
    s = write_spec(tmp_path / 'spec.yaml', {**SMALL, 'workload': {'profile': 'sine:0.5:1.0', 'duration_s': 120.0}})
    run = subprocess.Popen([str(ENV), 'ringgyro_mc', 'run', str(s), '--out', str(tmp_path / 'out'), '--workers', '1',
                            '--quiet'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ports = wait_for(lambda: len(_listening_ports(run.pid)) >= 4 and _listening_ports(run.pid), 120.0,
                         'the cluster\'s ports', poll_s=0.2)
        for port in ports:
            for payload in (b'GET / HTTP/1.0\r\n\r\n', b'\x00' * 64, b'\x16\x03\x01\x00\x05hello'):
                with contextlib.suppress(OSError), socket.create_connection(('127.0.0.1', port), timeout=5) as c:
                    c.sendall(payload)
        out, err = run.communicate(timeout=300)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 0 and err == '' and out == '', err


# ---- damaged results files ------------------------------------------------------------------------

@pytest.fixture(scope='module')
def finished(tmp_path_factory):
    d = tmp_path_factory.mktemp('mc_hostile')
    s = write_spec(d / 'spec.yaml', SMALL)
    assert mc_cli.main(['run', str(s), '--out', str(d / 'ref'), '--workers', '1', '--quiet']) == 0
    return s, d / 'ref'


def _without_identity(text):
    data = json.loads(text)
    del data['identity']
    return json.dumps(data)


@pytest.mark.parametrize('name, damage', [
    ('spec.json', lambda text: '[]'),
    ('spec.json', lambda text: '{"a": 1}'),
    ('spec.json', _without_identity),
    ('run.json', lambda text: '{"a": 1}'),
    ('run.json', lambda text: '[1]'),
    ('run.json', lambda text: '[{"wall_s": "long"}]'),
])
def test_a_damaged_results_file_is_one_line_under_report_and_run(finished, tmp_path, capsys, name, damage):
    s, ref = finished
    d = tmp_path / 'd'
    shutil.copytree(ref, d)
    (d / name).write_text(damage((d / name).read_text()))
    before = sorted(p.name for p in d.rglob('*'))
    for args in (('report', d), ('run', s, '--out', d, '--quiet')):
        code, err = mc(capsys, *args)
        assert code == 2 and 'is damaged' in one_line(err) and name in err, (args[0], err)
    assert sorted(p.name for p in d.rglob('*')) == before


def test_a_failed_spec_json_write_leaves_no_new_directory(tmp_path, monkeypatch):
    """A full disk (ENOSPC from fsync, by fault injection) while spec.json is written: the directory the
    run made is removed, not left holding only .lock."""
    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(store.os, 'fsync', full)
    with pytest.raises(FileError, match='No space left on device'):
        store.Store.open(tmp_path / 'new', 'hash', {}, ['realisation'], False)
    assert list(tmp_path.iterdir()) == []


# ---- FIFOs where a file is read --------------------------------------------------------------------

def refused_without_blocking(fifo, call):
    """``call()`` must raise within 20 s; if it blocks on ``fifo``, a writer is opened to release it."""
    outcome = {}

    def target():
        try:
            call()
            outcome['error'] = None
        except Exception as exc:  # noqa: BLE001 - reported below
            outcome['error'] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(20.0)
    if t.is_alive():
        with contextlib.suppress(OSError):
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        t.join(10.0)
        raise AssertionError(f'blocked reading the FIFO {fifo}')
    return outcome['error']


def test_a_fifo_as_params_file_profile_or_results_part_is_refused_without_blocking(finished, tmp_path, capsys):
    fifo = tmp_path / 'fifo'
    os.mkfifo(fifo)
    for tree, key in (({**SMALL, 'params_file': str(fifo)}, 'params_file'),
                      ({**SMALL, 'workload': {'profile': str(fifo), 'duration_s': 2.0}}, 'workload.profile')):
        s = write_spec(tmp_path / 'spec.yaml', tree)
        exc = refused_without_blocking(fifo, lambda s=s: spec.load(s))
        assert exc is not None and key in str(exc) and 'is a FIFO' in str(exc), exc
    s, ref = finished
    d = tmp_path / 'd'
    shutil.copytree(ref, d)
    part = next((d / 'parts').glob('batch-*.csv'))
    part.unlink()
    os.mkfifo(part)
    meta = json.loads((d / 'spec.json').read_text())
    results = store.Store.open(d, meta['hash'], meta, meta['columns'], False)
    try:
        exc = refused_without_blocking(part, results.rows)
    finally:
        results.close()
    assert isinstance(exc, FileError) and 'is a FIFO' in str(exc) and part.name in str(exc), exc


def test_the_reader_guard_still_reads_files_and_bounds_character_devices(tmp_path):
    (tmp_path / 'a.txt').write_text('one\ntwo\n')
    assert files.read_text(tmp_path / 'a.txt', 'text', 100) == 'one\ntwo\n'
    assert list(files.text_lines(tmp_path / 'a.txt', 'text', 100)) == [(1, 'one'), (2, 'two')]
    with pytest.raises(FileError, match='larger than'):
        files.read_text('/dev/zero', 'text', 100)


# ---- spec validation ---------------------------------------------------------------------------------

def test_a_realisation_that_would_keep_more_than_1_gib_of_samples_is_refused_with_the_figure(tmp_path, capsys):
    tree = {**SMALL, 'realisations': 1, 'params': {**SMALL['params'], 'output_rate_hz': 10000.0},
            'workload': {'profile': 'const:0.1', 'duration_s': 86400.0}}
    s = write_spec(tmp_path / 'spec.yaml', tree)
    code, err = mc(capsys, 'run', s, '--out', tmp_path / 'out', '--workers', '1')
    line = one_line(err)
    assert code == 2 and 'would keep 24.1 GiB of samples' in line and '1 GiB' in line, line
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('seed', [2**63, 2**64 - 1, 12345678901234567890])
def test_a_seed_from_2_63_to_2_64_minus_1_is_read_exactly(tmp_path, seed):
    s = tmp_path / 'spec.yaml'
    s.write_text(yaml.safe_dump({**SMALL, 'seed': 0}, sort_keys=False).replace('seed: 0', f'seed: {seed}'))
    assert spec.load(s).seed == seed


def test_a_seed_of_2_64_is_refused(tmp_path):
    s = tmp_path / 'spec.yaml'
    s.write_text(yaml.safe_dump({**SMALL, 'seed': 0}, sort_keys=False).replace('seed: 0', f'seed: {2**64}'))
    with pytest.raises(Exception, match='seed: must be an integer from 0 to 2'):
        spec.load(s)


def test_a_bag_gap_is_reported_by_the_spec_key(tmp_path):
    write_bag(tmp_path / 'gappy', duration_s=3.0, rate_hz=100.0, skip=lambda t: 1.0 < t < 2.5)
    tree = {**SMALL, 'workload': {'bags': ['gappy'], 'topic': '/body_rate', 'max_gap_s': 0.5}}
    s = write_spec(tmp_path / 'spec.yaml', tree)
    with pytest.raises(BagError) as err:
        workload.prepare(spec.load(s))
    assert 'gaps longer than workload.max_gap_s 0.5 s are refused' in str(err.value), err.value
    assert '--max-gap' not in str(err.value)
