"""VMC protocol (OSC over UDP) blendshapes: our ten parameters in and out.

The VMC protocol (protocol.vmc.info) carries an avatar's face as blendshape weights in
[0, 1]: any number of ``/VMC/Ext/Blend/Val <name:s> <value:f>`` messages, then one
``/VMC/Ext/Blend/Apply`` that makes the set current. Names are the VRM preset
expressions (``A I U E O Blink Blink_L Blink_R Joy Angry Sorrow Fun`` in VRM 0.x;
``aa ih ou ee oh blink blinkLeft blinkRight happy angry sad relaxed surprised`` in VRM 1.0)
and, for "perfect sync" avatars, Apple ARKit's 52 face blendshapes (``eyeBlinkLeft``,
``jawOpen``, ``mouthSmileLeft``, ...). Head pose, when sent, is the ``Head`` bone's local
rotation in ``/VMC/Ext/Bone/Pos <name:s> <px py pz qx qy qz qw:f>`` (Unity axes:
left-handed, y up, the avatar faces +z).

Both directions go through the same art-set-independent physical units as our stream
(``protocol/_params.py``): a blendshape is 0 at the protocol's neutral value and 1 at a
documented full-scale value (:data:`FULL_SCALE`); see ``docs/bridges.md`` for the table and
what is lost. The mapping is exactly invertible for parameters inside the ranges the
blendshapes can express: ``VmcReceiver`` fed ``vmc_bundles(p)`` gives ``p`` back (to
float32 precision) for eyelids, brows and the mouth; head position (``pupil_x``,
``pupil_y``) has no VMC blendshape and comes back neutral; head roll (``angle``) survives
only with ``head=True``.

OSC is built and parsed with python-osc (``OscMessageBuilder``, ``OscBundleBuilder``,
``OscMessage``, ``OscBundle``). Before a bundle is handed to ``OscBundle`` its element sizes
are checked with python-osc's own ``osc_types`` readers: python-osc 1.10 loops forever on a
bundle element of negative size, and logs a warning for every unknown element. This file
knows OSC bytes and the VMC addresses; the blendshape <-> parameter mapping is
``_vmc_map.py``. Pure: no sockets, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
from pythonosc import osc_bundle_builder, osc_message, osc_message_builder
from pythonosc.parsing import osc_types

from ._errors import ProtocolError
from ._vmc_map import (
    ARKIT_BLENDSHAPES,
    FULL_SCALE,
    VRM_PRESETS,
    blendshapes_from_parameters,
    canonical_blendshape,
    parameters_from_blendshapes,
)

__all__ = [
    "ARKIT_BLENDSHAPES",
    "FULL_SCALE",
    "VMC_ADDRESS_APPLY",
    "VMC_ADDRESS_BLEND",
    "VMC_ADDRESS_BONE",
    "VMC_MAX_BUNDLE_BYTES",
    "VMC_PORT",
    "VRM_PRESETS",
    "VmcMessage",
    "VmcReceiver",
    "blendshapes_from_parameters",
    "canonical_blendshape",
    "parameters_from_blendshapes",
    "parse_vmc",
    "vmc_bundles",
]

FloatArray = npt.NDArray[np.float64]

VMC_PORT: Final = 39539
"""The VMC "Marionette" port most receivers listen on (VSeeFace, Warudo, VNyan, EVMC4U)."""

VMC_MAX_BUNDLE_BYTES: Final = 1200
"""Upper bound on each datagram :func:`vmc_bundles` makes (no IP fragmentation on any path)."""

VMC_ADDRESS_BLEND: Final = "/VMC/Ext/Blend/Val"
VMC_ADDRESS_APPLY: Final = "/VMC/Ext/Blend/Apply"
VMC_ADDRESS_BONE: Final = "/VMC/Ext/Bone/Pos"

# --- OSC out ---------------------------------------------------------------------------


def _message(address: str, *args: str | float) -> osc_message.OscMessage:
    builder = osc_message_builder.OscMessageBuilder(address=address)
    for arg in args:
        if isinstance(arg, str):
            builder.add_arg(arg, osc_message_builder.OscMessageBuilder.ARG_TYPE_STRING)
        else:
            builder.add_arg(float(arg), osc_message_builder.OscMessageBuilder.ARG_TYPE_FLOAT)
    return builder.build()


def _pack(messages: Sequence[osc_message.OscMessage], max_bytes: int) -> list[bytes]:
    """Greedy: as many whole messages per bundle as fit in max_bytes, order kept."""
    header = 16  # "#bundle\0" + time tag
    bundles: list[bytes] = []
    current: list[osc_message.OscMessage] = []
    size = header
    for message in messages:
        element = 4 + message.size
        if header + element > max_bytes:
            raise ProtocolError(
                f"OSC message {message.address} is {message.size} bytes, "
                f"too long for a {max_bytes}-byte bundle"
            )
        if size + element > max_bytes:
            bundles.append(_bundle(current))
            current, size = [], header
        current.append(message)
        size += element
    if current:
        bundles.append(_bundle(current))
    return bundles


def _bundle(messages: Sequence[osc_message.OscMessage]) -> bytes:
    builder = osc_bundle_builder.OscBundleBuilder(osc_bundle_builder.IMMEDIATELY)
    for message in messages:
        builder.add_content(message)
    return builder.build().dgram


def vmc_bundles(
    params: npt.ArrayLike,
    *,
    shapes: Iterable[str] = ("vrm", "arkit"),
    emotions: bool = False,
    head: bool = False,
    max_bytes: int = VMC_MAX_BUNDLE_BYTES,
) -> list[bytes]:
    """One frame as VMC datagrams: OSC bundles of at most ``max_bytes`` each.

    The bundles hold one ``/VMC/Ext/Blend/Val`` per blendshape of
    :func:`blendshapes_from_parameters` (``shapes``, ``emotions`` as there), the last one
    ends with ``/VMC/Ext/Blend/Apply``. ``head=True`` first adds the ``Head`` bone's rotation
    (head roll from ``angle``, position 0): off by default because receivers that also apply
    bone positions would pull the head onto the neck. Send them in order.
    """
    weights = blendshapes_from_parameters(params, shapes=shapes, emotions=emotions)
    messages = []
    if head:
        half = -float(np.asarray(params, dtype=np.float64)[2]) / 2.0
        messages.append(
            _message(
                VMC_ADDRESS_BONE, "Head", 0.0, 0.0, 0.0, 0.0, 0.0, math.sin(half), math.cos(half)
            )
        )
    messages.extend(_message(VMC_ADDRESS_BLEND, name, value) for name, value in weights.items())
    messages.append(_message(VMC_ADDRESS_APPLY))
    return _pack(messages, max_bytes)


# --- OSC in ----------------------------------------------------------------------------

_BUNDLE_PREFIX: Final = b"#bundle\x00"
_MAX_DEPTH: Final = 4
_SCALAR_TAGS: Final = frozenset("ifdhsTFN")
_HANDLED: Final = frozenset({VMC_ADDRESS_BLEND, VMC_ADDRESS_APPLY, VMC_ADDRESS_BONE})
_OSC_ERRORS: Final = (
    osc_types.ParseError,
    osc_message.ParseError,
    ValueError,  # includes UnicodeDecodeError from a non-UTF-8 string
    IndexError,
    OverflowError,
    TypeError,
)


@dataclass(frozen=True, slots=True)
class VmcMessage:
    """One OSC message of a VMC datagram: its address and its arguments."""

    address: str
    args: tuple[str | float | int | bool | None, ...]


def _address(element: bytes) -> str | None:
    """The address of a message element, or None when it is unreadable."""
    try:
        return osc_types.get_string(element, 0)[0]
    except _OSC_ERRORS:
        return None


def _rebuild(address: str, tags: str, args: Sequence[object]) -> bytes:
    """The canonical encoding of a parsed message, by python-osc's builder."""
    builder = osc_message_builder.OscMessageBuilder(address=address)
    for tag, arg in zip(tags, args, strict=True):
        builder.add_arg(arg, tag)  # type: ignore[arg-type]
    return builder.build().dgram


