"""What the sensor puts out per ring and sample: the output fields and the status codes, declared once.

:data:`FIELDS` is the single table of a ring's output sample. Everything that writes one follows from it:
the interface ``ringgyro_msgs/msg/RingSample.msg`` (a test holds the two equal, name, type and order),
the Python sample :class:`RingSample`, the ROS message builder (:mod:`ringgyro_ros.formats.messages`), the
CDR writer of the bag converter (:mod:`ringgyro_ros.formats.cdr`) and the CSV columns of ``ringgyro_sim``
(:func:`csv_columns`). :class:`Status` is the single table of status codes (the .msg constants follow
it, held by the same test).

A :class:`SampleBlock` is one ring's samples of one call as arrays (what writers of many samples use);
:meth:`SampleBlock.ring_samples` turns it into :class:`RingSample` objects. No ROS imports.
"""
from __future__ import annotations

import dataclasses
import enum

import numpy as np

FMT_SIG9, FMT_FIXED9, FMT_NAME = 0.0, 1.0, 2.0
"""CSV formats (the kernel's format_rows): 9 significant digits, 9 decimals, a name."""


IMU_TOPIC = 'imu/data_raw'
"""The sensor's rate output (sensor_msgs/Imu, REP-145's raw gyro), relative to the node's namespace; bags
and the tools that read or name them take it at the root (``'/' + IMU_TOPIC``)."""
RING_STATE_TOPIC = 'ring_state'
"""The per-ring diagnostics (ringgyro_msgs/RingState, one :data:`FIELDS` sample per ring), as :data:`IMU_TOPIC`."""


class Status(enum.IntEnum):
    """A ring's status at a sample; the worst condition wins (RingSample.msg's STATUS_* constants, each
    commented with its :attr:`doc`)."""

    OK = 0
    SETTLING = 1
    SATURATED = 2
    PULL_IN = 3
    NONFINITE = 4

    @property
    def label(self) -> str:
        """The lower-case name used in CSV files and diagnostics."""
        return self.name.lower()

    @property
    def stopped(self) -> bool:
        return self in (Status.PULL_IN, Status.NONFINITE)

    @property
    def doc(self) -> str:
        """What the status says (the constant's comment in RingSample.msg, word for word)."""
        return STATUS_DOCS[self]


STATUS_DOCS = {
    Status.OK: 'a measurement',
    Status.SETTLING: ('a transient, a drive off its operating point or a loop not locked: the estimate is not yet '
                      'a measurement'),
    Status.SATURATED: ('the estimated rate beyond the configured range (clipped to it), or a rebalance forcer at '
                       'its limit'),
    Status.PULL_IN: 'an electrode gap collapsed below the safe fraction: the ring stopped',
    Status.NONFINITE: 'the integrator produced a non-finite state: the ring stopped',
}
"""What each status says."""

STATUS_NAMES = {s.value: s.label for s in Status}
"""Status code -> label (``ok``, ``settling``, ...)."""


@dataclasses.dataclass(frozen=True)
class Field:
    """One output field of a ring sample.

    ``name`` and ``msg_type`` as in RingSample.msg; ``doc`` with the unit (the field's comment in the .msg,
    word for word); ``block`` reads the field's values of a :class:`SampleBlock` (n,); ``csv`` is its
    ``ringgyro_sim`` column (``{axis}`` for the ring's axis) and ``csv_order`` the column's place, or None if
    not written there; ``diagnostic``: the node's per-ring /diagnostics entry carries it under its name;
    ``per_sensor``: the same for every ring of a sample (its CSV column once, after ``t_s``, and only where
    :func:`csv_columns` is asked for it).
    """

    name: str
    msg_type: str
    doc: str
    block: object
    csv: str | None = None
    csv_order: int = 0
    csv_format: float = FMT_SIG9
    diagnostic: bool = False
    per_sensor: bool = False


def _x(k):
    return lambda b: b.x[:, k]


def _attr(name):
    return lambda b: getattr(b, name)


