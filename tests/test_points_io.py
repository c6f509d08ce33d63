"""Point-set files: round trips by extension, atomic writes and clear errors (e2e_apps.io.points)."""
import numpy as np
import pytest

from e2e_apps.errors import E2EError, InputError
from e2e_apps.io.points import PointsFileError, read_points, write_points


@pytest.fixture
def pts():
    return np.random.default_rng(0).random((100, 2))


@pytest.mark.parametrize("ext", ["npy", "txt", "csv"])
@pytest.mark.parametrize("dim", [1, 2, 3, 5])
def test_round_trip_exact(tmp_path, ext, dim):
    x = np.random.default_rng(dim).random((37, dim))
    path = write_points(tmp_path / f"p.{ext}", x)
    y = read_points(path)
    assert y.dtype == np.float64 and y.shape == (37, dim)
    np.testing.assert_array_equal(y, x)  # 17 significant digits round-trip exactly


def test_csv_header(tmp_path, pts):
    write_points(tmp_path / "p.csv", pts)
    assert (tmp_path / "p.csv").read_text().splitlines()[0] == "x,y"
    write_points(tmp_path / "q.csv", np.zeros((2, 5)))
    assert (tmp_path / "q.csv").read_text().splitlines()[0] == "x0,x1,x2,x3,x4"


def test_text_variants(tmp_path):
    text = "# a comment\nx y\n0.1 0.2\n\n0.3,0.4\n  0.5\t 0.6  \n0.7, 0.8\n"
    (tmp_path / "a.txt").write_text(text)
    np.testing.assert_array_equal(read_points(tmp_path / "a.txt"), [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6], [0.7, 0.8]])
    (tmp_path / "b.csv").write_text("0.1,0.2\r\n0.3,0.4\r\n")  # no header, Windows line ends
    assert read_points(tmp_path / "b.csv").shape == (2, 2)


def test_npy_1d_and_int(tmp_path):
    np.save(tmp_path / "a.npy", np.arange(4) / 4)
    assert read_points(tmp_path / "a.npy").shape == (4, 1)
    np.save(tmp_path / "b.npy", np.zeros((3, 2), dtype=np.int32))
    assert read_points(tmp_path / "b.npy").dtype == np.float64


def test_upper_case_extension(tmp_path, pts):
    write_points(tmp_path / "P.NPY", pts)
    np.testing.assert_array_equal(read_points(tmp_path / "P.NPY"), pts)


def test_atomic_write_leaves_no_temporaries_and_replaces(tmp_path, pts):
    path = tmp_path / "out" / "p.npy"
    write_points(path, pts)
    write_points(path, pts[:10])
    assert [p.name for p in path.parent.iterdir()] == ["p.npy"]
    assert read_points(path).shape == (10, 2)


def test_failed_write_keeps_old_file(tmp_path, pts):
    path = write_points(tmp_path / "p.txt", pts)
    with pytest.raises(InputError):
        write_points(path, np.full((3, 2), np.nan))
    np.testing.assert_array_equal(read_points(path), pts)
    assert [p.name for p in tmp_path.iterdir()] == ["p.txt"]


# ----------------------------------------------------------------------------- errors

def test_missing_file(tmp_path):
    with pytest.raises(PointsFileError, match="does not exist") as exc:
        read_points(tmp_path / "nope.npy")
    assert isinstance(exc.value, OSError) and isinstance(exc.value, E2EError)


def test_directory_is_not_a_file(tmp_path):
    (tmp_path / "d.txt").mkdir()
    with pytest.raises(PointsFileError, match="not a regular file"):
        read_points(tmp_path / "d.txt")


@pytest.mark.parametrize("name", ["p.png", "p", "p.json"])
def test_wrong_extension(tmp_path, pts, name):
    (tmp_path / name).write_text("0.1 0.2\n")
    with pytest.raises(InputError, match="extension"):
        read_points(tmp_path / name)
    with pytest.raises(InputError, match="extension"):
        write_points(tmp_path / ("w" + name), pts)


@pytest.mark.parametrize("text,match", [
    ("0.1 0.2\n0.3 abc\n", "line 2: 'abc' is not a number"),
    ("0.1 0.2\n0.3\n", "line 2.*ragged"),
    ("0.1 0.2\nnan 0.3\n", "NaN"),
    ("0.1 inf\n", "NaN or Inf"),
    ("", "no points"),
    ("# only a comment\nx,y\n", "no points"),
])
def test_bad_text(tmp_path, text, match):
    (tmp_path / "p.txt").write_text(text)
    with pytest.raises(InputError, match=match):
        read_points(tmp_path / "p.txt")


def test_binary_text_file(tmp_path):
    (tmp_path / "p.txt").write_bytes(b"\xff\xfe\x00\x01garbage")
    with pytest.raises(InputError, match="UTF-8"):
        read_points(tmp_path / "p.txt")


def test_bad_npy(tmp_path):
    (tmp_path / "corrupt.npy").write_bytes(b"not an npy file at all")
    with pytest.raises(PointsFileError, match="not a valid .npy"):
        read_points(tmp_path / "corrupt.npy")
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(PointsFileError):  # pickles are never loaded
        read_points(tmp_path / "obj.npy")
    np.save(tmp_path / "cube.npy", np.zeros((2, 3, 2)))
    with pytest.raises(InputError, match=r"\(N, D\)"):
        read_points(tmp_path / "cube.npy")
    np.save(tmp_path / "nan.npy", np.array([[0.1, np.nan]]))
    with pytest.raises(InputError, match="NaN"):
        read_points(tmp_path / "nan.npy")
    np.save(tmp_path / "str.npy", np.array([["a", "b"]]))
    with pytest.raises(InputError, match="numeric"):
        read_points(tmp_path / "str.npy")
    np.save(tmp_path / "empty.npy", np.zeros((0, 2)))
    with pytest.raises(InputError, match="no points"):
        read_points(tmp_path / "empty.npy")


@pytest.mark.parametrize("bad", [np.zeros((2, 2, 2)), np.zeros((0, 2)), "abc", np.array([[np.inf, 0.0]])])
def test_bad_write(tmp_path, bad):
    with pytest.raises(InputError):
        write_points(tmp_path / "p.npy", bad)
    assert not any(tmp_path.iterdir())
