"""The conventions of ROS 2's Zenoh middleware (rmw_zenoh_cpp), as plain functions.

Taken from the rmw_zenoh sources (``docs/ros2.md`` names the files, commits and versions):

- **Data key** (``liveliness_utils.cpp``, ``TopicInfo``)::

      <domain>/<topic without its leading slash>/<pkg>::msg::dds_::<Type>_/RIHS01_<sha256>

- **Liveliness tokens** (``liveliness_utils.cpp``, ``Entity``): one per node and one per
  publisher, parts joined by ``/``, every name *mangled* (each ``/`` → ``%``)::

      @ros2_lv/<domain>/<zid>/<node id>/<entity id>/NN/<enclave>/<namespace>/<node name>
      @ros2_lv/<domain>/<zid>/<node id>/<entity id>/MP/<enclave>/<namespace>/<node name>/
          <topic>/<type>/<type hash>/<qos>

  A node's entity id is its node id. ``<qos>`` is ``:``-separated (reliability, durability,
  ``history,depth``, ``deadline s,ns``, ``lifespan s,ns``, ``liveliness,lease s,lease ns``),
  each value left empty where it equals rmw_zenoh's default (``qos.cpp``: reliable,
  volatile, keep last 42, infinite durations, automatic liveliness).
- **GID** of an entity: the 128-bit XXH3 hash of its liveliness key, low 64 bits then high 64
  bits, each little endian (16 bytes, ``RMW_GID_STORAGE_SIZE``).
- **Attachment** of every sample (``attachment_helpers.cpp``, Zenoh's serialisation format):
  the sequence number (int64, from 1, +1 per sample of a publisher), the source time stamp
  (int64, the system clock [ns] at publishing) and the publisher's GID (a sequence: its length
  16 as a LEB128 byte, then the 16 bytes). This is the layout of rmw_zenoh ≥ 0.2.4 on Jazzy and
  of Kilted and Rolling; Jazzy up to 0.2.3 wrote each value after its name as a string.
- **Payload**: the CDR encapsulation header and the message, as an MCAP file holds it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import xxhash

from teachapp.errors import InvalidInputError
from teachapp.live.tap import LiveChannel

ADMIN_SPACE = "@ros2_lv"
NODE_KIND = "NN"
PUBLISHER_KIND = "MP"
GID_BYTES = 16  # RMW_GID_STORAGE_SIZE
MAX_DOMAIN_ID = 232  # ROS 2's largest domain id (ROS_DOMAIN_ID)

# rmw/types.h enum values
RELIABILITY_RELIABLE = 1
DURABILITY_TRANSIENT_LOCAL = 1
DURABILITY_VOLATILE = 2
HISTORY_KEEP_LAST = 1
LIVELINESS_AUTOMATIC = 1
_INFINITE_S, _INFINITE_NS = 9223372036, 854775807  # RMW_DURATION_INFINITE

_ATTACHMENT_HEAD = struct.Struct("<qqB")


@dataclass(frozen=True, slots=True)
class RmwQos:
    """The QoS a publisher declares in its liveliness token (``rmw_qos_profile_t``'s fields)."""

    reliability: int = RELIABILITY_RELIABLE
    durability: int = DURABILITY_VOLATILE
    history: int = HISTORY_KEEP_LAST
    depth: int = 42
    deadline: tuple[int, int] = (_INFINITE_S, _INFINITE_NS)
    lifespan: tuple[int, int] = (_INFINITE_S, _INFINITE_NS)
    liveliness: int = LIVELINESS_AUTOMATIC
    lease: tuple[int, int] = (_INFINITE_S, _INFINITE_NS)

    def keyexpr(self) -> str:
        """The ``<qos>`` part of a token (``qos_to_keyexpr``): defaults left empty."""
        d = _RMW_ZENOH_DEFAULT

        def v(value: int, default: int) -> str:
            return "" if value == default else str(value)

        return ":".join(
            (
                v(self.reliability, d.reliability),
                v(self.durability, d.durability),
                f"{v(self.history, d.history)},{v(self.depth, d.depth)}",
                f"{v(self.deadline[0], d.deadline[0])},{v(self.deadline[1], d.deadline[1])}",
                f"{v(self.lifespan[0], d.lifespan[0])},{v(self.lifespan[1], d.lifespan[1])}",
                f"{v(self.liveliness, d.liveliness)},{v(self.lease[0], d.lease[0])},"
                f"{v(self.lease[1], d.lease[1])}",
            )
        )


_RMW_ZENOH_DEFAULT = RmwQos()
"""rmw_zenoh's default profile (``qos.cpp``), against which a token's QoS is written."""


def channel_qos(channel: LiveChannel) -> RmwQos:
    """The QoS of a channel as a recording offers it (``teachapp.recording.topics``): reliable,
    keep last; latched topics transient local with depth 1, the others volatile with depth 10."""
    if channel.latched:
        return RmwQos(durability=DURABILITY_TRANSIENT_LOCAL, depth=1)
    return RmwQos(durability=DURABILITY_VOLATILE, depth=10)


def mangle(name: str) -> str:
    """A name as a token part: each ``/`` → ``%`` (``mangle_name``)."""
    return name.replace("/", "%")


def dds_type_name(schema_name: str) -> str:
    """``sensor_msgs/msg/JointState`` → ``sensor_msgs::msg::dds_::JointState_``."""
    package, kind, short = schema_name.split("/")
    return f"{package}::{kind}::dds_::{short}_"


def check_domain_id(domain_id: int) -> int:
    """``domain_id`` if it is a ROS 2 domain id (0 … 232); InvalidInputError otherwise."""
    if not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise InvalidInputError(f"ROS domain id must be in 0..{MAX_DOMAIN_ID}, got {domain_id}")
    return domain_id


def data_keyexpr(domain_id: int, channel: LiveChannel, type_hash: str) -> str:
    """The key the samples of ``channel`` are put on (``TopicInfo::topic_keyexpr_``)."""
    topic = channel.topic.strip("/")
    return f"{domain_id}/{topic}/{dds_type_name(channel.schema_name)}/{type_hash}"


@dataclass(frozen=True, slots=True)
class RmwNode:
    """A ROS 2 node as rmw_zenoh names it in the graph."""

    domain_id: int
    zid: str
    """The Zenoh session id (lowercase hex)."""
    name: str = "teachapp"
    namespace: str = "/"
    enclave: str = "/"
    node_id: int = 0

    def _prefix(self, entity_id: int, kind: str) -> str:
        return "/".join(
            (
                ADMIN_SPACE, str(self.domain_id), self.zid, str(self.node_id), str(entity_id),
                kind, mangle(self.enclave), mangle(self.namespace), mangle(self.name),
            )
        )  # fmt: skip

    def node_token(self) -> str:
        """The node's liveliness key (entity id = node id)."""
        return self._prefix(self.node_id, NODE_KIND)

    def publisher_token(
        self, entity_id: int, channel: LiveChannel, type_hash: str, qos: RmwQos
    ) -> str:
        """A publisher's liveliness key."""
        topic = "/".join(
            (mangle(channel.topic), mangle(dds_type_name(channel.schema_name)), mangle(type_hash))
        )
        return f"{self._prefix(entity_id, PUBLISHER_KIND)}/{topic}/{qos.keyexpr()}"


def entity_gid(liveliness_key: str) -> bytes:
    """The 16-byte GID of an entity: XXH3-128 of its liveliness key, low then high 64 bits,
    little endian (``Entity::Entity``)."""
    digest = xxhash.xxh3_128_intdigest(liveliness_key.encode("utf-8"))
    return digest.to_bytes(GID_BYTES, "little")


def encode_attachment(sequence_number: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """The attachment of a sample (``AttachmentData::serialize_to_zbytes``, rmw_zenoh ≥ 0.2.4):
    int64 sequence number, int64 source time stamp [ns], GID as a sequence of 16 bytes."""
    if len(gid) != GID_BYTES:
        raise InvalidInputError(f"a GID has {GID_BYTES} bytes, not {len(gid)}")
    return _ATTACHMENT_HEAD.pack(sequence_number, source_timestamp_ns, GID_BYTES) + gid
