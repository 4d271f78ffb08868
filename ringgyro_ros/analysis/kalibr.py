"""The gyroscope's noise in Kalibr's IMU format (``imu.yaml``, which OpenVINS and VINS-Fusion read too).

Pure Python and NumPy, no ROS. Kalibr's continuous-time model (its wiki, "IMU Noise Model") is
omega_meas = omega + b + n, n white with density sigma_g, and db/dt = sigma_bg w, w unit white noise;
a filter at the update rate f uses sigma_g sqrt(f) per sample and sigma_bg / sqrt(f) per bias step.
In IEEE Std 952 terms (:mod:`.allan`):

- ``gyroscope_noise_density`` sigma_g [rad/s/sqrt(Hz)] is the angle random walk N, sigma(tau) = N / sqrt(tau):
  the square root of the two-sided rate PSD (sqrt(S_one-sided / 2)); docs/model.md section 9's N.
- ``gyroscope_random_walk`` sigma_bg [rad/s^2/sqrt(Hz)] is the rate random walk K,
  sigma(tau) = K sqrt(tau / 3). The model's bias instability B (flicker) is another process; it is
  mapped onto a random walk by :func:`equivalent_random_walk` and added in quadrature (docs/timing.md
  says why this mapping and what it costs).
- ``accelerometer_noise_density`` from the covariance of the pass-through accelerometer where one is
  known: sqrt(variance / f_a), f_a the rate of the accelerometer it belongs to. Its random walk is never
  known here (the pass-through adds no bias drift; the source's own drift is not in its covariance):
  written as null with a comment, as the noise density is when no covariance is known.

Two sources: :func:`from_model` (the configured model's closed forms) and :func:`from_allan` (the IEEE
952 fit of a record). :func:`yaml_text` formats either, :func:`write` writes it atomically.
"""
from __future__ import annotations

import dataclasses
import math

import yaml

from ..physics.samples import IMU_TOPIC
from . import allan

NOT_MODELLED = 'not modelled'


@dataclasses.dataclass(frozen=True)
class PassThroughAccel:
    """The accelerometer passed through the gyro's Imu messages, as far as it is known.

    Attributes
    ----------
    covariance_m2_s4 : sequence of 9 float
        linear_acceleration_covariance of its messages (row-major, [(m/s^2)^2]); [0] = -1 or all zeros:
        unknown (sensor_msgs convention).
    sample_rate_hz : float
        The rate of the accelerometer whose covariance that is [Hz] (the input Imu's, not the gyro's
        output rate: held samples repeat and are not white).
    """

    covariance_m2_s4: tuple
    sample_rate_hz: float

    def noise_density(self) -> float | None:
        """sqrt(largest diagonal variance / rate) [m/s^2/sqrt(Hz)]; None when the covariance is unknown."""
        cov = [float(v) for v in self.covariance_m2_s4]
        if len(cov) != 9 or cov[0] == -1.0 or not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0.0):
            return None
        diagonal = cov[0], cov[4], cov[8]
        if not all(math.isfinite(v) and v >= 0.0 for v in diagonal) or max(diagonal) == 0.0:
            return None
        return math.sqrt(max(diagonal) / self.sample_rate_hz)


@dataclasses.dataclass(frozen=True)
class ImuNoise:
    """One IMU's figures in Kalibr's terms (None: not modelled, written as null with a comment).

    Attributes
    ----------
    rostopic : str
    update_rate_hz : float
        The nominal output rate [Hz] (Kalibr discretises with it).
    gyroscope_noise_density : float
        sigma_g = N [rad/s/sqrt(Hz)].
    gyroscope_random_walk : float
        sigma_bg [rad/s^2/sqrt(Hz)].
    accelerometer_noise_density : float or None
        [m/s^2/sqrt(Hz)].
    accelerometer_random_walk : float or None
        [m/s^3/sqrt(Hz)].
    notes : dict
        Field name -> comment line saying where the value comes from; '' -> header lines.
    """

    rostopic: str
    update_rate_hz: float
    gyroscope_noise_density: float
    gyroscope_random_walk: float
    accelerometer_noise_density: float | None
    accelerometer_random_walk: float | None
    notes: dict = dataclasses.field(default_factory=dict)


