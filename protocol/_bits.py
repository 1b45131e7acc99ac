"""MSB-first bit packing for the datagram bodies (used by the parameter and FAP codecs).

This file knows how bits are laid into bytes; it knows nothing about what the fields mean.
"""

from __future__ import annotations

from ._errors import ProtocolError

__all__ = ["BitReader", "BitWriter"]


class BitWriter:
    """Accumulates unsigned fields most-significant bit first; ``getvalue`` zero-pads."""

    __slots__ = ("_value", "_bits")

    def __init__(self) -> None:
        self._value = 0
        self._bits = 0

    @property
    def bit_length(self) -> int:
        """Bits written so far (before padding)."""
        return self._bits

    def write(self, value: int, width: int) -> None:
        """Append ``value`` as an unsigned ``width``-bit field (0 <= value < 2**width)."""
        if width < 0 or not 0 <= value < (1 << width):
            raise ValueError(f"value {value} does not fit in {width} bits")
        self._value = (self._value << width) | value
        self._bits += width

    def getvalue(self) -> bytes:
        """The bits written so far, zero-padded to whole bytes."""
        pad = -self._bits % 8
        return (self._value << pad).to_bytes((self._bits + pad) // 8, "big")


class BitReader:
    """Reads unsigned fields most-significant bit first from ``data``.

    ``what`` names the thing being read ("datagram body") in error messages.
    """

    __slots__ = ("_value", "_total", "_pos", "_what")

    def __init__(self, data: bytes, what: str = "datagram body") -> None:
        self._value = int.from_bytes(data, "big")
        self._total = len(data) * 8
        self._pos = 0
        self._what = what

    @property
    def position(self) -> int:
        """Bits consumed so far."""
        return self._pos

    @property
    def remaining(self) -> int:
        """Bits left, padding included."""
        return self._total - self._pos

    def read(self, width: int, field: str, *args: object) -> int:
        """The next ``width`` bits as an unsigned int; ProtocolError naming ``field`` at the end.

        ``field`` may be a format string for ``args`` (formatted only for the error).
        """
        end = self._pos + width
        if end > self._total:
            self._fail(end, field, args)
        self._pos = end
        return (self._value >> (self._total - end)) & ((1 << width) - 1)

    def read_ones(self, limit: int, field: str, *args: object) -> int:
        """Count 1 bits up to ``limit``; the 0 that ends a shorter run is consumed too.

        A unary code: ``q`` ones then a zero (q < limit), or ``limit`` ones and no zero.
        """
        left = self._total - self._pos
        span = min(limit + 1, left)
        window = (self._value >> (left - span)) & ((1 << span) - 1)
        zeros = ~window & ((1 << span) - 1)
        ones = span - zeros.bit_length()
        if ones >= limit:
            self._pos += limit
            return limit
        if ones == span:  # ran out of bits before the terminating zero
            self._fail(self._total + 1, field, args)
        self._pos += ones + 1
        return ones

    def _fail(self, end: int, field: str, args: tuple[object, ...]) -> None:
        name = field.format(*args) if args else field
        raise ProtocolError(
            f"{self._what} ends inside field {name}: it needs bit {end} of {self._total}"
        )

    def check_padding(self) -> None:
        """Strict end: fewer than 8 bits may be left, and they must all be zero."""
        left = self.remaining
        if left >= 8:
            raise ProtocolError(
                f"{self._what} has {left // 8} trailing byte(s) after the last field; "
                "at most 7 padding bits are allowed"
            )
        padding = self._value & ((1 << left) - 1)
        if padding:
            raise ProtocolError(
                f"{self._what} padding bits are 0b{padding:0{left}b}, they must be zero"
            )
