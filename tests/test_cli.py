"""The front door: help, version, usage errors, -v, a closed pipe, missing extras."""

from __future__ import annotations

import argparse
import os
import shlex
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from inkface import cli
from inkface.protocol import NEUTRAL, Recording, write_recording

REPO = Path(__file__).resolve().parents[1]


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.startswith("inkface 0.")


def test_help_lists_every_registered_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert name in out
    if cli.BENCHES:
        assert "bench" in out


def test_console_script_runs() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "inkface.cli", "--version"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0
    assert "inkface" in result.stdout


INKFACE = [sys.executable, "-m", "inkface"]


@pytest.mark.parametrize("words", [["artset", "list"], ["play", "REC", "--stdout"], ["--help"]])
def test_a_reader_that_leaves_is_no_error(words: list[str], tmp_path: Path) -> None:
    # was: "inkface: error: Broken pipe" (exit 2) from `inkface artset list | head -1`
    rec = tmp_path / "r.ifp"
    write_recording(rec, Recording.from_parameters(30.0, np.tile(NEUTRAL, (3, 1))))
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the first line
    try:
        done = subprocess.run(
            [*INKFACE, *[str(rec) if w == "REC" else w for w in words]], stdout=write_end,
            stderr=subprocess.PIPE, timeout=60, check=False,
        )  # fmt: skip
    finally:
        os.close(write_end)
    assert done.stderr.decode() == ""
    # as git and coreutils, killed by SIGPIPE; --help's text: argparse drops a failed write
    assert done.returncode == (0 if words == ["--help"] else 128 + signal.SIGPIPE)