def equivalent_random_walk(arw_rad_s_rthz: float, bias_instability_rad_s: float) -> float:
    """The rate random walk standing in for a bias instability B [rad/s^2/sqrt(Hz)]:
    K_B = sqrt(3) (0.664 B)^2 / N.

    Its +1/2 line K_B sqrt(tau / 3) passes through the point where the white line N / sqrt(tau) meets the
    flicker floor 0.664 B, tau* = (N / (0.664 B))^2. White noise plus this random walk then has an Allan
    deviation at most 9 % below white noise plus the floor at any tau (at tau = 0.414 tau*), equal at
    tau*, and above it beyond: the estimator's bias may wander faster than the sensor's, never much
    slower (docs/timing.md). 0 without a floor; nan without white noise (the floor then has no start).
    """
    if bias_instability_rad_s <= 0.0:
        return 0.0
    if not arw_rad_s_rthz > 0.0:
        return math.nan
    floor = allan.BIAS_INSTABILITY_FACTOR * bias_instability_rad_s
    return math.sqrt(3.0) * floor * floor / arw_rad_s_rthz


def flicker_part(arw_rad_s_rthz: float, bias_instability_rad_s: float, rrw_rad_s2_rthz: float | None) -> float:
    """The part of a fitted bias instability B that is flicker [rad/s]: the floor a fit reads is the curve's
    minimum, and white noise with a rate random walk K has a minimum of its own, sigma_min^2 = 2 N K / sqrt(3)
    (at tau = sqrt(3) N / K), where the fit reports a "floor" of sigma_min / 0.664 with no flicker at all.
    With K identified, the flicker floor is what exceeds it: (0.664 B_f)^2 = (0.664 B)^2 - 2 N K / sqrt(3)
    (the minimum of N^2 / tau + (0.664 B_f)^2 + K^2 tau / 3), 0 if nothing does."""
    floor2 = (allan.BIAS_INSTABILITY_FACTOR * bias_instability_rad_s) ** 2
    if rrw_rad_s2_rthz:
        floor2 -= 2.0 * arw_rad_s_rthz * rrw_rad_s2_rthz / math.sqrt(3.0)
    return math.sqrt(max(floor2, 0.0)) / allan.BIAS_INSTABILITY_FACTOR


def _accelerometer(accel: PassThroughAccel | None) -> tuple:
    """(noise density or None, random walk None, notes) of the pass-through accelerometer."""
    density = accel.noise_density() if accel is not None else None
    notes = {'accelerometer_random_walk': f'{NOT_MODELLED}: the pass-through adds no bias drift and the '
                                          'source accelerometer\'s own is not in its covariance'}
    if density is None:
        notes['accelerometer_noise_density'] = (f'{NOT_MODELLED}: no accelerometer covariance known (the gyro '
                                                'carries none unless an input Imu\'s is passed through)')
    else:
        notes['accelerometer_noise_density'] = (f'pass-through covariance: sqrt(largest variance / '
                                                f'{accel.sample_rate_hz:g} Hz)')
    return density, None, notes


def _largest(per_axis: dict) -> float:
    return max(per_axis.values())


def _axes_text(per_axis: dict, fmt: str = '{:.4g}', sep: str = ' ', join: str = ', ') -> str:
    """'x 1, y 2' per axis; 'x, y, z 1' where every axis has the same text."""
    texts = {ax: fmt.format(v) for ax, v in per_axis.items()}
    if len(set(texts.values())) == 1:
        return ', '.join(texts) + sep + next(iter(texts.values()))
    return join.join(f'{ax}{sep}{t}' for ax, t in texts.items())


