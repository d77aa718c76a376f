"""Trial files: lossless ``.npz`` round trips, no pickle, clear errors, atomic saves."""

from __future__ import annotations

import json
import os
import stat
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ilckit.control import CartesianImpedance, ComputedTorque, DisturbanceObserver
from ilckit.control.dob import PAPER_CUTOFFS
from ilckit.errors import IlckitError, TrialFormatError
from ilckit.model import NominalModel
from ilckit.references import point_to_point, sinusoid_mixture
from ilckit.runner import run_trial
from ilckit.sim.plant import Plant
from ilckit.sim.typical import typical_mismatch
from ilckit.trial import FORMAT_VERSION, REQUIRED, Trial

DT = 1e-3
N = 301  # 0.3 s trials


@pytest.fixture(scope="module")
def cartesian_trial(panda) -> Trial:
    """0.3 s of Cartesian impedance on the Panda (typical mismatch)."""
    model = NominalModel(panda)
    p0, r0 = model.pose(panda.q_home)
    reference = point_to_point(p0, r0, np.array([0.0, 0.03, 0.02]), 0.3, DT, hold=0.1)
    plant = Plant(panda, mismatch=typical_mismatch(panda, 0), dt=DT)
    return run_trial(plant, CartesianImpedance(model, dt=DT), reference, progress=False)


@pytest.fixture(scope="module")
def joint_trial(ra605) -> Trial:
    """0.3 s of computed torque + DOB on the RA605 (typical mismatch), with extra metadata."""
    model = NominalModel(ra605)
    reference = sinusoid_mixture(ra605.q_home, 0.3, DT, ramp=0.1)
    plant = Plant(ra605, mismatch=typical_mismatch(ra605, 3), dt=DT)
    controller = ComputedTorque(model, dob=DisturbanceObserver(PAPER_CUTOFFS, DT), dt=DT)
    extra = {"note": "unit test, ünïcode", "nested": {"list": [1, 2.5, None, True], "empty": {}}}
    return run_trial(plant, controller, reference, progress=False, extra_metadata=extra)


@pytest.fixture(params=["cartesian", "joint"])
def sim_trial(request) -> Trial:
    return request.getfixturevalue(f"{request.param}_trial")


def small_trial(n: int = 5, **extra: np.ndarray) -> Trial:
    t = np.arange(n) * DT
    arrays = {"t": t, "q": np.ones((n, 2)), "qd": np.zeros((n, 2)), "tau": np.full((n, 2), 0.5), **extra}
    return Trial(arrays=arrays, metadata={"robot": {"name": "test"}, "seed": 7})


def write_npz(path: Path, metadata: object = None, **arrays: np.ndarray) -> Path:
    """An .npz built by hand: metadata (a dict is dumped as JSON, a str used as is, None omitted)."""
    n = 3
    payload = {"t": np.arange(n) * DT, "q": np.zeros((n, 2)), "qd": np.zeros((n, 2)), "tau": np.zeros((n, 2))}
    payload.update(arrays)
    payload = {k: v for k, v in payload.items() if v is not None}
    if metadata is not None:
        payload["metadata"] = np.array(metadata if isinstance(metadata, str) else json.dumps(metadata))
    with path.open("wb") as handle:
        np.savez(handle, **payload)
    return path


def json_round_trip(value: object) -> object:
    return json.loads(json.dumps(value))


# ---------------------------------------------------------------------------------------------
# round trip and layout


def test_round_trip_preserves_every_array_and_the_metadata(sim_trial, tmp_path):
    path = sim_trial.save(tmp_path / "trial.npz")
    assert path == tmp_path / "trial.npz"
    loaded = Trial.load(path)
    assert sorted(loaded.arrays) == sorted(sim_trial.arrays)
    for name, array in sim_trial.arrays.items():
        assert loaded[name].dtype == array.dtype, name
        assert loaded[name].shape == array.shape, name
        assert np.array_equal(loaded[name], array), name
    assert loaded.metadata == json_round_trip({**sim_trial.metadata, "format_version": FORMAT_VERSION})
    assert "format_version" not in sim_trial.metadata  # saving does not change the trial in memory
    assert loaded.dt == pytest.approx(DT, rel=1e-9)


def test_saved_again_the_file_loads_identically(joint_trial, tmp_path):
    first = Trial.load(joint_trial.save(tmp_path / "a.npz"))
    second = Trial.load(first.save(tmp_path / "b.npz"))
    assert second.metadata == first.metadata
    assert all(np.array_equal(second[name], first[name]) for name in first.arrays)


