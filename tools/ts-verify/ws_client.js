#!/usr/bin/env node
// A Foxglove WebSocket client with the official client side of the protocol: connects to a
// server (gr_foxglove_bridge, or any Foxglove WebSocket server), subscribes to the advertised
// channels and decodes every message the way the Foxglove app does for ROS 2 data: CDR with a
// ros2msg schema, parsed with @foxglove/rosmsg and decoded with @foxglove/rosmsg2-serialization.
//
// usage: node ws_client.js URL [--topic TOPIC]... [--messages N] [--timeout S] [--channels]
//   URL          ws://127.0.0.1:8765
//   --topic      subscribe only to these topics (repeatable; default: every advertised channel)
//   --messages   exit 0 once N messages in total have been decoded (default: run until killed)
//   --timeout    exit 1 after S seconds (default 60)
//   --channels   print the first advertisement and exit 0, subscribing to nothing:
//                {"event": "advertise", "channels": [{"topic", "encoding", "schemaName", "schemaEncoding"}]}
//
// Prints one JSON document per line on stdout, in the order events happen:
//   {"event": "serverInfo", "name", "capabilities", "subprotocol"}
//   {"event": "subscribed", "topic", "schemaName", "encoding", "schemaEncoding"}
//   {"event": "message", "topic", "schemaName", "logTime": "<ns>", "message": <decoded>}
// A channel that is not cdr + ros2msg, a schema that does not parse or a message that does not
// decode ends the client with exit code 1 and a one-line message on stderr.
//
// The client offers the subprotocol of @foxglove/ws-protocol ("foxglove.websocket.v1") and the
// one the foxglove-sdk server accepts ("foxglove.sdk.v1"); the server picks one.
"use strict";

const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const WebSocket = require("ws");

const SUBPROTOCOLS = [FoxgloveClient.SUPPORTED_SUBPROTOCOL, "foxglove.sdk.v1"];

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

function parseArgs(argv) {
  const args = { url: undefined, topics: [], messages: Infinity, timeout: 60, channels: false };
  for (let i = 0; i < argv.length; i++) {
    const arg = argv[i];
    if (arg === "--topic") {
      args.topics.push(argv[++i]);
    } else if (arg === "--messages") {
      args.messages = Number(argv[++i]);
    } else if (arg === "--timeout") {
      args.timeout = Number(argv[++i]);
    } else if (arg === "--channels") {
      args.channels = true;
    } else if (args.url === undefined && !arg.startsWith("--")) {
      args.url = arg;
    } else {
      throw new Error(`unknown argument ${arg}`);
    }
  }
  if (args.url === undefined || !(args.messages > 0) || !(args.timeout > 0)) {
    throw new Error("usage: node ws_client.js URL [--topic TOPIC]... [--messages N] [--timeout S] [--channels]");
  }
  return args;
}

function emit(record) {
  process.stdout.write(JSON.stringify(record) + "\n");
}

function run(args) {
  return new Promise((resolve, reject) => {
    const ws = new WebSocket(args.url, SUBPROTOCOLS);
    const client = new FoxgloveClient({ ws });
    const bySubscription = new Map(); // subscription id -> { topic, schemaName, reader }
    let received = 0;
    const timer = setTimeout(() => finish(new Error(`timed out after ${args.timeout} s (${received} messages)`)),
      args.timeout * 1000);

    function finish(error) {
      clearTimeout(timer);
      client.close();
      if (error) {
        reject(error);
      } else {
        resolve(0);
      }
    }

    client.on("error", (err) => finish(new Error(`connection error: ${err.message ?? err}`)));
    client.on("close", (event) => finish(new Error(`connection closed (${event.code ?? "?"})`)));
    client.on("serverInfo", (info) => {
      emit({ event: "serverInfo", name: info.name, capabilities: info.capabilities, subprotocol: ws.protocol });
    });
    client.on("advertise", (channels) => {
      if (args.channels) {
        emit({ event: "advertise", channels: channels.map(({ topic, encoding, schemaName, schemaEncoding }) =>
          ({ topic, encoding, schemaName, schemaEncoding })) });
        finish();
        return;
      }
      for (const channel of channels) {
        if (args.topics.length > 0 && !args.topics.includes(channel.topic)) {
          continue;
        }
        if (channel.encoding !== "cdr" || channel.schemaEncoding !== "ros2msg") {
          finish(new Error(`${channel.topic}: encoding ${channel.encoding} / schema ${channel.schemaEncoding}, ` +
            "not cdr / ros2msg"));
          return;
        }
        let reader;
        try {
          reader = new MessageReader(parse(channel.schema, { ros2: true }));
        } catch (err) {
          finish(new Error(`${channel.topic}: the ros2msg schema of ${channel.schemaName} does not parse: ${err.message}`));
          return;
        }
        const id = client.subscribe(channel.id);
        bySubscription.set(id, { topic: channel.topic, schemaName: channel.schemaName, reader });
        emit({ event: "subscribed", topic: channel.topic, schemaName: channel.schemaName,
          encoding: channel.encoding, schemaEncoding: channel.schemaEncoding });
      }
    });
    client.on("message", ({ subscriptionId, timestamp, data }) => {
      const sub = bySubscription.get(subscriptionId);
      if (sub === undefined) {
        return;
      }
      let decoded;
      try {
        decoded = sub.reader.readMessage(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
      } catch (err) {
        finish(new Error(`a message on ${sub.topic} does not decode: ${err.message}`));
        return;
      }
      emit({ event: "message", topic: sub.topic, schemaName: sub.schemaName, logTime: String(timestamp),
        message: plain(decoded) });
      received += 1;
      if (received >= args.messages) {
        finish();
      }
    });
  });
}

let args;
try {
  args = parseArgs(process.argv.slice(2));
} catch (err) {
  process.stderr.write(`ws_client: ${err.message}\n`);
  process.exit(2);
}
run(args).then(
  (code) => {
    process.exitCode = code;
  },
  (err) => {
    process.stderr.write(`ws_client: ${String(err.message ?? err).split("\n")[0]}\n`);
    process.exitCode = 1;
  },
);
