"""CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0x0000).

Written by hand instead of using the PyPI ``crcmod``/``crc`` packages: it is a few lines, it has
to match the firmware's C implementation (firmware/lib/sensor_link.c) byte for byte, and a
dependency-free reference keeps the two easy to compare. Check value: CRC("123456789") = 0x29B1.

:func:`crc16_ccitt_false` is the fast path used by the parser: the standard library's
``binascii.crc_hqx`` computes exactly this CRC (CCITT polynomial, MSB first, caller-chosen initial
value) in C. :func:`crc16_ccitt_false_reference` is the bit-by-bit transcription of the
firmware's loop; the tests check that both agree on arbitrary input.
"""
import binascii

POLY = 0x1021
INIT = 0xFFFF
CHECK_VALUE = 0x29B1  # CRC over b'123456789'


def crc16_ccitt_false_reference(data: bytes, crc: int = INIT) -> int:
    """Return the CRC-16/CCITT-FALSE of ``data`` (bitwise reference, same loop as the C code)."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            if crc & 0x8000:
                crc = ((crc << 1) ^ POLY) & 0xFFFF
            else:
                crc = (crc << 1) & 0xFFFF
    return crc


def crc16_ccitt_false(data: bytes, crc: int = INIT) -> int:
    """Return the CRC-16/CCITT-FALSE of ``data`` (C speed via ``binascii.crc_hqx``)."""
    return binascii.crc_hqx(data, crc)
