"""``inkface artset validate`` and ``inkface artset list``, end to end through the CLI."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from inkface import cli
from inkface.commands import artset as cmd_artset
from inkface.receiver import artset as artset_module
from inkface.receiver.synthetic import make_tiny_artset


def test_validate_a_good_set_exits_zero(
    tiny_artset_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["artset", "validate", str(tiny_artset_path)]) == 0
    out = capsys.readouterr().out
    assert out.strip() == f"{tiny_artset_path}: ok (0 error(s), 0 warning(s))"


def test_validate_a_broken_set_prints_every_problem(
    tiny_artset_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = Path(shutil.copytree(tiny_artset_path, tmp_path / "broken"))
    (broken / "eyes_wide.png").unlink()
    manifest = broken / "artset.toml"
    manifest.write_text(
        manifest.read_text().replace("training = [0.5, 0.3, 0.4]", "training = [0.5]")
    )
    assert cli.main(["artset", "validate", str(broken), str(tiny_artset_path)]) == 1
    out = capsys.readouterr().out.splitlines()
    problems = [line for line in out if ": error: " in line]
    assert len(problems) == 2
    assert any(
        "artset.toml:" in p and "eyes 'wide': image 'eyes_wide.png' not found" in p
        for p in problems
    )
    assert any("mouths 'o': training must be 3 finite numbers" in p for p in problems)
    assert f"{broken}: invalid (2 error(s), 0 warning(s))" in out
    assert f"{tiny_artset_path}: ok (0 error(s), 0 warning(s))" in out


def test_warnings_pass_unless_strict(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    few = make_tiny_artset(tmp_path / "few", mouths=2)
    assert cli.main(["artset", "validate", str(few)]) == 0
    assert "warning: only 2 [[mouths]] drawing(s)" in capsys.readouterr().out
    assert cli.main(["artset", "validate", "--strict", "-q", str(few)]) == 1
    assert "invalid" not in capsys.readouterr().out


def test_validate_a_missing_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["artset", "validate", str(tmp_path / "nope")]) == 1
    assert "no art set" in capsys.readouterr().out


def test_list_prints_one_set_per_line_name_first(
    tiny_artset_path: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    root = tmp_path / "bundled"
    root.mkdir()
    monkeypatch.setattr(artset_module, "installed_root", lambda: root)
    assert cli.main(["artset", "list"]) == 0
    assert capsys.readouterr().out == ""  # none installed: nothing, exit 0
    shutil.copytree(tiny_artset_path, root / "tiny")
    shutil.copytree(tiny_artset_path, root / "another")
    assert cli.main(["artset", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split("\t")[0] for line in lines] == ["another", "tiny"]
    assert "generated test shapes" in lines[1]
    assert cli.main(["artset", "list", "--names"]) == 0
    assert capsys.readouterr().out.split() == ["another", "tiny"]


def test_list_names_are_what_load_takes(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["artset", "list", "--names"]) == 0
    names = capsys.readouterr().out.split()
    assert names == artset_module.installed_artsets()


def test_artset_help_lists_the_actions(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["artset", "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for name in cmd_artset.ACTIONS:
        assert name in out


def test_action_help_and_bad_action(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["artset", "validate", "--help"])
    assert exit_info.value.code == 0
    assert "--strict" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["artset", "no-such-action"])
    assert exit_info.value.code == 2


@pytest.mark.parametrize("action", sorted(cmd_artset.ACTIONS))
def test_every_action_has_configure_and_run(action: str) -> None:
    target = cmd_artset._load(cmd_artset.ACTIONS[action][0])
    assert callable(target.configure) and callable(target.run)


def test_validate_from_a_real_process(tiny_artset_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "inkface.cli", "artset", "validate", str(tiny_artset_path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert "ok (0 error(s), 0 warning(s))" in result.stdout
