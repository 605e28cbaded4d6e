"""The shared MAVLink mission protocol (groundstation.protocol): the rules both the ASV link and the mock ASV use.

Messages are packed and parsed by pymavlink's real codec, so a field that does not survive the wire fails here.
"""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from groundstation.links.asv_wire import same_item
from groundstation.model import GeoPoint, MavCmd, MavFrame, MissionItem
from groundstation.protocol import mission as mp
from groundstation.protocol.mission_items import (as_item_int, as_legacy_item, download_frame, frame_class, home_item,
                                                   item_from_wire, item_to_wire, sanity_check)

SUPPORTED = frozenset({16, 20, 93, 183})


def wire(msg: mav.MAVLink_message) -> mav.MAVLink_message:
    """``msg`` packed and parsed back, as the other end receives it."""
    codec = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    parsed = codec.decode(bytearray(msg.pack(codec)))
    assert parsed.get_type() == msg.get_type()
    return parsed


@given(lat=st.floats(-90, 90), lon=st.floats(-180, 180), alt=st.floats(-100, 1000),
       frame=st.sampled_from([int(MavFrame.GLOBAL_INT), int(MavFrame.GLOBAL_RELATIVE_ALT_INT)]))
def test_an_item_survives_the_wire_both_ways_and_as_a_legacy_item(lat: float, lon: float, alt: float,
                                                                   frame: int) -> None:
    item = MissionItem(int(MavCmd.NAV_WAYPOINT), frame, 0.0, 2.0, 0.0, math.nan, lat, lon, alt)
    sent = wire(item_to_wire(item, 3, (1, 1)))
    assert (sent.seq, sent.target_system, sent.mission_type) == (3, 1, mav.MAV_MISSION_TYPE_MISSION)
    assert same_item(item, item_from_wire(sent))
    legacy = wire(as_legacy_item(sent, (255, 190), frame_class(frame), 0))       # float degrees (float32)
    back = item_from_wire(legacy)
    assert math.isclose(back.lat_deg, lat, abs_tol=1e-5) and math.isclose(back.lon_deg, lon, abs_tol=1e-5)
    again = as_item_int(legacy)
    assert abs(again.x - sent.x) <= 100 and abs(again.y - sent.y) <= 200   # float32 degrees: ~1 cm


def test_nan_is_sent_as_zero_except_a_waypoints_yaw_and_the_vehicle_refuses_it_elsewhere() -> None:
    servo = MissionItem(int(MavCmd.DO_SET_SERVO), int(MavFrame.MISSION), 9.0, 1900.0)    # params 3-7 NaN
    sent = wire(item_to_wire(servo, 1, (1, 1)))
    assert (sent.param3, sent.param4, sent.x, sent.z) == (0.0, 0.0, 0, 0.0)
    assert sanity_check(sent, SUPPORTED) == mav.MAV_MISSION_ACCEPTED
    raw = mav.MAVLink_mission_item_int_message(1, 1, 1, 2, 183, 0, 1, 9, 1900, math.nan, 0, 0, 0, 0, 0)
    assert sanity_check(wire(raw), SUPPORTED) == mav.MAV_MISSION_INVALID_PARAM3
    waypoint = MissionItem(int(MavCmd.NAV_WAYPOINT), int(MavFrame.GLOBAL_INT), 0, 0, 0, math.nan, 41.0, -8.7, 0)
    sent = wire(item_to_wire(waypoint, 1, (1, 1)))
    assert math.isnan(sent.param4) and sanity_check(sent, SUPPORTED) == mav.MAV_MISSION_ACCEPTED


def test_the_vehicle_refuses_a_position_outside_the_globe_a_local_frame_and_an_unknown_command() -> None:
    def check(command: int, frame: int, lat: float) -> int:
        item = MissionItem(command, frame, 0, 0, 0, 0, lat, 0.0, 0.0)
        return sanity_check(wire(item_to_wire(item, 1, (1, 1))), SUPPORTED)

    assert check(16, int(MavFrame.GLOBAL_INT), 91.0) == mav.MAV_MISSION_INVALID_PARAM5_X
    assert check(16, int(MavFrame.MISSION), 10.0) == mav.MAV_MISSION_UNSUPPORTED_FRAME
    assert check(20, int(MavFrame.MISSION), 0.0) == mav.MAV_MISSION_ACCEPTED      # RTL has no position
    assert check(93, int(MavFrame.MISSION), 0.0) == mav.MAV_MISSION_ACCEPTED      # nor has NAV_DELAY
    assert check(17, int(MavFrame.GLOBAL_INT), 10.0) == mav.MAV_MISSION_UNSUPPORTED