FIELDS = (
    Field('axis', 'string', 'which body axis the ring senses ("x", "y" or "z")', lambda b: [b.axis] * len(b)),
    Field('sensitive_axis', 'geometry_msgs/Vector3', 'its unit vector in the sensor frame [-]',
          lambda b: np.broadcast_to(b.axis_vector, (len(b), 3))),
    Field('a_m', 'float64', 'drive coordinate A_n at the sample time [m]', _x(0), 'a_{axis}_m', 2),
    Field('a_dot_m_s', 'float64', 'dA_n/dt at the sample time [m/s]', _x(1)),
    Field('b_m', 'float64', 'sense coordinate B_n at the sample time [m]', _x(2), 'b_{axis}_m', 3),
    Field('b_dot_m_s', 'float64', 'dB_n/dt at the sample time [m/s]', _x(3)),
    Field('drive_amplitude_m', 'float64', 'drive demodulator: amplitude of A [m]',
          _attr('drive_amplitude_m'), 'drive_amplitude_{axis}_m', 4, diagnostic=True),
    Field('drive_phase_rad', 'float64', 'drive demodulator: phase of A against the drive reference [rad]',
          _attr('drive_phase_rad')),
    Field('sense_in_phase_m', 'float64', 'sense demodulator: B in the direction that rate produces [m]',
          _attr('sense_in_phase_m'), 'sense_i_{axis}_m', 5),
    Field('sense_quadrature_m', 'float64', 'sense demodulator: B 90 degrees from it [m]',
          _attr('sense_quadrature_m'), 'sense_q_{axis}_m', 6, diagnostic=True),
    Field('true_rate_rad_s', 'float64', 'input rate about sensitive_axis [rad/s]', _attr('true_rate_rad_s'),
          'true_rate_{axis}_rad_s', 0, diagnostic=True),
    Field('estimated_rate_rad_s', 'float64', "the sensor's measurement [rad/s] (clipped to range when saturated)",
          _attr('estimated_rate_rad_s'), 'est_rate_{axis}_rad_s', 1, diagnostic=True),
    Field('drive_frequency_hz', 'float64', 'electrical drive frequency, mean over the sample interval [Hz]',
          _attr('drive_frequency_hz'), 'drive_frequency_{axis}_hz', 10, FMT_FIXED9, diagnostic=True),
    Field('min_gap_m', 'float64', 'smallest electrode gap in the sample interval [m]', _attr('min_gap_m'),
          'min_gap_{axis}_m', 7, diagnostic=True),
    Field('quadrature_rate_rad_s', 'float64', 'quadrature, rate-equivalent [rad/s]',
          _attr('quadrature_rate_rad_s'), 'quadrature_rate_{axis}_rad_s', 8, diagnostic=True),
    Field('drive_v_ac_v', 'float64', 'AC drive amplitude, mean over the sample interval [V]', _attr('drive_v_ac_v'),
          'drive_v_ac_{axis}_v', 9, diagnostic=True),
    Field('drive_locked', 'bool', 'the drive loops are locked (always true open loop)', _attr('drive_locked'),
          diagnostic=True),
    Field('status', 'uint8', 'a STATUS_* code: the worst condition of the sample', _attr('status'), 'status_{axis}',
          11, FMT_NAME),
    Field('status_message', 'string', 'why the status is not STATUS_OK (empty when it is)',
          lambda b: b.status_messages()),
    Field('pattern_angle_rad', 'float64',
          "the vibration pattern's antinode against the case, unwrapped: atan2(S, R) / (2 n) of the sample's mean "
          'envelopes [rad] (docs/whole_angle.md section 1)', _attr('pattern_angle_rad'), 'pattern_angle_{axis}_rad',
          12, diagnostic=True),
    Field('pattern_energy_m2', 'float64', "the pattern's energy E = |a|^2 + |b|^2 of the sample's mean envelopes "
          '[m^2]', _attr('pattern_energy_m2'), diagnostic=True),
    Field('pattern_quadrature_m2', 'float64', "the pattern's quadrature Q = 2 Im(a conj(b)) [m^2]",
          _attr('pattern_quadrature_m2'), diagnostic=True),
    Field('sample_time_s', 'float64',
          "the true sampling instant [s since the sensor's start]; header.stamp is its stamp (docs/timing.md)",
          _attr('t_s'), 'sample_time_s', -1, FMT_FIXED9, per_sensor=True),
)
"""Every field of a ring sample, in RingSample.msg's order."""
FIELD = {f.name: f for f in FIELDS}

_PY_TYPES = {'string': str, 'float64': float, 'bool': bool, 'uint8': int}

RingSample = dataclasses.make_dataclass(
    'RingSample', [(f.name, _PY_TYPES[f.msg_type]) for f in FIELDS if f.msg_type in _PY_TYPES],
    namespace={'__doc__': 'One ring at one output sample: the fields of :data:`FIELDS` (SI units; '
               'sensitive_axis follows from axis).'})


_SAMPLE_FIELDS = tuple((f, _PY_TYPES[f.msg_type]) for f in FIELDS if f.msg_type in _PY_TYPES)
"""RingSample's fields with their Python types, in order."""


DIAGNOSTIC_FLAGS = (Status.SETTLING, Status.SATURATED)
"""The statuses a ring's /diagnostics entry also reports as a true/false key named by their label."""


