"""pyserial URL handler ``emu://``: an emulated ARCOS controller inside the process.

After ``import hil``, ``serial.serial_for_url("emu://?model=p3dx&seed=1&ber=1e-4")`` returns
a :class:`Serial` whose other end is a :class:`hil.emulator.ArcosEmulator` (``ser.emulator``)
running on ``time.monotonic``: it is advanced inside ``read``/``write``/``in_waiting``, and a
read with a timeout blocks until data is due, as a device would.

URL parameters (all optional)::

    model=p3dx-sh|p3dx  name=EMU_P3DX  sip_ms=100  watchdog_ms=2000  seed=0
    ber p_drop p_dup p_garbage garbage_max  p r h k (Gilbert–Elliott, per frame)
    max_chunk delay_ms jitter_ms           (see hil.faults; both directions, own streams)
    unplug_at=S replug_at=S                (seconds after the first open: SerialException on
                                            read/write from unplug_at; reopen fails until replug_at)
    stale_open=0|1                         (controller already OPEN and streaming)
    estop_at=S estop_release_at=S          (e-stop button, seconds after the first open)
    baud=0|9600|...                        (controller baud; != port baudrate garbles; 0 = any)

Closing and reopening the same object keeps the robot (it stays powered, and there is no EOF
on a serial line: a robot left OPEN keeps streaming); a new ``serial_for_url`` is a new robot.
"""

from __future__ import annotations

import math
import random
import time
import urllib.parse
from collections import deque

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from hil.emulator import ArcosEmulator
from hil.faults import FaultModel, parse_fault_params

__all__ = ["Serial", "HOSTBAUD_RATES"]

HOSTBAUD_RATES = (9600, 19200, 38400, 57600, 115200)  # HOSTBAUD 0..4 (docs/protocol.md §3)
_EMU_KEYS = {"model", "name", "sip_ms", "watchdog_ms", "seed", "unplug_at", "replug_at",
             "stale_open", "estop_at", "estop_release_at", "baud"}


def _split_frames(data: bytes) -> list[bytes]:
    """Split the emulator's output (whole frames back to back) into frames."""
    out, pos, n = [], 0, len(data)
    while pos + 3 <= n:
        end = pos + 3 + data[pos + 2]
        out.append(data[pos:end])
        pos = end
    if pos < n:  # pragma: no cover - the emulator emits whole frames only
        out.append(data[pos:])
    return out


