"""Lint (ruff, pinned in scripts/requirements.lock) over the whole Python tree."""
import pathlib
import shutil
import subprocess

import pytest

from conftest import STRICT

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_ruff_clean():
    ruff = shutil.which('ruff')
    if ruff is None:
        # scripts/setup always installs it (scripts/requirements.lock) and sets RINGGYRO_STRICT;
        # a plain apt + colcon workspace may not have it
        assert not STRICT, 'ruff is missing though scripts/setup installs it'
        pytest.skip('ruff is not installed (pip install ruff==0.17.5)')
    res = subprocess.run([ruff, 'check', '--no-cache', 'ringgyro_ros', 'test', 'bench', 'launch', 'setup.py'], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
