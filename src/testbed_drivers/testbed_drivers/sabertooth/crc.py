"""Check values of the Sabertooth packet protocols (pure functions, no I/O).

* :func:`checksum7` - the 7-bit checksum of the legacy and the new checksum-protected
  packet serial: ``sum(bytes) & 0x7F``.
* :func:`crc7` - the CRC-7 of the first three bytes of a CRC-protected packet: reflected,
  init 0x7F, polynomial 0x76, final XOR 0x7F (Dimension Engineering's USBSabertoothCRC7).
* :func:`crc14` - the CRC-14 of the data bytes after the first check byte: reflected,
  init 0x3FFF, polynomial 0x22F0, final XOR 0x3FFF (Dimension Engineering's USBSabertoothCRC14).
"""


def checksum7(data):
    """Return ``sum(data) & 0x7F`` for an iterable of byte values."""
    return sum(data) & 0x7F


def _reflected_crc(data, init, poly):
    crc = init
    for byte in data:
        crc ^= byte
        for _ in range(8):
            if crc & 1:
                crc = (crc >> 1) ^ poly
            else:
                crc >>= 1
    return crc


def crc7(data):
    """Return the 7-bit Sabertooth CRC (0..127) of ``data`` (bytes or ints)."""
    return _reflected_crc(data, 0x7F, 0x76) ^ 0x7F


def crc14(data):
    """Return the 14-bit Sabertooth CRC (0..16383) of ``data`` (bytes or ints)."""
    return _reflected_crc(data, 0x3FFF, 0x22F0) ^ 0x3FFF
