// Independent check of Groundhog episodes: shares no code with Groundhog.
//
// Every file is read twice with the TypeScript MCAP library (@mcap/core): once record by record
// with CRC validation (McapStreamReader), once through its summary and indexes
// (McapIndexedReader). Every message is parsed as JSON and validated with ajv against the JSON
// Schema embedded in the file; the `episode` and `summary` metadata and the `scenario.toml` and
// `map.txt` attachments must be present.
//
// Usage: node validate.mjs PATH... (files or directories; *.mcap files are checked)
// Prints one line per bad file and a total; exits 1 if any file is bad.
import { readFile, readdir, stat } from "node:fs/promises";
import path from "node:path";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import Ajv2020 from "ajv/dist/2020.js";

const decompressHandlers = await loadDecompressHandlers();

async function* episodeFiles(p) {
  const s = await stat(p);
  if (s.isDirectory()) {
    const entries = (await readdir(p)).sort();
    for (const e of entries) yield* episodeFiles(path.join(p, e));
  } else if (p.endsWith(".mcap")) {
    yield p;
  }
}

function bufferReadable(buf) {
  return {
    size: async () => BigInt(buf.byteLength),
    read: async (offset, size) => buf.subarray(Number(offset), Number(offset + size)),
  };
}

async function check(file) {
  const buf = new Uint8Array(await readFile(file));
  // 1. Linear pass: structure and every CRC.
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(buf);
  let streamMessages = 0;
  for (let rec; (rec = stream.nextRecord()) !== undefined; ) {
    if (rec.type === "Message") streamMessages++;
  }
  if (!stream.done()) throw new Error("the file does not end with a footer and magic (truncated)");
  // 2. Indexed pass: summary, indexes, metadata, attachments, messages against their schemas.
  const reader = await McapIndexedReader.Initialize({ readable: bufferReadable(buf), decompressHandlers });
  const names = [];
  let content = "full";
  for await (const m of reader.readMetadata()) {
    names.push(m.name);
    if (m.name === "episode" && m.metadata.has("content")) content = m.metadata.get("content");
  }
  for (const required of ["episode", "summary"]) {
    if (!names.includes(required)) throw new Error(`metadata '${required}' is missing`);
  }
  const attachments = [];
  for await (const a of reader.readAttachments({ validateCrcs: true })) attachments.push(a.name);
  // A summary-only episode (an imported legacy results file) carries no configuration.
  for (const required of content === "summary-only" ? [] : ["scenario.toml", "map.txt"]) {
    if (!attachments.includes(required)) throw new Error(`attachment '${required}' is missing`);
  }
  const ajv = new Ajv2020({ strict: false, allErrors: true });
  const validators = new Map();
  for (const [id, schema] of reader.schemasById) {
    if (schema.encoding !== "jsonschema") throw new Error(`schema ${schema.name} is not jsonschema`);
    validators.set(id, ajv.compile(JSON.parse(new TextDecoder().decode(schema.data))));
  }
  const decoder = new TextDecoder();
  let count = 0;
  for await (const msg of reader.readMessages({ validateCrcs: true })) {
    const channel = reader.channelsById.get(msg.channelId);
    if (channel.messageEncoding !== "json") throw new Error(`${channel.topic}: encoding ${channel.messageEncoding}`);
    const validate = validators.get(channel.schemaId);
    const value = JSON.parse(decoder.decode(msg.data));
    if (!validate(value)) {
      const err = validate.errors[0];
      throw new Error(`${channel.topic} at log time ${msg.logTime}: ${err.instancePath || "/"} ${err.message}`);
    }
    count++;
  }
  const expected = reader.statistics ? Number(reader.statistics.messageCount) : count;
  if (count !== expected || streamMessages !== expected) {
    throw new Error(`statistics say ${expected} messages, indexed read found ${count}, linear read ${streamMessages}`);
  }
  return count;
}

const args = process.argv.slice(2);
if (args.length === 0) {
  console.error("usage: node validate.mjs PATH...");
  process.exit(2);
}
let ok = 0;
let bad = 0;
let messages = 0;
for (const arg of args) {
  for await (const file of episodeFiles(arg)) {
    try {
      messages += await check(file);
      ok++;
    } catch (err) {
      bad++;
      console.log(`${file}: ${err.message}`);
    }
  }
}
console.log(`${ok} valid, ${bad} invalid (${messages} messages validated against their embedded schemas)`);
process.exit(bad ? 1 : 0);