def test_npz_layout_and_no_pickle(cartesian_trial, joint_trial, tmp_path):
    for trial, kind in ((cartesian_trial, "cartesian"), (joint_trial, "joint")):
        path = trial.save(tmp_path / f"{kind}.npz")
        with np.load(path, allow_pickle=False) as npz:
            files = set(npz.files)
            assert {"t", "q", "qd", "tau", "metadata", "pose", "twist"} <= files
            assert npz["t"].shape == (N,)
            for name in ("q", "qd", "tau"):
                assert npz[name].shape == (N, 6), name
            assert npz["pose"].shape == (N, 7)
            assert npz["twist"].shape == (N, 6)
            meta = npz["metadata"]
            assert meta.ndim == 0
            assert meta.dtype.kind == "U"
            metadata = json.loads(str(meta))
        assert metadata["format_version"] == FORMAT_VERSION
        assert metadata["reference_kind"] == kind
        if kind == "cartesian":
            assert {"cmd_pose", "ref_pose", "cmd_wrench"} <= files
            assert metadata["robot"]["name"] == "panda"
        else:
            assert {"q_des", "qd_des", "qdd_des", "r", "u_ilc"} <= files
            assert metadata["robot"]["name"] == "ra605"
            assert metadata["nested"] == {"list": [1, 2.5, None, True], "empty": {}}
        with zipfile.ZipFile(path) as archive:
            assert all(info.compress_type == zipfile.ZIP_DEFLATED for info in archive.infolist())


def test_round_trip_of_hand_built_arrays_keeps_dtypes_and_special_values(tmp_path):
    n = 4
    extra = {
        "f32": np.linspace(0, 1, n, dtype=np.float32),
        "i64": np.arange(n, dtype=np.int64) - 2,
        "flags": np.array([True, False, True, True]),
        "special": np.array([np.nan, np.inf, -np.inf, -0.0]),
        "cube": np.arange(n * 6, dtype=float).reshape(n, 2, 3),
        "fortran": np.asfortranarray(np.arange(n * 3, dtype=float).reshape(n, 3)),
        "tiny": np.array([5e-324, 1e308, -1e-300, 1.0 + 2**-52]),
    }
    trial = small_trial(n, **extra)
    loaded = Trial.load(trial.save(tmp_path / "t.npz"))
    for name, array in trial.arrays.items():
        assert loaded[name].dtype == array.dtype, name
        assert np.array_equal(loaded[name], array, equal_nan=True), name
    assert np.signbit(loaded["special"][3])  # -0.0 stays negative
    assert loaded.metadata == {"robot": {"name": "test"}, "seed": 7, "format_version": FORMAT_VERSION}


def test_trial_accessors(joint_trial):
    assert joint_trial["q"] is joint_trial.arrays["q"]
    assert "q" in joint_trial
    assert "pose" in joint_trial
    assert "cmd_pose" not in joint_trial
    assert joint_trial.t.shape == (N,)
    assert joint_trial.t[-1] == pytest.approx(0.3, abs=1e-12)
    assert joint_trial.dt == pytest.approx(DT, rel=1e-9)
    with pytest.raises(KeyError, match=r"trial has no array 'cmd_pose'\. Arrays: .*q_des"):
        joint_trial["cmd_pose"]


def test_save_creates_missing_folders_and_leaves_no_temp_files(tmp_path):
    path = small_trial().save(tmp_path / "a" / "b" / "trial.npz")
    assert path.is_file()
    assert [p.name for p in path.parent.iterdir()] == ["trial.npz"]
    assert Trial.load(path).t.shape == (5,)


def test_save_replaces_an_existing_file(tmp_path):
    path = tmp_path / "trial.npz"
    small_trial(5).save(path)
    small_trial(8).save(path)
    assert Trial.load(path).t.shape == (8,)
    assert [p.name for p in tmp_path.iterdir()] == ["trial.npz"]


def test_save_accepts_a_str_path_without_npz_suffix(tmp_path):
    path = small_trial().save(str(tmp_path / "trial.data"))
    assert path == tmp_path / "trial.data"  # no ".npz" appended behind the user's back
    assert Trial.load(path).t.shape == (5,)


# ---------------------------------------------------------------------------------------------
# interrupted saves never corrupt an existing file


