"""The redesigned physics core computes what the old one did (issue 13).

Every case of :mod:`reference_cases` is replayed and compared sample by sample with the recording
made on main before the redesign (``data/reference_outputs.npz``; its commit is stored in it): rates
to 1e-6 rad/s (carrier) and 1e-5 rad/s (envelope), the other fields to matching relative
tolerances, statuses and lock flags identical.
"""
import numpy as np
import pytest
import reference_cases as ref

RATE_TOL = {'carrier': 1e-6, 'envelope': 1e-5}
"""Largest difference of any rate field [rad/s] (issue 13's bound)."""
REL_TOL = {'carrier': 1e-6, 'envelope': 1e-5}
"""Relative tolerance of the amplitudes, phases, frequencies and voltages (scaled by each field's range)."""

RATE_FIELDS = ('true_rate_rad_s', 'estimated_rate_rad_s', 'quadrature_rate_rad_s')
EXACT_FIELDS = ('status', 'drive_locked')


@pytest.fixture(scope='module')
def recorded():
    with np.load(ref.DATA) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize('name', list(ref.CASES))
def test_replay_matches_recording(name, recorded):
    fidelity = ref.CASES[name][0]
    got = ref.run_case(name)
    keys = sorted(k.split('/', 1)[1] for k in recorded if k.startswith(name + '/'))
    assert sorted(got) == keys
    np.testing.assert_allclose(got['t'], recorded[f'{name}/t'], rtol=0, atol=1e-12)
    for key in keys:
        want, have = recorded[f'{name}/{key}'], got[key]
        assert have.shape == want.shape, key
        field = key.split('.', 1)[-1]
        if field in EXACT_FIELDS:
            np.testing.assert_array_equal(have, want, err_msg=f'{name}: {key}')
        elif field in RATE_FIELDS:
            np.testing.assert_allclose(have, want, rtol=0, atol=RATE_TOL[fidelity], err_msg=f'{name}: {key}')
        else:
            scale = np.max(np.abs(want)) if want.size else 0.0
            np.testing.assert_allclose(have, want, rtol=0, atol=REL_TOL[fidelity] * max(scale, 1e-300),
                                       err_msg=f'{name}: {key}')