def _parse_message(element: bytes, where: str) -> VmcMessage:
    """One OSC message, strictly: python-osc parses it, and it must be its canonical encoding.

    python-osc is lenient (it zero-pads a truncated float, skips padding bytes unread and
    warns about unknown type tags); the re-encoding check and the tag check make the result
    exact: what we accept is exactly what a conforming sender can produce.
    """
    if len(element) % 4:
        raise ProtocolError(
            f"{where}: OSC message is {len(element)} bytes, must be a multiple of 4"
        )
    try:
        address, index = osc_types.get_string(element, 0)
        tags = osc_types.get_string(element, index)[0] if index < len(element) else ","
    except _OSC_ERRORS as error:
        raise ProtocolError(f"{where}: unreadable OSC address or type tags ({error})") from None
    if not address.startswith("/"):
        raise ProtocolError(f"{where}: OSC address {address!r} must start with '/'")
    if not tags.startswith(","):
        raise ProtocolError(f"{where}: OSC type tags {tags!r} must start with ','")
    odd = sorted(set(tags[1:]) - _SCALAR_TAGS)
    if odd:
        raise ProtocolError(
            f"{where}: {address} has OSC type tag(s) {''.join(odd)!r}; "
            "VMC uses only i f d h s T F N"
        )
    try:
        parsed = osc_message.OscMessage(element)
        canonical = _rebuild(address, tags[1:], parsed.params)
    except (*_OSC_ERRORS, osc_message_builder.BuildError) as error:
        raise ProtocolError(f"{where}: malformed OSC message {address}: {error}") from None
    if canonical != element and not (index == len(element) and canonical[:index] == element):
        raise ProtocolError(
            f"{where}: OSC message {address} is not canonically encoded "
            f"({len(element)} bytes, its arguments take {len(canonical)})"
        )
    return VmcMessage(address, tuple(parsed.params))


