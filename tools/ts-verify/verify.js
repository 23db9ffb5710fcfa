#!/usr/bin/env node
// Independent check of grstab bags with the TypeScript stack Foxglove uses.
//
// usage: node verify.js PATH...   (PATH: a .mcap file, or a bag directory: all its *.mcap files)
//
// Each file is opened through its summary index (McapIndexedReader: footer, summary offsets, chunk
// indexes, statistics); every message is read back through the chunk indexes with CRC validation and
// decoded with @foxglove/rosmsg2-serialization from the ros2msg schema stored in the file
// (@foxglove/rosmsg). Prints one JSON document on stdout:
//   {"files": [{"path", "profile", "library", "chunks", "metadata": [names],
//               "topics": {topic: {"type", "encoding", "schema_encoding", "qos", "type_hash", "count"}}}],
//    "topics": {topic: {"type", "count", "last": <last decoded message>}}, "message_count": N}
// and exits 1 with a one-line message on stderr when a file cannot be read or a message does not
// decode, or when the decoded counts differ from the file's statistics.
"use strict";

const fs = require("fs");
const path = require("path");
const { McapIndexedReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const { loadDecompressHandlers } = require("@mcap/support");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");

const textDecoder = new TextDecoder();

function mcapFiles(target) {
  if (fs.statSync(target).isDirectory()) {
    return fs
      .readdirSync(target)
      .filter((name) => name.endsWith(".mcap"))
      .sort((a, b) => a.localeCompare(b, "en", { numeric: true }))
      .map((name) => path.join(target, name));
  }
  return [target];
}

// JSON for decoded messages: typed arrays as arrays, 64-bit integers as numbers when exact.
function plain(value) {
  if (typeof value === "bigint") {
    return Number.isSafeInteger(Number(value)) ? Number(value) : value.toString();
  }
  if (ArrayBuffer.isView(value)) {
    return Array.from(value, plain);
  }
  if (Array.isArray(value)) {
    return value.map(plain);
  }
  if (value !== null && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

async function verifyFile(file, decompressHandlers, totals) {
  const handle = await fs.promises.open(file, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle),
      decompressHandlers,
    });
    if (reader.header.profile !== "ros2") {
      throw new Error(`profile is ${JSON.stringify(reader.header.profile)}, not "ros2"`);
    }
    if (reader.statistics === undefined) {
      throw new Error("the summary has no statistics record");
    }
    const readers = new Map();
    const topics = {};
    for (const channel of reader.channelsById.values()) {
      const schema = reader.schemasById.get(channel.schemaId);
      if (schema === undefined || schema.encoding !== "ros2msg" || channel.messageEncoding !== "cdr") {
        throw new Error(`topic ${channel.topic} is not cdr with a ros2msg schema`);
      }
      if (!readers.has(schema.id)) {
        readers.set(schema.id, new MessageReader(parse(textDecoder.decode(schema.data), { ros2: true })));
      }
      topics[channel.topic] = {
        type: schema.name,
        encoding: channel.messageEncoding,
        schema_encoding: schema.encoding,
        qos: channel.metadata.get("offered_qos_profiles") ?? null,
        type_hash: channel.metadata.get("topic_type_hash") ?? null,
        count: 0,
      };
    }
    let previousLogTime = -1n;
    for await (const message of reader.readMessages({ validateCrcs: true })) {
      const channel = reader.channelsById.get(message.channelId);
      let decoded;
      try {
        decoded = readers.get(channel.schemaId).readMessage(message.data);
      } catch (err) {
        throw new Error(`a message on ${channel.topic} at log time ${message.logTime} does not decode: ${err.message}`);
      }
      if (message.logTime < previousLogTime) {
        throw new Error("messages are not in log-time order");
      }
      previousLogTime = message.logTime;
      topics[channel.topic].count += 1;
      const total = (totals[channel.topic] ??= { type: topics[channel.topic].type, count: 0, last: null });
      total.count += 1;
      total.last = plain(decoded);
    }
    for (const channel of reader.channelsById.values()) {
      const expected = Number(reader.statistics.channelMessageCounts.get(channel.id) ?? 0n);
      if (topics[channel.topic].count !== expected) {
        throw new Error(`${channel.topic}: decoded ${topics[channel.topic].count} messages, statistics say ${expected}`);
      }
    }
    const metadata = [];
    for await (const record of reader.readMetadata()) {
      metadata.push(record.name);
    }
    return {
      path: file,
      profile: reader.header.profile,
      library: reader.header.library,
      chunks: reader.chunkIndexes.length,
      metadata,
      topics,
    };
  } finally {
    await handle.close();
  }
}

async function main(argv) {
  if (argv.length === 0) {
    process.stderr.write("usage: node verify.js PATH...  (.mcap files or bag directories)\n");
    return 2;
  }
  const decompressHandlers = await loadDecompressHandlers();
  const totals = {};
  const files = [];
  for (const target of argv) {
    for (const file of mcapFiles(target)) {
      try {
        files.push(await verifyFile(file, decompressHandlers, totals));
      } catch (err) {
        process.stderr.write(`ts-verify: ${file}: ${String(err.message ?? err).split("\n")[0]}\n`);
        return 1;
      }
    }
  }
  const messageCount = Object.values(totals).reduce((sum, t) => sum + t.count, 0);
  process.stdout.write(JSON.stringify({ files, topics: totals, message_count: messageCount }) + "\n");
  return 0;
}

main(process.argv.slice(2)).then(
  (code) => {
    process.exitCode = code;
  },
  (err) => {
    process.stderr.write(`ts-verify: ${String(err.message ?? err).split("\n")[0]}\n`);
    process.exitCode = 1;
  },
);
