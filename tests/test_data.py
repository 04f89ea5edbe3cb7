"""Demo schema validation and file I/O: bad files are refused, naming the file."""

import numpy as np
import pytest

from lfd.data import Demo, DemoFileError, DemoValidationError, load_arrays, load_demo, save_arrays, save_demo


def make_demo(n=50):
    t = np.arange(n) * 1e-3
    z = np.zeros((n, 2))
    return Demo("sculpt", {"t_s": t, "x_m": z + 0.001, "xd_m_s": z, "xdd_m_s2": z, "f_N": z + 1.0}, {"seed": 1})


def test_roundtrip(tmp_path):
    d = make_demo()
    p = save_demo(tmp_path / "d.npz", d)
    e = load_demo(p, kind="sculpt")
    assert e.meta == {"seed": 1}
    for k in d.channels:
        np.testing.assert_array_equal(d[k], e[k])
    assert not list(tmp_path.glob(".*tmp*"))  # no temp file left behind


def test_nan_is_refused_with_file_name(tmp_path):
    d = make_demo()
    d.channels["f_N"][7, 1] = np.nan
    with pytest.raises(DemoValidationError, match="non-finite"):
        save_demo(tmp_path / "x.npz", d)
    # a NaN smuggled into a file is refused on load, naming the file
    p = tmp_path / "nan.npz"
    np.savez(p, __kind__="sculpt", __meta__="{}", **d.channels)
    with pytest.raises(DemoFileError, match=r"nan\.npz.*f_N.*\(7, 1\)"):
        load_demo(p)


def test_channels_of_different_length(tmp_path):
    d = make_demo()
    d.channels["x_m"] = d.channels["x_m"][:-3]
    with pytest.raises(DemoValidationError, match="same length"):
        d.validate()


def test_missing_channel(tmp_path):
    d = make_demo()
    del d.channels["xdd_m_s2"]
    with pytest.raises(DemoValidationError, match="missing channel.*xdd_m_s2"):
        d.validate()


def test_wrong_shape_and_time():
    d = make_demo()
    d.channels["f_N"] = np.zeros((50, 3))
    with pytest.raises(DemoValidationError, match="f_N"):
        d.validate()
    d = make_demo()
    d.channels["t_s"][10] = d.channels["t_s"][9]
    with pytest.raises(DemoValidationError, match="strictly increasing"):
        d.validate()


def test_truncated_and_missing_files(tmp_path):
    p = save_demo(tmp_path / "d.npz", make_demo())
    data = p.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(DemoFileError, match="trunc.npz.*corrupted or truncated"):
        load_demo(tmp_path / "trunc.npz")
    (tmp_path / "garbage.npz").write_bytes(b"not a zip file at all")
    with pytest.raises(DemoFileError, match="garbage.npz"):
        load_demo(tmp_path / "garbage.npz")
    with pytest.raises(DemoFileError, match="does not exist"):
        load_demo(tmp_path / "nope.npz")
    with pytest.raises(DemoFileError, match="expected 'rope'"):
        load_demo(p, kind="rope")


def test_unknown_kind():
    with pytest.raises(DemoValidationError, match="unknown demonstration kind"):
        Demo("bogus", {"t_s": np.arange(3.0)}).validate()


def test_arrays_roundtrip_and_nan(tmp_path):
    save_arrays(tmp_path / "a.npz", {"a": np.ones((2, 3))}, {"k": 1})
    arrays, meta = load_arrays(tmp_path / "a.npz", required=("a",))
    assert meta == {"k": 1} and arrays["a"].shape == (2, 3)
    with pytest.raises(DemoFileError, match="lacks"):
        load_arrays(tmp_path / "a.npz", required=("b",))
    with pytest.raises(DemoValidationError, match="NaN"):
        save_arrays(tmp_path / "b.npz", {"a": np.array([np.nan])})
    assert not (tmp_path / "b.npz").exists()
