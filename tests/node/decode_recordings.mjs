// Decode every message of teachapp recordings the way Foxglove's open-source app does:
// @mcap/core's indexed reader (CRCs checked, zstd chunks through @foxglove/wasm-zstd),
// @foxglove/rosmsg's ros2msg parser and @foxglove/rosmsg2-serialization's CDR MessageReader.
//
//   node tests/node/decode_recordings.mjs FILE.mcap [FILE.mcap ...]
//
// Prints one JSON object (file -> what was decoded) for the Python test to compare with
// teachapp's own reader; exits 1 with one line per problem on stderr if any message fails.

import { open } from "node:fs/promises";

import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import zstd from "@foxglove/wasm-zstd";
import { McapIndexedReader } from "@mcap/core";

/** An @mcap/core IReadable over a file handle. */
function fileReadable(handle, size) {
  return {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buffer = new Uint8Array(Number(length));
      const { bytesRead } = await handle.read(buffer, 0, buffer.length, Number(offset));
      if (bytesRead !== buffer.length) {
        throw new Error(`short read at ${offset}: ${bytesRead} of ${length} bytes`);
      }
      return buffer;
    },
  };
}

const time = (stamp) => BigInt(stamp.sec) * 1_000_000_000n + BigInt(stamp.nanosec);

async function decodeFile(path, problems) {
  const handle = await open(path, "r");
  try {
    const { size } = await handle.stat();
    const reader = await McapIndexedReader.Initialize({
      readable: fileReadable(handle, size),
      decompressHandlers: { zstd: (data, decompressedSize) => zstd.decompress(data, Number(decompressedSize)) },
    });
    const readers = new Map();
    const out = {
      profile: reader.header.profile,
      topics: {},
      joint_positions: [],
      joint_names: null,
      state_modes: [],
      state_stamps_ns: [],
      waypoints: [],
      waypoint_removals: [],
      events: [],
      robot_description: null,
      tf_static_children: null,
      marker_arrays: 0,
    };
    for (const [id, channel] of reader.channelsById) {
      const schema = reader.schemasById.get(channel.schemaId);
      if (schema === undefined || schema.encoding !== "ros2msg" || channel.messageEncoding !== "cdr") {
        problems.push(`${path}: channel ${channel.topic} is not ros2msg/cdr`);
        continue;
      }
      const definitions = parse(new TextDecoder().decode(schema.data), { ros2: true });
      readers.set(id, new MessageReader(definitions));
      out.topics[channel.topic] = { schema: schema.name, count: 0 };
    }
    for await (const message of reader.readMessages({ validateCrcs: true })) {
      const channel = reader.channelsById.get(message.channelId);
      const messageReader = readers.get(message.channelId);
      if (channel === undefined || messageReader === undefined) {
        problems.push(`${path}: message on unknown channel ${message.channelId}`);
        continue;
      }
      let decoded;
      try {
        decoded = messageReader.readMessage(message.data);
      } catch (error) {
        problems.push(`${path}: ${channel.topic} at ${message.logTime}: ${error.message}`);
        continue;
      }
      if (messageReader.lastReadHadTrailingBytes()) {
        problems.push(`${path}: ${channel.topic} at ${message.logTime}: trailing bytes`);
      }
      out.topics[channel.topic].count += 1;
      switch (channel.topic) {
        case "/joint_states":
          out.joint_names ??= decoded.name;
          out.joint_positions.push(Array.from(decoded.position));
          break;
        case "/teach/state":
          out.state_modes.push(decoded.mode);
          out.state_stamps_ns.push(time(decoded.header.stamp).toString());
          break;
        case "/teach/waypoints":
          out.waypoints.push({ index: decoded.index, label: decoded.label, q: Array.from(decoded.q) });
          break;
        case "/teach/waypoint_removals":
          out.waypoint_removals.push(decoded.index);
          break;
        case "/teach/events":
          out.events.push({ level: decoded.level, name: decoded.name, msg: decoded.msg });
          break;
        case "/robot_description":
          out.robot_description = decoded.data;
          break;
        case "/tf_static":
          out.tf_static_children = decoded.transforms.map((t) => t.child_frame_id);
          break;
        case "/teach/markers":
          out.marker_arrays += 1;
          break;
        default:
          break;
      }
    }
    return out;
  } finally {
    await handle.close();
  }
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node tests/node/decode_recordings.mjs FILE.mcap [FILE.mcap ...]");
  process.exit(2);
}
await zstd.isLoaded;
const problems = [];
const result = {};
for (const path of files) {
  try {
    result[path] = await decodeFile(path, problems);
  } catch (error) {
    problems.push(`${path}: ${error.message}`);
  }
}
for (const problem of problems.slice(0, 50)) {
  console.error(problem);
}
process.stdout.write(JSON.stringify(result));
process.exitCode = problems.length === 0 ? 0 : 1; // not process.exit(): it cuts a piped stdout
