"""snake_control.campaign.bag: a trial's rosbag2 MCAP bag, read back by an independent reader."""

from __future__ import annotations

from pathlib import Path

import yaml


def test_a_bag_reads_back_with_an_independent_reader(tmp_path: Path) -> None:
    """rosbags writes, the mcap package reads: rosbag2 metadata, ros2msg schemas, CDR bytes."""
    from mcap.reader import make_reader

    from snake_control.campaign.bag import TrialBag

    bag = TrialBag(tmp_path / "bags" / "forward_0.4_1",
                   {"valve_states": "std_msgs/msg/UInt8MultiArray",
                    "odom": "nav_msgs/msg/Odometry"})
    payload = bytes.fromhex("000100000000000000000000000600000001000100010000")
    for i in range(5):
        bag.write("valve_states", 10**9 + i * 10**7, payload)
    bag.close()
    bag.write("valve_states", 5 * 10**9, payload)  # after close: dropped
    meta = yaml.safe_load((tmp_path / "bags/forward_0.4_1/metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 5
    files = list((tmp_path / "bags/forward_0.4_1").glob("*.mcap"))
    assert len(files) == 1
    with open(files[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
        assert set(channels) == {"valve_states", "odom"}
        assert schemas[channels["valve_states"].schema_id].name == "std_msgs/msg/UInt8MultiArray"
        assert schemas[channels["odom"].schema_id].encoding == "ros2msg"
        got = [(m.log_time, m.data) for _, _, m in reader.iter_messages()]
    assert [t for t, _ in got] == [10**9 + i * 10**7 for i in range(5)]
    assert all(d == payload for _, d in got)
