"""booster/heap.py: the start-up heap frozen before a loop, and both loops freezing it."""

from __future__ import annotations

import gc
from collections.abc import Iterator

import pytest

from booster import protocol as p
from booster.heap import freeze_startup_heap
from booster.link import MavEndpoint, MemoryTransport
from fsw.executive import Executive, ExecutiveTiming
from fsw.params import ParamStore
from fsw.thesis_pitch import build_flight_software
from plant.server import HilServer, LinkTiming
from plant.simulation import Plant
from tests.conftest import make_mission


@pytest.fixture
def unfrozen() -> Iterator[None]:
    gc.unfreeze()
    yield
    gc.unfreeze()  # the other tests run with the collector as they found it


def test_freezing_moves_the_heap_out_of_reach_and_leaves_new_garbage_collectable(unfrozen: None) -> None:
    assert gc.get_freeze_count() == 0
    frozen = freeze_startup_heap()
    assert frozen == gc.get_freeze_count() > 1000  # the interpreter and the imports alone are thousands
    cycle: list[object] = []
    cycle.append(cycle)  # garbage only the collector can free: a reference cycle made after the freeze
    del cycle
    assert gc.collect() >= 1


def test_the_executive_freezes_before_its_loop(unfrozen: None) -> None:
    mission = make_mission("terminal_descent")
    _, fsw_side = MemoryTransport.pair()
    _, gcs_side = MemoryTransport.pair()
    executive = Executive(
        build_flight_software(mission, ParamStore()),
        MavEndpoint(fsw_side, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
        MavEndpoint(gcs_side, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
        pace_standby=False,
        timing=ExecutiveTiming(first_contact_s=0.0, linger_s=0.0),
    )
    assert executive.run().startswith("no plant contact")  # no plant on the other end: it gives up at once
    assert gc.get_freeze_count() > 1000


def test_the_plant_server_freezes_before_its_loop(unfrozen: None) -> None:
    _, plant_side = MemoryTransport.pair()
    server = HilServer(
        Plant(make_mission("terminal_descent"), 1),
        MavEndpoint(plant_side, p.SYSID_PLANT, p.COMPID_PLANT),
        timing=LinkTiming(first_contact_s=0.0),
    )
    assert server.run().reason.startswith("no FSW contact")
    assert gc.get_freeze_count() > 1000
