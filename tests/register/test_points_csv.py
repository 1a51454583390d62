"""Registration points CSV: round trip, and errors that name the file, line and column."""

import numpy as np
import pytest

from colorstation.errors import RegistrationError
from colorstation.register.points import PointsWarning, read_points, write_points


def test_round_trip(tmp_path):
    uv = np.array([[612.4, 380.9], [10.0, 20.5]])
    xyz = np.array([[-0.12, 0.052, 0.231], [0.5, -0.1, 0.0]])
    write_points(tmp_path / "A.csv", ["f00", "f01"], uv, xyz)
    s = read_points(tmp_path / "A.csv")
    assert s.label == "A" and s.names == ("f00", "f01")
    np.testing.assert_allclose(s.uv, uv, atol=1e-3)
    np.testing.assert_allclose(s.xyz, xyz, atol=1e-6)


def test_columns_in_any_order_and_an_unknown_column_warns_with_the_nearest_name(tmp_path):
    (tmp_path / "B.csv").write_text("x,y,z,name,u,v,wieght\n0,0,1,f00,5,6,1\n")
    with pytest.warns(PointsWarning, match="'wieght' is ignored"):
        s = read_points(tmp_path / "B.csv")
    np.testing.assert_allclose(s.uv, [[5, 6]])
    np.testing.assert_allclose(s.xyz, [[0, 0, 1]])
    (tmp_path / "C.csv").write_text("name,u,v,x,y,z,uu\nf00,5,6,0,0,1,1\n")
    with pytest.warns(PointsWarning, match="did you mean 'u'"):
        read_points(tmp_path / "C.csv")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("name,u,v,x,y\nf00,1,2,3,4\n", r"line 1: no column 'z'.*expected the header name,u,v,x,y,z"),
        ("name,u,v,x,y,z\nf00,1,2,3,4,5\nf01,1,abc,3,4,5\n", r"line 3, column v: 'abc' is not a number.*pixels"),
        ("name,u,v,x,y,z\nf00,1,2,3,nan,5\n", r"line 2, column y: 'nan' is not a number.*scene units"),
        (
            "name,u,v,x,y,z\nf00,1,2,3,4,5\nf00,1,2,3,4,5\n",
            r"line 3, column name: fiducial 'f00' again \(first on line 2\)",
        ),
        ("name,u,v,x,y,z\n,1,2,3,4,5\n", r"line 2, column name: empty name"),
        ("name,u,v,x,y,z\nf00,1,2\n", r"line 2: 3 values, the header has 6"),
        ("name,u,v,x,y,z\n", r"no fiducial lines"),
        ("", r"empty file"),
    ],
)
def test_bad_files_name_file_line_and_column(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(RegistrationError, match=match) as info:
        read_points(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(RegistrationError, match="nope.csv: file not found"):
        read_points(tmp_path / "nope.csv")
