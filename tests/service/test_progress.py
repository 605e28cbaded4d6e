"""How the service judges a mission's progress, end and failsafes from telemetry (service/progress.py).

The telemetry sequences are the ones real PX4 v1.16 SITL and the project's mocks send (see
../shared/px4-sitl/README.md): real PX4 keeps the current item at the RTL item (count - 1), lands,
disarms and goes back to Mission; the older mock says count while still in RTL and armed.
"""

from __future__ import annotations

from collections.abc import Iterable

from groundstation.model import VehicleState
from groundstation.service.progress import MissionRun

COUNT = 25


def _states(*rows: tuple[str, bool, float, int], count: int = COUNT, t0: float = 0.0) -> list[VehicleState]:
    """(mode, armed, alt_m, mission_current) rows, one second apart."""
    return [VehicleState("uav1", "uav", t0 + i, lat_deg=41.0, lon_deg=-8.7, alt_m=alt, mode=mode, armed=armed,
                         mission_current=cur, mission_count=count, battery_pct=90.0)
            for i, (mode, armed, alt, cur) in enumerate(rows)]


def _feed(run: MissionRun, states: Iterable[VehicleState]) -> list[bool]:
    return [run.observe(s) for s in states]


def _failsafes(run: MissionRun, states: Iterable[VehicleState]) -> list[str]:
    found = []
    for s in states:
        run.observe(s)
        found += [f.kind for f in run.failsafes(s)]
    return found


def _sortie(count: int = COUNT) -> list[tuple[str, bool, float, int]]:
    climb = [("MISSION", True, 5.0 + i, 0) for i in range(3)]
    legs = [("MISSION", True, 10.0, i) for i in range(1, count - 1)]
    return climb + legs


def test_real_px4_sortie_completes_only_when_landed_and_disarmed_at_the_rtl_item() -> None:
    run = MissionRun(1, COUNT, "uav")
    flying = _sortie()
    rtl = [("RETURN_TO_LAUNCH", True, 10.0, COUNT - 1), ("RETURN_TO_LAUNCH", True, 0.2, COUNT - 1)]
    landed = [("RETURN_TO_LAUNCH", False, 0.0, COUNT - 1), ("MISSION", False, 0.0, COUNT - 1)]
    done = _feed(run, _states(*flying, *rtl, *landed))
    assert not any(done[:len(flying) + len(rtl)])        # at the RTL item but still flying: not yet
    assert done[len(flying) + len(rtl)]                  # disarmed at the RTL item: the sortie is over
    assert run.failsafes(_states(("MISSION", False, 0.0, COUNT - 1))[0]) == []


def test_older_mock_ending_current_equals_count_in_rtl_completes_once_disarmed() -> None:
    run = MissionRun(1, COUNT, "uav")
    states = _states(*_sortie(), ("RETURN_TO_LAUNCH", True, 10.0, COUNT), ("RETURN_TO_LAUNCH", True, 0.0, COUNT),
                     ("RETURN_TO_LAUNCH", False, 0.0, COUNT))
    assert _feed(run, states) == [False] * (len(states) - 1) + [True]


def test_new_mission_is_never_judged_from_the_previous_missions_current_item() -> None:
    """The bug of issue #11: sortie 2 (25 items) 'completed' at start because the vehicle still said 32."""
    run = MissionRun(2, COUNT, "uav")
    stale = _states(("HOLD", False, 0.0, 32), ("HOLD", True, 0.0, 32), ("MISSION", True, 0.5, 32),
                    count=33)
    assert _feed(run, stale) == [False, False, False] and run.current == -1 and run.progress == 0.0
    # the old count gone, the item still the last one of before (>= count - 1) and then a disarm: no flight
    stale_same_count = _states(("MISSION", True, 0.5, 24), ("MISSION", False, 0.0, 24), t0=10.0)
    assert _feed(run, stale_same_count) == [False, False]


def test_auto_preflight_disarm_without_a_flight_is_not_a_completed_sortie() -> None:
    run = MissionRun(3, COUNT, "uav")
    states = _states(("HOLD", True, 0.0, 0), ("HOLD", True, 0.0, 0), ("HOLD", False, 0.0, 0))
    assert _feed(run, states) == [False, False, False]


def test_failsafe_land_mid_mission_is_reported_once_and_the_rtl_item_is_not() -> None:
    run = MissionRun(4, COUNT, "uav")
    flying = _states(*_sortie()[:10])
    for s in flying:
        run.observe(s)
        assert run.failsafes(s) == []
    land = _states(*[("LAND", True, 8.0 - i, 7) for i in range(5)], t0=100.0)
    found = []
    for s in land:
        run.observe(s)
        found += run.failsafes(s)
    assert [f.kind for f in found] == ["mode"] and found[0].interrupts and "LAND by itself" in found[0].message

    # the mission's own RTL item: its mode may come a moment before its item number: no failsafe
    run = MissionRun(5, COUNT, "uav")
    ending = _states(*_sortie(), ("RETURN_TO_LAUNCH", True, 10.0, COUNT - 2), ("RETURN_TO_LAUNCH", True, 10.0,
                                                                               COUNT - 1),
                     *[("RETURN_TO_LAUNCH", True, 10.0 - i, COUNT - 1) for i in range(5)])
    assert _failsafes(run, ending) == []


