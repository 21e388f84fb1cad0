"""Transports to the hand: the private serial protocol over pyserial (115200 8N1) or Modbus RTU."""

from __future__ import annotations

import time

from . import inspire_protocol as P


class DeviceError(RuntimeError):
    """The hand did not answer, answered garbage, or reported an error."""


class SerialHand:
    """Private-protocol client. ``port`` is a serial device path (or a pty for the simulated hand)."""

    def __init__(self, port: str, baudrate: int = 115200, hand_id: int = 1, timeout: float = 0.2):
        import serial

        self.hand_id = hand_id
        try:
            self.ser = serial.Serial(port, baudrate=baudrate, bytesize=8, parity="N", stopbits=1, timeout=timeout)
        except serial.SerialException as e:
            raise DeviceError(f"cannot open {port}: {e}") from e

    def _exchange(self, frame: bytes) -> P.Frame:
        self.ser.reset_input_buffer()
        self.ser.write(frame)
        head = self._read(4)
        n = P.frame_length(head)
        raw = head + self._read(n - 4)
        try:
            resp = P.parse_frame(raw)
        except P.ProtocolError as e:
            raise DeviceError(f"bad response {raw.hex(' ')}: {e}") from e
        if resp.hand_id != self.hand_id:
            raise DeviceError(f"response from hand {resp.hand_id}, expected {self.hand_id}")
        return resp

    def _read(self, n: int) -> bytes:
        data = b""
        deadline = time.monotonic() + max(self.ser.timeout or 0.2, 0.05) * 5
        while len(data) < n:
            chunk = self.ser.read(n - len(data))
            if chunk:
                data += chunk
            elif time.monotonic() > deadline:
                raise DeviceError(f"timeout: got {len(data)} of {n} bytes")
        return data

    def write(self, address: int, values) -> None:
        self._exchange(P.write_registers_frame(address, values, self.hand_id))

    def read(self, address: int, count: int, signed: bool = False) -> list[int]:
        return self._exchange(P.read_registers_frame(address, count, self.hand_id)).values(signed)

    def set_angles(self, cmd) -> None:
        self.write(P.ANGLE_SET, list(cmd))

    def angles(self) -> list[int]:
        return self.read(P.ANGLE_ACT, P.NUM_DOF)

    def forces(self) -> list[int]:
        return self.read(P.FORCE_ACT, P.NUM_DOF, signed=True)

    def errors(self) -> list[int]:
        raw = self._exchange(P.read_registers_frame(P.ERROR, 3, self.hand_id)).data
        return list(raw[:6])

    def close(self) -> None:
        self.ser.close()


class ModbusHand(SerialHand):
    """Modbus RTU over RS485 (FC 0x03 / 0x10, big-endian registers, one register per value)."""

    def _modbus(self, frame: bytes, expect: int) -> bytes:
        self.ser.reset_input_buffer()
        self.ser.write(frame)
        raw = self._read(expect)
        try:
            return P.modbus_parse(raw)[2]
        except P.ProtocolError as e:
            raise DeviceError(str(e)) from e

    def write(self, address: int, values) -> None:
        self._modbus(P.modbus_write_multiple(self.hand_id, address, values), 8)

    def read(self, address: int, count: int, signed: bool = False) -> list[int]:
        import struct

        payload = self._modbus(P.modbus_read_holding(self.hand_id, address, count), 5 + 2 * count)
        return list(struct.unpack(">" + ("h" if signed else "H") * count, payload[1:1 + 2 * count]))
