// The official Foxglove ws-protocol client (@foxglove/ws-protocol, subprotocol
// foxglove.websocket.v1) against a cosim Foxglove server: subscribes to every channel as it
// is advertised, counts messages per topic until the server closes the connection, and prints
// one JSON line: {subprotocol, channels: {topic: schemaName}, counts: {topic: n}, statuses,
// errors}. Usage: node client.mjs ws://127.0.0.1:8765 [connect-timeout-s]
import foxglove from "@foxglove/ws-protocol"; // CommonJS: no named exports in Node's ESM
import WebSocket from "ws";

const { FoxgloveClient } = foxglove;
const url = process.argv[2] ?? "ws://127.0.0.1:8765";
const deadline = Date.now() + 1000 * Number(process.argv[3] ?? 60);

const channels = {}; // topic -> schema name
const counts = {}; // topic -> messages
const statuses = []; // the server's status messages ("Unknown channel ID" among them)
const errors = [];
const topicOf = new Map(); // subscription id -> topic

function open() {
  return new Promise((resolve) => {
    const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
    ws.once("open", () => resolve(ws));
    ws.once("error", () => {
      // not listening yet: try again until the deadline
      if (Date.now() > deadline) {
        console.error(`could not connect to ${url}`);
        process.exit(2);
      }
      setTimeout(() => open().then(resolve), 100);
    });
  });
}

const ws = await open();
const client = new FoxgloveClient({ ws });
client.on("advertise", (advertised) => {
  for (const ch of advertised) {
    channels[ch.topic] = ch.schemaName;
    counts[ch.topic] ??= 0;
    topicOf.set(client.subscribe(ch.id), ch.topic);
  }
});
client.on("message", ({ subscriptionId }) => {
  counts[topicOf.get(subscriptionId)] += 1;
});
client.on("status", (s) => statuses.push(s.message));
client.on("error", (e) => errors.push(String(e?.message ?? e)));
client.on("close", () => {
  const out = { subprotocol: ws.protocol, channels, counts, statuses, errors };
  console.log(JSON.stringify(out));
  process.exit(0);
});
