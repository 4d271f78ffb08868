"""No mode name outside its own module and the registries: the tools ask the configured mode (issue: modes own
their analysis). A drive or sense mode's parameter value ('open_loop', 'pll_agc', 'force_rebalance', and any
mode added to the registries) may appear as a literal only in its mode module (physics/drive_modes.py,
physics/sense_modes/), the parameter declarations, and the kernel's registry and mode cases (rg_fields.h,
rg_controller.[ch]); a C enum constant RG_DRIVE_<mode> / RG_SENSE_<mode> likewise. Docs, tests and benchmarks
are not searched."""
import pathlib
import re
import sys

from ringgyro_ros.physics.drive_modes import DRIVE_MODES
from ringgyro_ros.physics.sense_modes import SENSE_MODES

SOURCE = pathlib.Path(__file__).resolve().parents[1] / 'ringgyro_ros'
ALLOWED = {
    'physics/drive_modes.py',                                     # the modes (and physics/sense_modes/)
    'physics/settings.py', 'parameters/registry.py',              # the parameter declarations
    'kernel/rg_fields.h', 'kernel/rg_controller.c', 'kernel/rg_controller.h',
}
ALLOWED_DIRS = ('parameters/', 'physics/sense_modes/')             # the parameter registry, a module per sense mode


def offending_lines():
    names = sorted(set(DRIVE_MODES) | set(SENSE_MODES))
    alternatives = '|'.join(names)
    literal = re.compile(r'''(['"])(''' + alternatives + r''')\1''')
    constant = re.compile(r'\bRG_(DRIVE|SENSE)_(' + alternatives + r')\b')
    for path in sorted(SOURCE.rglob('*')):
        if path.suffix not in ('.py', '.c', '.h') or 'build' in path.parts:
            continue
        rel = path.relative_to(SOURCE).as_posix()
        if rel in ALLOWED or rel.startswith(ALLOWED_DIRS):
            continue
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            if literal.search(line) or constant.search(line):
                yield f'{rel}:{number}: {line.strip()}'


def test_no_mode_name_outside_the_modes_and_the_registries():
    found = list(offending_lines())
    assert not found, 'mode names outside the modes and the registries:\n' + '\n'.join(found)


def test_the_search_finds_what_it_looks_for(tmp_path, monkeypatch):
    """The grep itself: a planted test of a mode's name is found (so the test above can fail)."""
    planted = tmp_path / 'ringgyro_ros' / 'analysis'
    planted.mkdir(parents=True)
    (planted / 'x.py').write_text("if mode == 'force_rebalance':\n    pass\n")
    (planted / 'y.c').write_text('if (c->drive_mode != RG_DRIVE_open_loop) {}\n')
    monkeypatch.setattr(sys.modules[__name__], 'SOURCE', tmp_path / 'ringgyro_ros')
    assert [line.split(':')[0] for line in offending_lines()] == ['analysis/x.py', 'analysis/y.c']
