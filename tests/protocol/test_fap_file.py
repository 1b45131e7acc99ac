"""The ASCII .fap file: real files, quirks, malformed vectors, round trips, atomic writes."""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inkface.protocol import ProtocolError
from inkface.protocol._fap_file import FapSequence, format_fap, parse_fap, read_fap, write_fap

DATA = Path(__file__).resolve().parents[1] / "data" / "fap"

SHARED_FILES = {  # name -> (frames, fps, FAPs masked in the first frame)
    "greta_au_interpolation_1270.fap": (1, 25, 4),
    "xface_anger.fap": (108, 25, 48),
    "xface_fear.fap": (107, 25, 50),
    "xface_joy.fap": (108, 25, 42),
    "xface_test.fap": (43, 25, 48),
}

INVALID = {
    "invalid_value_count.fap": "line 5: frame 1 has 3 values, the mask on line 4 calls for 4",
    "invalid_non_numeric.fap": "line 3: value 2 (FAP 19) is 'fifty', not a number",
    "invalid_count_more.fap": "line 4: frame 2 is beyond the 1 frame(s) that the header on line 1",
    "invalid_count_fewer.fap": "line 5: the file ends after 2 frame(s), the header on line 1 "
    "declares 3",
    "invalid_missing_values.fap": "line 4: the file ends after this mask line, its value line "
    "is missing",
    "invalid_short_mask.fap": "line 2: mask has 40 entries, expected 68",
    "invalid_frame_gap.fap": "line 5: frame number 2, expected 1 (frame numbers count up by 1)",
    "invalid_no_header.fap": "line 1: expected the header '<version> <name> <fps> <frame count>'",
    "invalid_header_fps.fap": "line 1: header fps is 'zero', expected a number in 1..1000",
    "invalid_mask_entry.fap": "line 2: mask entry 3 is 'x', expected 0 or 1",
    "invalid_high_level_count.fap": "line 3: frame 0 has 4 values, the mask on line 2 calls for 5",
}


@pytest.mark.parametrize("name", sorted(SHARED_FILES))
def test_every_shared_file_parses(shared_data: Path, name: str) -> None:
    path = shared_data / "fap" / name
    sequence = read_fap(path)
    frames, fps, masked = SHARED_FILES[name]
    assert len(sequence) == frames and sequence.fps == fps
    assert sequence.mask[0].sum() == masked
    assert sequence.version == "2.1" and sequence.first_frame == 0
    assert not sequence.mask[:, :2].any()  # no viseme/expression in the samples
    again = parse_fap(format_fap(sequence))  # .fap -> .fap keeps every FAP
    assert np.array_equal(again.mask, sequence.mask) and np.array_equal(
        again.values, sequence.values
    )
    assert again.name == sequence.name


def test_shared_quirks(shared_data: Path) -> None:
    greta = read_fap(shared_data / "fap" / "greta_au_interpolation_1270.fap")
    assert greta.name == "AU Interpolation_1270.fap"  # a name with a space; a 69-entry mask
    assert [int(v) for v in greta.values[0, 18:22]] == [626, 626, 133, 133]
    joy = read_fap(shared_data / "fap" / "xface_joy.fap")  # CRLF, a Windows path as name
    assert joy.name == r"C:\Users\balci\Work\FACE\exml2fap\files\TempFile"


def test_valid_vectors() -> None:
    crlf = read_fap(DATA / "valid_crlf_tabs.fap")
    assert crlf.name == r"C:\Temp\crlf tabs.fap" and crlf.fps == 10 and len(crlf) == 2
    assert [int(crlf.values[0, n - 1]) for n in (3, 19, 20, 52)] == [100, 50, 50, -200]
    one = read_fap(DATA / "valid_69_mask_one_based.fap")
    assert one.first_frame == 1 and one.name == "AU Interpolation 1.fap"
    assert one.values[0, 18] == 626
    comments = read_fap(DATA / "valid_comments_blank.fap")
    assert comments.version == "2.0" and comments.fps == 5 and len(comments) == 1
    high = read_fap(DATA / "valid_high_level.fap")
    assert high.viseme[0].tolist() == [1, 2, 40, 0]
    assert high.expression[0].tolist() == [1, 63, 0, 0, 0, 0]
    assert high.values[0, 2] == 120
    assert format_fap(parse_fap(format_fap(high))) == format_fap(high)


@pytest.mark.parametrize("name", sorted(INVALID))
def test_invalid_vectors(name: str) -> None:
    with pytest.raises(ProtocolError) as caught:
        read_fap(DATA / name)
    assert str(caught.value) == f"{DATA / name}: {INVALID[name]}" or INVALID[name] in str(
        caught.value
    )
    assert str(caught.value).startswith(str(DATA / name))


def test_every_invalid_vector_has_a_valid_neighbour() -> None:
    names = {p.name for p in DATA.glob("*.fap")}
    assert set(INVALID) == {n for n in names if n.startswith("invalid_")}
    assert len([n for n in names if n.startswith("valid_")]) >= 5


