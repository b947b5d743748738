"""cdr_fields decodes every message of a sample bag exactly as rosbags' full deserialisation."""

from pathlib import Path

import pytest
from decoded_fields import FIELDS, get_path, same_value
from rosbags.rosbag2 import Reader

from vehicle_state_estimator.replay import cdr_fields

BAG = Path(__file__).resolve().parents[1] / "bags" / "dlc_80kmh.mcap"


@pytest.mark.skipif(not BAG.exists(), reason="sample bag not present")
def test_every_message_matches_full_deserialisation():
    seen: dict[str, int] = {}
    with Reader(BAG) as reader:
        for connection, _, raw in reader.messages():
            msgtype = connection.msgtype
            fast = cdr_fields.decode(raw, msgtype)
            if msgtype not in FIELDS:
                continue
            assert type(fast).__module__ == cdr_fields.__name__, msgtype  # the fast path ran
            full = cdr_fields._TYPESTORE.deserialize_cdr(raw, msgtype)
            for path in FIELDS[msgtype]:
                mine, ref = get_path(fast, path), get_path(full, path)
                assert same_value(mine, ref), (connection.topic, path, mine, ref)
            seen[msgtype] = seen.get(msgtype, 0) + 1
    assert set(seen) == set(FIELDS), seen  # the bag exercises every fast decoder
    assert seen["geometry_msgs/msg/WrenchStamped"] >= 4 * 7000


def test_short_buffer_falls_back_to_rosbags():
    with pytest.raises(Exception):  # noqa: B017 - rosbags raises its own error types
        cdr_fields.decode(b"\x00\x01\x00\x00\x01", "geometry_msgs/msg/WrenchStamped")
