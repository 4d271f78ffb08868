"""The spec and the draws: what a realisation is, from the spec and its index alone (issue 16).

- realisation i's noise seed comes from ``SeedSequence(seed).spawn(n)[i]`` whatever n is;
- a drawn parameter's values depend only on (seed, i, its name): adding or removing another draw, or
  changing the number of realisations, changes nothing else;
- the distributions have the moments their closed forms give (the truncated normal's variance), inside
  the bounds the spec allows;
- per-axis draws give each ring its own value, shared draws one value for the sensor.
"""
import math
import pathlib

import numpy as np
import pytest

from ringgyro_ros.errors import ConfigError
from ringgyro_ros.mc import draws, spec

ROOT = pathlib.Path(__file__).resolve().parents[2]


def make(draws_tree, realisations=10, seed=7, params=None):
    tree = {'params': {'fidelity': 'envelope', 'axes': ['x', 'y', 'z'], **(params or {})},
            'realisations': realisations, 'seed': seed, 'draws': draws_tree,
            'workload': {'profile': 'const:0', 'duration_s': 1.0}}
    return spec.from_tree(tree, ROOT / 'spec.yaml')


DAMPING = {'normal': {'mean': 1.0e-4, 'sd': 1.0e-5, 'truncate_sigma': 3}}
SPLIT = {'uniform': [0.0, 0.5]}


def test_the_issue_example_spec_reads_as_documented(tmp_path):
    path = tmp_path / 'SPEC.yaml'
    path.write_text('params_file: ' + str(ROOT / 'config' / 'ringgyro.yaml') + '\n'
                    'params: {fidelity: envelope}\nrealisations: 1000\nseed: 1\ndraws:\n'
                    '  ring.damping_ratio: {normal: {mean: 1.0e-4, sd: 1e-5, truncate_sigma: 3}}\n'
                    '  imperfection.frequency_split_hz: {uniform: [0.0, 0.5]}\n'
                    'workload:\n  profile: sine:0.5:1.0\n  duration_s: 60\n')
    s = spec.load(path)
    assert s.realisations == 1000 and s.seed == 1 and s.axes == ('x', 'y', 'z')
    assert s.values['fidelity'] == 'envelope' and s.values['drive.mode'] == 'pll_agc'
    assert s.draws[0].dist == spec.Normal(1e-4, 1e-5, 3.0)       # '1e-5' is a number, as in a params file
    assert s.draws[1].dist == spec.Uniform(0.0, 0.5)
    assert s.draw_columns() == ['ring.damping_ratio', 'imperfection.frequency_split_hz']
    assert s.workload.kind == 'profile' and s.workload.duration_s == 60.0


def test_a_realisation_seed_is_the_spawned_child_of_the_root_seed():
    s = make({'ring.damping_ratio': DAMPING}, realisations=50, seed=123)
    children = np.random.SeedSequence(123).spawn(50)
    for i in (0, 1, 17, 49):
        expected = int(children[i].generate_state(1, np.uint32)[0]) % (2**31 - 1) + 1
        assert draws.realisation(s, i).seed == expected
    seeds = {draws.realisation(s, i).seed for i in range(50)}
    assert len(seeds) == 50 and all(1 <= v <= 2**31 - 1 for v in seeds)


def test_draws_depend_only_on_the_seed_the_index_and_the_name():
    both = make({'ring.damping_ratio': DAMPING, 'imperfection.frequency_split_hz': SPLIT}, realisations=20)
    alone = make({'imperfection.frequency_split_hz': SPLIT}, realisations=5)
    other_seed = make({'ring.damping_ratio': DAMPING, 'imperfection.frequency_split_hz': SPLIT}, seed=8)
    for i in range(5):
        a, b = draws.realisation(both, i), draws.realisation(alone, i)
        assert a.drawn['imperfection.frequency_split_hz'] == b.drawn['imperfection.frequency_split_hz']
        assert a.seed == b.seed
        assert draws.realisation(other_seed, i).drawn != a.drawn
    values = [draws.realisation(both, i).drawn['ring.damping_ratio'] for i in range(20)]
    assert len(set(values)) == 20


