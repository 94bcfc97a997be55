"""The client handshake as data: SYNC0 -> SYNC1 -> SYNC2 and stale-link recovery
(docs/protocol.md §4.2, §4.3), one explicit transition table.

:data:`TRANSITIONS` maps (state, input) to (action, next state). Inputs are what arrived
(:func:`classify` of a frame body) or a timer (``TIMEOUT``); :class:`p2os.connection.Connection`
runs the named action and moves to the next state (``None``: the action decides, e.g. OPEN may
fail on an unknown subtype). A pair missing from the table is ignored.

Choices in the table, beyond ARIA's "id != step restarts at SYNC0":

- the answer of the step *before* the current one (a SYNC0 reply while waiting for SYNC1) is a
  late answer to a retry, or one of a burst of queued answers (a client queued behind another
  on TCP), and is ignored rather than restarting the handshake;
- a restart waits until ``sync_retry_s`` after the previous SYNC0 (no flood against a robot
  that always answers with the wrong id);
- from the second silent SYNC0 on, each retry is preceded by ``CLOSE 1``, as ARIA does: a
  controller left at READY by a client that died mid-handshake ignores SYNC0 (PULSE) until it
  is closed.
"""

from __future__ import annotations

from enum import Enum

from p2os.tables import PacketType

__all__ = ["State", "Input", "Action", "TRANSITIONS", "classify", "HANDSHAKE_STATES", "SYNC_STATES"]


class State(str, Enum):
    IDLE = "idle"
    SYNC0 = "sync0"
    SYNC1 = "sync1"
    SYNC2 = "sync2"
    STALE_DRAIN = "stale-drain"
    OPENING = "opening"          # OPEN sent: waiting for CONFIG and the first SIP
    BAUD_SWITCH = "baud-switch"
    READY = "ready"
    LOST = "lost"
    FAILED = "failed"
    CLOSED = "closed"


#: States run by :data:`TRANSITIONS`.
SYNC_STATES = frozenset({State.SYNC0, State.SYNC1, State.SYNC2, State.STALE_DRAIN})
#: States bounded by the connect timeout.
HANDSHAKE_STATES = SYNC_STATES | {State.OPENING, State.BAUD_SWITCH}


class Input(str, Enum):
    REPLY0 = "reply0"            # bare 0x00
    REPLY1 = "reply1"            # bare 0x01
    REPLY2 = "reply2"            # bare 0x02 (no identity)
    IDENTITY = "identity"        # 0x02 + name, class, subclass
    SIP = "sip"                  # 0x30..0x34: the robot is already OPEN (stale link)
    TIMEOUT = "timeout"          # the state's timer ran out


class Action(str, Enum):
    SEND_SYNC1 = "send_sync1"
    SEND_SYNC2 = "send_sync2"
    OPEN = "open"                # identity received: choose the model, OPEN 1, CONFIG 1
    RESTART = "restart"          # wrong step: SYNC0 again, no sooner than sync_retry_s after the last
    RESYNC = "resync"            # SYNC0 now (a timer already waited)
    RETRY_SYNC0 = "retry_sync0"  # SYNC0 unanswered: baud sweep, CLOSE 1 from the 2nd silent try, SYNC0
    STALE_CLOSE = "stale_close"  # SONAR 0, CLOSE 1, drain
    STALE_SIP = "stale_sip"      # count SIPs while draining
    STALE_NEXT = "stale_next"    # drain over: resync, close again, or a last try past the watchdog
    IGNORE = "ignore"


S, A = State, Action
_COLUMNS = (S.SYNC0, S.SYNC1, S.SYNC2, S.STALE_DRAIN)
# One row per input, one column per state: (action, next state); None = ignored.
_GRID: dict[Input, tuple[tuple[Action, State | None] | None, ...]] = {
    #                  SYNC0                        SYNC1                        SYNC2                   STALE_DRAIN
    Input.REPLY0:   ((A.SEND_SYNC1, S.SYNC1),    (A.IGNORE, S.SYNC1),         (A.RESTART, S.SYNC0),   None),
    Input.REPLY1:   ((A.RESTART, S.SYNC0),       (A.SEND_SYNC2, S.SYNC2),     (A.IGNORE, S.SYNC2),    None),
    Input.REPLY2:   ((A.RESTART, S.SYNC0),       (A.RESTART, S.SYNC0),        None,                   None),
    Input.IDENTITY: ((A.RESTART, S.SYNC0),       (A.RESTART, S.SYNC0),        (A.OPEN, None),         None),
    # a SIP in any SYNC step: the robot is still OPEN for a client that died
    Input.SIP:      ((A.STALE_CLOSE, S.STALE_DRAIN), (A.STALE_CLOSE, S.STALE_DRAIN), (A.STALE_CLOSE, S.STALE_DRAIN),
                     (A.STALE_SIP, S.STALE_DRAIN)),
    Input.TIMEOUT:  ((A.RETRY_SYNC0, S.SYNC0),   (A.RESYNC, S.SYNC0),         (A.RESYNC, S.SYNC0),    (A.STALE_NEXT, None)),
}
TRANSITIONS: dict[tuple[State, Input], tuple[Action, State | None]] = {
    (state, inp): cell for inp, row in _GRID.items() for state, cell in zip(_COLUMNS, row) if cell is not None
}
del S, A

_BARE = {PacketType.SYNC0: Input.REPLY0, PacketType.SYNC1: Input.REPLY1, PacketType.SYNC2: Input.REPLY2}


def classify(body: bytes) -> Input | None:
    """The handshake input a frame body is, or None (not part of the handshake)."""
    typ = body[0]
    if typ in PacketType.SIP_TYPES:
        return Input.SIP
    if len(body) == 1:
        return _BARE.get(typ)
    if typ == PacketType.SYNC2:
        return Input.IDENTITY
    return None
