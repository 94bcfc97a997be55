"""Incremental P2OS frame parser (sans-I/O): ``feed(bytes) -> [body, ...]``.

Receiver rules of docs/protocol.md §1: sliding-window header search (``FA FA FB`` syncs),
junk skipped, N < 3 rejected, N up to 255 accepted (unsigned), and a bad checksum rescans from
the byte after the rejected ``FA`` so a corrupted frame costs only itself. The retained buffer
never exceeds one maximal frame (258 bytes).

Checksums of candidate frames are computed in O(1) from prefix sums of the even- and
odd-position bytes, so adversarial input (``FA FB C8`` repeated: a would-be 203-byte frame at
every third byte) costs the same per byte as clean input.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import accumulate

from p2os.tables import HEADER, MAX_N, MIN_N

__all__ = ["FrameParser", "ParserStats", "MAX_FRAME"]

MAX_FRAME = MAX_N + 3
_FA = 0xFA


@dataclass
class ParserStats:
    frames: int = 0          # frames accepted
    bad_checksum: int = 0    # candidate frames rejected by checksum
    bad_length: int = 0      # headers with N < 3
    junk_bytes: int = 0      # bytes skipped outside any accepted frame
    timeouts: int = 0        # partial frames abandoned by the inter-byte timeout
    bytes_in: int = 0


class FrameParser:
    """Feed bytes in, get frame bodies (type byte + payload, checksum verified) out.

    With ``now`` passed to :meth:`feed`, a partial frame is abandoned *whole* (every byte
    retained for it is dropped, then the new bytes are parsed afresh) when

    - its bytes stopped for longer than ``interbyte_timeout_s`` (ARIA: 100 ms), or
    - it is older than ``frame_timeout_s`` since its first byte arrived, however often bytes
      keep coming: a stray ``FA FB FF`` must not swallow the next 255 bytes of retries
      (default: ``interbyte_timeout_s`` plus the time of a 258-byte frame at 9600 baud).

    None disables both.
    """

    def __init__(self, interbyte_timeout_s: float | None = 0.1, frame_timeout_s: float | None = None) -> None:
        self._buf = b""
        self._last_rx: float | None = None
        self._since: float | None = None      # arrival of the retained partial frame's first byte
        self.interbyte_timeout_s = interbyte_timeout_s
        if frame_timeout_s is None and interbyte_timeout_s is not None:
            frame_timeout_s = interbyte_timeout_s + MAX_FRAME * 10 / 9600
        self.frame_timeout_s = frame_timeout_s
        self.stats = ParserStats()

    @property
    def pending(self) -> int:
        """Bytes retained waiting for the rest of a frame (always <= MAX_FRAME)."""
        return len(self._buf)

    def reset(self) -> None:
        self._buf = b""
        self._last_rx = None
        self._since = None

    def _expired(self, now: float | None) -> bool:
        if now is None or not self._buf:
            return False
        gap = self.interbyte_timeout_s
        age = self.frame_timeout_s
        return bool((gap is not None and self._last_rx is not None and now - self._last_rx > gap)
                    or (age is not None and self._since is not None and now - self._since > age))

    def feed(self, data: bytes, now: float | None = None) -> list[bytes]:
        st = self.stats
        st.bytes_in += len(data)
        if self._expired(now):
            st.timeouts += 1
            st.junk_bytes += len(self._buf)   # the stale partial frame goes whole
            self._buf = b""
        if data:
            self._last_rx = now
        old = len(self._buf)
        buf = self._buf + bytes(data) if self._buf else bytes(data)
        out: list[bytes] = []
        n_buf = len(buf)
        even = odd = None  # prefix sums, built lazily once a complete candidate exists
        pos = 0
        find = buf.find
        while True:
            hdr = find(HEADER, pos)
            if hdr < 0:
                keep = n_buf - 1 if n_buf and buf[-1] == _FA and n_buf - 1 >= pos else n_buf
                st.junk_bytes += keep - pos
                pos = keep
                break
            st.junk_bytes += hdr - pos
            if hdr + 3 > n_buf:
                pos = hdr
                break
            n = buf[hdr + 2]
            if n < MIN_N:
                st.bad_length += 1
                st.junk_bytes += 1
                pos = hdr + 1
                continue
            end = hdr + 3 + n
            if end > n_buf:
                pos = hdr
                break
            if even is None:
                even = list(accumulate(buf[0::2], initial=0))
                odd = list(accumulate(buf[1::2], initial=0))
            s = hdr + 3
            length = n - 2
            m = length >> 1
            a = s >> 1
            if s & 1:
                hi = odd[a + m] - odd[a]
                lo = even[a + 1 + m] - even[a + 1]
            else:
                hi = even[a + m] - even[a]
                lo = odd[a + m] - odd[a]
            c = (hi * 256 + lo) & 0xFFFF
            if length & 1:
                c ^= buf[end - 3]
            if c == (buf[end - 2] << 8 | buf[end - 1]):
                out.append(buf[s:end - 2])
                st.frames += 1
                pos = end
            else:
                st.bad_checksum += 1
                st.junk_bytes += 1
                pos = hdr + 1
        self._buf = buf[pos:]
        if not self._buf:
            self._since = None
        elif pos >= old or self._since is None:
            self._since = now                  # the retained bytes all arrived just now
        if len(self._buf) > MAX_FRAME:  # cannot happen by construction; keep the bound explicit
            st.junk_bytes += len(self._buf) - MAX_FRAME
            self._buf = self._buf[-MAX_FRAME:]
        return out
