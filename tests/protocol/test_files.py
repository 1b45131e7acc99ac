"""protocol._files: inputs and atomic outputs, with one-line errors naming the file."""

from __future__ import annotations

import os
import stat
import threading
from pathlib import Path

import numpy as np
import pytest

from inkface.protocol import (
    FAP_FILE_LIMIT,
    IFP_FILE_LIMIT,
    FileError,
    InkfaceError,
    InputRefused,
    ProtocolError,
    Recording,
    check_not_input,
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


# --- the bounded reader (issue 22) --------------------------------------------------------


def test_read_input_refuses_a_character_device() -> None:
    # was: /dev/zero read until MemoryError
    with pytest.raises(InputRefused) as info:
        read_input("/dev/zero", "recording", limit=1000)
    assert str(info.value) == (
        "recording /dev/zero is a character device, not a regular file: "
        "a recording is read only from a regular file of at most 1000 bytes"
    )
    assert isinstance(info.value, ProtocolError) and isinstance(info.value, FileError)


def test_read_input_refuses_a_fifo_without_waiting(tmp_path: Path) -> None:
    # was: open() of a FIFO with no writer blocked forever
    fifo = tmp_path / "key"
    os.mkfifo(fifo)
    done: list[BaseException] = []

    def read() -> None:
        try:
            read_input(fifo, "key file", limit=64 * 1024)
        except BaseException as error:  # noqa: BLE001 - handed to the test thread
            done.append(error)

    worker = threading.Thread(target=read, daemon=True)
    worker.start()
    worker.join(10)
    assert not worker.is_alive(), "read_input blocked on a FIFO"
    assert isinstance(done[0], InputRefused)
    assert str(done[0]) == (
        f"key file {fifo} is a FIFO (named pipe), not a regular file: "
        "a key file is read only from a regular file of at most 64 KiB"
    )


def test_read_input_refuses_a_file_over_its_limit(tmp_path: Path) -> None:
    path = tmp_path / "big.fap"
    path.write_bytes(b"x" * 2049)
    with pytest.raises(InputRefused) as info:
        read_input(path, "FAP file", limit=2048)
    assert str(info.value) == f"FAP file {path} is 2049 bytes, the limit for a FAP file is 2 KiB"
    path.write_bytes(b"x" * 2048)
    assert read_input(path, "FAP file", limit=2048) == b"x" * 2048


def test_readers_pass_their_own_limits(tmp_path: Path) -> None:
    sparse = tmp_path / "huge.ifp"
    with sparse.open("wb") as handle:  # a sparse file: nothing is written, nothing read
        handle.truncate(IFP_FILE_LIMIT + 1)
    with pytest.raises(InputRefused, match=r"huge\.ifp is 67108865 bytes, .* is 64 MiB$"):
        read_recording(sparse)
    fap = tmp_path / "huge.fap"
    os.replace(sparse, fap)
    with pytest.raises(InputRefused, match=r"the limit for a FAP file is 32 MiB$"):
        read_fap(fap)
    assert FAP_FILE_LIMIT == 32 * 2**20


def test_check_not_input_refuses_an_output_that_is_an_input(tmp_path: Path) -> None:
    source = tmp_path / "g.fap"
    source.write_bytes(b"keep")
    with pytest.raises(FileError) as info:
        check_not_input(source, [None, tmp_path / "missing", source], "recording")
    assert str(info.value) == (
        f"refusing to write recording {source}: it is the input {source}, "
        "which writing would destroy"
    )
    link = tmp_path / "link.fap"
    link.symlink_to(source)
    with pytest.raises(FileError, match=r"link\.fap: it is the input .*g\.fap"):
        check_not_input(link, [source], "recording")
    hard = tmp_path / "hard.fap"
    os.link(source, hard)
    with pytest.raises(FileError, match="refusing to write"):
        check_not_input(hard, [source], "recording")
    check_not_input(tmp_path / "new.ifp", [source], "recording")  # a new file: fine
    check_not_input(tmp_path / "other", [source], "recording")
    assert source.read_bytes() == b"keep"


def test_write_atomic_goes_through_a_partial_output_and_cleans_up_after_a_kill(
    tmp_path: Path,
) -> None:
    """A killed run's partial file (a PID that no longer runs) is removed by the next
    write of the same output; another output's partial files are left alone."""
    from inkface.protocol import PARTIAL_TAG, write_atomic

    target = tmp_path / "stats.json"
    dead = tmp_path / f".stats.json.{PARTIAL_TAG}-999999999-abcd1234.tmp"
    other = tmp_path / f".other.json.{PARTIAL_TAG}-999999999-abcd1234.tmp"
    dead.write_bytes(b"half")
    other.write_bytes(b"half")
    write_atomic(target, b"{}", "stats file")
    assert target.read_bytes() == b"{}"
    assert not dead.exists() and other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([target.name, other.name])
    assert oct(target.stat().st_mode & 0o777) == oct(0o644)


def test_write_atomic_failing_leaves_no_partial_file(tmp_path: Path) -> None:
    from inkface.protocol import FileError, write_atomic

    target = tmp_path / "out.json"
    target.mkdir()  # a folder in the way: the rename fails
    with pytest.raises(FileError, match=r"cannot write stats file .*out\.json"):
        write_atomic(target, b"{}", "stats file")
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]
