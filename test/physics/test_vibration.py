"""The vibration input (physics/vibration.py): the random vibration's spectrum and variance are the
configured PSD over its band (Welch's estimate), the sines their amplitudes, the breakpoints fine enough."""
import math

import numpy as np
import pytest
from scipy.signal import welch

from ringgyro_ros.physics.inputs import BodyInput
from ringgyro_ros.physics.settings import VibrationConfig
from ringgyro_ros.physics.vibration import Vibration


def test_random_vibration_has_the_configured_psd_in_its_band_and_none_outside():
    c = VibrationConfig(sine_hz=(), sine_amplitude_m_s2=(), random_psd_m2_s4_hz=(0.5, 0.0, 2.0),
                        random_band_hz=(20.0, 2000.0))
    v = Vibration(c, 3)
    fs = 64000.0
    x = v.value(np.arange(0.0, 8.0, 1.0 / fs))
    np.testing.assert_allclose(x.var(axis=0), [0.5 * 1980.0, 0.0, 2.0 * 1980.0], rtol=2e-3)
    f, p = welch(x, fs=fs, nperseg=8192, axis=0)
    band = (f > 100.0) & (f < 1800.0)
    np.testing.assert_allclose(p[band].mean(axis=0)[[0, 2]], [0.5, 2.0], rtol=0.01)
    assert p[f > 2500.0].max() < 1e-9
    # independent axes, and the seed decides the realisation
    assert abs(np.corrcoef(x[:, 0], x[:, 2])[0, 1]) < 0.02
    assert not np.allclose(Vibration(c, 4).value(np.arange(0.0, 0.01, 1e-4)), v.value(np.arange(0.0, 0.01, 1e-4)))
    np.testing.assert_array_equal(Vibration(c, 3).value([0.1, 0.2]), v.value([0.1, 0.2]))


def test_sines_and_their_breakpoints():
    c = VibrationConfig(sine_hz=(100.0, 0.0, 300.0), sine_amplitude_m_s2=(1.0, 0.0, 0.0, 5.0, 5.0, 5.0,
                                                                          0.0, 2.0, 0.0),
                        random_psd_m2_s4_hz=(0.0, 0.0, 0.0), random_band_hz=(20.0, 2000.0))
    v = Vibration(c, 1)
    assert len(c.sines) == 2 and c.top_hz == 300.0 and v.step_s == pytest.approx(1.0 / (64 * 300.0))
    t = np.linspace(0.0, 0.05, 5001)
    np.testing.assert_allclose(v.value(t)[:, 0], np.sin(2 * math.pi * 100.0 * t), atol=1e-12)
    body = v.added(BodyInput.points([0.0, 0.05], np.zeros((2, 3)), [[0.0, 0.0, 9.8]] * 2), 0.0, 0.05)
    assert np.all(np.diff(body.t_s) <= v.step_s * (1 + 1e-9))
    # linear between the breakpoints, the sine within 0.12 % of its amplitude
    assert np.abs(body.force_at(t)[:, 1] - 2.0 * np.sin(2 * math.pi * 300.0 * t)).max() < 2.0 * 1.3e-3
    np.testing.assert_allclose(body.force_at(t)[:, 2], 9.8)