def test_frames_download_as_ardupilot_reports_them() -> None:
    assert [frame_class(f) for f in (0, 3, 5, 6, 10, 11, 2)] == [0, 3, 0, 3, 10, 10, 2]
    assert download_frame(int(MavCmd.DO_SET_SERVO), int(MavFrame.MISSION)) == 0     # a DO item: frame 0
    assert download_frame(int(MavCmd.NAV_WAYPOINT), int(MavFrame.GLOBAL_RELATIVE_ALT_INT)) == 3
    home = wire(item_to_wire(home_item(GeoPoint(41.179, -8.715, 3.0)), 0, (0, 0)))
    assert (home.command, home.x, home.y, home.z) == (16, 411790000, -87150000, 3.0)


def test_a_receipt_takes_each_item_once_in_order() -> None:
    def item(seq: int) -> mav.MAVLink_message:
        return wire(item_to_wire(home_item(GeoPoint(41.0, -8.0)), seq, (1, 1)))

    receipt = mp.Receipt(3)
    assert receipt.take(item(1)) == mav.MAV_MISSION_INVALID_SEQUENCE and receipt.next_seq == 0
    assert receipt.take(item(0)) == mp.ACCEPTED
    assert receipt.take(item(0)) == mav.MAV_MISSION_INVALID_SEQUENCE                # a duplicate
    assert not receipt.expects(wire(mp.request_message((1, 1), 1)))                 # not an item
    assert receipt.take(item(1)) == mp.ACCEPTED and receipt.take(item(2)) == mp.ACCEPTED
    assert receipt.complete and receipt.take(item(3)) == mav.MAV_MISSION_INVALID_SEQUENCE
    assert [m.seq for m in receipt.items] == [0, 1, 2]
    assert mp.Receipt(0).complete
    assert [mp.in_sequence(s, 3) for s in (-1, 0, 2, 3)] == [False, True, True, False]


def test_what_each_ack_means_to_the_uploader() -> None:
    assert mp.upload_ack(mav.MAV_MISSION_ACCEPTED, last_item_sent=True) is mp.UploadAck.DONE
    assert mp.upload_ack(mav.MAV_MISSION_ACCEPTED, last_item_sent=False) is mp.UploadAck.EARLY
    assert mp.upload_ack(mav.MAV_MISSION_INVALID_SEQUENCE, last_item_sent=False) is mp.UploadAck.DUPLICATE
    assert mp.upload_ack(mav.MAV_MISSION_ERROR, last_item_sent=True) is mp.UploadAck.AMBIGUOUS
    assert mp.upload_ack(mav.MAV_MISSION_ERROR, last_item_sent=False) is mp.UploadAck.REFUSED
    assert mp.upload_ack(mav.MAV_MISSION_NO_SPACE, last_item_sent=True) is mp.UploadAck.REFUSED
    err = mp.rejected("asv1", mav.MAV_MISSION_NO_SPACE, "upload")
    assert err.result == "NO_SPACE" and "split the mission" in str(err) and "keeps its previous" in str(err)
    assert mp.result_code(mp.result_name(mav.MAV_MISSION_DENIED)) == mav.MAV_MISSION_DENIED
    assert mp.result_name(250) == "RESULT_250"


def test_messages_carry_the_mission_type_and_their_target() -> None:
    for msg in (mp.count_message((1, 1), 4), mp.request_list_message((1, 1)), mp.ack_message((1, 1), 0),
                mp.clear_all_message((1, 1)), mp.request_message((1, 1), 2, legacy=True)):
        got = wire(msg)
        assert (got.target_system, got.target_component) == (1, 1) and mp.is_mission_type(got)
        assert mp.sender(got) == (255, 190)
    assert wire(mp.request_message((1, 1), 2)).get_type() == "MISSION_REQUEST_INT"
    assert wire(mp.request_message((1, 1), 2, legacy=True)).get_type() == "MISSION_REQUEST"