def from_model(designs, update_rate_hz: float, rostopic: str, accel: PassThroughAccel | None = None) -> ImuNoise:
    """Kalibr's figures from the configured model's closed forms.

    Per ring: N = sqrt(N_thermal^2 + N_pickoff^2) (``design.angle_random_walk()``, docs/model.md section
    9; under force-to-rebalance the loop leaves the low-frequency density the same), and
    sigma_bg = sqrt(K^2 + K_B^2) with K = ``noise.rate_random_walk_rad_s2_rthz`` and K_B the
    :func:`equivalent_random_walk` of ``noise.bias_instability_rad_s``. A triad writes the largest over
    its rings (one IMU, one figure); the comments give each ring's.

    Parameters
    ----------
    designs : sequence of RingDesign
        The rings (``GyroSensor(config).designs``); each carries its axis and configuration.
    update_rate_hz : float
        ``output_rate_hz`` [Hz].
    rostopic : str
        The Imu topic (the node's ``imu/data_raw``, resolved).
    accel : PassThroughAccel, optional
    """
    white, walk, notes_n, notes_k = {}, {}, {}, {}
    lsb = []
    for design in designs:
        nc = design.config.noise
        thermal, pickoff = design.angle_random_walk()
        n = math.hypot(thermal, pickoff)
        b = nc.bias_instability_rad_s if nc.enabled else 0.0
        k = nc.rate_random_walk_rad_s2_rthz if nc.enabled else 0.0
        k_b = equivalent_random_walk(n, b)
        if not math.isfinite(k_b):
            k_b = 0.0
            notes_k[design.axis] = 'its flicker has no white noise to meet: not mapped'
        white[design.axis] = n
        walk[design.axis] = math.hypot(k, k_b)
        notes_n[design.axis] = f'thermomechanical {thermal:.3g} and pickoff {pickoff:.3g} in quadrature'
        notes_k[design.axis] = notes_k.get(design.axis, f'K {k:.3g}, bias instability {b:.3g} rad/s as K_B {k_b:.3g}')
        if design.config.output.lsb_rad_s > 0.0:
            lsb.append(design.axis)
    density, accel_walk, notes = _accelerometer(accel)
    notes['gyroscope_noise_density'] = ('closed form N = sqrt(N_thermal^2 + N_pickoff^2) per ring: '
                                        + _axes_text(white) + ' rad/s/sqrt(Hz); '
                                        + _axes_text(notes_n, '{}', ': ', '; '))
    if lsb:
        notes['gyroscope_noise_density'] += ('; output.lsb_rad_s > 0 on ' + ', '.join(lsb) + ': its rounding '
                                             '(up to lsb / sqrt(12 f)) is not included')
    if _largest(white) == 0.0:
        notes['gyroscope_noise_density'] += '. 0: the configured sensor is noise-free (Kalibr asks for > 0)'
    rw = _largest(walk)
    notes['gyroscope_random_walk'] = ('sqrt(K^2 + K_B^2), K_B = sqrt(3) (0.664 B)^2 / N (docs/timing.md): '
                                      + _axes_text(walk) + ' rad/s^2/sqrt(Hz); '
                                      + _axes_text(notes_k, '{}', ': ', '; '))
    if rw == 0.0:
        notes['gyroscope_random_walk'] += ('. 0: the configured bias does not wander (Kalibr asks for > 0: '
                                           'configure noise.bias_instability_rad_s or '
                                           'noise.rate_random_walk_rad_s2_rthz, or enter your own)')
    notes[''] = 'From the configured model\'s closed forms (ringgyro; docs/timing.md).'
    return ImuNoise(rostopic, float(update_rate_hz), _largest(white), rw, density, accel_walk, notes)


def from_allan(fits: dict, duration_s: float, update_rate_hz: float, rostopic: str,
               accel: PassThroughAccel | None = None) -> ImuNoise:
    """Kalibr's figures from the IEEE 952 fit of a static record (:func:`.allan.fit_figures` per axis).

    sigma_g = the fitted N. sigma_bg = sqrt(K^2 + K_B^2) of what the fit identified (K from the +1/2
    line, K_B the :func:`equivalent_random_walk` of the fitted B's :func:`flicker_part`). Where it
    identified neither, an upper bound: a random walk would have shown where its line met the white line
    within the record's longest reliable tau_max = duration / MIN_CLUSTERS, so K < sqrt(3) N / tau_max.
    The largest over the axes.

    Parameters
    ----------
    fits : dict
        axis -> :class:`.allan.NoiseFigures`.
    duration_s : float
        The record's length [s].

    Raises
    ------
    ValueError
        An axis without a fitted N (no -1/2 slope), or no axis at all.
    """
    if not fits:
        msg = 'no axis was fitted: no Kalibr figures to write'
        raise ValueError(msg)
    white, walk, how = {}, {}, {}
    tau_max = duration_s / allan.MIN_CLUSTERS
    for axis, f in fits.items():
        n = f.arw_rad_s_rthz
        if not (math.isfinite(n) and n > 0.0):
            msg = f'axis {axis}: the Allan fit found no white-noise (-1/2) slope, so no gyroscope_noise_density'
            raise ValueError(msg)
        white[axis] = n
        k = f.rrw_rad_s2_rthz if math.isfinite(f.rrw_rad_s2_rthz) else None
        b = f.bias_instability_rad_s if math.isfinite(f.bias_instability_rad_s) else None
        if k is None and b is None:
            walk[axis] = math.sqrt(3.0) * n / tau_max
            how[axis] = f'neither K nor B identified up to tau = {tau_max:.3g} s: upper bound sqrt(3) N / tau_max'
        else:
            k_b = equivalent_random_walk(n, flicker_part(n, b, k)) if b is not None else 0.0
            walk[axis] = math.hypot(k or 0.0, k_b)
            k_text = f'{k:.3g}' if k is not None else 'not identified'
            b_text = f'{b:.3g} rad/s, its flicker part as K_B {k_b:.3g}' if b is not None else 'not identified'
            how[axis] = f'K {k_text}, B {b_text}'
    density, accel_walk, notes = _accelerometer(accel)
    notes['gyroscope_noise_density'] = 'fitted N (sigma = N / sqrt(tau)): ' + _axes_text(white) + ' rad/s/sqrt(Hz)'
    notes['gyroscope_random_walk'] = ('sqrt(K^2 + K_B^2) of the fit (docs/timing.md): ' + _axes_text(walk)
                                      + ' rad/s^2/sqrt(Hz); ' + _axes_text(how, '{}', ': ', '; '))
    notes[''] = f'From the IEEE Std 952 fit of a {duration_s:g} s static record (ringgyro; docs/timing.md).'
    return ImuNoise(rostopic, float(update_rate_hz), _largest(white), _largest(walk), density, accel_walk, notes)


