"""Golden vectors of docs/protocol.md §1.1 and codec round trips."""

import pytest
from hypothesis import given, strategies as st

from p2os.codec import (
    Sip, checksum, decode_command, decode_config, decode_encoder, decode_io, decode_sip,
    decode_sync2, encode_command, encode_config, encode_encoder, encode_int, encode_io,
    encode_sip, encode_sync2, encode_sync_reply, encode_vel2_arg, frame, unframe,
)
from p2os.errors import DecodeError, EncodeError
from p2os.tables import BY_NUMBER, COMMANDS, CONFIG_FIELDS


def h(s: str) -> bytes:
    return bytes.fromhex(s)


COMMAND_VECTORS = [
    # (id, encoded by, expected bytes)
    ("1 SYNC0", encode_command("SYNC0"), "FA FB 03 00 00 00"),
    ("2 SYNC1", encode_command(1), "FA FB 03 01 00 01"),
    ("2 SYNC2", encode_command(2), "FA FB 03 02 00 02"),
    ("3 OPEN 1", encode_command("OPEN", 1), "FA FB 06 01 3B 01 00 02 3B"),
    ("4 CLOSE 1", encode_command("CLOSE", 1), "FA FB 06 02 3B 01 00 03 3B"),
    ("5 ENABLE 1", encode_command("ENABLE", 1), "FA FB 06 04 3B 01 00 05 3B"),
    ("5 ENABLE 0", encode_command("ENABLE", 0), "FA FB 06 04 3B 00 00 04 3B"),
    ("6 CONFIG 1", encode_command("CONFIG", 1), "FA FB 06 12 3B 01 00 13 3B"),
    ("7 SYNC2 reply", encode_sync2("MyP3DX", "Pioneer", "p3dx-sh"),
     "FA FB 1A 02 4D 79 50 33 44 58 00 50 69 6F 6E 65 65 72 00 70 33 64 78 2D 73 68 00 08 3B"),
    ("8 VEL 300", encode_command("VEL", 300), "FA FB 06 0B 3B 2C 01 37 3C"),
    ("9 VEL -200", encode_command("VEL", -200), "FA FB 06 0B 1B C8 00 D3 1B"),
    ("10 RVEL -30", encode_command("RVEL", -30), "FA FB 06 15 1B 1E 00 33 1B"),
    ("11 SETA -300", encode_command("SETA", -300), "FA FB 06 05 1B 2C 01 31 1C"),
    ("12 SETV -32767", encode_command("SETV", -32767), "FA FB 06 06 1B FF 7F 05 9A"),
    ("13 VEL2 100/300", encode_command("VEL2", encode_vel2_arg(100, 300)), "FA FB 06 20 3B 0F 05 2F 40"),
    ("14 VEL2 ARIA", encode_command("VEL2", encode_vel2_arg(-100, 100)), "FA FB 06 20 1B FB 04 1B 1F"),
    ("14 VEL2 Player", encode_command("VEL2", encode_vel2_arg(-100, 100, style="player"), unsigned=True),
     "FA FB 06 20 3B 05 FB 26 36"),
    ("15 HOSTBAUD 2", encode_command("HOSTBAUD", 2), "FA FB 06 32 3B 02 00 34 3B"),
    ("15 SONAR 0", encode_command("SONAR", 0), "FA FB 06 1C 3B 00 00 1C 3B"),
    ("16 SETO", encode_command("SETO"), "FA FB 03 07 00 07"),
    ("16 STOP", encode_command("STOP"), "FA FB 03 1D 00 1D"),
    ("16 E_STOP", encode_command("E_STOP"), "FA FB 03 37 00 37"),
    ("17 TTY2 hello", encode_command("TTY2", "hello"), "FA FB 0A 2A 2B 05 68 65 6C 6C 6F 01 6E"),
    ("18 TTY2 hello+NUL", encode_command("TTY2", "hello", nul=True), "FA FB 0B 2A 2B 05 68 65 6C 6C 6F 00 01 6E"),
    ("19 TTY2 123xA", encode_command("TTY2", "A" * 123), "FA FB 80 2A 2B 7B" + " 41" * 123 + " 31 E9"),
    ("20 TTY2 124xA", encode_command("TTY2", "A" * 124), "FA FB 81 2A 2B 7C" + " 41" * 124 + " 32 A8"),
    ("sync reply 0", encode_sync_reply(0), "FA FB 03 00 00 00"),
    ("sync reply 1", encode_sync_reply(1), "FA FB 03 01 00 01"),
]


@pytest.mark.parametrize("name,got,want", COMMAND_VECTORS, ids=[v[0] for v in COMMAND_VECTORS])
def test_command_vectors(name, got, want):
    assert got == h(want)
    assert unframe(got)  # checksum verifies


