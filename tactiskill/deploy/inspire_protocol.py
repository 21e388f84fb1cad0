"""The Inspire RH56 hand's register map and its private serial protocol (plus Modbus RTU).

Private protocol (RS232/RS485, 115200 8N1), addresses are byte addresses, 16-bit values little-endian:
    request   EB 90 | id | len | cmd | addr_L addr_H | data ... | checksum
    response  90 EB | id | len | cmd | addr_L addr_H | data ... | checksum
    cmd 0x11 read (data = one byte: number of bytes to read), 0x12 write (data = the values)
    len = 1 (cmd) + 2 (address) + len(data); checksum = low byte of the sum of every byte after the
    two header bytes (id .. last data byte).
Modbus RTU: FC 0x03 read holding / 0x10 write multiple, big-endian registers, CRC16 (poly 0xA001),
one register per value (register k of a block = base + k).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

# register map (decimal; 6-value blocks in actuator order pinky, ring, middle, index, thumb bend, thumb rotation)
HAND_ID = 1000
BAUD = 1002
CLEAR_ERROR = 1004
SAVE = 1005
RESET_PARA = 1006
GESTURE_FORCE_CLB = 1009
CURRENT_LIMIT = 1020
DEFAULT_SPEED_SET = 1032
DEFAULT_FORCE_SET = 1044
VOLTAGE = 1472
POS_SET = 1474
ANGLE_SET = 1486
HAND_ID_RANGE = (0, 254)  # the id byte of a frame
FORCE_SET = 1498
SPEED_SET = 1522
POS_ACT = 1534
ANGLE_ACT = 1546
FORCE_ACT = 1582
CURRENT = 1594
ERROR = 1606
STATUS = 1612
TEMP = 1618
NUM_DOF = 6

REQUEST_HEADER = b"\xeb\x90"
RESPONSE_HEADER = b"\x90\xeb"
CMD_READ = 0x11
CMD_WRITE = 0x12


class ProtocolError(ValueError):
    """A frame that is not a valid Inspire protocol frame (header, length, checksum, fields)."""


def checksum(body: bytes) -> int:
    return sum(body) & 0xFF


def _u16(values, signed=False) -> bytes:
    out = bytearray()
    for v in values:
        v = int(v)
        lo, hi = (-32768, 32767) if signed else (-1, 65535)
        if not lo <= v <= hi:
            raise ValueError(f"register value {v} does not fit 16 bits")
        out += struct.pack("<h" if signed or v < 0 else "<H", v)
    return bytes(out)


def _frame(header: bytes, hand_id: int, cmd: int, address: int, data: bytes) -> bytes:
    if not HAND_ID_RANGE[0] <= hand_id <= HAND_ID_RANGE[1]:
        raise ValueError(f"hand_id {hand_id} out of range {HAND_ID_RANGE[0]}..{HAND_ID_RANGE[1]}")
    if not 0 <= address <= 0xFFFF:
        raise ValueError(f"address {address} out of range")
    body = bytes([hand_id, 3 + len(data), cmd]) + struct.pack("<H", address) + data
    if body[1] > 255:
        raise ValueError("frame too long")
    return header + body + bytes([checksum(body)])


def write_registers_frame(address: int, values, hand_id: int = 1) -> bytes:
    """Write 16-bit ``values`` starting at byte address ``address`` (-1 allowed: "do not move")."""
    return _frame(REQUEST_HEADER, hand_id, CMD_WRITE, address, _u16(values))


def read_registers_frame(address: int, count: int, hand_id: int = 1) -> bytes:
    """Read ``count`` 16-bit values (2·count bytes) from byte address ``address``."""
    if not 1 <= count <= 127:
        raise ValueError(f"count {count} out of range 1..127")
    return _frame(REQUEST_HEADER, hand_id, CMD_READ, address, bytes([2 * count]))


def response_frame(hand_id: int, cmd: int, address: int, data: bytes) -> bytes:
    """A hand's response frame (what the simulated hand sends)."""
    return _frame(RESPONSE_HEADER, hand_id, cmd, address, data)


@dataclass
class Frame:
    hand_id: int
    cmd: int
    address: int
    data: bytes

    def values(self, signed: bool = False) -> list[int]:
        if len(self.data) % 2:
            raise ProtocolError(f"odd data length {len(self.data)} for 16-bit values")
        fmt = "<" + ("h" if signed else "H") * (len(self.data) // 2)
        return list(struct.unpack(fmt, self.data))


def parse_frame(frame: bytes, header: bytes = RESPONSE_HEADER) -> Frame:
    """Parse one complete frame; raises :class:`ProtocolError` naming what is wrong."""
    frame = bytes(frame)
    if len(frame) < 8:
        raise ProtocolError(f"frame too short ({len(frame)} bytes)")
    if frame[:2] != header:
        raise ProtocolError(f"bad header {frame[:2].hex(' ')} (expected {header.hex(' ')})")
    length = frame[3]
    if len(frame) != 4 + length + 1:
        raise ProtocolError(f"length field {length} does not match a {len(frame)}-byte frame")
    body = frame[2:-1]
    if checksum(body) != frame[-1]:
        raise ProtocolError(f"bad checksum {frame[-1]:#04x} (computed {checksum(body):#04x})")
    cmd = frame[4]
    if cmd not in (CMD_READ, CMD_WRITE):
        raise ProtocolError(f"unknown command {cmd:#04x}")
    return Frame(frame[2], cmd, struct.unpack("<H", frame[5:7])[0], frame[7:-1])


def frame_length(prefix: bytes) -> int | None:
    """Total length of a frame from its first 4 bytes (None if fewer are known)."""
    return None if len(prefix) < 4 else 4 + prefix[3] + 1


# -- Modbus RTU ------------------------------------------------------------------------------
def crc16(data: bytes) -> int:
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def _with_crc(pdu: bytes) -> bytes:
    return pdu + struct.pack("<H", crc16(pdu))


def modbus_write_multiple(unit: int, register: int, values) -> bytes:
    data = b"".join(struct.pack(">h" if int(v) < 0 else ">H", int(v)) for v in values)
    return _with_crc(struct.pack(">BBHHB", unit, 0x10, register, len(values), len(data)) + data)


def modbus_read_holding(unit: int, register: int, count: int) -> bytes:
    return _with_crc(struct.pack(">BBHH", unit, 0x03, register, count))


def modbus_parse(frame: bytes) -> tuple[int, int, bytes]:
    """(unit, function, payload) of a Modbus RTU response; raises on CRC or exception responses."""
    if len(frame) < 5:
        raise ProtocolError("modbus frame too short")
    if crc16(frame[:-2]) != struct.unpack("<H", frame[-2:])[0]:
        raise ProtocolError("modbus CRC mismatch")
    unit, fn = frame[0], frame[1]
    if fn & 0x80:
        raise ProtocolError(f"modbus exception {frame[2]:#04x} for function {fn & 0x7F:#04x}")
    return unit, fn, frame[2:-2]
