"""``inkface fap import|export``: MPEG-4 ``.fap`` files <-> ``.ifp`` recordings.

A thin shell over protocol's FAP conversion: it reads and writes files and applies a
tracker profile when one is given; it knows no FAP or file-format details itself. An
output that is one of the inputs is refused before anything is read.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np
import numpy.typing as npt

from inkface.protocol import (
    NEUTRAL_ON_GRID,
    PARAMETERS,
    FaceCalibration,
    check_not_input,
    fap_from_recording,
    read_fap,
    read_recording,
    recording_from_fap,
    write_fap,
    write_recording,
)
from inkface.sender.profile import Profile, load_profile

logger = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]


def configure(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="fap_action", metavar="ACTION", required=True)
    imp = actions.add_parser(
        "import",
        help="convert an MPEG-4 .fap file into an .ifp recording",
        description="Convert an MPEG-4 .fap file (Xface, Greta, VREng) into an .ifp recording; "
        "FAPs the ten parameters do not use are kept in its metadata for a later export.",
    )
    imp.add_argument("fap", type=Path, metavar="FILE.fap", help="the .fap file to read")
    imp.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="REC.ifp",
        help="the recording to write (replaced if it exists)",
    )
    _profile_option(
        imp,
        "FAP units from this profile's neutral face; the parameters are then "
        "normalised by the profile as `inkface track --profile` does",
    )
    imp.add_argument(
        "--ranges", action="store_true", help="print each parameter's range over the file"
    )
    exp = actions.add_parser(
        "export",
        help="convert an .ifp recording into an MPEG-4 .fap file",
        description="Convert an .ifp recording into an MPEG-4 .fap file (version 2.1, 68-entry "
        "masks, LF line ends); a frame without a face gets an empty mask.",
    )
    exp.add_argument("recording", type=Path, metavar="REC.ifp", help="the recording to read")
    exp.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="FILE.fap",
        help="the .fap file to write (replaced if it exists)",
    )
    _profile_option(
        exp,
        "FAP units from this profile's neutral face; the recording is taken "
        "to be normalised by it (as `inkface track --profile` writes)",
    )
    exp.add_argument(
        "--name",
        metavar="NAME",
        help="the name in the .fap header (default: kept from an "
        "import, else the output file's name)",
    )


def _profile_option(parser: argparse.ArgumentParser, help_text: str) -> None:
    parser.add_argument("--profile", type=Path, metavar="FILE", help=help_text)


def run(args: argparse.Namespace) -> int:
    if args.fap_action == "import":
        return _import(args)
    return _export(args)


class _ProfileMap:
    """A tracker profile's normalisation, anchored on the code grid, and its exact inverse.

    ``Profile.normalise`` is an offset for indices 0..2 and piecewise linear with one gain
    on each side of the neutral value for 3..9; probing it at neutral +-1 gives the gains.
    Here the neutral face maps to NEUTRAL_ON_GRID (not NEUTRAL, half a code step away) so
    that the neutral codes export as FAPs of 0 and an import of an export is exact.
    """

    def __init__(self, profile: Profile) -> None:
        self.neutral = np.asarray(profile.neutral, dtype=np.float64)
        centre = np.asarray(profile.normalise(self.neutral), dtype=np.float64)
        self.up = np.asarray(profile.normalise(self.neutral + 1.0), dtype=np.float64) - centre
        self.down = centre - np.asarray(profile.normalise(self.neutral - 1.0), dtype=np.float64)

    def normalise(self, raw: FloatArray) -> FloatArray:
        delta = raw - self.neutral
        return np.asarray(NEUTRAL_ON_GRID + delta * np.where(delta >= 0, self.up, self.down))

    def denormalise(self, values: FloatArray) -> FloatArray:
        delta = values - NEUTRAL_ON_GRID
        return np.asarray(self.neutral + delta / np.where(delta >= 0, self.up, self.down))


def _profile(path: Path | None) -> tuple[FaceCalibration | None, _ProfileMap | None]:
    if path is None:
        return None, None
    profile = load_profile(path)
    return FaceCalibration.from_neutral(profile.neutral), _ProfileMap(profile)


def _import(args: argparse.Namespace) -> int:
    check_not_input(args.output, (args.fap, args.profile), "recording")
    calibration, mapping = _profile(args.profile)
    sequence = read_fap(args.fap)
    recording = recording_from_fap(
        sequence,
        calibration,
        source=str(args.fap),
        adjust=None if mapping is None else mapping.normalise,
    )
    write_recording(args.output, recording)
    print(f"{args.output}: {len(recording)} frames at {recording.fps:g} fps from {args.fap}")
    if args.ranges:
        _print_ranges(recording.parameters())
    return 0


def _print_ranges(params: FloatArray) -> None:
    for index, spec in enumerate(PARAMETERS):
        column = params[:, index] if len(params) else np.zeros(1)
        print(f"  {spec.name:<13} {column.min():8.3f} .. {column.max():8.3f} {spec.unit}")


def _export(args: argparse.Namespace) -> int:
    check_not_input(args.output, (args.recording, args.profile), "FAP file")
    calibration, mapping = _profile(args.profile)
    recording = read_recording(args.recording)
    if recording.truncated:
        logger.warning(
            "%s is truncated; exporting its %d whole frames", args.recording, len(recording)
        )
    name = args.name
    if name is None and "fap" not in recording.metadata:
        name = args.output.name.replace(" ", "_")
    sequence = fap_from_recording(
        recording,
        calibration,
        name=name,
        adjust=None if mapping is None else mapping.denormalise,
    )
    write_fap(args.output, sequence)
    print(
        f"{args.output}: {len(sequence)} frames at {sequence.fps:g} fps from {args.recording}",
        file=sys.stdout,
    )
    return 0
