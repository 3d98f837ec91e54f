"""RIHS01 type hashes (REP 2011): ours equal rosbags' for every type a recording holds."""

from __future__ import annotations

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from teachapp.live.tap import LIVE_CHANNELS
from teachapp.live.type_hash import type_hash_rihs01

JAZZY = get_typestore(Stores.ROS2_JAZZY)


@pytest.mark.parametrize("channel", LIVE_CHANNELS, ids=lambda c: c.topic)
def test_hash_equals_rosbags_from_the_schema_text(channel) -> None:
    """rosbags parses the channel's schema text (the one the MCAP file embeds) and hashes it
    with its own implementation: the same RIHS01 string as ours."""
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel.schema_text, channel.schema_name))
    assert type_hash_rihs01(channel.schema_name) == store.hash_rihs01(channel.schema_name)


@pytest.mark.parametrize(
    "channel",
    [c for c in LIVE_CHANNELS if not c.schema_name.startswith("teachapp_msgs/")],
    ids=lambda c: c.topic,
)
def test_standard_types_hash_as_in_jazzy(channel) -> None:
    """The standard types' hashes equal those of rosbags' own Jazzy type store: a Jazzy
    subscriber (whose key carries its hash) matches our publisher."""
    assert type_hash_rihs01(channel.schema_name) == JAZZY.hash_rihs01(channel.schema_name)


def test_a_changed_definition_changes_the_hash(monkeypatch: pytest.MonkeyPatch) -> None:
    """The hash follows the definition: one field renamed, another hash (cache cleared)."""
    from teachapp.recording import msgdefs

    name = "teachapp_msgs/msg/WaypointRemoval"
    before = type_hash_rihs01(name)
    real = msgdefs.own_definition
    renamed = real(name).replace("uint32 index", "uint32 number")
    assert renamed != real(name)
    monkeypatch.setattr(msgdefs, "own_definition", lambda t: renamed if t == name else real(t))
    type_hash_rihs01.cache_clear()
    try:
        assert type_hash_rihs01(name) != before
    finally:
        type_hash_rihs01.cache_clear()
