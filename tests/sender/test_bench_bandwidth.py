"""`inkface bench bandwidth`: the paper's budget holds with our header on a real stream."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from inkface import cli
from inkface.bench import bandwidth as bench_bandwidth
from inkface.protocol import PARAMETERS, Recording, quantisation_step, write_recording


def run_json(capsys: pytest.CaptureFixture[str], *extra: str) -> dict[str, object]:
    assert cli.main(["bench", "bandwidth", "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)  # type: ignore[no-any-return]


@pytest.mark.parametrize(
    ("flags", "named"), [([], "inkface's tracker"), (["--reference"], "reference_osf")]
)
def test_a_real_stream_meets_the_budget(
    flags: list[str],
    named: str,
    shared_data: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setenv("INKFACE_SHARED_DATA", str(shared_data))
    result = run_json(capsys, *flags)
    assert named in str(result["source"]) and "liveportrait_d3" in str(result["source"])
    rates = result["rates"]
    assert isinstance(rates, dict) and list(rates) == ["30", "15", "10"]
    for key, entry in rates.items():
        assert entry["fps"] == float(key)
        assert entry["frames"] == {"30": 820, "15": 410, "10": 273}[key]
        assert entry["lossless"] is True
        assert entry["wire_bits_per_s"] > entry["payload_bits_per_s"] > 0
        errors = entry["max_quant_error"]
        assert list(errors) == [p.name for p in PARAMETERS]
        # the figures are printed to 6 significant digits
        assert np.all(np.array(list(errors.values())) <= quantisation_step() / 2 * (1 + 1e-5))
    assert rates["30"]["payload_bits_per_s"] <= 2400
    assert rates["10"]["payload_bits_per_s"] <= 800
    assert rates["30"]["within_target"] and rates["10"]["within_target"]


def test_a_recording_as_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(1)
    codes = np.clip(128 + np.cumsum(rng.integers(-2, 3, size=(90, 10)), axis=0), 0, 255)
    tracked = np.ones(90, bool)
    tracked[40:45] = False
    path = tmp_path / "walk.ifp"
    write_recording(path, Recording(30.0, codes.astype(np.uint8), tracked, {"source": "test"}))
    result = run_json(capsys, "--input", str(path))
    assert str(path) in str(result["source"])
    rates = result["rates"]
    assert isinstance(rates, dict) and set(rates) == {"30", "15", "10"}
    assert rates["30"]["frames"] == 90 and rates["10"]["frames"] == 30
    assert all(entry["lossless"] for entry in rates.values())


def test_real_rate_of_a_25_fps_recording_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "r.ifp"
    write_recording(path, Recording(25.0, np.full((50, 10), 100, np.uint8), np.ones(50, bool)))
    rates = bench_bandwidth.measure([bench_bandwidth.recording_stream(str(path))])["rates"]
    assert isinstance(rates, dict) and list(rates) == ["25", "12.5", "8.33"]


def test_human_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "r.ifp"
    write_recording(path, Recording(30.0, np.full((30, 10), 100, np.uint8), np.ones(30, bool)))
    assert cli.main(["bench", "bandwidth", "--input", str(path)]) == 0
    out = capsys.readouterr().out
    assert "30 fps: payload" in out and "(target 2400)" in out


def test_missing_input_is_a_clean_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.ifp").write_bytes(b"hello")
    assert cli.main(["bench", "bandwidth", "--input", str(tmp_path / "bad.ifp")]) == 2
    assert "not an .ifp recording" in capsys.readouterr().err


@pytest.mark.parametrize("flags", [[], ["--reference"]])
def test_without_shared_data_the_bench_says_how_to_give_it(
    flags: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("INKFACE_SHARED_DATA", raising=False)
    assert cli.main(["bench", "bandwidth", *flags]) == 2
    assert capsys.readouterr().err == (
        "inkface: error: inkface bench bandwidth: no shared data: "
        "pass --data-dir DIR or set INKFACE_SHARED_DATA\n"
    )


def test_data_dir_option(
    shared_data: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("INKFACE_SHARED_DATA", raising=False)
    result = run_json(capsys, "--reference", "--data-dir", str(shared_data))
    assert "reference_osf" in str(result["source"])
    assert cli.main(["bench", "bandwidth", "--data-dir", str(shared_data / "nope")]) == 2
    assert "--data-dir" in capsys.readouterr().err