@pytest.mark.parametrize("error", [OSError("No space left on device"), KeyboardInterrupt()], ids=["oserror", "ctrl-c"])
def test_interrupted_save_keeps_the_old_file(error, tmp_path, monkeypatch):
    path = small_trial(5).save(tmp_path / "trial.npz")
    before = path.read_bytes()

    def half_written(file, *args, **kwargs):
        file.write(b"PK\x03\x04 half of a zip archive")
        raise error

    monkeypatch.setattr(np, "savez_compressed", half_written)
    with pytest.raises(type(error)):
        small_trial(8).save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["trial.npz"]  # the temporary file is gone
    monkeypatch.undo()
    assert Trial.load(path).t.shape == (5,)


def test_interrupted_first_save_leaves_nothing(tmp_path, monkeypatch):
    def fails(file, *args, **kwargs):
        file.write(b"partial")
        raise OSError("I/O error")

    monkeypatch.setattr(np, "savez_compressed", fails)
    with pytest.raises(OSError, match="I/O error"):
        small_trial().save(tmp_path / "trial.npz")
    assert list(tmp_path.iterdir()) == []


def test_failed_rename_keeps_the_old_file(tmp_path, monkeypatch):
    path = small_trial(5).save(tmp_path / "trial.npz")
    before = path.read_bytes()

    def no_replace(src, dst):
        raise PermissionError("replace denied")

    monkeypatch.setattr(os, "replace", no_replace)
    with pytest.raises(PermissionError):
        small_trial(8).save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["trial.npz"]


def test_unserializable_metadata_fails_before_touching_the_file(tmp_path):
    path = small_trial().save(tmp_path / "trial.npz")
    before = path.read_bytes()
    bad = small_trial()
    bad.metadata["gain"] = np.float32(1.5)  # not JSON
    with pytest.raises(TypeError):
        bad.save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["trial.npz"]


def test_saved_file_has_the_permissions_of_any_new_file(tmp_path):
    umask = os.umask(0o022)
    try:
        reference = tmp_path / "plain.bin"
        reference.write_bytes(b"")
        path = small_trial().save(tmp_path / "trial.npz")
    finally:
        os.umask(umask)
    assert stat.S_IMODE(reference.stat().st_mode) == 0o644
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


# ---------------------------------------------------------------------------------------------
# loading bad files


def test_newer_format_version_asks_to_upgrade(tmp_path):
    path = write_npz(tmp_path / "new.npz", {"format_version": FORMAT_VERSION + 1, "ilckit_version": "9.0"})
    with pytest.raises(TrialFormatError, match="upgrade") as info:
        Trial.load(path)
    message = str(info.value)
    assert f"format {FORMAT_VERSION + 1}" in message
    assert "ilckit 9.0" in message
    assert str(path) in message


def test_older_and_current_format_versions_load(tmp_path):
    for version in (0, FORMAT_VERSION):
        trial = Trial.load(write_npz(tmp_path / f"v{version}.npz", {"format_version": version}))
        assert trial.metadata == {"format_version": version}


def test_missing_file(tmp_path):
    with pytest.raises(TrialFormatError, match="does not exist"):
        Trial.load(tmp_path / "nope.npz")
    with pytest.raises(TrialFormatError, match="does not exist"):
        Trial.load(tmp_path)  # a folder is not a trial file


@pytest.mark.parametrize(
    "content",
    [b"", b"garbage" * 100, b"PK\x03\x04" + bytes(200), b"\x93NUMPY garbage"],
    ids=["empty", "garbage", "zip-magic", "npy-magic"],
)
def test_garbage_file(content, tmp_path):
    path = tmp_path / "bad.npz"
    path.write_bytes(content)
    with pytest.raises(TrialFormatError, match="corrupt or not an .npz"):
        Trial.load(path)


@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9, -1], ids=["10%", "50%", "90%", "all-but-one-byte"])
def test_truncated_file(keep, joint_trial, tmp_path):
    path = joint_trial.save(tmp_path / "trial.npz")
    raw = path.read_bytes()
    path.write_bytes(raw[: int(len(raw) * keep)] if keep > 0 else raw[:keep])
    with pytest.raises(TrialFormatError, match="corrupt or not an .npz"):
        Trial.load(path)


def test_trial_format_error_is_an_ilckit_error():
    assert issubclass(TrialFormatError, IlckitError)
    assert issubclass(TrialFormatError, ValueError)


def test_file_without_metadata(tmp_path):
    with pytest.raises(TrialFormatError, match="no 'metadata' entry"):
        Trial.load(write_npz(tmp_path / "plain.npz"))


