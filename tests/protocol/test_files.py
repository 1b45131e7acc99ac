"""protocol._files: inputs and atomic outputs, with one-line errors naming the file."""

from __future__ import annotations

import stat
from pathlib import Path

import numpy as np
import pytest

from protocol import (
    FileError,
    InkfaceError,
    Recording,
    check_output,
    read_fap,
    read_input,
    read_recording,
    write_atomic,
    write_recording,
)


def _recording() -> Recording:
    return Recording.from_parameters(30.0, np.full((3, 10), np.nan))


def test_read_input_names_what_and_where(tmp_path: Path) -> None:
    with pytest.raises(FileError, match=r"^recording .*nope\.ifp does not exist$"):
        read_input(tmp_path / "nope.ifp", "recording")
    with pytest.raises(FileError, match=r"^FAP file .* is a folder, not a file$"):
        read_input(tmp_path, "FAP file")
    (tmp_path / "a").write_bytes(b"xyz")
    assert read_input(tmp_path / "a", "thing") == b"xyz"


def test_readers_raise_file_errors_not_os_errors(tmp_path: Path) -> None:
    with pytest.raises(FileError, match="recording .* does not exist"):
        read_recording(tmp_path / "missing.ifp")
    with pytest.raises(FileError, match="FAP file .* is a folder"):
        read_fap(tmp_path)
    assert issubclass(FileError, InkfaceError)


def test_check_output_refuses_what_cannot_be_written(tmp_path: Path) -> None:
    with pytest.raises(
        FileError, match=r"cannot write x .*out\.bin: folder .*nodir does not exist"
    ):
        check_output(tmp_path / "nodir" / "out.bin", "x")
    with pytest.raises(FileError, match="cannot write x .*: it is a folder"):
        check_output(tmp_path, "x")
    (tmp_path / "file").write_text("")
    with pytest.raises(FileError, match="file is not a folder"):
        check_output(tmp_path / "file" / "out.bin", "x")
    assert check_output(tmp_path / "new.bin", "x") == tmp_path / "new.bin"


def test_write_atomic_replaces_leaves_no_temp_and_is_0644(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    write_atomic(target, b"new", "thing")
    assert target.read_bytes() == b"new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]


def test_write_errors_name_the_output_not_the_temporary(tmp_path: Path) -> None:
    # was: "No such file or directory: /…/nodir/.x.ifp.s_dvaig_.tmp" (the temp name)
    with pytest.raises(FileError) as info:
        write_recording(tmp_path / "nodir" / "x.ifp", _recording())
    assert str(info.value) == (
        f"cannot write recording {tmp_path / 'nodir' / 'x.ifp'}: "
        f"folder {tmp_path / 'nodir'} does not exist"
    )
    with pytest.raises(FileError, match="cannot write recording .*: it is a folder"):
        write_recording(tmp_path, _recording())
    assert list(tmp_path.iterdir()) == []


def test_write_failure_mid_way_leaves_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "rec.ifp"
    write_recording(target, _recording())
    before = target.read_bytes()
    with pytest.raises(TypeError):
        write_atomic(target, "not bytes", "recording")  # type: ignore[arg-type]
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["rec.ifp"]


def test_file_error_is_still_an_os_error(tmp_path: Path) -> None:
    with pytest.raises(OSError, match="does not exist"):
        read_input(tmp_path / "gone", "thing")
