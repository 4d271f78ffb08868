"""Shared helpers of the test suite (pure numerics; no ROS graph)."""
import dataclasses
import os
import signal

import numpy as np
import pytest

from ringgyro_ros.physics import etd, linear
from ringgyro_ros.physics.carrier import run_fixed
from ringgyro_ros.physics.model import (
    ELECTRODE_COLUMNS,
    ModalCoefficients,
    RingConfig,
    electrode_array,
    push_pull_layout,
)

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

# A suite started as a background job (``scripts/test &``, or from a script's subshell) inherits SIGINT
# ignored, and so would every process it starts: a node or scripts/run sent SIGINT by a test would never
# see it (a signal ignored at a process's start is lost until the process resets it, and bash cannot
# trap one at all). The tests send signals as a terminal's Ctrl-C does, to processes that start with the
# default dispositions.
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.signal(signal.SIGTERM, signal.SIG_DFL)

STRICT = os.environ.get('RINGGYRO_STRICT') == '1'
"""scripts/test sets RINGGYRO_STRICT=1: there an optional tool missing is a failure, not a skip."""


def require(module: str, why: str):
    """Import ``module``; skip (or, under RINGGYRO_STRICT, fail) the tests needing it if absent."""
    try:
        return __import__(module)
    except ImportError:
        if STRICT:
            raise
        pytest.skip(f'{module} is not installed ({why})', allow_module_level=True)

OPEN_LOOP = [('drive.mode', 'open_loop'), ('sense.mode', 'open_loop')]
"""Parameter overrides of the paper's operation (no PLL/AGC, no force-to-rebalance), for tests of the
open-loop physics against its closed forms."""

NO_ELECTRODES = np.zeros((0, len(ELECTRODE_COLUMNS)))
SPC = 16


@dataclasses.dataclass
class Ring:
    """A bare ring for kernel-level tests: coefficients, electrodes, step, matrices."""

    coeffs: ModalCoefficients
    electrodes: np.ndarray
    omega0: float
    drive_omega: float
    step: float
    omega_ref: float

    def mats(self):
        lin = linear.linear_model(self.coeffs, self.electrodes, self.omega_ref)
        force = linear.drive_force_phasor(self.coeffs, self.electrodes) / self.coeffs.m0
        return etd.etd_matrices(lin.state_matrix(), self.step, self.omega0,
                                np.array([0.0, force[0], 0.0, force[1]]), self.drive_omega)

    def run(self, x0, nsteps, omega=0.0, omega_dot=0.0, phase=0.0, spc=SPC, marks=(), translation=(0.0, 0.0)):
        """Run the C kernel from x0 with this ring's fixed propagator; return (raw steps (n, 5), why it
        stopped (``'running'``: it did not), the :class:`FixedRun`)."""
        run = run_fixed(self.coeffs, self.electrodes, self.mats(), self.step, self.drive_omega, x0, nsteps, omega,
                        omega_dot, phase, spc, marks, translation_m=translation)
        return run.steps, run.stop, run


def make_ring(electrodes=None, spc=SPC, omega_ref=0.0, **ring_kw):
    """Ring with the paper's parameters (overridable) and the given electrode table."""
    params = RingConfig(**ring_kw)
    coeffs = ModalCoefficients.from_ring(params)
    table = NO_ELECTRODES if electrodes is None else electrodes
    w0 = params.omega0_rad_s
    return Ring(coeffs, table, w0, w0, 2.0 * np.pi / (w0 * spc), omega_ref)


def push_pull_table(v_dc=5.0, v_ac=0.1, pickoff=5.0, gap=5e-6, area=4.5e-9):
    return electrode_array(push_pull_layout(gap, area, v_dc, v_ac, pickoff), 2, 0.1)


@pytest.fixture
def ring_factory():
    return make_ring