def _elements(data: bytes, depth: int, where: str, out: list[tuple[bytes, str]]) -> None:
    """The message elements of a bundle, nested bundles flattened, with where each one is.

    Element sizes must be positive multiples of 4 inside the bundle, nesting at most 4 deep.
    (python-osc's own OscBundle loops forever on a negative element size, and one bad
    message would lose the whole bundle, so the framing is walked here with its readers.)
    """
    if depth > _MAX_DEPTH:
        raise ProtocolError(f"{where}: OSC bundles nested deeper than {_MAX_DEPTH}")
    try:
        osc_types.get_date(data, len(_BUNDLE_PREFIX))
    except _OSC_ERRORS:
        raise ProtocolError(
            f"{where}: OSC bundle is {len(data)} bytes, the shortest is 16"
        ) from None
    index = 16
    count = 0
    while index < len(data):
        try:
            size, index = osc_types.get_int(data, index)
        except _OSC_ERRORS:
            raise ProtocolError(f"{where}: element {count} has a truncated size field") from None
        if size <= 0 or size % 4 or index + size > len(data):
            raise ProtocolError(
                f"{where}: element {count} size is {size}, "
                f"must be a positive multiple of 4 within the {len(data) - index} bytes left"
            )
        element = data[index : index + size]
        inner = f"{where} element {count}"
        if element.startswith(_BUNDLE_PREFIX):
            _elements(element, depth + 1, inner, out)
        elif element.startswith(b"/"):
            out.append((element, inner))
        else:
            raise ProtocolError(
                f"{inner}: starts with {element[:1]!r}, neither an OSC message '/' nor a bundle"
            )
        index += size
        count += 1


def _split(datagram: bytes | bytearray | memoryview) -> list[tuple[bytes, str]]:
    """A datagram's message elements (ProtocolError when its framing is broken)."""
    data = bytes(datagram)
    out: list[tuple[bytes, str]] = []
    if data.startswith(_BUNDLE_PREFIX):
        _elements(data, 1, "OSC bundle", out)
    elif data.startswith(b"/"):
        out.append((data, "OSC message"))
    else:
        raise ProtocolError(
            f"datagram of {len(data)} bytes starts with {data[:8]!r}, "
            "neither an OSC message '/' nor '#bundle'"
        )
    return out


