"""The UAV link: a PX4 multirotor over MAVSDK 4.x (the native asyncio binding, ``mavsdk.asyncio``).

Only ``links/px4*.py`` import :mod:`mavsdk`. Each :class:`Px4Link` owns its own ``Mavsdk`` instance
(MAVSDK 4 runs in-process; there is no mavsdk_server or gRPC port to share), so several links run side
by side, one UDP port each; ``links/isolated.py`` runs one in a child process so a crash of MAVSDK
cannot take the service down.

* :meth:`Px4Link.connect` waits for the autopilot's heartbeat, then for a global position and a home
  position (``telemetry.health``), then sets the telemetry rates the service needs
  (``links/px4_telemetry.py``: PX4's own rates overflow MAVSDK's callback queue).
* :meth:`Px4Link.upload_mission` sends the mission with ``mission_raw`` (so DO_SET_ACTUATOR sprayer
  items go as they are), downloads it back and compares (a mismatch clears the vehicle's mission), then
  sets the current item to 0: PX4 keeps its current item on an identical re-upload.
* :meth:`Px4Link.start_mission` confirms MISSION mode from the heartbeat; while PX4 says Mission is
  "currently not available" (right after a large upload) it retries, re-arming if PX4 disarmed itself
  meanwhile; otherwise it raises with PX4's refusal.
* Refusals quote only the STATUSTEXT that arrives with or just after the command's ACK
  (``links/px4_texts.py``); commands retry briefly on ``BUSY``; every call has an explicit timeout;
  MAVSDK results become :class:`~groundstation.errors.MissionRejected`, :class:`CommandDenied` or
  :class:`LinkTimeout`.
* :meth:`Px4Link.states` fills ``VehicleState.sprayer_on`` by inference: MAVSDK has no sprayer
  telemetry, so it is the state the last sprayer item before the current item set, for the mission this
  link uploaded and verified, while the vehicle flies it in MISSION mode (``px4_items.sprayer_table``).
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import logging
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, replace
from typing import Any, TypeVar

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkConnectionError
from mavsdk.asyncio.plugins.action import ActionAsync, ActionError, ActionResult
from mavsdk.asyncio.plugins.mission_raw import MissionItem as RawItem
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync, MissionRawError, MissionRawResult
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from groundstation.errors import CommandDenied, LinkError, LinkTimeout, MissionRejected
from groundstation.links import px4_telemetry as feeds
from groundstation.links.px4_items import (
    from_raw_item, items_differ, sprayer_table, to_raw_items, unsupported_items,
)
from groundstation.links.px4_texts import StatusTexts
from groundstation.model import NAN, GeoPoint, Mission, VehicleKind, VehicleState

__all__ = ["LinkState", "Px4Link", "Px4Timeouts", "from_raw_item", "items_differ", "sprayer_table", "to_raw_items"]

log = logging.getLogger(__name__)
T = TypeVar("T")

#: PX4's words when a mode switch is refused only for the moment (right after a large upload).
_NOT_AVAILABLE = "currently not available"
_SELF_DISARMED = "preflight disarming"


class LinkState(enum.Enum):
    DISCONNECTED = "disconnected"
    CONNECTING = "connecting"
    CONNECTED = "connected"
    CLOSED = "closed"


@dataclass(frozen=True)
class Px4Timeouts:
    """Explicit timeouts (wall seconds) of each kind of call."""

    heartbeat_s: float = 30.0
    command_s: float = 10.0
    upload_base_s: float = 20.0
    upload_per_item_s: float = 0.05
    busy_retries: int = 3
    busy_wait_s: float = 0.5
    #: start_mission: how long to retry while Mission is "currently not available" and to see the mode.
    mode_s: float = 20.0
    #: How long a refusal waits for its STATUSTEXT (PX4 sends it after the ACK).
    reason_s: float = 1.5
    #: start_mission from MISSION mode (after a landing): the mode must hold this long with no refusal text.
    settle_s: float = 0.5


_MISSION_ADVICE = {
    MissionRawResult.UNSUPPORTED: "an item the vehicle cannot execute; fix the plan and upload again",
    MissionRawResult.TOO_MANY_MISSION_ITEMS: "the mission is larger than the vehicle can store; split it "
                                             "into sorties",
    MissionRawResult.DENIED: "the vehicle does not accept a mission now; hold or land it and retry",
    MissionRawResult.ERROR: "the vehicle reported an error (busy with another transfer, bad frame or "
                            "parameter); check its messages and retry",
    MissionRawResult.INVALID_ARGUMENT: "an item has an invalid parameter or sequence; check the plan",
    MissionRawResult.PROTOCOL_ERROR: "the mission protocol broke off; retry the upload",
}


class Px4Link:
    """A :class:`~groundstation.links.base.VehicleLink` to one PX4 UAV.

    ``url`` is a MAVSDK connection URL; PX4 SITL and ``groundstation sim`` send to
    ``udpin://0.0.0.0:14540``. ``sprayer_actuator`` (DO_SET_ACTUATOR, on when > 0.5) and
    ``sprayer_servo_channel`` (DO_SET_SERVO, on at PWM >= 1500) say which mission items switch the
    sprayer, for the inferred ``sprayer_on`` of :meth:`states`.
    """

    kind: VehicleKind = "uav"

    def __init__(self, vehicle_id: str = "uav1", url: str = "udpin://0.0.0.0:14540",
                 timeouts: Px4Timeouts | None = None, sprayer_actuator: int = 1,
                 sprayer_servo_channel: int = 9) -> None:
        self.vehicle_id = vehicle_id
        self.url = url
        self.timeouts = timeouts or Px4Timeouts()
        self.sprayer_actuator = sprayer_actuator
        self.sprayer_servo_channel = sprayer_servo_channel
        #: The last mission this link uploaded and verified (survives failed uploads: the vehicle keeps it).
        self._uploaded: list[RawItem] | None = None
        #: sprayer_table() of the mission the vehicle is known to hold; None = unknown (sprayer reported off).
        self._spray_table: tuple[bool, ...] | None = None
        #: The vehicle reported the mission finished (current = count) since the last upload / start.
        self._finished = False
        self.state = LinkState.DISCONNECTED
        self.home: GeoPoint | None = None
        self._mavsdk: Mavsdk | None = None
        self._system: Any = None
        self._action: ActionAsync | None = None
        self._mission: MissionRawAsync | None = None
        self._telemetry: TelemetryAsync | None = None
        self._texts = StatusTexts()
        self._tasks: list[asyncio.Task[None]] = []

    # ------------------------------------------------------------------ connection
    async def connect(self, timeout_s: float | None = None) -> None:
        if self.state == LinkState.CONNECTED:
            return
        timeout = self.timeouts.heartbeat_s if timeout_s is None else timeout_s
        self.state = LinkState.CONNECTING
        deadline = time.monotonic() + timeout
        try:
            await self._open(timeout)
            await self._wait_position(max(deadline - time.monotonic(), 0.1))
            await feeds.set_rates(self._telemetry, self.vehicle_id, self.timeouts.command_s)
        except BaseException:
            await self.close()
            raise
        self.state = LinkState.CONNECTED

    async def _open(self, timeout_s: float) -> None:
        self._mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            await self._mavsdk.add_any_connection(self.url)
        except MavsdkConnectionError as exc:
            raise LinkError(f"{self.vehicle_id}: cannot open {self.url}: {exc}; is the port free and the "
                            "address right?", result="CONNECTION_ERROR") from exc
        system = await self._mavsdk.first_autopilot(timeout_s=timeout_s)
        if system is None:
            raise LinkTimeout(f"{self.vehicle_id}: no PX4 heartbeat on {self.url} within {timeout_s:.0f} s; "
                              "check the vehicle is on and sends to this port", result="NO_SYSTEM")
        self._system = system
        self._action, self._mission = ActionAsync(system), MissionRawAsync(system)
        self._telemetry = TelemetryAsync(system)
        self._tasks.append(asyncio.create_task(self._collect_texts(), name=f"{self.vehicle_id}-statustext"))

    async def _wait_position(self, timeout_s: float) -> None:
        assert self._telemetry is not None
        try:
            async with asyncio.timeout(timeout_s):
                async for health in self._telemetry.subscribe_health():
                    if health.is_global_position_ok and health.is_home_position_ok:
                        break
                home = await self._telemetry.home()
        except TimeoutError as exc:
            raise LinkTimeout(f"{self.vehicle_id}: connected, but no global position within {timeout_s:.0f} s; "
                              "wait for a GPS fix (or check the GPS) and connect again",
                              result="NO_GLOBAL_POSITION") from exc
        self.home = GeoPoint(home.latitude_deg, home.longitude_deg, home.absolute_altitude_m)

    async def _collect_texts(self) -> None:
        assert self._telemetry is not None
        async for text in self._telemetry.subscribe_status_text():
            self._texts.add(text.text, int(text.type))

    def vehicle_says(self, within_s: float = 10.0) -> str:
        """The vehicle's latest STATUSTEXT of the last ``within_s`` seconds ('' when none)."""
        return self._texts.latest(within_s)

    async def _says(self, mark: float) -> str:
        """' Vehicle says: ...' with the texts that came after ``mark`` (the command's send time), or ''."""
        text = await self._texts.reason(mark, self.timeouts.reason_s)
        return f" Vehicle says: {text!r}." if text else ""

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        self._tasks.clear()
        for plugin in (self._action, self._mission, self._telemetry):
            destroy = getattr(plugin, "destroy", None)
            if destroy is not None:
                destroy()
        self._action = self._mission = self._telemetry = None
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None
        self.state = LinkState.CLOSED

    def _require(self, plugin: T | None) -> T:
        if plugin is None or self.state != LinkState.CONNECTED:
            raise LinkError(f"{self.vehicle_id}: not connected; call connect() first", result="NOT_CONNECTED")
        return plugin

    # ------------------------------------------------------------------ mission
    def _upload_timeout(self, n: int) -> float:
        return self.timeouts.upload_base_s + self.timeouts.upload_per_item_s * n

    async def upload_mission(self, mission: Mission, verify: bool = True) -> None:
        """Upload with MissionRaw, then (``verify``) download and compare (a mismatch clears the vehicle),
        then set the current item to 0 (PX4 keeps its current item when the same mission comes again)."""
        plugin = self._require(self._mission)
        raw = to_raw_items(mission)
        self._spray_table = None  # from here on the vehicle may hold either mission
        self._finished = False
        await self._mission_call(lambda: plugin.upload_mission(raw), "upload", self._upload_timeout(len(raw)), raw)
        if verify:
            got = await self._mission_call(plugin.download_mission, "verify download", self._upload_timeout(len(raw)))
            problem = items_differ(raw, list(got))
            if problem is not None:
                self._uploaded = None
                with contextlib.suppress(LinkError):
                    await self._mission_call(plugin.clear_mission, "clear", self.timeouts.command_s)
                raise MissionRejected(f"{self.vehicle_id}: the mission read back is not the one sent ({problem}); "
                                      "the vehicle's mission was cleared, upload again", result="VERIFY_MISMATCH")
        await self._mission_call(lambda: plugin.set_current_mission_item(0), "set current item 0",
                                 self.timeouts.command_s)
        if verify:
            self._adopt(raw)

    async def download_mission(self) -> Mission:
        plugin = self._require(self._mission)
        got = list(await self._mission_call(plugin.download_mission, "download", self._upload_timeout(2000)))
        # The vehicle still holds (or holds again) the mission we uploaded: its sprayer items are known.
        if self._uploaded is not None and items_differ(self._uploaded, got) is None:
            self._adopt(self._uploaded)
        else:
            self._spray_table = None
        home = self.home or GeoPoint(NAN, NAN)
        return Mission(self.vehicle_id, "uav", home, tuple(from_raw_item(r) for r in got))

    async def remember_mission(self, mission: Mission) -> bool:
        """After a restart of this link: the mission uploaded before; True when the vehicle still holds it
        (then its sprayer items are known again)."""
        self._uploaded = to_raw_items(mission)
        await self.download_mission()
        return self._spray_table is not None

    async def clear_mission(self) -> None:
        plugin = self._require(self._mission)
        self._spray_table = None
        await self._mission_call(plugin.clear_mission, "clear", self.timeouts.command_s)

    def _adopt(self, raw: list[RawItem]) -> None:
        self._uploaded = raw
        self._spray_table = sprayer_table(raw, self.sprayer_actuator, self.sprayer_servo_channel)

    def sprayer_inferred(self, state: VehicleState) -> bool:
        """Whether the sprayer is on, inferred from the mission and its progress (MAVSDK has no sprayer telemetry).

        On only while the vehicle is armed in MISSION mode flying the mission this link uploaded
        and verified (same item count), and the last sprayer item before the current one switched
        it on (at the end of the mission: the last sprayer item's state; the planner's missions end
        off). Off otherwise: in HOLD, RTL, LAND, or for a mission the link did not upload and
        verify (unknown). PX4 itself leaves the actuator where the mission left it when the mode
        changes; this is what the ground station reports, not a measurement.
        """
        table = self._spray_table
        if table is None or state.mode != "MISSION" or not state.armed or state.mission_count != len(table) - 1:
            return False
        if self._finished or state.mission_current >= state.mission_count:
            self._finished = True  # MAVSDK may show the last waypoint again after the end: still finished
            return table[-1]
        return 0 <= state.mission_current < len(table) and table[state.mission_current]

    async def _mission_call(self, call: Callable[[], Awaitable[T]], what: str, timeout_s: float,
                            items: list[RawItem] | None = None) -> T:
        for attempt in range(self.timeouts.busy_retries + 1):
            mark = time.monotonic()
            try:
                return await asyncio.wait_for(call(), timeout_s)
            except MissionRawError as exc:
                if exc.result == MissionRawResult.BUSY and attempt < self.timeouts.busy_retries:
                    await asyncio.sleep(self.timeouts.busy_wait_s)
                    continue
                raise await self._mission_error(what, exc, mark, items) from exc
            except TimeoutError as exc:
                raise LinkTimeout(f"{self.vehicle_id}: mission {what} got no answer within {timeout_s:.0f} s; "
                                  "check the link and retry", result="TIMEOUT") from exc
        raise AssertionError("unreachable")

    async def _mission_error(self, what: str, exc: MissionRawError, mark: float,
                             items: list[RawItem] | None = None) -> LinkError:
        result = exc.result
        if result == MissionRawResult.NO_SYSTEM:
            return LinkTimeout(f"{self.vehicle_id}: mission {what}: the vehicle is gone (no heartbeat); "
                               "check the link", result=result.name)
        says = await self._says(mark)
        if result == MissionRawResult.TIMEOUT:
            return LinkTimeout(f"{self.vehicle_id}: mission {what} timed out: the link to the vehicle was lost "
                               f"or too lossy.{says} The vehicle keeps its previous mission; check the "
                               "radio link and upload again", result=result.name)
        advice = _MISSION_ADVICE.get(result, "check the vehicle's messages and retry")
        if result == MissionRawResult.UNSUPPORTED and items is not None and (cause := unsupported_items(items)):
            advice = f"{cause}; fix the plan and upload again"
        kept = " The vehicle keeps its previous mission." if items is not None else ""
        return MissionRejected(f"{self.vehicle_id}: the vehicle refused the mission {what} ({result.name}).{says} "
                               f"Reason: {advice}.{kept}", result=result.name)

    # ------------------------------------------------------------------ commands
    async def _action_call(self, call: Callable[[], Awaitable[T]], what: str) -> T:
        for attempt in range(self.timeouts.busy_retries + 1):
            mark = time.monotonic()
            try:
                return await asyncio.wait_for(call(), self.timeouts.command_s)
            except ActionError as exc:
                if exc.result == ActionResult.BUSY and attempt < self.timeouts.busy_retries:
                    await asyncio.sleep(self.timeouts.busy_wait_s)
                    continue
                raise await self._action_error(what, exc, mark) from exc
            except MissionRawError as exc:  # start / pause go through mission_raw
                raise await self._mission_error(what, exc, mark) from exc
            except TimeoutError as exc:
                raise LinkTimeout(f"{self.vehicle_id}: {what} got no answer within {self.timeouts.command_s:.0f} s; "
                                  "check the link", result="TIMEOUT") from exc
        raise AssertionError("unreachable")

    async def _action_error(self, what: str, exc: ActionError, mark: float) -> LinkError:
        result = exc.result
        if result in (ActionResult.TIMEOUT, ActionResult.NO_SYSTEM, ActionResult.CONNECTION_ERROR):
            return LinkTimeout(f"{self.vehicle_id}: {what} was not answered ({result.name}); the vehicle may be "
                               "out of range; check the link and retry", result=result.name)
        return CommandDenied(f"{self.vehicle_id}: the vehicle refused to {what} ({result.name}).{await self._says(mark)} "
                             "Fix what it names (GPS fix, battery, mode, landed state) and retry", result=result.name)

    async def arm(self) -> None:
        action = self._require(self._action)
        await self._action_call(action.arm, "arm")

    async def disarm(self) -> None:
        action = self._require(self._action)
        await self._action_call(action.disarm, "disarm")

    async def takeoff(self, altitude_m: float) -> None:
        if not (math.isfinite(altitude_m) and altitude_m > 0):
            raise LinkError(f"{self.vehicle_id}: takeoff altitude {altitude_m} m must be > 0", result="INVALID_ARGUMENT")
        action = self._require(self._action)
        await self._action_call(lambda: action.set_takeoff_altitude(float(altitude_m)), "set the takeoff altitude")
        await self._action_call(action.takeoff, "take off")

    async def start_mission(self) -> None:
        """Switch to MISSION and see it in the heartbeat; retry while PX4 says Mission is "currently not
        available" (re-arming when PX4 disarmed itself meanwhile), else raise with PX4's refusal."""
        plugin = self._require(self._mission)
        telemetry = self._require(self._telemetry)
        was_armed = await self._latest(telemetry.armed, False)
        was_mission = feeds.mode(await self._latest(telemetry.flight_mode, 0))["mode"] == "MISSION"
        self._finished = False
        deadline = time.monotonic() + self.timeouts.mode_s
        while True:
            mark = time.monotonic()
            refusal: LinkError | None = None
            try:
                await self._action_call(plugin.start_mission, "start the mission")
            except (CommandDenied, MissionRejected) as exc:
                refusal = exc
            retry = _NOT_AVAILABLE in self._texts_since(mark)
            if refusal is None and not retry:
                settle_s = self.timeouts.settle_s if was_mission else 0.0
                retry = not await self._mission_mode_seen(telemetry, mark, was_armed, deadline, settle_s)
                if not retry:
                    return
            texts = self._texts_since(mark)
            if _NOT_AVAILABLE in texts and time.monotonic() < deadline:
                log.info("%s: %s; retrying the start", self.vehicle_id, texts)
                await asyncio.sleep(self.timeouts.busy_wait_s)
                if was_armed and not await self._latest(telemetry.armed, True):
                    log.warning("%s: PX4 disarmed itself while Mission was unavailable; arming again", self.vehicle_id)
                    await self.arm()
                continue
            if refusal is not None:
                raise refusal
            raise await self._mode_not_seen(telemetry, mark)

    async def _mission_mode_seen(self, telemetry: TelemetryAsync, mark: float, was_armed: bool,
                                 deadline: float, settle_s: float) -> bool:
        """MISSION mode (and armed, when it was) held ``settle_s`` with no "not available" since ``mark``
        (``settle_s`` 0 when the mode was another before: the switch itself is the answer)."""
        since = None
        while time.monotonic() < deadline:
            if _NOT_AVAILABLE in self._texts_since(mark) or _SELF_DISARMED in self._texts_since(mark):
                return False
            mode = feeds.mode(await self._latest(telemetry.flight_mode, 0))["mode"]
            ok = mode == "MISSION" and (not was_armed or await self._latest(telemetry.armed, False))
            now = time.monotonic()
            since = (since or now) if ok else None
            if since is not None and now - since >= settle_s:
                return True
            await asyncio.sleep(0.05)
        return False

    async def _mode_not_seen(self, telemetry: TelemetryAsync, mark: float) -> LinkError:
        mode = feeds.mode(await self._latest(telemetry.flight_mode, 0))["mode"]
        armed = await self._latest(telemetry.armed, False)
        return CommandDenied(f"{self.vehicle_id}: the vehicle did not enter MISSION mode within "
                             f"{self.timeouts.mode_s:.0f} s (it reports {mode}, {'armed' if armed else 'disarmed'})."
                             f"{await self._says(mark)} Check the mission and the vehicle's messages, then start "
                             "again", result="MODE_NOT_CONFIRMED")

    def _texts_since(self, mark: float) -> str:
        return " / ".join(t.text for t in self._texts.since(mark))

    async def _latest(self, getter: Callable[[], Awaitable[Any]], default: Any) -> Any:
        """MAVSDK's latest value of a telemetry topic (``default`` when it has none yet)."""
        try:
            return await asyncio.wait_for(getter(), 2.0)
        except Exception:
            return default

    async def pause(self) -> None:
        plugin = self._require(self._mission)
        await self._action_call(plugin.pause_mission, "pause (hold)")

    async def resume(self) -> None:
        await self.start_mission()

    async def return_to_launch(self) -> None:
        action = self._require(self._action)
        await self._action_call(action.return_to_launch, "return to launch")

    async def land(self) -> None:
        action = self._require(self._action)
        await self._action_call(action.land, "land")

    async def abort(self) -> None:
        """Return to launch; land where it is when RTL is refused."""
        try:
            await self.return_to_launch()
        except CommandDenied:
            await self.land()

    # ------------------------------------------------------------------ telemetry
    async def states(self) -> AsyncIterator[VehicleState]:
        """A :class:`VehicleState` per position update and per link / mode / arming / progress / sprayer change.

        ``sprayer_on`` is inferred (:meth:`sprayer_inferred`), not measured.
        """
        telemetry = self._require(self._telemetry)
        mission = self._require(self._mission)
        latest = await self._snapshot(telemetry)
        changes: asyncio.Queue[dict[str, Any]] = asyncio.Queue()
        plugins = {"telemetry": telemetry, "mission": mission, "system": self._system}
        tasks = feeds.start_feeds(plugins, changes, self.vehicle_id)
        try:
            while True:
                change = await changes.get()
                latest = replace(latest, time_s=time.time(), **change)
                sprayer = self.sprayer_inferred(latest)
                switched = sprayer != latest.sprayer_on
                if switched:
                    latest = replace(latest, sprayer_on=sprayer)
                if switched or feeds.EVENTS.intersection(change):
                    yield latest
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    async def _snapshot(self, telemetry: TelemetryAsync) -> VehicleState:
        """The latest values MAVSDK holds, so the first states are complete."""
        state = VehicleState(self.vehicle_id, "uav", time.time())
        for name, convert in (("flight_mode", feeds.mode), ("armed", feeds.armed), ("battery", feeds.battery)):
            with contextlib.suppress(Exception):
                state = replace(state, **convert(await asyncio.wait_for(getattr(telemetry, name)(), 2.0)))
        return state

    async def mission_progress(self) -> AsyncIterator[VehicleState]:
        """Mission progress as states (``mission_current`` of ``mission_count``)."""
        mission = self._require(self._mission)
        async for progress in mission.subscribe_mission_progress():
            yield VehicleState(self.vehicle_id, "uav", time.time(), mission_current=progress.current,
                               mission_count=progress.total)

    async def set_rate_position(self, rate_hz: float) -> None:
        telemetry = self._require(self._telemetry)
        await self._action_call(lambda: telemetry.set_rate_position(rate_hz), "set the position rate")