class Serial(SerialBase):
    """In-process serial port connected to an emulated ARCOS controller."""

    BAUDRATES = HOSTBAUD_RATES
    clock = staticmethod(time.monotonic)   # both replaceable per instance (do_not_open=True,
    sleep = staticmethod(time.sleep)       # set them, then open()) to run on a simulated clock

    def __init__(self, *args, **kwargs):
        self.emulator: ArcosEmulator | None = None
        self._t_first_open: float | None = None
        self._dead = False
        super().__init__(*args, **kwargs)

    # -------------------------------------------------------------- URL and open/close
    def from_url(self, url: str) -> dict:
        parts = urllib.parse.urlsplit(url)
        if parts.scheme.lower() != "emu":
            raise SerialException(f"expected an emu:// URL, got {url!r}")
        try:
            query = dict(urllib.parse.parse_qsl(parts.query, keep_blank_values=True, strict_parsing=False))
            faults, rest = parse_fault_params(query)
        except ValueError as exc:
            raise SerialException(f"{url}: {exc}") from None
        unknown = set(rest) - _EMU_KEYS
        if unknown:
            raise SerialException(f"{url}: unknown emu:// parameter(s) {', '.join(sorted(unknown))}")
        model = rest.get("model") or (parts.netloc or "p3dx-sh")

        def num(key, default, typ=float):
            raw = rest.get(key)
            if raw in (None, ""):
                return default
            try:
                return typ(raw)
            except ValueError:
                raise SerialException(f"{url}: {key}={raw!r} is not a number") from None

        def seconds(key):
            v = num(key, None)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise SerialException(f"{url}: {key}={rest[key]!r} must be a finite number of seconds >= 0")
            return v

        baud = num("baud", 0, int)
        if baud < 0:
            raise SerialException(f"{url}: baud={rest['baud']!r} must be 0 (any) or a positive baud rate")
        return {
            "model": model, "name": rest.get("name") or "EMU_P3DX",
            "sip_ms": num("sip_ms", None, int), "watchdog_ms": num("watchdog_ms", None, int),
            "seed": num("seed", 0, int), "unplug_at": seconds("unplug_at"),
            "replug_at": seconds("replug_at"), "stale_open": bool(num("stale_open", 0, int)),
            "estop_at": seconds("estop_at"), "estop_release_at": seconds("estop_release_at"),
            "baud": baud, "faults": faults,
        }

    def open(self) -> None:
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        if self.is_open:
            raise SerialException("Port is already open.")
        now = self.clock()
        if self.emulator is None:
            opts = self.from_url(self.port)
            try:
                emu = ArcosEmulator(opts["model"], name=opts["name"], sip_ms=opts["sip_ms"],
                                    watchdog_ms=opts["watchdog_ms"], seed=opts["seed"])
            except Exception as exc:  # UnknownRobot, ValueError: one clear line
                raise SerialException(f"{self.port}: {exc}") from None
            self._opts = opts
            seed = opts["seed"]
            self._rx_faults = FaultModel(opts["faults"], seed, "robot->host")
            self._tx_faults = FaultModel(opts["faults"], seed, "host->robot")
            self._garble = random.Random(f"cpsnav-emu-baud:{seed}")
            self.emulator = emu
            self._t_first_open = now
            emu.step(now)
            if opts["stale_open"]:
                emu.start_open(now)
            self._rx: deque[tuple[float, bytes]] = deque()   # (arrival time, bytes)
            self._rx_ready = bytearray()                      # arrived, not yet read
            self._tx: deque[tuple[float, bytes]] = deque()   # (arrival time at robot, bytes)
            self._last_rx_at = now
            self._last_tx_at = now
            self._estop_done = [False, False]
            self._emu_baud = opts["baud"]
            self._seen_hostbaud = emu.hostbaud
        elif self._unplugged(now):
            raise SerialException(f"could not open port {self.port}: device unplugged")
        self._dead = False
        self.is_open = True
        self._pump(now, listening=False)
        self._rx_ready.clear()  # bytes sent while nobody listened are lost
        self._reconfigure_port()

    def close(self) -> None:
        if self.is_open and self.emulator is not None and not self._dead:
            try:
                self._pump(self.clock(), listening=False)
            except SerialException:  # pragma: no cover - the port is going anyway
                pass
        self.is_open = False

    def _reconfigure_port(self) -> None:  # nothing to configure; baud compared on each transfer
        pass

    def _update_rts_state(self) -> None:
        pass

    def _update_dtr_state(self) -> None:
        pass

    def _update_break_state(self) -> None:
        pass

    @property
    def cts(self) -> bool:
        return True

    @property
    def dsr(self) -> bool:
        return True

    @property
    def ri(self) -> bool:
        return False

    @property
    def cd(self) -> bool:
        return True

    # -------------------------------------------------------------- the link
    def _rel(self, now: float) -> float:
        return now - (self._t_first_open or now)

    def _unplugged(self, now: float) -> bool:
        u, r = self._opts["unplug_at"], self._opts["replug_at"]
        if u is None:
            return False
        rel = self._rel(now)
        return rel >= u and (r is None or rel < r)

    def _check(self, now: float) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        if self._dead or self._unplugged(now):
            self._dead = True  # the old handle stays dead; only a reopen after replug works
            raise SerialException("device reports readiness to read but returned no data "
                                  "(device disconnected or multiple access on port?)")

    def _baud_ok(self) -> bool:
        emu = self.emulator
        if emu.hostbaud != self._seen_hostbaud:
            self._seen_hostbaud = emu.hostbaud
            self._emu_baud = HOSTBAUD_RATES[emu.hostbaud]
        return not self._emu_baud or self._emu_baud == self._baudrate

    def _garbled(self, data: bytes) -> bytes:
        return bytes(self._garble.getrandbits(8) for _ in data if self._garble.random() < 0.5)

    def _deliver_out(self, out: bytes, t: float, listening: bool) -> None:
        if not out:
            return
        if not listening:
            return
        data = self._rx_faults.frames(_split_frames(out))
        if not self._baud_ok():
            data = self._garbled(data)
        if not data:
            return
        arrive = max(t + self._rx_faults.delay_s(), self._last_rx_at)
        self._last_rx_at = arrive
        self._rx.append((arrive, data))

    def _pump(self, now: float, listening: bool = True) -> None:
        emu = self.emulator
        rel = self._rel(now)
        for i, key in enumerate(("estop_at", "estop_release_at")):
            at = self._opts[key]
            if at is not None and not self._estop_done[i] and rel >= at:
                self._estop_done[i] = True
                emu.set_estop(i == 0, (self._t_first_open or now) + at)
        listening = listening and not self._unplugged(now) and not self._dead
        while self._tx and self._tx[0][0] <= now:
            t, data = self._tx.popleft()
            self._deliver_out(emu.step(t), t, listening)
            emu.feed(data, t)
        self._deliver_out(emu.step(now), now, listening)
        while self._rx and self._rx[0][0] <= now:
            self._rx_ready += self._rx.popleft()[1]

    def _next_event(self, now: float) -> float:
        times = [now + 0.05]
        dl = self.emulator.next_deadline()
        if dl is not None:
            times.append(dl)
        if self._rx:
            times.append(self._rx[0][0])
        if self._tx:
            times.append(self._tx[0][0])
        return min(times)

    @property
    def in_waiting(self) -> int:
        now = self.clock()
        self._check(now)
        self._pump(now)
        return len(self._rx_ready)

    def read(self, size: int = 1) -> bytes:
        now = self.clock()
        self._check(now)
        if size <= 0:
            return b""
        deadline = None if self._timeout is None else now + self._timeout
        out = bytearray()
        while True:
            self._check(now)
            self._pump(now)
            avail = len(self._rx_ready)
            if avail:
                take = min(avail, size - len(out))
                if self._rx_faults.config.max_chunk > 0:
                    take = self._rx_faults.chunk(take)
                out += self._rx_ready[:take]
                del self._rx_ready[:take]
                if len(out) >= size or self._rx_faults.config.max_chunk > 0:
                    return bytes(out)
            if deadline is not None and now >= deadline:
                return bytes(out)
            wake = self._next_event(now)
            if deadline is not None:
                wake = min(wake, deadline)
            u = self._opts["unplug_at"]
            if u is not None and self._t_first_open is not None:
                t_unplug = self._t_first_open + u
                if now < t_unplug:
                    wake = min(wake, t_unplug)
            delay = wake - now
            if delay > 0:
                self.sleep(delay)
            now = self.clock()

    def write(self, data) -> int:
        now = self.clock()
        self._check(now)
        data = bytes(data)
        if not data:
            return 0
        sent = self._tx_faults.frames([data])
        if not self._baud_ok():
            sent = self._garbled(sent)
        arrive = max(now + self._tx_faults.delay_s(), self._last_tx_at)
        self._last_tx_at = arrive
        if sent:
            self._tx.append((arrive, sent))
        self._pump(now)
        return len(data)

    def flush(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()

    def reset_input_buffer(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        self._rx_ready.clear()

    def reset_output_buffer(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()

    def send_break(self, duration: float = 0.25) -> None:  # pragma: no cover - nothing to break
        if not self.is_open:
            raise PortNotOpenError()

