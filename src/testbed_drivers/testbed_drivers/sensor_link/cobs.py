r"""Consistent Overhead Byte Stuffing (COBS), Cheshire & Baker 1999.

Written by hand instead of using the PyPI ``cobs`` package: the algorithm is ~30 lines, and the
Python and firmware (firmware/lib/sensor_link.c) encoders must produce identical bytes, which is
easiest to guarantee with two transcriptions of the same loop. Encoded data contains no 0x00 byte;
frames on the wire are ``cobs_encode(frame) + b'\x00'``. Blocks are at most 254 data bytes
(code byte 0xFF = 254 data bytes, no implied zero).
"""


class CobsError(ValueError):
    """Raised for an invalid COBS block; the message names the byte offset."""


def cobs_encode(data: bytes) -> bytes:
    """Return the COBS encoding of ``data`` (no trailing delimiter)."""
    out = bytearray()
    start = 0
    n = len(data)
    while True:
        zero = data.find(0, start, start + 254)
        if zero < 0:
            end = min(start + 254, n)
            block = data[start:end]
            if len(block) == 254:
                out.append(0xFF)
                out += block
                start = end
                if start == n:
                    # A full 254-byte block ending the data: no implied zero follows, and the
                    # reference algorithm emits no empty trailing block.
                    return bytes(out)
                continue
            out.append(len(block) + 1)
            out += block
            return bytes(out)
        out.append(zero - start + 1)
        out += data[start:zero]
        start = zero + 1


def cobs_decode(data: bytes) -> bytes:
    """Decode one COBS-encoded frame (without its 0x00 delimiter).

    Raises :class:`CobsError` naming the byte offset of a zero byte inside the encoding or of a
    code byte that points beyond the end of the frame.
    """
    zero = data.find(0)
    if zero >= 0:
        raise CobsError(f'COBS: zero byte at offset {zero} inside an encoded frame')
    out = bytearray()
    i = 0
    n = len(data)
    while i < n:
        code = data[i]
        end = i + code
        if end > n:
            raise CobsError(
                f'COBS: code byte 0x{code:02X} at offset {i} points past the end of the '
                f'{n}-byte frame')
        out += data[i + 1:end]
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
