"""The redesigned physics core computes what the old one did (issue 13).

Every case of :mod:`reference_cases` is replayed and compared sample by sample with the recording
made on main before the redesign (``data/reference_outputs.npz``; its commit is stored in it), or for
the cases of ``reference_cases.LATER`` after it, once checked against a reference integration: rates
to 1e-6 rad/s (carrier) and 1e-5 rad/s (envelope), the other fields to the same relative tolerance on
their physical scale, statuses and lock flags identical.
"""
import numpy as np
import pytest
import reference_cases as ref

RATE_TOL = {'carrier': 1e-6, 'envelope': 1e-5}
"""Largest difference of any rate field [rad/s] (issue 13's bound)."""
REL_TOL = {'carrier': 1e-6, 'envelope': 1e-5}
"""Tolerance of the other fields relative to their physical scale (:func:`scale`)."""

RATE_FIELDS = ('true_rate_rad_s', 'estimated_rate_rad_s', 'quadrature_rate_rad_s')
EXACT_FIELDS = ('status', 'drive_locked')
DRIVE_SCALED = ('drive_amplitude_m', 'sense_in_phase_m', 'sense_quadrature_m')
"""Displacements compared on the drive amplitude's scale (the sense motion is nulled to round-off by
force-to-rebalance, so its own size is no scale)."""


def scale(recorded, name, axis, field):
    """The scale a field's differences are measured on: the drive's amplitude (and velocity) for the
    displacements, one radian for the phase, the field's own largest value otherwise."""
    if field in DRIVE_SCALED:
        return np.max(np.abs(recorded[f'{name}/{axis}.drive_amplitude_m']))
    if field == 'x':
        x = np.abs(recorded[f'{name}/{axis}.x'])
        return np.array([x[:, 0].max(), x[:, 1].max(), x[:, 0].max(), x[:, 1].max()])
    if field == 'drive_phase_rad':
        return 1.0
    return np.max(np.abs(recorded[f'{name}/{axis}.{field}']))


SINCE_RECORDED = [('ring.translation_stiffness_n_m', 0.0)]
"""What the model gained since the recording before the redesign, turned off: the ring's translation on
its support (issue 15; in 1 g it sags 0.51 nm, which moves the x and y rings' smallest gap by that and
nothing else by more than these tolerances: test/physics/test_acceleration.py)."""


@pytest.fixture(scope='module')
def recorded():
    with np.load(ref.DATA) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize('name', list(ref.CASES))
def test_replay_matches_recording(name, recorded):
    fidelity = ref.CASES[name][0]
    got = ref.run_case(name, () if name in ref.LATER else SINCE_RECORDED)
    keys = sorted(k.split('/', 1)[1] for k in recorded if k.startswith(name + '/'))
    assert keys, f'{name} is not recorded'
    if name in ref.LATER:
        assert f'commit/{name}' in recorded, f'{name}: the commit it was recorded on is not stored'
    assert sorted(got) == keys
    np.testing.assert_allclose(got['t'], recorded[f'{name}/t'], rtol=0, atol=1e-12)
    for key in keys:
        if key == 't':
            continue
        want, have = recorded[f'{name}/{key}'], got[key]
        assert have.shape == want.shape, key
        axis, field = key.split('.', 1)
        if field in EXACT_FIELDS:
            np.testing.assert_array_equal(have, want, err_msg=f'{name}: {key}')
        elif field in RATE_FIELDS:
            np.testing.assert_allclose(have, want, rtol=0, atol=RATE_TOL[fidelity], err_msg=f'{name}: {key}')
        elif want.size:
            tol = REL_TOL[fidelity] * np.maximum(scale(recorded, name, axis, field), 1e-300)
            worst = float(np.max(np.abs(have - want) / tol))
            assert worst <= 1.0, f'{name}: {key}: largest difference {worst:.3g} times the tolerance'
