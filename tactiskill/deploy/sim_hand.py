"""A simulated Inspire hand that speaks the private protocol on a pseudo-terminal (tests, dry runs).

Registers are a byte array; ANGLE_ACT follows ANGLE_SET with a first-order lag per request, and
FORCE_ACT reports a force when a finger closes past ``contact_at``. ``python -m tactiskill.deploy sim``
prints the pty path to pass to ``play --port``.
"""

from __future__ import annotations

import os
import struct
import threading

from . import inspire_protocol as P


class SimulatedHand:
    def __init__(self, hand_id: int = 1, lag: float = 0.5, contact_at: int = 400):
        self.hand_id, self.lag, self.contact_at = hand_id, lag, contact_at
        self.writes = 0  # write frames received (commands that reached the wire)
        self.mem = bytearray(4096)
        for k in range(P.NUM_DOF):
            self._put(P.ANGLE_SET + 2 * k, 1000)
            self._put(P.ANGLE_ACT + 2 * k, 1000)
        self.master, slave = os.openpty()
        import tty

        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave
        self.requests = 0
        self.corrupt_next = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _put(self, addr: int, v: int, signed=False) -> None:
        self.mem[addr:addr + 2] = struct.pack("<h" if signed or v < 0 else "<H", int(v))

    def _get(self, addr: int, signed=False) -> int:
        return struct.unpack("<h" if signed else "<H", bytes(self.mem[addr:addr + 2]))[0]

    def _physics(self) -> None:
        for k in range(P.NUM_DOF):
            tgt = self._get(P.ANGLE_SET + 2 * k, signed=True)
            if tgt < 0:
                continue  # -1: hold
            act = self._get(P.ANGLE_ACT + 2 * k)
            act = int(round(act + self.lag * (tgt - act)))
            self._put(P.ANGLE_ACT + 2 * k, act)
            self._put(P.FORCE_ACT + 2 * k, max(0, self.contact_at - act), signed=True)

    def _read_exact(self, n: int) -> bytes:
        buf = b""
        while len(buf) < n and not self._stop.is_set():
            chunk = os.read(self.master, n - len(buf))
            if not chunk:
                break
            buf += chunk
        return buf

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                head = self._read_exact(4)
                if len(head) < 4:
                    return
                raw = head + self._read_exact(P.frame_length(head) - 4)
                req = P.parse_frame(raw, header=P.REQUEST_HEADER)
            except (OSError, P.ProtocolError):
                continue
            self.requests += 1
            if req.cmd == P.CMD_WRITE:
                self.writes += 1
                self.mem[req.address:req.address + len(req.data)] = req.data
                resp = P.response_frame(self.hand_id, P.CMD_WRITE, req.address, b"\x01")
            else:
                n = req.data[0]
                self._physics()
                resp = P.response_frame(self.hand_id, P.CMD_READ, req.address, bytes(self.mem[req.address:req.address + n]))
            if self.corrupt_next:
                resp = resp[:-1] + bytes([(resp[-1] + 1) & 0xFF])
                self.corrupt_next = False
            try:
                os.write(self.master, resp)
            except OSError:
                return

    def angles_set(self) -> list[int]:
        return [self._get(P.ANGLE_SET + 2 * k, signed=True) for k in range(P.NUM_DOF)]

    def close(self) -> None:
        self._stop.set()
        for fd in (self._slave, self.master):
            try:
                os.close(fd)
            except OSError:
                pass
