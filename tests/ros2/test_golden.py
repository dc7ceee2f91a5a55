"""The golden file of the Rust message test (``deploy/tests/fixtures/ros2/golden.json``) is what
``rosbags`` writes from the pinned definitions today, and ``rosbags`` agrees with ROS 2 itself:
its REP-2016 hashes of the standard types equal those the ROS 2 wheels ship in
``share/<pkg>/msg/<Type>.json``, and zenoh-ext lays out ``rmw_zenoh``'s attachment as the node
writes it (``deploy/src/ros2/rmw_zenoh.rs``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from zenoh import ext

from .ros_types import CASES, GOLDEN, golden


def test_the_committed_golden_file_is_what_rosbags_writes():
    assert json.loads(GOLDEN.read_text()) == golden(), "run `python tests/ros2/ros_types.py` and commit the file"


def test_rosbags_hashes_equal_the_ros2_wheels():
    share = Path(sys.prefix) / "share"
    checked = 0
    for typename, case in golden().items():
        description = share / f"{typename}.json"
        if not description.is_file():
            continue  # the teams' types have no wheels
        hashes = {h["type_name"]: h["hash_string"] for h in json.loads(description.read_text())["type_hashes"]}
        assert hashes[typename] == case["hash"], typename
        checked += 1
    assert checked == 5, f"{checked} standard types found under {share}: are the ROS 2 wheels installed?"
    assert len(CASES) == 9


def test_the_attachment_layout_is_zenoh_exts():
    gid = bytes([0xAB] * 16)
    ours = (7).to_bytes(8, "little", signed=True) + (0x0102030405060708).to_bytes(8, "little", signed=True) + bytes([16]) + gid
    assert ext.z_serialize((ext.Int64(7), ext.Int64(0x0102030405060708), gid)).to_bytes() == ours
