"""CSV profiles with a specific force and an ambient temperature (issue 15): the columns a header names,
what is read without one, every refusal with its line (pure; no graph, no process)."""
import numpy as np
import pytest

from ringgyro_ros.errors import ProfileError
from ringgyro_ros.formats.csv_profiles import load_csv_profile, parse_profile
from ringgyro_ros.physics import profiles

G = 9.80665


def write(tmp_path, text, name='p.csv'):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize('text, columns', [
    ('0,0,0,0.1\n1,0,0,0.3\n', ('t', 'wx', 'wy', 'wz')),
    ('time_s,x,y,z\n0,0,0,0.1\n1,0,0,0.3\n', ('t', 'wx', 'wy', 'wz')),            # a rate-only header: by position
    ('0,0,0,0.1,1,2,9,305\n1,0,0,0.3,3,4,10,315\n', ('t', 'wx', 'wy', 'wz', 'ax', 'ay', 'az', 'temperature_k')),
    ('0,0,0,0.1,1,2,9\n1,0,0,0.3,3,4,10\n', ('t', 'wx', 'wy', 'wz', 'ax', 'ay', 'az')),
    ('t,wx,wy,wz,temperature_k\n0,0,0,0.1,305\n1,0,0,0.3,315\n', ('t', 'wx', 'wy', 'wz', 'temperature_k')),
    ('# a comment\nt,wx,wy,wz,ax,ay,az\n\n0,0,0,0.1,1,2,9\n1,0,0,0.3,3,4,10\n',
     ('t', 'wx', 'wy', 'wz', 'ax', 'ay', 'az')),
])
def test_the_columns_and_their_values_between_the_rows(tmp_path, text, columns):
    p = parse_profile(str(write(tmp_path, text)))
    assert p.columns == columns
    rows = p.at(np.array([0.5, 2.0]))
    assert rows.shape == (7 if 'temperature_k' in columns else 6 if 'ax' in columns else 3, 2)
    np.testing.assert_allclose(rows[:3, 0], (0.0, 0.0, 0.2))              # linear between the rows
    np.testing.assert_allclose(p(0.5), (0.0, 0.0, 0.2))
    if 'ax' in columns:
        np.testing.assert_allclose(rows[3:6, 0], (2.0, 3.0, 9.5))
        np.testing.assert_allclose(rows[3:6, 1], (3.0, 4.0, 10.0))          # held past the last row
        np.testing.assert_allclose(p.force_at(0.25), (1.5, 2.5, 9.25))
    elif len(columns) > 4:
        np.testing.assert_allclose(rows[3:6, 0], (0.0, 0.0, G))            # gravity without force columns
    if 'temperature_k' in columns:
        np.testing.assert_allclose(rows[6], (310.0, 315.0))
        assert p.temperature_at(0.25) == pytest.approx(307.5)
    else:
        assert p.temperature_at(0.25) is None
    assert p.at.knots(0.0, 2.0).tolist() == [1.0]


def test_analytic_profiles_stay_rate_only():
    for spec in ('const:0.5', 'sine:0.1:1', 'step:0.1:0.2', 'demo'):
        p = parse_profile(spec)
        assert type(p) is profiles.Profile and p.at(np.array([0.3])).shape == (3, 1)


@pytest.mark.parametrize('text, needle', [
    ('0,0,0,0.1,305\n', 'p.csv:1: 5 columns without a header; 4, 7 or 8'),
    ('t,wx,wy,wz,temp\n0,0,0,0.1,305\n', "p.csv:1: the header names columns 't,wx,wy,wz,temp'; use"),
    ('t,wx,wy,wz,temperature_k,ax,ay,az\n', 'p.csv:1: the header names columns'),
    ('t,wz,wy,wx\n0,0,0,1\n', 'p.csv:1: the header names columns'),               # known names, another order
    ('t,wx,wy,wz,ax,ay,az\n0,0,0,0.1,1,2,9\n1,0,0,0.1,1,2\n', 'p.csv:3: expected 7 columns t,wx,wy,wz,ax,ay,az, got 6'),
    ('t,wx,wy,wz,temperature_k\n0,0,0,0.1,nan\n', 'p.csv:2: values must be finite'),
    ('0,0,0,0.1,1,2,2e5\n', 'p.csv:1: a specific force of 200000 m/s^2 is beyond +-100000 m/s^2'),
    ('0,0,0,0.1,0,0,9.8,0.5\n', 'p.csv:1: a temperature of 0.5 K is outside [1, 1000] K'),
    ('t,wx,wy,wz,temperature_k\n0,0,0,0.1,300\n1,0,0,0.1,1300\n', 'p.csv:3: a temperature of 1300 K is outside'),
    ('0,0,0,0.1,0,0,9.8,300\n0,0,0,0.1,0,0,9.8,300\n', 'p.csv:2: times must be strictly increasing'),
    ('0,0,0,2000,0,0,9.8,300\n', 'p.csv:1: a rate of 2000 rad/s is beyond'),
    ('t,wx,wy,wz,ax,ay,az\n', 'no data rows (t,wx,wy,wz,ax,ay,az)'),
])
def test_bad_columns_and_values_are_refused_with_the_line(tmp_path, text, needle):
    with pytest.raises(ProfileError) as err:
        load_csv_profile(write(tmp_path, text))
    assert needle in str(err.value) and '\n' not in str(err.value)


def test_rate_only_files_read_as_before(tmp_path):
    """A rate-only file (the format before issue 15) reads as its rows, linear between them and held beyond
    them, through every front end's parse_profile (the physics' own reads no file and says which does); a bad
    one names the file and the line."""
    text = 't,wx,wy,wz\n0,0.1,0,0.3\n0.5,0.2,0,0.1\n1,0.1,0,0.3\n'
    path = write(tmp_path, text)
    rows = np.array([[0, 0.1, 0, 0.3], [0.5, 0.2, 0, 0.1], [1, 0.1, 0, 0.3]])
    t = np.linspace(-0.5, 1.5, 41)
    expected = np.array([np.interp(t, rows[:, 0], rows[:, k]) for k in (1, 2, 3)])
    for p in (load_csv_profile(path), parse_profile(str(path))):
        np.testing.assert_allclose(p.at(t), expected, rtol=0.0, atol=1e-15)
    for bad, line in (('0,0,0\n', 1), ('0,0,0,1\n0,0,0,1\n', 2), ('0,0,0,x\n1,0,0,1\n2,0,0,x\n', 3)):
        path = write(tmp_path, bad, 'bad.csv')
        for reader in (load_csv_profile, parse_profile):
            with pytest.raises(ProfileError) as err:
                reader(path if reader is load_csv_profile else str(path))
            assert f'bad.csv:{line}:' in str(err.value), str(err.value)
    with pytest.raises(ProfileError, match='formats.csv_profiles.parse_profile'):
        profiles.parse_profile(str(path))