def test_each_ring_carries_its_draws_and_the_seed():
    s = make({'ring.damping_ratio': {**DAMPING, 'per_axis': True}, 'imperfection.frequency_split_hz': SPLIT})
    r = draws.realisation(s, 3)
    assert list(r.drawn) == ['ring.damping_ratio[x]', 'ring.damping_ratio[y]', 'ring.damping_ratio[z]',
                             'imperfection.frequency_split_hz']
    for axis, ring in zip(r.axes, r.ring_values):
        assert ring['ring.damping_ratio'] == r.drawn[f'ring.damping_ratio[{axis}]']
        assert ring['imperfection.frequency_split_hz'] == r.drawn['imperfection.frequency_split_hz']
        assert ring['noise.seed'] == r.seed
    assert len({ring['ring.damping_ratio'] for ring in r.ring_values}) == 3


def test_the_distributions_have_their_closed_form_moments():
    k = 1.5
    s = make({'ring.damping_ratio': {'normal': {'mean': 1e-4, 'sd': 2e-5, 'truncate_sigma': k}},
              'imperfection.frequency_split_hz': {'uniform': [0.1, 0.4]}}, realisations=3000)
    d = np.array([[draws.realisation(s, i).drawn[c] for c in s.draw_columns()] for i in range(3000)])
    zeta, split = d[:, 0], d[:, 1]
    # the normal truncated at +-k: variance sd^2 (1 - 2 k phi(k) / (2 Phi(k) - 1))
    phi = math.exp(-k * k / 2) / math.sqrt(2 * math.pi)
    cdf = 0.5 * (1 + math.erf(k / math.sqrt(2)))
    sd = 2e-5 * math.sqrt(1 - 2 * k * phi / (2 * cdf - 1))
    assert zeta.min() >= 1e-4 - k * 2e-5 and zeta.max() <= 1e-4 + k * 2e-5
    assert zeta.mean() == pytest.approx(1e-4, abs=4 * sd / math.sqrt(3000))
    assert zeta.std() == pytest.approx(sd, rel=0.05)
    assert split.min() >= 0.1 and split.max() <= 0.4
    assert split.mean() == pytest.approx(0.25, abs=4 * 0.3 / math.sqrt(12 * 3000))
    assert split.std() == pytest.approx(0.3 / math.sqrt(12), rel=0.05)
    # uniform in distribution (Kolmogorov-Smirnov distance far below its 0.1 % point, 1.95 / sqrt(n))
    u = np.sort((split - 0.1) / 0.3)
    assert np.max(np.abs(u - (np.arange(1, 3001) - 0.5) / 3000)) < 1.95 / math.sqrt(3000)


def test_the_identity_excludes_only_the_number_of_realisations():
    a = make({'ring.damping_ratio': DAMPING}, realisations=10)
    assert a.identity() == make({'ring.damping_ratio': DAMPING}, realisations=99).identity()
    assert a.identity() != make({'ring.damping_ratio': DAMPING}, seed=8).identity()
    assert a.identity() != make({'ring.damping_ratio': {**DAMPING, 'per_axis': True}}).identity()
    assert a.identity() != make({'ring.damping_ratio': DAMPING}, params={'temperature.k': 310.0}).identity()


def test_a_normal_without_truncation_reaches_what_a_float64_uniform_takes_it_to():
    """The issue's example, timing.clock_error_ppm: {normal: {mean: 0, sd: 50}}, is accepted: drawn from
    float64 uniforms in [0, 1) it reaches -ndtri(2^-53) = 8.2095 sd, far inside the clock's +-1e4 ppm; the
    extreme uniforms (0 included) give finite values at that reach."""
    s = make({'timing.clock_error_ppm': {'normal': {'mean': 0.0, 'sd': 50.0}}})
    dist = s.draws[0].dist
    assert dist.support() == pytest.approx((-50.0 * 8.209536151601387, 50.0 * 8.209536151601387), rel=1e-15)
    edge = dist.quantile(np.array([0.0, 2.0**-53, 0.5, 1.0 - 2.0**-53]))
    assert np.all(np.isfinite(edge))
    assert edge == pytest.approx([-410.4768, -410.4768, 0.0, 410.4768], abs=1e-3)
    with pytest.raises(ConfigError, match='draws.timing.clock_error_ppm: normal .* reaches .*outside the range'):
        make({'timing.clock_error_ppm': {'normal': {'mean': 0.0, 'sd': 2000.0}}})