V21 = h("FA FB 28 33 E8 03 0C 7E 00 04 C8 00 C8 00 7D 00 00 00 00 1F 00 00 02 03 DC 05 04 FC 08 00 00 00 "
        "FF 00 7D 00 00 00 00 00 00 E0 67")
V22 = h("FA FB 21 32 00 00 00 00 00 00 00 00 00 00 90 FE FE 00 00 00 00 00 02 04 00 7D 07 00 7D 05 00 59 "
        "30 F0 11 B4")
V23 = h("FA FB 0B 90 A0 86 01 00 FE FF FF FF 17 61")
V24 = h("FA FB 0F F0 04 FF 00 00 00 01 00 02 00 02 FF 03 F5 00")
V25 = h("""FA FB 86 20 50 69 6F 6E 65 65 72 00 70 33 64 78 2D 73 68 00 45 4D 55 5F 30 30 30 31 00 00 68 01
E8 03 2C 01 D0 07 F4 01 45 4D 55 5F 50 33 44 58 00 64 00 00 00 00 01 00 01 6E 00 BA 40 D0 07 00
F4 01 64 00 2C 01 32 00 2C 01 B0 04 64 00 64 00 28 00 14 00 00 00 2C 01 2C 01 28 00 14 00 00 00
05 05 00 28 00 00 00 00 00 00 80 00 69 00 45 4D 55 31 00 00 00 00 00 00 00 00 00 00 00 00 00 00
00 00 00 00 00 00 00 E9 62""")


def test_vector21_sip_0x33_with_tail():
    sip = decode_sip(unframe(V21))
    assert sip.type == 0x33 and sip.moving
    assert (sip.xpos, sip.ypos & 0x7FFF, sip.thpos) == (1000, 0x7E0C, 1024)
    assert (0x8000 - 500) == sip.ypos  # y = -500 mm as a 15-bit counter
    assert (sip.lvel, sip.rvel, sip.battery, sip.flags) == (200, 200, 125, 0x1F)
    assert sip.sonars == ((3, 1500), (4, 2300))
    assert (sip.digin, sip.batteryx10, sip.chargestate, sip.rotvel, sip.faultflags) == (0xFF, 125, 0, 0, 0)
    assert encode_sip(sip) == V21


def test_vector22_real_p2_sip_without_tail():
    sip = decode_sip(unframe(V22))
    assert sip.type == 0x32 and not sip.moving
    assert sip.battery == 144 and sip.stallbump == 0xFEFE
    assert [i for i, _ in sip.sonars] == [4, 7]
    assert sip.batteryx10 is None and sip.rotvel is None
    assert encode_sip(sip) == V22


def test_vector23_encoder():
    enc = decode_encoder(unframe(V23))
    assert (enc.left, enc.right) == (100000, -2)
    assert encode_encoder(100000, -2) == V23


def test_vector24_io():
    io = decode_io(unframe(V24))
    assert io.digin == (0xFF, 0, 0, 0) and io.digout == (0,) and io.analog == (512, 1023)
    assert encode_io(io.digin, io.digout, io.analog) == V24


def test_vector25_config_n_over_0x80():
    assert V25[2] == 0x86 and len(V25) == 137
    cfg = decode_config(unframe(V25))
    assert (cfg["type"], cfg["subtype"], cfg["serial"], cfg["name"]) == ("Pioneer", "p3dx-sh", "EMU_0001", "EMU_P3DX")
    assert (cfg["rotveltop"], cfg["transveltop"], cfg["rotacceltop"], cfg["transacceltop"], cfg["pwmmax"]) == (
        360, 1000, 300, 2000, 500)
    assert (cfg["sipcycle"], cfg["watchdog"], cfg["revcount"], cfg["rearsonar"]) == (100, 2000, 16570, 1)
    assert (cfg["rotvelmax"], cfg["transvelmax"], cfg["rotaccel"], cfg["transaccel"]) == (300, 1200, 100, 300)
    assert (cfg["resetbaud"], cfg["ticksmm"], cfg["shutdownvoltage"], cfg["firmware"]) == (0, 128, 105, "EMU1")
    assert len(cfg) == len(CONFIG_FIELDS)
    assert encode_config(cfg) == V25


def test_config_may_end_anywhere():
    body = unframe(V25)
    for cut in range(1, len(body)):
        cfg = decode_config(body[:cut])
        assert all(k in dict(CONFIG_FIELDS) for k in cfg)


def test_sync2_decode():
    info = decode_sync2(unframe(COMMAND_VECTORS[8][1]))
    assert (info.name, info.robot_class, info.subclass) == ("MyP3DX", "Pioneer", "p3dx-sh")


