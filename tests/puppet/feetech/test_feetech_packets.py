"""Our SYNC_WRITE (``FeetechBus._sync_write``, made in one pass for the goals' latency) against
the official SDK's GroupSyncWrite: the same bytes through the same port calls, for either byte
order, any servos, registers and values."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from penpuppet.puppet.errors import OutputError
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.tables import SCS0009, STS3215

sdk = pytest.importorskip("scservo_sdk")


class Port:
    """The SDK's PortHandler as its packet handler uses it for a broadcast: what it writes."""

    def __init__(self) -> None:
        self.is_using = False
        self.calls: list[tuple[str, bytes]] = []

    def clearPort(self) -> None:  # (the SDK's name)
        self.calls.append(("clear", b""))

    def writePort(self, packet: bytes | bytearray | list[int]) -> int:
        self.calls.append(("write", bytes(packet)))
        return len(packet)


def ours(big_endian: bool, address: int, size: int, values: dict[int, int]) -> Port:
    bus = FeetechBus("/dev/sdk-bytes", model=SCS0009 if big_endian else STS3215)
    port = Port()
    bus.port, bus.ph = port, object()  # type: ignore[assignment] (only the port is used)
    m = bus.model
    bus._sync_write("goals", address, size, {i: m.encode(v, size) for i, v in values.items()})
    return port


def theirs(big_endian: bool, address: int, size: int, values: dict[int, int]) -> tuple[Port, int]:
    port = Port()
    ph = sdk.PacketHandler(1 if big_endian else 0)  # (sets the SDK's byte order)
    group = sdk.GroupSyncWrite(port, ph, address, size)
    for ident, v in values.items():
        group.addParam(ident, [sdk.SCS_LOBYTE(v), sdk.SCS_HIBYTE(v)] if size == 2 else [v])
    return port, group.txPacket()


@given(
    st.booleans(),
    st.integers(0, 70),
    st.sampled_from([1, 2]),
    st.dictionaries(st.integers(0, 253), st.integers(0, 0xFFFF), min_size=1, max_size=100),
)
def test_a_sync_write_is_the_sdks_byte_for_byte(
    big_endian: bool, address: int, size: int, values: dict[int, int]
) -> None:
    if size == 1:
        values = {i: v & 0xFF for i, v in values.items()}
    try:
        want, result = theirs(big_endian, address, size, values)
    finally:
        sdk.PacketHandler(0)  # the SDK's byte order back to the STS one the other tests use
    if result != sdk.COMM_SUCCESS:  # over the SDK's longest packet: refused, unsent
        assert result == sdk.COMM_TX_ERROR and len(values) * (1 + size) + 8 > 250
        with pytest.raises(OutputError, match="malformed"):
            ours(big_endian, address, size, values)
        assert want.calls == []
        return
    got = ours(big_endian, address, size, values)
    assert want.calls[-1][0] == "write" and got.calls == want.calls and not got.is_using


def test_a_busy_port_is_refused_and_nothing_is_sent() -> None:
    bus = FeetechBus("/dev/sdk-bytes")
    port = Port()
    port.is_using = True
    bus.port, bus.ph = port, object()  # type: ignore[assignment]
    with pytest.raises(OutputError, match="busy"):
        bus.sync_write("goal_position", {1: 2048})
    assert port.calls == []
