"""The kernel's thread pool (kernel/rg_pool.h): rings shared among threads compute, bit for bit, what one
thread computes, for the carrier as for the envelope (test/physics/test_bank.py holds the envelope's
seven rings); and the pool survives what a process does to it: a fork, two Python threads at once."""
import multiprocessing
import threading

import numpy as np
import pytest

from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.batch import RingBatch
from ringgyro_ros.physics.profiles import parse_profile

FIELDS = ('estimated_rate_rad_s', 'quadrature_rate_rad_s', 'drive_amplitude_m', 'sense_in_phase_m', 'x',
          'drive_frequency_hz', 'drive_v_ac_v', 'min_gap_m', 'status')


def run_triad(fidelity, threads, ends_s, seed=3):
    """The default triad (noise on, closed loops, 1 g: the x and y rings translate) on the demo profile,
    advanced in calls ending at ``ends_s``: {(call, ring, field): values}."""
    config = sensor_config(resolve({}, [('fidelity', fidelity), ('noise.seed', seed)]))
    profile = parse_profile('demo')
    batch = RingBatch([config] * 3, ['x', 'y', 'z'], [seed] * 3, profile(0.0), threads=threads)
    out = {}
    for k, t_end in enumerate(ends_s):
        _, blocks = batch.advance_blocks(t_end, profile(t_end), None, profile.at)
        for i, b in enumerate(blocks):
            for name in FIELDS:
                out[(k, i, name)] = np.asarray(getattr(b, name))
    return out


def assert_same(got, want):
    assert got.keys() == want.keys()
    for key in want:
        np.testing.assert_array_equal(got[key], want[key], err_msg=str(key))


@pytest.mark.parametrize('threads', [2, 3])
def test_carrier_triad_on_threads_equals_one_thread(threads):
    one = run_triad('carrier', 1, (0.03, 0.06))
    many = run_triad('carrier', threads, (0.03, 0.06))
    assert_same(many, one)
    # the rings differ (their axes' inputs and noise streams): a share mixed up would show
    assert not np.array_equal(one[(1, 0, 'estimated_rate_rad_s')], one[(1, 2, 'estimated_rate_rad_s')])


def test_a_call_after_a_larger_one_uses_its_own_shares():
    """Eight envelope rings on eight threads leave seven workers waiting; a triad on two threads then gives
    its three rings to two of them and the caller, in the shares of two threads."""
    config = sensor_config(resolve({}, [('fidelity', 'envelope'), ('noise.seed', 3)]))
    profile = parse_profile('demo')
    big = RingBatch([config] * 8, ['z'] * 8, list(range(1, 9)), profile(0.0), threads=8)
    big.advance_blocks(0.2, profile(0.2), None, profile.at)
    assert_same(run_triad('carrier', 2, (0.03,)), run_triad('carrier', 1, (0.03,)))


def _child(queue):
    queue.put(run_triad('envelope', 2, (0.5,)))


def test_pool_works_in_a_forked_child():
    """A child forked after the pool's workers started has none of them: it starts its own (a child that
    waited on its parent's workers would hang, and fail by the timeout)."""
    parent = run_triad('envelope', 2, (0.5,))
    ctx = multiprocessing.get_context('fork')
    queue = ctx.Queue()
    child = ctx.Process(target=_child, args=(queue,))
    child.start()
    try:
        got = queue.get(timeout=60)
    finally:
        child.join(timeout=60)
        if child.is_alive():
            child.kill()
    assert child.exitcode == 0
    assert_same(got, parent)


def test_two_python_threads_in_the_kernel_at_once():
    """Two callers release the GIL into the kernel together: one has the pool, the other steps its
    rings on its own thread; both compute what they compute alone."""
    want = run_triad('carrier', 1, (0.02,))
    results = [None, None]

    def work(k):
        results[k] = run_triad('carrier', 2, (0.02,))

    callers = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in callers:
        t.start()
    for t in callers:
        t.join(timeout=120)
    for got in results:
        assert got is not None
        assert_same(got, want)