def parse_vmc(datagram: bytes | bytearray | memoryview) -> list[VmcMessage]:
    """Every OSC message of one datagram (a message or a bundle, nested bundles flattened).

    Strict: ProtocolError when anything is not well-formed, canonical OSC: empty or junk
    datagrams, a bundle element of a bad size, bundles nested deeper than 4, unreadable
    strings, argument types other than ``i f d h s T F N``, truncated arguments, nonzero
    padding. :class:`VmcReceiver` instead drops a bad message alone.
    """
    return [_parse_message(element, where) for element, where in _split(datagram)]


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProtocolError(f"{where} is {value!r}, must be a number")
    number = float(value)
    if not math.isfinite(number):
        raise ProtocolError(f"{where} is {number!r}, must be finite")
    return number


class VmcReceiver:
    """Sans-IO VMC input: feed datagrams, get one (10,) parameter vector per Apply.

    ``feed(datagram)`` never raises on bad input: a datagram that is not well-formed OSC
    is dropped whole and a VMC message with wrong arguments (a Val without a string name
    and a finite number, a Head bone without 7 finite numbers) is dropped alone; both count
    in ``malformed`` (``last_error`` keeps the latest reason). Blendshape values persist
    across frames until overwritten (senders may send only what changed); names we do not
    know count in ``unknown_names``, other addresses (``/VMC/Ext/Root/Pos``, ``/VMC/Ext/T``,
    other bones, ...) in ``ignored``.

    Counters: ``datagrams``, ``messages``, ``frames`` (Apply seen), ``malformed``,
    ``unknown_names``, ``ignored``.
    """

    def __init__(self) -> None:
        self.values: dict[str, float] = {}
        self.head_rotation: tuple[float, float, float, float] | None = None
        self.datagrams = 0
        self.messages = 0
        self.frames = 0
        self.malformed = 0
        self.unknown_names = 0
        self.ignored = 0
        self.last_error: str | None = None

    def reset(self) -> None:
        """Forget every blendshape value and the head pose (counters are kept)."""
        self.values.clear()
        self.head_rotation = None

    def counters(self) -> dict[str, int]:
        """The counters as a dict (for stats files)."""
        return {
            "datagrams": self.datagrams,
            "messages": self.messages,
            "frames": self.frames,
            "malformed": self.malformed,
            "unknown_names": self.unknown_names,
            "ignored": self.ignored,
        }

    def parameters(self) -> FloatArray:
        """The (10,) parameters of the current state (what the next Apply would give)."""
        return parameters_from_blendshapes(self.values, self.head_rotation)

    def feed(self, datagram: bytes | bytearray | memoryview) -> list[FloatArray]:
        """Take one UDP datagram; return the parameter vectors of the Applies in it, in order."""
        self.datagrams += 1
        try:
            elements = _split(datagram)
        except ProtocolError as error:
            self._bad(str(error))
            return []
        frames: list[FloatArray] = []
        for element, where in elements:
            self.messages += 1
            address = _address(element)
            if address is not None and address not in _HANDLED:
                self.ignored += 1  # not parsed further: a full-body sender sends many of these
                continue
            try:
                if self._handle(_parse_message(element, where)):
                    self.frames += 1
                    frames.append(self.parameters())
            except ProtocolError as error:
                self._bad(str(error))
        return frames

    def _bad(self, reason: str) -> None:
        self.malformed += 1
        self.last_error = reason

    def _handle(self, message: VmcMessage) -> bool:
        """Apply one message to the state; True for an Apply."""
        address, args = message.address, message.args
        if address == VMC_ADDRESS_BLEND:
            if len(args) != 2 or not isinstance(args[0], str):
                raise ProtocolError(f"{address} needs (name: string, value: float), got {args!r}")
            value = _number(args[1], f"{address} {args[0]!r} value")
            name = canonical_blendshape(args[0])
            if name is None:
                self.unknown_names += 1
            else:
                self.values[name] = value
            return False
        if address == VMC_ADDRESS_APPLY:
            return True
        if address == VMC_ADDRESS_BONE and args and args[0] == "Head":
            if len(args) != 8:
                raise ProtocolError(
                    f"{address} Head needs 7 numbers after the name, got {len(args) - 1}"
                )
            qx, qy, qz, qw = (
                _number(a, f"{address} Head argument {i + 5}") for i, a in enumerate(args[4:])
            )
            self.head_rotation = (qx, qy, qz, qw)
            return False
        self.ignored += 1
        return False