UNITS = {
    'accelerometer_noise_density': 'm/s^2/sqrt(Hz), continuous time',
    'accelerometer_random_walk': 'm/s^3/sqrt(Hz), bias random walk',
    'gyroscope_noise_density': 'rad/s/sqrt(Hz), continuous time (sqrt of the two-sided PSD)',
    'gyroscope_random_walk': 'rad/s^2/sqrt(Hz), bias random walk',
    'rostopic': 'the Imu topic',
    'update_rate': 'Hz, for the discretisation of the values above',
}


def yaml_text(imu: ImuNoise, header: str = '') -> str:
    """The ``imu.yaml`` text: Kalibr's six keys, each with its unit and where it comes from in comments."""
    lines = [f'# {line}' for line in header.splitlines()]
    lines += [f'# {imu.notes[""]}'] if imu.notes.get('') else []
    values = {
        'accelerometer_noise_density': imu.accelerometer_noise_density,
        'accelerometer_random_walk': imu.accelerometer_random_walk,
        'gyroscope_noise_density': imu.gyroscope_noise_density,
        'gyroscope_random_walk': imu.gyroscope_random_walk,
        'rostopic': imu.rostopic,
        'update_rate': imu.update_rate_hz,
    }
    for key, value in values.items():
        for what in ((UNITS[key],) + ((imu.notes[key],) if key in imu.notes else ())):
            lines.append(f'# {key}: {what}')
        if value is None:
            text = 'null'
        elif isinstance(value, str):
            text = yaml.safe_dump(value, default_style='"').strip()
        else:
            if not math.isfinite(value):
                msg = f'{key} is {value!r}: not a figure Kalibr can read'
                raise ValueError(msg)
            text = repr(float(value))
        lines.append(f'{key}: {text}')
    return '\n'.join(lines) + '\n'


def write(path, imu: ImuNoise, header: str = '') -> None:
    """Write :func:`yaml_text` to ``path``, complete or not at all (:class:`ringgyro_ros.files.AtomicOutput`)."""
    from .. import files

    text = yaml_text(imu, header)
    output = files.AtomicOutput(path, 'Kalibr IMU file')
    try:
        output.write(text.encode())
        output.commit()
    finally:
        output.discard()


ROSTOPIC = '/' + IMU_TOPIC
"""The topic the files name: the node's Imu output (``imu/data_raw``, resolved at the root namespace)."""
MODEL_FILE = 'imu.yaml'
"""The file of the configured model's closed forms (:func:`from_model`)."""
MEASURED_FILE = 'imu_measured.yaml'
"""The file of the Allan fit (:func:`from_allan`)."""


def write_files(out, update_rate_hz: float, header: str, designs=None, fits=None, duration_s: float = 0.0) -> list:
    """Write :data:`MODEL_FILE` (from ``designs``, when given) and :data:`MEASURED_FILE` (from ``fits`` over a
    record of ``duration_s`` [s], when the fit found a white-noise slope on every axis) into directory
    ``out``, topic :data:`ROSTOPIC`, ``update_rate`` ``update_rate_hz`` [Hz]. Returns (the names written,
    a one-line reason why the measured file was not written or '')."""
    import pathlib

    out = pathlib.Path(out)
    names, why = [], ''
    if designs is not None:
        write(out / MODEL_FILE, from_model(designs, update_rate_hz, ROSTOPIC), header)
        names.append(MODEL_FILE)
    if fits is not None:
        try:
            measured = from_allan(fits, duration_s, update_rate_hz, ROSTOPIC)
        except ValueError as exc:
            why = f'{MEASURED_FILE} not written: {exc}'
        else:
            write(out / MEASURED_FILE, measured, header)
            names.append(MEASURED_FILE)
    return names, why
