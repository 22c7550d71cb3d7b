"""The Protocol 2.0 emulator against the official SDK's own encoder and decoder."""

import math
import random
import time

import pytest

sdk = pytest.importorskip("dynamixel_sdk")  # the optional "hardware" extra

from omegaturn.hardware import BusEmulator
from omegaturn.hardware.bus import _port_handler
from omegaturn.hardware.emulator import crc16, decode_packet, encode_packet

# The SDK's reply timeout with a latency of 100 ms instead of its 16 (202 ms instead of 34): the
# emulator is a thread of this process, and the SDK holds the GIL while it polls for a reply, so
# on loaded cores a reply can take longer than 34 ms (the runner's tests use 100 ms too)
LATENCY_MS = 100.0


def test_crc_matches_the_sdk_and_the_manual():
    ph = sdk.PacketHandler(2.0)
    rng = random.Random(0)
    for n in (1, 7, 64, 300):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert crc16(data) == ph.updateCRC(0, list(data), n)
    # e-Manual Protocol 2.0, Ping example for ID 1: FF FF FD 00 01 03 00 01 19 4E
    assert encode_packet(1, 0x01) == bytes.fromhex("FFFFFD0001030001194E")


def test_byte_stuffing_round_trip():
    params = bytes([0xFF, 0xFF, 0xFD, 0x10, 0xFF, 0xFF, 0xFD])
    pkt = encode_packet(5, 0x55, params)
    assert pkt.count(bytes([0xFF, 0xFF, 0xFD, 0xFD])) == 2      # both occurrences stuffed
    (dxl_id, inst, got, ok), rest = decode_packet(b"\x00\x13" + pkt + b"\xFF")
    assert (dxl_id, inst, got, ok, rest) == (5, 0x55, params, True, b"\xFF")
    bad = bytearray(pkt)
    bad[-1] ^= 1
    assert decode_packet(bytes(bad))[0][3] is False


@pytest.fixture
def bus(request):
    tau = getattr(request, "param", 0.02)
    with BusEmulator([1, 2, 7], model_number=1020, time_constant_s=tau) as emu:
        port = _port_handler(sdk, emu.port_name, LATENCY_MS)
        assert port.openPort() and port.setBaudRate(1_000_000)
        yield emu, port, sdk.PacketHandler(2.0)
        port.closePort()


def test_sdk_ping_read_write_sync(bus):
    emu, port, ph = bus
    number, result, error = ph.ping(port, 7)
    assert (number, result, error) == (1020, sdk.COMM_SUCCESS, 0)
    _, result, _ = ph.ping(port, 9)                   # no such servo: the SDK times out
    assert result == sdk.COMM_RX_TIMEOUT
    assert ph.write1ByteTxRx(port, 2, 64, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 2, 64) == (1, sdk.COMM_SUCCESS, 0)
    gw = sdk.GroupSyncWrite(port, ph, 116, 4)
    for i, v in ((1, 1000), (2, 3000), (7, 2048)):
        gw.addParam(i, list(v.to_bytes(4, "little")))
    assert gw.txPacket() == sdk.COMM_SUCCESS  # no reply: the emulator takes it in its own time
    deadline = time.monotonic() + 5
    while not emu.goal_log and time.monotonic() < deadline:
        time.sleep(0.005)
    assert emu.goal_log[-1][1] == {1: 1000, 2: 3000, 7: 2048}
    gr = sdk.GroupSyncRead(port, ph, 126, 10)
    for i in (1, 2, 7):
        gr.addParam(i)
    assert gr.txRxPacket() == sdk.COMM_SUCCESS
    # torque off on 1: it stays at its start position; torque on at 2: it moves towards 3000
    assert gr.getData(1, 132, 4) == 2048
    assert 2048 < gr.getData(2, 132, 4) <= 3000


def test_first_order_dynamics(bus):
    emu, port, ph = bus
    tau = emu.time_constant_s
    ph.write4ByteTxRx(port, 1, 116, 3048)
    ph.write1ByteTxRx(port, 1, 64, 1)
    t0 = time.perf_counter()
    x = [emu.positions()[1]]
    while time.perf_counter() - t0 < 6 * tau:
        time.sleep(tau / 4)
        x.append(emu.positions()[1])
    x.append(emu.positions()[1])  # at 6 tau or later (the loop's last sample may come just before)
    # x' = (goal - x) / tau: monotone approach, within 1000 exp(-6) ~ 2.5 ticks after 6 tau
    assert all(b >= a for a, b in zip(x, x[1:]))
    assert 3048 - x[-1] < 1000 * 2.8e-3
    value, result, _ = ph.read4ByteTxRx(port, 1, 132)
    assert result == sdk.COMM_SUCCESS and abs(value - 3048) <= 3


@pytest.mark.parametrize("bus", [0.2], indirect=True)  # tau = 0.2 s: half-way when the watchdog trips
def test_bus_watchdog_stops_a_servo_whose_host_went_silent(bus):
    emu, port, ph = bus
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    # 25 x 20 ms = 500 ms: the goal below is written before it trips even if this process stalls
    assert ph.write1ByteTxRx(port, 1, 98, 25) == (sdk.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, 116, 4000) == (sdk.COMM_SUCCESS, 0)  # a long move
    time.sleep(1.0)                                                        # the host goes silent
    x = emu.positions()[1]
    # e-Manual Bus Watchdog(98): stopped after 500 ms of silence, item -1, Goal Position read-only;
    # it moved from 2048 towards 4000 for those 500 ms: 4000 - 1952 exp(-0.5 / 0.2) = 3839.8
    assert emu.register(1, 98, 1) == -1 and emu.register(1, 116, 4) == round(x)
    assert abs(x - (4000 - 1952 * math.exp(-0.5 / 0.2))) < 1
    assert ph.write4ByteTxRx(port, 1, 116, 3000) == (sdk.COMM_SUCCESS, 0x04)  # Data Range Error
    assert ph.write1ByteTxRx(port, 1, 98, 0) == (sdk.COMM_SUCCESS, 0)    # 0 clears the error
    assert ph.write4ByteTxRx(port, 1, 116, 3000) == (sdk.COMM_SUCCESS, 0)