def diagnostic_values(ring) -> dict:
    """A ring sample's /diagnostics values (a :class:`RingSample`, or anything with its fields): ``status``
    (its label), a flag per :data:`DIAGNOSTIC_FLAGS`, then every field marked ``diagnostic``, by name."""
    out = {'status': STATUS_NAMES[ring.status]}
    out.update({s.label: ring.status == s for s in DIAGNOSTIC_FLAGS})
    out.update({f.name: getattr(ring, f.name) for f in FIELDS if f.diagnostic})
    return out


def csv_fields(per_sensor: bool = False):
    """The fields ``ringgyro_sim`` writes per ring (``per_sensor``: once per sample), in column order."""
    return sorted((f for f in FIELDS if f.csv and f.per_sensor == per_sensor), key=lambda f: f.csv_order)


def csv_columns(axes, per_sensor: bool = False) -> list:
    """The ``ringgyro_sim`` CSV header: ``t_s`` (the stamp), the per-sensor fields where ``per_sensor``
    (``sample_time_s``: written where the clock is not the identity), then every CSV field per axis."""
    shared = [f.csv for f in csv_fields(True)] if per_sensor else []
    return ['t_s'] + shared + [f.csv.format(axis=axis) for axis in axes for f in csv_fields()]


@dataclasses.dataclass
class SensorSample:
    """All rings at one output sample, stamped ``t_s`` [s since sensor start] (the stamp: each ring's
    ``sample_time_s`` is the true sampling instant)."""

    t_s: float
    rings: list


class Message(enum.IntEnum):
    """Which status message a sample carries (:meth:`SampleBlock.status_messages`)."""

    NONE = 0
    NO_STEP = 1
    SETTLING = 2
    DRIVE_OFF = 3
    SATURATED = 4
    STOPPED = 5
    UNLOCKED = 6
    FORCER = 7


@dataclasses.dataclass(kw_only=True)
class SampleBlock:
    """One ring's samples of one call as arrays (n samples; SI units, :data:`FIELDS`), built by keyword:
    each field of the output by its name, and the block's own ``axis_vector``, ``t_s``, ``x``, ``kind`` and
    ``messages``.

    ``kind`` says which message of ``messages`` applies per sample (:class:`Message`; the drive-off
    message is a format with ``{amp}``).
    """

    axis: str
    axis_vector: np.ndarray        # (3,)
    t_s: np.ndarray                # the true sampling instants [s since the sensor's start]
    x: np.ndarray                  # (n, 4): A [m], A' [m/s], B [m], B' [m/s] at t_s
    drive_amplitude_m: np.ndarray
    drive_phase_rad: np.ndarray
    sense_in_phase_m: np.ndarray
    sense_quadrature_m: np.ndarray
    true_rate_rad_s: np.ndarray
    estimated_rate_rad_s: np.ndarray
    min_gap_m: np.ndarray
    status: np.ndarray             # int, Status
    kind: np.ndarray               # int, Message
    drive_frequency_hz: np.ndarray  # mean over the interval [Hz]
    messages: dict                 # Message -> text
    quadrature_rate_rad_s: np.ndarray
    drive_v_ac_v: np.ndarray       # mean AC drive amplitude [V]
    drive_locked: np.ndarray       # bool
    pattern_angle_rad: np.ndarray  # unwrapped [rad]
    pattern_energy_m2: np.ndarray  # E [m^2]
    pattern_quadrature_m2: np.ndarray  # Q [m^2]

    def __len__(self) -> int:
        return len(self.t_s)

    def take(self, keep) -> SampleBlock:
        """The block of the samples where ``keep`` (bool, (n,)) is true."""
        per_sample = {f.name: getattr(self, f.name)[keep] for f in dataclasses.fields(self)
                      if f.name != 'axis_vector' and isinstance(getattr(self, f.name), np.ndarray)}
        return dataclasses.replace(self, **per_sample)

    def values(self, name: str):
        """The values of field ``name`` over the block (n,), or (n, 3) for sensitive_axis."""
        return FIELD[name].block(self)

    def status_messages(self) -> list:
        """The status message of every sample (empty where the status is OK)."""
        kinds = self.kind.tolist()
        texts = {kind: self.messages.get(kind, '') for kind in set(kinds)}
        out = [texts[kind] for kind in kinds]
        if Message.DRIVE_OFF in texts:
            for i in np.flatnonzero(self.kind == Message.DRIVE_OFF).tolist():
                out[i] = texts[Message.DRIVE_OFF].format(amp=float(self.drive_amplitude_m[i]))
        return out

    def ring_samples(self) -> list:
        """The samples as :class:`RingSample` objects."""
        columns = []
        for field, kind in _SAMPLE_FIELDS:
            values = field.block(self)
            columns.append(list(map(kind, values.tolist() if isinstance(values, np.ndarray) else values)))
        return [RingSample(*row) for row in zip(*columns)]
