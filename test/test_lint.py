"""Lint (ruff, pinned in scripts/requirements.lock) over the whole Python tree."""
import pathlib
import shutil
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_ruff_clean():
    ruff = shutil.which('ruff')
    assert ruff, 'ruff is installed by scripts/setup'
    res = subprocess.run([ruff, 'check', '--no-cache', 'ringgyro_ros', 'test', 'bench', 'setup.py'], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
