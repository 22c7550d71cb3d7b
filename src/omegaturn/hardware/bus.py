"""The servo bus through the official ROBOTIS ``dynamixel-sdk`` (Protocol 2.0).

:class:`DynamixelBus` is the only module that imports ``dynamixel_sdk``. Per control tick it sends
one GroupSyncWrite of Goal Position(116) and one GroupSyncRead of Present Current(126) .. Present
Position(132) (10 bytes per servo). Every failure of the SDK (a result other than ``COMM_SUCCESS``,
a servo's error byte, missing data) raises :class:`BusError` with the SDK's own text.

The SDK's ``PortHandler`` opens the port with pyserial at the chosen baud rate; on a
pseudo-terminal the baud rate is accepted and ignored. It does not set the USB latency timer
(its constant ``LATENCY_TIMER = 16`` ms only enters its packet timeouts); on a real FTDI adapter
(U2D2) set ``/sys/bus/usb-serial/devices/ttyUSB0/latency_timer`` to 1 for short round trips
(:func:`latency_timer_ms` reads it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._validate import InputError, show
from .servos import ServoModel

__all__ = ["BusError", "DynamixelBus", "latency_timer_ms"]


class BusError(RuntimeError):
    """A communication failure on the servo bus (timeout, corrupt packet, servo error)."""


def latency_timer_ms(port: str) -> int | None:
    """The FTDI latency timer (ms) of a ``/dev/ttyUSB*`` port, or None where there is none.

    Parameters
    ----------
    port : str or os.PathLike
        The serial port's device path (e.g. ``/dev/ttyUSB0``); its file name is looked up under
        ``/sys/bus/usb-serial/devices``.

    Returns
    -------
    int or None
        The latency timer in ms; None for a port that is not a USB serial adapter (or not readable).
    """
    name = Path(str(port)).name
    p = Path("/sys/bus/usb-serial/devices") / name / "latency_timer"
    try:
        return int(p.read_text().strip())
    except (OSError, ValueError):
        return None


def _signed(value: int, bits: int) -> int:
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


def _port_handler(sdk, name: str, latency_ms: float):
    """The SDK's ``PortHandler`` with the latency in its packet timeout as a parameter.

    The SDK waits ``tx_time_per_byte * bytes + 2 * LATENCY_TIMER + 2`` ms for a status packet,
    with the module constant ``LATENCY_TIMER = 16`` (the FTDI default). This subclass uses
    ``latency_ms`` instead (16 = the SDK's behaviour): smaller with the adapter's latency timer at
    1 ms, larger for the emulator on a busy machine. Nothing else changes.
    """
    class PortHandler(sdk.PortHandler):
        def setPacketTimeout(self, packet_length):
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * latency_ms + 2.0

    return PortHandler(name)


class DynamixelBus:
    """Servos ``ids`` of one ``model`` on ``port``, through the SDK.

    Parameters
    ----------
    port : str
        Serial device (``/dev/ttyUSB0``) or the path of a :class:`~.emulator.BusEmulator`.
    ids : sequence of int
        Servo IDs, in joint order (joint 1 first).
    model : ServoModel
    baud : int
        Baud rate (the servos' Baud Rate(8) setting; 1,000,000 is ROBOTIS's code 3).
    latency_ms : float
        Latency allowed for in the SDK's status-packet timeout (see :func:`_port_handler`).
    """

    def __init__(self, port: str, ids, model: ServoModel, *, baud: int = 1_000_000, latency_ms: float = 16.0):
        try:
            import dynamixel_sdk as sdk
        except ImportError:
            raise InputError("the servo bus needs the official dynamixel-sdk: pip install 'omegaturn[hardware]'") from None
        self.sdk = sdk
        self.port_name = str(port)
        self.ids = [int(i) for i in ids]
        self.model = model
        self.baud = int(baud)
        self.port = _port_handler(sdk, self.port_name, latency_ms)
        self.ph = sdk.PacketHandler(2.0)
        self.is_open = False
        T = model.table
        self._goal = sdk.GroupSyncWrite(self.port, self.ph, T.goal_position, 4)
        self._state = sdk.GroupSyncRead(self.port, self.ph, T.present_current, T.state_length)
        for i in self.ids:
            self._state.addParam(i)

    # -- opening -------------------------------------------------------------------------------
    def open(self):
        """Open the port and ping every servo; a wrong port or a missing or wrong servo is an
        :class:`InputError` (one line)."""
        try:
            ok = self.port.openPort()
        except Exception as e:  # pyserial's SerialException (an OSError) and friends
            raise InputError(f"--port: cannot open {show(self.port_name)}: {show(str(e), 120)}") from None
        if not ok:
            raise InputError(f"--port: cannot open {show(self.port_name)}")
        self.is_open = True
        if not self.port.setBaudRate(self.baud):
            self.close()
            raise InputError(f"--baud: {self.baud} is not a rate the SDK can set")
        for i in self.ids:
            for _ in range(3):
                number, result, error = self.ph.ping(self.port, i)
                if result == self.sdk.COMM_SUCCESS:
                    break
            if result != self.sdk.COMM_SUCCESS:
                self.close()
                raise InputError(f"--ids: no answer from servo ID {i} on {show(self.port_name)} "
                                 f"({self.ph.getTxRxResult(result)})")
            if number != self.model.model_number:
                self.close()
                raise InputError(f"--servo: servo ID {i} reports model number {number}, not "
                                 f"{self.model.model_number} ({self.model.name})")

    def close(self):
        if self.is_open:
            self.port.closePort()
            self.is_open = False

    # -- per tick ------------------------------------------------------------------------------
    def _check(self, what, result, error=0):
        if result != self.sdk.COMM_SUCCESS:
            raise BusError(f"{what}: {self.ph.getTxRxResult(result)}")
        if error:
            raise BusError(f"{what}: {self.ph.getRxPacketError(error)}")

    def write_goal(self, ticks):
        """GroupSyncWrite of Goal Position: ``ticks`` (J,) ints, one per ID.

        Parameters
        ----------
        ticks : array_like of int
            Goal positions, shape (J,) (servo ticks), in the order of the bus's IDs.
        """
        self._goal.clearParam()
        for i, t in zip(self.ids, np.asarray(ticks, dtype=np.int64)):
            v = int(t) & 0xFFFFFFFF
            self._goal.addParam(i, [v & 0xFF, (v >> 8) & 0xFF, (v >> 16) & 0xFF, (v >> 24) & 0xFF])
        self._check("sync write of Goal Position", self._goal.txPacket())

    def read_state(self):
        """GroupSyncRead of Present Current/Load, Velocity and Position.

        Returns ``(position_ticks (J,), current_raw (J,), velocity_raw (J,))`` as int arrays.
        """
        T = self.model.table
        self._check("sync read of Present Position/Current", self._state.txRxPacket())
        pos, cur, vel = [], [], []
        for i in self.ids:
            if not self._state.isAvailable(i, T.present_current, T.state_length):
                raise BusError(f"sync read: no data from servo ID {i}")
            cur.append(_signed(self._state.getData(i, T.present_current, 2), 16))
            vel.append(_signed(self._state.getData(i, T.present_velocity, 4), 32))
            pos.append(_signed(self._state.getData(i, T.present_position, 4), 32))
        return np.array(pos), np.array(cur), np.array(vel)

    def write_byte(self, dxl_id: int, address: int, value: int):
        result, error = self.ph.write1ByteTxRx(self.port, dxl_id, address, value)
        self._check(f"write of address {address} on servo ID {dxl_id}", result, error)

    def read_byte(self, dxl_id: int, address: int) -> int:
        value, result, error = self.ph.read1ByteTxRx(self.port, dxl_id, address)
        self._check(f"read of address {address} on servo ID {dxl_id}", result, error)
        return int(value)

    def read_u32(self, dxl_id: int, address: int) -> int:
        value, result, error = self.ph.read4ByteTxRx(self.port, dxl_id, address)
        self._check(f"read of address {address} on servo ID {dxl_id}", result, error)
        return _signed(int(value), 32)

    def write_u32(self, dxl_id: int, address: int, value: int):
        result, error = self.ph.write4ByteTxRx(self.port, dxl_id, address, int(value) & 0xFFFFFFFF)
        self._check(f"write of address {address} on servo ID {dxl_id}", result, error)

    def set_torque(self, on: bool):
        """Torque Enable(64) on every servo, each write confirmed.

        Parameters
        ----------
        on : bool
            Enable (True) or disable (False) torque.
        """
        for i in self.ids:
            self.write_byte(i, self.model.table.torque_enable, 1 if on else 0)

    def torque_off_all(self, *, retries: int = 3, give_up_after: int = 3) -> list[int]:
        """Disable torque on every servo however the bus is doing; returns the IDs not confirmed.

        First a GroupSyncWrite of Torque Enable = 0 (lands even if the servos' replies are lost) and
        one of Bus Watchdog(98) = 0 (clears it), then a confirmed Torque Enable write per servo,
        ``retries`` tries each. When ``give_up_after`` servos in a row confirmed nothing, the bus
        is taken as dead and the remaining servos are listed unconfirmed without waiting for their
        timeouts (each costs the SDK's packet timeout, ~0.15 s at 100 ms latency: 16 servos on a
        dead bus took 2.5 s; the broadcast torque-off has gone out either way). Safe to call
        after an interrupted SDK call (it clears the port's busy flag and input buffer).

        Parameters
        ----------
        retries : int
            Tries of the confirmed write per servo.
        give_up_after : int
            Consecutive unconfirmed servos after which the rest are not tried.
        """
        if not self.is_open:
            return list(self.ids)
        self.port.is_using = False  # an exception inside an SDK call leaves the port marked busy
        try:
            self.port.clearPort()
            for address in (self.model.table.torque_enable, self.model.table.bus_watchdog):
                gw = self.sdk.GroupSyncWrite(self.port, self.ph, address, 1)  # torque off, then
                for i in self.ids:                                            # clear the watchdog
                    gw.addParam(i, [0])
                gw.txPacket()
        except Exception:
            pass
        missing, silent = [], 0
        for i in self.ids:
            if silent >= give_up_after:
                missing.append(i)
                continue
            for _ in range(retries):
                self.port.is_using = False
                try:
                    result, error = self.ph.write1ByteTxRx(self.port, i, self.model.table.torque_enable, 0)
                except Exception:
                    continue
                if result == self.sdk.COMM_SUCCESS:
                    silent = 0
                    break
            else:
                missing.append(i)
                silent += 1
        return missing
