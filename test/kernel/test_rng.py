"""The kernel's normal deviates (kernel/rg_rng.h): the same stream as an independent pure-Python
xoshiro256** and ziggurat (tables built here from their definition), and the standard normal
distribution by its moments, a chi-square over bins out to the tail, and independence of neighbours."""
import math

import numpy as np
import pytest
from scipy import stats

from ringgyro_ros import kernel
from ringgyro_ros.physics import noise

MASK = (1 << 64) - 1
LAYERS, R, V = 128, 3.442619855899, 9.91256303526217e-3


def _rotl(x, k):
    return ((x << k) | (x >> (64 - k))) & MASK


class Xoshiro:
    """xoshiro256** after Blackman and Vigna's reference C (prng.di.unimi.it/xoshiro256starstar.c)."""

    def __init__(self, slots):
        self.s = [int(w) for w in np.asarray(slots).view(np.uint64)]

    def next(self):
        s = self.s
        result = (_rotl((s[1] * 5) & MASK, 7) * 9) & MASK
        t = (s[1] << 17) & MASK
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = _rotl(s[3], 45)
        return result


def _layers():
    """The ziggurat's layer edges: equal areas V under exp(-x^2/2), the base taking the tail beyond R."""
    x = [0.0] * (LAYERS + 1)
    f = math.exp(-0.5 * R * R)
    x[0], x[1] = V / f, R
    for i in range(2, LAYERS):
        x[i] = math.sqrt(-2.0 * math.log(V / x[i - 1] + f))
        f = math.exp(-0.5 * x[i] ** 2)
    return x


def _signed(b):
    return b - (1 << 64) if b >> 63 else b


def python_normals(slots, n):
    gen, x = Xoshiro(slots), _layers()
    out = []
    while len(out) < n:
        b = gen.next()
        i, u = b & 0x7F, (_signed(b) >> 10) * 2.0 ** -53
        if abs(u) < x[i + 1] / x[i]:
            out.append(u * x[i])
        elif i == 0:
            while True:
                tx = math.log(((gen.next() >> 11) + 1) * 2.0 ** -53) / R
                ty = math.log(((gen.next() >> 11) + 1) * 2.0 ** -53)
                if -2.0 * ty >= tx * tx:
                    break
            out.append(tx - R if u < 0.0 else R - tx)
        else:
            z = u * x[i]
            f0 = math.exp(-0.5 * (x[i] ** 2 - z * z))
            f1 = math.exp(-0.5 * (x[i + 1] ** 2 - z * z))
            if f1 + (gen.next() >> 11) * 2.0 ** -53 * (f0 - f1) < 1.0:
                out.append(z)
    return np.array(out)


def _state(seed):
    return noise.xoshiro_state(np.random.SeedSequence(seed))


def test_layers_have_equal_areas():
    """Each layer's rectangle x_i (f(x_{i+1}) - f(x_i)) is V, and the top one closes at x = 0, f = 1."""
    x = _layers()
    f = [math.exp(-0.5 * v * v) for v in x]
    areas = [x[i] * (f[i + 1] - f[i]) for i in range(1, LAYERS - 1)]
    assert max(abs(a / V - 1.0) for a in areas) < 1e-9
    assert abs(x[LAYERS - 1] * (1.0 - f[LAYERS - 1]) / V - 1.0) < 1e-6
    tail = R * f[1] + math.sqrt(math.pi / 2.0) * math.erfc(R / math.sqrt(2.0))
    assert abs(tail / V - 1.0) < 1e-9


def test_kernel_stream_equals_python_twin():
    state = _state(3)
    twin = python_normals(state.copy(), 20_000)
    got = kernel.normals(state, 20_000)
    np.testing.assert_array_equal(got, twin)
    # the state advanced: the next draws continue the stream
    assert not np.array_equal(kernel.normals(state, 10), got[:10])


def test_deviates_are_standard_normal():
    z = np.concatenate([kernel.normals(_state(seed), 2_000_000) for seed in (1, 2)])
    n = len(z)
    assert abs(z.mean()) < 5 * math.sqrt(1 / n)
    assert abs(z.var() - 1.0) < 5 * math.sqrt(2 / n)
    assert abs(stats.skew(z)) < 5 * math.sqrt(6 / n)
    assert abs(stats.kurtosis(z)) < 5 * math.sqrt(24 / n)
    edges = np.array([-np.inf, -4, -3.5, -3, -2.5, -2, -1.5, -1, -0.5, 0, 0.5, 1, 1.5, 2, 2.5, 3, 3.5, 4, np.inf])
    counts = np.histogram(z, edges)[0]
    expected = n * np.diff(stats.norm.cdf(edges))
    assert stats.chisquare(counts, expected).pvalue > 1e-3
    # neighbours uncorrelated, and their squares too (the layer and the value come from one draw)
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 5 / math.sqrt(n)
    assert abs(np.corrcoef(z[:-1] ** 2, z[1:] ** 2)[0, 1]) < 5 / math.sqrt(n)


def test_state_is_checked():
    with pytest.raises(ValueError, match='shape'):
        kernel.normals(np.zeros(3), 4)