def test_commanded_rtl_disarm_in_flight_gps_and_battery() -> None:
    run = MissionRun(6, COUNT, "uav", low_battery_pct=20.0)
    run.commanded_mode = "RETURN_TO_LAUNCH"
    states = _states(*_sortie()[:6], *[("RETURN_TO_LAUNCH", True, 10.0, 4)] * 5)
    assert _failsafes(run, states) == []   # we asked for it

    run = MissionRun(7, COUNT, "uav", low_battery_pct=20.0)
    states = _states(*_sortie()[:6])
    for s in states:
        run.observe(s)
        run.failsafes(s)
    from dataclasses import replace
    last = states[-1]
    kinds = [f.kind for f in run.failsafes(replace(last, time_s=last.time_s + 1, battery_pct=15.0))]
    kinds += [f.kind for f in run.failsafes(replace(last, time_s=last.time_s + 2, battery_pct=14.0,
                                                     lat_deg=float("nan"), lon_deg=float("nan")))]
    kinds += [f.kind for f in run.failsafes(replace(last, time_s=last.time_s + 3, armed=False, alt_m=9.0))]
    kinds += [f.kind for f in run.failsafes(replace(last, time_s=last.time_s + 4, battery_pct=12.0))]
    assert kinds == ["battery", "gps", "disarm"]


def test_asv_mission_completes_past_its_last_item_after_being_under_way() -> None:
    run = MissionRun(8, 5, "asv")
    rows = [("AUTO", True, 0.0, i) for i in (1, 2, 3, 4, 5)]
    states = [VehicleState("asv1", "asv", i, lat_deg=41.0, lon_deg=-8.7, mode=m, armed=a, mission_current=c,
                           mission_count=5) for i, (m, a, _alt, c) in enumerate(rows)]
    assert _feed(run, states) == [False, False, False, False, True]
    stale = MissionRun(9, 5, "asv")     # a new mission that the boat still reports at the old one's end
    assert _feed(stale, states[-1:]) == [False]


def test_catch_up_after_a_restart_counts_only_what_the_vehicle_shows() -> None:
    landed_at_rtl = _states(*[("MISSION", False, 0.0, COUNT - 1)] * 5)
    run = MissionRun(10, COUNT, "uav", recovering=True)
    verdicts = [run.catch_up(s, 12) for s in landed_at_rtl]
    assert verdicts[0][0] == "wait" and verdicts[-1][0] == "completed"

    landed_midway = _states(*[("MISSION", False, 0.0, 12)] * 5)
    run = MissionRun(11, COUNT, "uav", recovering=True)
    assert [run.catch_up(s, 12) for s in landed_midway][-1][0] == "interrupted"

    flying = _states(*[("MISSION", True, 10.0, 14)] * 5)
    run = MissionRun(12, COUNT, "uav", recovering=True)
    assert [run.catch_up(s, 12) for s in flying][-1] is None
    assert run.flying_seen and run.low_seen and run.current == 14


def test_a_land_without_position_updates_is_the_mode_failsafe_not_a_disarm_in_flight() -> None:
    """GPS lost: PX4 lands by itself and stops sending positions, so the last altitude seen is the flying one."""
    run = MissionRun(13, COUNT, "uav")
    states = _states(*_sortie()[:8], ("LAND", True, 10.0, 6), ("LAND", False, 10.0, 6))
    assert _failsafes(run, states) == ["mode"]


def test_px4_geofence_hold_then_rtl_is_one_failsafe_and_its_text_an_alert() -> None:
    """PX4 v1.16 on a geofence breach (GF_ACTION 3, seen on SITL): "Geofence: exceeding maximum distance to
    Home", "Failsafe activated: entering Hold for 5 seconds", then RTL. Hold for less than settle_s, then RTL:
    still the vehicle's own failsafe (it was missed when the Hold turned into RTL)."""
    run = MissionRun(8, COUNT, "uav")
    for s in _states(*_sortie()[:8]):
        run.observe(s)
        assert run.failsafes(s) == []
    assert [f.kind for f in run.vehicle_text("Geofence: exceeding maximum distance to Home")] == ["geofence"]
    assert run.vehicle_text("Geofence: exceeding maximum distance to Home") == []      # once per run
    assert run.vehicle_text("RTL: start return at 30 m") == []
    assert run.fence_breached
    chain = _states(("HOLD", True, 10.0, 5), ("HOLD", True, 10.0, 5),
                    *[("RETURN_TO_LAUNCH", True, 10.0, 5)] * 4, t0=100.0)
    assert _failsafes(run, chain) == ["mode"]
    fresh = MissionRun(9, COUNT, "uav")
    assert fresh.vehicle_text("Preflight Fail: Geofence RTL requires valid home") == []
    assert [f.kind for f in fresh.vehicle_text("Fence Breached")] == ["geofence"]     # ArduPilot's words