def test_metadata_that_is_not_json(tmp_path):
    with pytest.raises(TrialFormatError, match="metadata is not valid JSON"):
        Trial.load(write_npz(tmp_path / "bad.npz", "{format_version: 1"))


@pytest.mark.parametrize("metadata", [{}, {"format_version": "1"}, {"format_version": 1.0}, {"format_version": None}])
def test_metadata_without_an_integer_format_version(metadata, tmp_path):
    with pytest.raises(TrialFormatError, match="integer format_version"):
        Trial.load(write_npz(tmp_path / "bad.npz", metadata))


@pytest.mark.parametrize("name", REQUIRED)
def test_missing_required_array(name, tmp_path):
    path = write_npz(tmp_path / "bad.npz", {"format_version": 1}, **{name: None})
    with pytest.raises(TrialFormatError, match=rf"lacks arrays \['{name}'\]"):
        Trial.load(path)


def test_arrays_of_different_lengths(tmp_path):
    path = write_npz(tmp_path / "bad.npz", {"format_version": 1}, q=np.zeros((2, 2)), extra=np.array(1.0))
    with pytest.raises(TrialFormatError, match=r"arrays \['q', 'extra'\] do not have 3 samples"):
        Trial.load(path)


def test_object_arrays_are_refused_not_unpickled(tmp_path):
    path = write_npz(
        tmp_path / "pickled.npz", {"format_version": 1}, payload=np.array([{"a": 1}, None, 3], dtype=object)
    )
    with pytest.raises(TrialFormatError, match="corrupt or not an .npz"):
        Trial.load(path)


# ---------------------------------------------------------------------------------------------
# regressions of bugs found and fixed in src


def _member_offsets(path: Path, member: str) -> tuple[int, int]:
    """(offset of the member's compressed data, offset of its central-directory entry)."""
    raw = path.read_bytes()
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo(member)
        names = [i.filename for i in archive.infolist()]
        central = archive.start_dir
    name_len, extra_len = struct.unpack("<HH", raw[info.header_offset + 26 : info.header_offset + 30])
    data = info.header_offset + 30 + name_len + extra_len
    for name in names:  # walk the central directory to this member's entry
        assert raw[central : central + 4] == b"PK\x01\x02"
        n, m, k = struct.unpack("<HHH", raw[central + 28 : central + 34])
        if name == member:
            return data, central
        central += 46 + n + m + k
    raise AssertionError(member)


@pytest.mark.parametrize("damage", ["deflate-stream", "compression-method", "encryption-flag"])
def test_corrupt_member_is_a_trial_format_error(damage, tmp_path):
    path = small_trial().save(tmp_path / "trial.npz")
    data, central = _member_offsets(path, "q.npy")
    raw = bytearray(path.read_bytes())
    if damage == "deflate-stream":
        raw[data] = 0xFF  # deflate block type 3 is reserved: "invalid block type"
    elif damage == "compression-method":
        raw[central + 10 : central + 12] = struct.pack("<H", 99)
    else:
        raw[central + 8] |= 0x01
    path.write_bytes(bytes(raw))
    with pytest.raises(TrialFormatError, match="corrupt"):
        Trial.load(path)


def test_corrupt_member_with_a_bad_checksum_is_a_trial_format_error(tmp_path):
    """Damage that still inflates is caught by the CRC (zipfile.BadZipFile)."""
    path = write_npz(tmp_path / "stored.npz", {"format_version": 1})  # np.savez: stored, not deflated
    data, _ = _member_offsets(path, "q.npy")
    raw = bytearray(path.read_bytes())
    raw[data + 130] ^= 0x01  # inside the float data of q, past the 128-byte .npy header
    path.write_bytes(bytes(raw))
    with pytest.raises(TrialFormatError, match="corrupt"):
        Trial.load(path)


@pytest.mark.parametrize("metadata", ["[1, 2]", "5", '"text"', "null"])
def test_metadata_that_is_not_an_object(metadata, tmp_path):
    with pytest.raises(TrialFormatError, match="metadata"):
        Trial.load(write_npz(tmp_path / "bad.npz", metadata))


def test_scalar_time_array(tmp_path):
    path = write_npz(tmp_path / "bad.npz", {"format_version": 1}, t=np.array(0.0))
    with pytest.raises(TrialFormatError, match="'t'"):
        Trial.load(path)


def test_npy_file_is_not_a_trial(tmp_path):
    path = tmp_path / "q.npy"
    np.save(path, np.zeros((3, 2)))
    with pytest.raises(TrialFormatError, match="not an .npz"):
        Trial.load(path)