def test_a_reader_that_leaves_through_a_shell_pipe() -> None:
    command = f"{shlex.join([*INKFACE, 'artset', 'list'])} | head -c 1"
    done = subprocess.run(
        ["bash", "-c", f"{command}; echo; echo ${{PIPESTATUS[0]}} >&2"],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert done.stderr.strip() in ("0", str(128 + signal.SIGPIPE)), done.stderr  # quiet either way


class _Spy:
    """A command module that configures as the real one and records what run was given."""

    def __init__(self, module: cli.CommandModule, seen: list[argparse.Namespace]) -> None:
        self.module, self.seen = module, seen

    def configure(self, parser: argparse.ArgumentParser) -> None:
        self.module.configure(parser)

    def run(self, args: argparse.Namespace) -> int:
        self.seen.append(args)
        return 0


@pytest.mark.parametrize(
    ("argv", "verbosity"),
    [
        (["send", "sample", "--to", "127.0.0.1:9"], 0),
        (["send", "sample", "-v", "--to", "127.0.0.1:9"], 1),  # was: unrecognized arguments
        (["-v", "send", "sample", "--to", "127.0.0.1:9", "-vv"], 3),
        (["play", "r.ifp", "--stdout", "--verbose"], 1),
        (["fap", "import", "a.fap", "-o", "b.ifp", "-v"], 1),
        (["bridge", "osf", "--to", "127.0.0.1:9", "-vv"], 2),
    ],
)
def test_verbose_before_or_after_the_command(
    argv: list[str], verbosity: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[argparse.Namespace] = []
    levels: list[int] = []
    load = cli._load
    monkeypatch.setattr(cli, "_load", lambda name: _Spy(load(name), seen))
    monkeypatch.setattr(cli, "configure_logging", levels.append)  # leave pytest's logging be
    assert cli.main(argv) == 0
    assert seen[0].verbose == verbosity and levels == [verbosity]
    assert not hasattr(seen[0], cli.VERBOSE_AFTER)


def test_verbose_after_an_artset_action() -> None:
    done = subprocess.run(
        [*INKFACE, "artset", "list", "--names", "-v"], capture_output=True, text=True,
        timeout=60, check=False,
    )  # fmt: skip
    assert done.returncode == 0 and done.stderr == "" and "ink" in done.stdout.split()


@pytest.mark.parametrize(
    ("argv", "prog"),
    [
        (["send", "sample", "--to", "127.0.0.1:9", "--x"], "inkface send"),
        (["play", "r.ifp", "--stdout", "--x"], "inkface play"),
        (["fap", "export", "r.ifp", "-o", "r.fap", "--x"], "inkface fap export"),
        (["artset", "list", "--x"], "inkface artset list"),
        (["bench", "link", "--x"], "inkface bench link"),
        (["--x"], "inkface"),
    ],
)
def test_an_unknown_flag_is_one_line_naming_the_command(
    argv: list[str], prog: str, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: "inkface: error: inkface artset list: unrecognized ..." (the prefix twice), and
    # "inkface: error: unrecognized arguments: --x (see inkface --help)" for any command
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    assert capsys.readouterr().err == (
        f"{prog}: error: unrecognized arguments: --x (see {prog} --help)\n"
    )


@pytest.mark.parametrize(
    "argv",
    [
        ["send", "sample", "--to", "127.0.0.1:9", "--frames", "0"],
        ["receive", "r.ifp", "--artset", "ink", "--sink", "null", "--frames", "0"],
        ["render", "r.ifp", "--artset", "ink", "-o", "null", "--frames", "-1"],
        ["bridge", "osf", "--to", "127.0.0.1:9", "--frames", "0"],
    ],
)
def test_frames_is_at_least_one_everywhere(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    value = argv[-1]
    assert capsys.readouterr().err == (
        f"inkface {argv[0]}: error: argument --frames: {value} is not at least 1 "
        f"(see inkface {argv[0]} --help)\n"
    )


def test_every_command_and_bench_names_its_extras() -> None:
    assert set(cli.COMMAND_EXTRAS) == set(cli.COMMANDS)
    assert set(cli.BENCH_EXTRAS) == set(cli.BENCHES)
    extras = set(cli.EXTRAS)
    for needs in (*cli.COMMAND_EXTRAS.values(), *cli.BENCH_EXTRAS.values()):
        assert set(needs) <= extras
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    declared = pyproject["project"]["optional-dependencies"]
    assert extras <= set(declared) and "all" in declared


@pytest.mark.parametrize(
    ("module", "command", "line"),
    [
        ("cv2", ("send",), "inkface send: needs the sender extra (missing module cv2): "
         "pip install 'inkface[sender]'"),
        ("av.error", ("render",), "inkface render: needs the receiver extra (missing module "
         "av): pip install 'inkface[receiver]'"),
        ("pyglet", ("render",), "inkface render: needs the window extra (missing module "
         "pyglet): pip install 'inkface[window]'"),
        ("scipy", ("demo",), "inkface demo: needs the sender and receiver extras (missing "
         "module scipy): pip install 'inkface[sender,receiver]'"),
        ("cv2", ("bench", "tracker"), "inkface bench tracker: needs the sender extra (missing "
         "module cv2): pip install 'inkface[sender]'"),
        ("glcontext", ("play",), "inkface play: needs the receiver extra (missing module "
         "glcontext): pip install 'inkface[receiver]'"),
        ("numpy", ("play",), None),  # a core dependency: no extra to name, let it show
        ("inkface.nothing", ("send",), None),
    ],
)  # fmt: skip
def test_missing_extra_names_the_pip_command(
    module: str, command: tuple[str, ...], line: str | None
) -> None:
    error = ModuleNotFoundError(f"No module named {module!r}", name=module)
    assert cli.missing_extra(error, command) == line


@pytest.fixture(scope="module")
def without_extras(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """An environment where every extra's modules fail to import, as if not installed."""
    blocked = tmp_path_factory.mktemp("no-extras")
    modules = {module for modules in cli.EXTRAS.values() for module in modules}
    for module in modules:
        (blocked / f"{module}.py").write_text(
            f"raise ModuleNotFoundError(\"No module named '{module}'\", name={module!r})\n"
        )
    return {**os.environ, "PYTHONPATH": str(blocked)}


def _inkface(env: dict[str, str], *words: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*INKFACE, *words], capture_output=True, text=True, env=env, timeout=120, check=False
    )


@pytest.mark.parametrize(
    ("words", "line"),
    [
        # at run time (send imports OpenCV only when it opens the source)
        (["send", "sample", "--to", "127.0.0.1:9", "--frames", "3"], "inkface send: needs the "
         "sender extra (missing module cv2): pip install 'inkface[sender]'"),
        # at import, for --help too (track imports the capture module at its top)
        (["track", "--help"], "inkface track: needs the sender extra (missing module cv2): "
         "pip install 'inkface[sender]'"),
        (["render", "REC", "--artset", "ink", "-o", "null"], "inkface render: needs the "
         "receiver extra (missing module av): pip install 'inkface[receiver]'"),
        (["demo", "--out", "OUT/d.mp4"], "inkface demo: needs the sender and receiver extras "
         "(missing module cv2): pip install 'inkface[sender,receiver]'"),
        (["bench", "tracker", "--help"], "inkface bench tracker: needs the sender extra "
         "(missing module cv2): pip install 'inkface[sender]'"),
    ],
)  # fmt: skip
def test_a_missing_extra_is_one_line(
    words: list[str], line: str, without_extras: dict[str, str], tmp_path: Path
) -> None:
    rec = tmp_path / "r.ifp"
    write_recording(rec, Recording.from_parameters(30.0, np.tile(NEUTRAL, (3, 1))))
    words = [str(rec) if w == "REC" else w.replace("OUT", str(tmp_path)) for w in words]
    done = _inkface(without_extras, *words)
    assert (done.returncode, done.stderr, done.stdout) == (2, line + "\n", "")


def test_the_core_commands_need_no_extra(without_extras: dict[str, str], tmp_path: Path) -> None:
    rec = tmp_path / "r.ifp"
    write_recording(rec, Recording.from_parameters(30.0, np.tile(NEUTRAL, (5, 1))))
    for command in ("play", "fap", "bridge", "artset"):
        assert _inkface(without_extras, command, "--help").returncode == 0, command
    streamed = subprocess.run(
        [*INKFACE, "play", str(rec), "--stdout", "--speed", "0"], capture_output=True,
        env=without_extras, timeout=120, check=False,
    )  # fmt: skip
    assert streamed.returncode == 0 and streamed.stdout[:4] == rec.read_bytes()[:4]
    played = _inkface(without_extras, "play", str(rec), "--to", "127.0.0.1:9", "--speed", "0")
    assert played.returncode == 0, played.stderr
    fap = tmp_path / "r.fap"
    exported = _inkface(without_extras, "fap", "export", str(rec), "-o", str(fap))
    assert exported.returncode == 0 and fap.is_file(), exported.stderr
    back = tmp_path / "back.ifp"
    imported = _inkface(without_extras, "fap", "import", str(fap), "-o", str(back))
    assert imported.returncode == 0 and back.is_file(), imported.stderr
    bridged = _inkface(
        without_extras, "bridge", "osf", "--listen", "127.0.0.1:0", "--to", "127.0.0.1:9",
        "--duration", "0.3",
    )  # fmt: skip
    assert bridged.returncode == 0 and "0 frames in" in bridged.stderr, bridged.stderr
    listed = _inkface(without_extras, "artset", "list", "--names")
    assert listed.returncode == 0 and "ink" in listed.stdout.split(), listed.stderr