def test_odd_trailing_nul_leaves_checksum_unchanged():
    assert checksum(b"\x2a\x2b\x05hello") == checksum(b"\x2a\x2b\x05hello\x00")


def test_minus_32768_rejected_and_limits():
    with pytest.raises(EncodeError):
        encode_int(-32768)
    with pytest.raises(EncodeError):
        encode_int(32768)
    with pytest.raises(EncodeError):
        encode_command("TTY2", "x" * 200)
    with pytest.raises(EncodeError):
        encode_command("NO_SUCH_COMMAND")
    with pytest.raises(EncodeError):
        encode_int(True)


def test_vel2_clamps_to_127_never_wraps():
    hi_, lo_ = decode_command(unframe(encode_command("VEL2", encode_vel2_arg(2560, -2560)))).two_bytes()
    assert (hi_, lo_) == (127, -127)
    hi_, lo_ = decode_command(unframe(encode_command("VEL2", encode_vel2_arg(-2560, 2560)))).two_bytes()
    assert (hi_, lo_) == (-127, 127)
    player = encode_command("VEL2", encode_vel2_arg(-2560, 2560, style="player"), unsigned=True)
    assert decode_command(unframe(player)).two_bytes() == (-127, 127)


def test_tolerant_command_decoding():
    assert decode_command(unframe(h("FA FB 04 07 3B 07 3B"))).arg is None  # ROS p2os truncated SETO
    assert decode_command(unframe(encode_command("OPEN"))).arg is None
    assert decode_command(unframe(encode_command("TTY2", "hello"))).arg == b"hello"
    soar = decode_command(b"\x2a\x2bhi\x00")  # Soar: string without a length byte
    assert soar.arg == b"hi"
    assert decode_command(b"\xc8").name == "CMD200"


def test_every_table_command_encodes_and_decodes():
    for name, spec in COMMANDS.items():
        bare = decode_command(unframe(encode_command(name)))
        assert bare.number == spec.number and bare.arg is None
        if spec.arg.value in ("int", "none/int", "2-byte"):
            assert decode_command(unframe(encode_command(name, -7))).arg == -7
        if spec.arg.value == "str":
            assert decode_command(unframe(encode_command(name, b"ab"))).arg == b"ab"
    assert set(BY_NUMBER) >= {0, 1, 2, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 18, 19, 21, 23, 28, 29, 30, 32, 40, 44, 50, 55, 62}


@given(st.integers(-32767, 32767), st.integers(0, 255))
def test_int_roundtrip(value, number):
    c = decode_command(unframe(encode_command(number, value)))
    assert (c.number, c.arg) == (number, value)


@given(st.binary(min_size=0, max_size=199), st.integers(0, 255))
def test_string_roundtrip_every_length(data, number):
    f = encode_command(number, data)
    assert f[2] == len(data) + 5
    c = decode_command(unframe(f))
    assert c.arg == data


@given(st.binary(min_size=1, max_size=252))
def test_frame_roundtrip_every_n(body):
    f = frame(body)
    assert f[2] == len(body) + 2
    assert unframe(f) == body


@given(st.integers(-2560, 2560), st.integers(-2560, 2560))
def test_vel2_roundtrip(left, right):
    hi_, lo_ = decode_command(unframe(encode_command("VEL2", encode_vel2_arg(left, right)))).two_bytes()
    assert hi_ == max(-127, min(127, round(left / 20)))
    assert lo_ == max(-127, min(127, round(right / 20)))


sip_st = st.builds(
    Sip,
    type=st.sampled_from([0x32, 0x33]),
    xpos=st.integers(0, 0x7FFF), ypos=st.integers(0, 0x7FFF), thpos=st.integers(-2048, 4095),
    lvel=st.integers(-32768, 32767), rvel=st.integers(-32768, 32767), battery=st.integers(0, 255),
    stallbump=st.integers(0, 0xFFFF), control=st.integers(-32768, 32767), flags=st.integers(0, 0xFFFF),
    compass=st.integers(0, 255),
    sonars=st.lists(st.tuples(st.integers(0, 31), st.integers(0, 0xFFFF)), max_size=16).map(tuple),
    digin=st.integers(0, 255), batteryx10=st.integers(0, 0xFFFF), chargestate=st.integers(0, 4),
    rotvel=st.integers(-32768, 32767), faultflags=st.integers(0, 0xFFFF),
)


@given(sip_st)
def test_sip_roundtrip(sip):
    f = encode_sip(sip)
    assert len(f) <= 203
    assert decode_sip(unframe(f)) == sip


def test_truncated_sip_is_a_decode_error():
    body = unframe(V21)
    with pytest.raises(DecodeError):
        decode_sip(body[:22])  # claims 2 sonar readings, has room for fewer
