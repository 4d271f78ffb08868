"""The paper's section 4 results from the model, as data (no plotting here).

Each function returns NumPy arrays or dicts that :mod:`.figures` plots and the CLI
writes as CSV. Units are SI; names carry them.

- :func:`frequency_table`: omega1, omega2 against input rate (paper Fig. 4), from the
  linearised 4x4 eigenproblem of the bare ring (no electrodes).
- :func:`simulated_frequencies`: the same from free vibration integrated by the kernel:
  the complex coordinate z = A + iB carries exp(+i omega1 t) and exp(-i omega2 t); each is
  isolated by demodulation and a boxcar over many cycles, and its frequency fitted to the
  unwrapped phase.
- :func:`amplitude_ratio_sweep`: |B/A| against drive frequency (Fig. 5), simulated to
  steady state at each frequency, with the linearised analytic curve.
- :func:`trajectory`: A, A', B, B' from rest (Figs. 6-9).
- :func:`poincare_section`: stroboscopic samples once per drive period (Figs. 10-13) and
  their spread.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..physics import etd, linear
from ..physics.carrier import run_fixed
from ..physics.model import ELECTRODE_COLUMNS, ModalCoefficients
from ..physics.sensor import GyroSensor
from ..physics.settings import SensorConfig

NO_ELECTRODES = np.zeros((0, len(ELECTRODE_COLUMNS)))


def frequency_table(config: SensorConfig, omegas_rad_s) -> np.ndarray:
    """Rows (Omega, omega1, omega2) [rad/s] from the eigenproblem of the bare ring."""
    coeffs = ModalCoefficients.from_ring(config.ring)
    rows = [(w, *linear.natural_frequencies(coeffs, NO_ELECTRODES, w)) for w in omegas_rad_s]
    return np.array(rows)


def free_vibration(config: SensorConfig, omega_rad_s: float, duration_s: float, amplitude_m: float = 1e-9,
                   steps_per_cycle: int = 16, damping_ratio: float = 0.0):
    """Free vibration of the bare ring (no electrodes) from A = amplitude_m, at constant rate.

    Returns (t [s], state (n, 4)). ``damping_ratio`` replaces the configured one (0: the
    motion persists, so frequencies can be measured over long records).
    """
    ring = dataclasses.replace(config.ring, damping_ratio=damping_ratio)
    coeffs = ModalCoefficients.from_ring(ring)
    w0 = ring.omega0_rad_s
    step = 2.0 * math.pi / (w0 * steps_per_cycle)
    lin = linear.linear_model(coeffs, NO_ELECTRODES, omega_rad_s)
    mats = etd.etd_matrices(lin.state_matrix(), step, w0)
    run = run_fixed(coeffs, NO_ELECTRODES, mats, step, w0, [amplitude_m, 0.0, 0.0, 0.0], int(duration_s / step),
                    omega_rad_s, steps_per_cycle=steps_per_cycle)
    return run.steps[:, 0], run.steps[:, 1:]


def _component_frequency(t, z, guess_rad_s, window_cycles, w0):
    """Frequency [rad/s] of the component of z near +guess (use -guess for negative ones),
    and the standard error of the phase-slope fit."""
    y = z * np.exp(-1j * guess_rad_s * t)
    dt = t[1] - t[0]
    m = max(1, int(round(window_cycles * 2.0 * math.pi / w0 / dt)))
    c = np.cumsum(np.concatenate([[0.0], y]))
    avg = (c[m:] - c[:-m]) / m
    tc = t[m - 1:] - 0.5 * (m - 1) * dt
    phase = np.unwrap(np.angle(avg))
    fit, cov = np.polyfit(tc, phase, 1, cov=True)
    return guess_rad_s + fit[0], math.sqrt(cov[0, 0])


def simulated_frequencies(config: SensorConfig, omegas_rad_s, duration_s: float = 0.2, window_cycles: int = 200):
    """Rows (Omega, omega1_sim, omega2_sim, omega1_eig, omega2_eig, resolution) [rad/s].

    The resolution is three standard errors of the phase-slope fit, or 1e-3 rad/s if
    larger (the boxcar's leakage of the other component).
    """
    table = frequency_table(config, omegas_rad_s)
    w0 = config.ring.omega0_rad_s
    rows = []
    for omega, w1, w2 in table:
        t, x = free_vibration(config, omega, duration_s)
        z = x[:, 0] + 1j * x[:, 2]
        s1, e1 = _component_frequency(t, z, w1, window_cycles, w0)
        s2, e2 = _component_frequency(t, z, -w2, window_cycles, w0)
        rows.append((omega, s1, -s2, w1, w2, max(1e-3, 3.0 * max(e1, e2))))
    return np.array(rows)


def amplitude_ratio_sweep(config: SensorConfig, omega_rad_s: float, frequencies_rad_s, settle_s: float = 0.3,
                          progress=None) -> np.ndarray:
    """Rows (drive frequency [rad/s], |B/A| simulated, |B/A| linearised) at constant rate.

    Each point is simulated from the linear steady state at that drive frequency for
    ``settle_s`` (7 time constants at Q = 5000), then read from the demodulator.
    """
    coeffs = ModalCoefficients.from_ring(config.ring)
    rows = []
    for k, wd in enumerate(frequencies_rad_s):
        c = dataclasses.replace(config, drive_frequency_hz=wd / (2.0 * math.pi), axes=('z',))
        sensor = GyroSensor(c, (0.0, 0.0, omega_rad_s))
        ring = sensor.designs[0]
        samples = []
        t = 0.0
        while t < settle_s - 1e-12:
            t = min(t + 0.01, settle_s)
            samples += sensor.advance_to(t, (0.0, 0.0, omega_rad_s))
        r = samples[-1].rings[0]
        sim = math.hypot(r.sense_in_phase_m, r.sense_quadrature_m) / r.drive_amplitude_m
        _, phasor = linear.steady_state(coeffs, ring.table, omega_rad_s, wd)
        rows.append((wd, sim, abs(phasor[1] / phasor[0])))
        if progress is not None:
            progress(k + 1, len(frequencies_rad_s))
    return np.array(rows)


def trajectory(config: SensorConfig, omega_rad_s: float, duration_s: float, keep_from_s: float = 0.0):
    """A, A', B, B' of the z ring from rest (start.steady_state off) under a constant rate.

    Returns (t [s], state (n, 4)) for t >= keep_from_s, every integrator step.
    """
    c = dataclasses.replace(config, axes=('z',), start_steady_state=False)
    sensor = GyroSensor(c, (0.0, 0.0, omega_rad_s))
    chunks = []

    def sink(axis, steps):
        if steps[-1, 0] >= keep_from_s:
            chunks.append(steps[steps[:, 0] >= keep_from_s].copy())

    t = 0.0
    while t < duration_s - 1e-12:
        t = min(t + 0.01, duration_s)
        sensor.advance_to(t, (0.0, 0.0, omega_rad_s), sink)
    data = np.concatenate(chunks) if chunks else np.empty((0, 5))
    return data[:, 0], data[:, 1:], sensor.designs[0]


def poincare_section(config: SensorConfig, omega_rad_s: float, settle_s: float, periods: int):
    """Stroboscopic section: the state once per drive period (at drive phase 0).

    Returns (points (periods, 4), spread): spread is the RMS distance of the points from
    their mean in the plane (A, A'/omega_d), over the RMS amplitude of the motion; 0 for a
    periodic motion of the drive period.
    """
    spc = config.steps_per_cycle
    t, x, ring = trajectory(config, omega_rad_s, settle_s + (periods + 1) * 2.0 * math.pi / drive_omega(config),
                            keep_from_s=settle_s)
    wd = ring.drive_omega_rad_s
    # steps are an integer fraction of the drive period: every spc-th step is one period on
    first = (spc - (int(round(t[0] / ring.carrier_step_s)) % spc)) % spc
    pts = x[first::spc][:periods]
    a = np.column_stack([pts[:, 0], pts[:, 1] / wd])
    scale = math.sqrt(np.mean(x[:, 0] ** 2 + (x[:, 1] / wd) ** 2))
    spread = float(np.sqrt(np.mean(np.sum((a - a.mean(axis=0)) ** 2, axis=1))) / scale) if scale > 0 else 0.0
    return pts, spread


def drive_omega(config: SensorConfig) -> float:
    """The drive frequency the sensor uses for ``config`` [rad/s]."""
    c = dataclasses.replace(config, axes=('z',))
    return GyroSensor(c).designs[0].drive_omega_rad_s