def test_odd_values_are_tolerated_or_refused() -> None:
    mask = " ".join(["0", "0", "1"] + ["0"] * 65)
    assert parse_fap(f"2.1 n 25 1\n{mask}\n0 12.6\n").values[0, 2] == 13  # decimals round
    assert parse_fap(f"\ufeff2.1 n 25 1\r{mask}\r0 -3\r").values[0, 2] == -3  # BOM, old Mac CR
    assert parse_fap(b"2.1 C:\\caf\xe9 25 1\n" + mask.encode() + b"\n0 1\n").name == "C:\\caf\xe9"
    with pytest.raises(ProtocolError, match="line 3: value 1 \\(FAP 3\\) is 'nan', not a number"):
        parse_fap(f"2.1 n 25 1\n{mask}\n0 nan\n")
    with pytest.raises(ProtocolError, match="beyond"):
        parse_fap(f"2.1 n 25 1\n{mask}\n0 99999999999\n")
    with pytest.raises(ProtocolError, match="line 1: the file is empty"):
        parse_fap("# only a comment\n\n")
    with pytest.raises(ProtocolError, match="line 1: header frame count is '-1'"):
        parse_fap("2.1 n 25 -1\n")
    assert len(parse_fap("2.1 25 0\n")) == 0  # no name, no frames
    for huge in ("1e400", "9" * 5000):
        with pytest.raises(ProtocolError, match="beyond"):
            parse_fap(f"2.1 n 25 1\n{mask}\n0 {huge}\n")
    with pytest.raises(ProtocolError, match="header frame count is '9999"):
        parse_fap("2.1 n 25 " + "9" * 5000 + "\n")
    with pytest.raises(ProtocolError, match="header fps is '1e400'"):
        parse_fap("2.1 n 1e400 1\n")
    with pytest.raises(ProtocolError, match="header has 2 fields"):
        parse_fap("2.1 25\n")


def test_a_huge_header_line_is_quick() -> None:
    text = "2.1 " + "a " * 200_000 + "b\n"  # no quadratic backtracking
    with pytest.raises(ProtocolError, match="header fps is 'a'"):
        parse_fap(text)


sequences = st.integers(0, 6).flatmap(
    lambda n: st.tuples(
        st.lists(st.lists(st.booleans(), min_size=68, max_size=68), min_size=n, max_size=n),
        st.lists(
            st.lists(st.integers(-5000, 5000), min_size=68, max_size=68), min_size=n, max_size=n
        ),
        st.lists(st.lists(st.integers(0, 63), min_size=10, max_size=10), min_size=n, max_size=n),
        st.sampled_from(["x", "name with spaces", r"C:\a\b.fap"]),
        st.sampled_from([25.0, 10.0, 29.97]),
        st.integers(0, 1),
    )
)


@settings(max_examples=50, deadline=None)
@given(sequences)
def test_format_parse_round_trip(parts: tuple) -> None:  # type: ignore[type-arg]
    masks, values, extras, name, fps, first = parts
    n = len(masks)
    sequence = FapSequence(
        fps=fps,
        mask=np.array(masks, bool).reshape(n, 68),
        values=np.array(values, np.int64).reshape(n, 68),
        name=name,
        first_frame=first,
        viseme=np.array([e[:4] for e in extras], np.int64).reshape(n, 4),
        expression=np.array([e[4:] for e in extras], np.int64).reshape(n, 6),
    )
    text = format_fap(sequence)
    again = parse_fap(text)
    assert np.array_equal(again.mask, sequence.mask)
    assert np.array_equal(again.values, sequence.values)
    assert again.fps == pytest.approx(fps) and again.name == name
    assert again.first_frame == (first if n else 0)
    assert format_fap(again) == text
    for line in text.splitlines()[1::2]:
        assert len(line.split()) == 68  # our masks always have exactly 68 entries


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_mutated_files_parse_or_raise_protocol_error(data: st.DataObject) -> None:
    source = (
        DATA / data.draw(st.sampled_from(sorted(p.name for p in DATA.glob("*.fap"))))
    ).read_bytes()
    position = data.draw(st.integers(0, max(len(source) - 1, 0)))
    junk = data.draw(st.binary(max_size=4))
    cut = data.draw(st.booleans())
    mutated = source[:position] + junk + (b"" if cut else source[position + 1 :])
    with contextlib.suppress(ProtocolError):
        parse_fap(mutated)


def test_write_is_atomic(tmp_path: Path) -> None:
    target = tmp_path / "out.fap"
    target.write_text("old content\n")
    sequence = read_fap(DATA / "valid_minimal.fap")
    write_fap(target, sequence)
    assert read_fap(target).values.tolist() == sequence.values.tolist()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.fap"]  # no temporary left
    with pytest.raises(OSError):
        write_fap(tmp_path / "missing" / "out.fap", sequence)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.fap"]


def test_sequence_validation() -> None:
    with pytest.raises(ProtocolError, match="mask has shape"):
        FapSequence(fps=25, mask=np.zeros((2, 67), bool), values=np.zeros((2, 68)))
    with pytest.raises(ProtocolError, match="fps is 0"):
        FapSequence(fps=0, mask=np.zeros((0, 68), bool), values=np.zeros((0, 68)))
    with pytest.raises(ProtocolError, match="one line"):
        FapSequence(fps=25, mask=np.zeros((0, 68), bool), values=np.zeros((0, 68)), name="a\nb")
