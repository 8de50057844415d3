// Reads an sna run log with Foxglove's own TypeScript MCAP reader and checks every message.
//
//   node check.mjs LOG.mcap            indexed reading (McapIndexedReader): the log must be whole
//   node check.mjs --stream LOG.mcap   streaming (McapStreamReader): also a truncated log
//
// Every message is decoded with protobufjs from its schema's FileDescriptorSet (as Foxglove
// does, via @mcap/support). Schemas named foxglove.* are compared field by field (name, number,
// type, repeated) with @foxglove/schemas; decoded Foxglove messages are checked for what makes
// Foxglove show nothing or garbage: non-unit quaternions (w = 0), invisible colours (alpha 0),
// non-finite numbers, missing poses, timestamps other than the log time (wall-clock mix-ups),
// inconsistent Grid / PointCloud buffers, degenerate lines and primitives.
//
// Prints one JSON object on stdout. Exit code: 0 no errors, 1 errors found, 2 unreadable file.

import { open, readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers, protobufFromBinaryDescriptor } from "@mcap/support";
import protobufjs from "protobufjs";
import internal from "@foxglove/schemas/internal.js";

const { foxgloveMessageSchemas } = internal;
const MAX_LISTED = 50;
const MAX_SPAN_NS = 7n * 86400n * 1_000_000_000n;

const errors = [];
let errorCount = 0;
const warnings = new Set();
function error(text) {
  errorCount += 1;
  if (errors.length < MAX_LISTED) errors.push(text);
}

// --- schema comparison with @foxglove/schemas ---------------------------------------------

const PRIMITIVE_TO_PROTO = {
  int32: "sfixed32",
  uint32: "fixed32",
  bytes: "bytes",
  string: "string",
  boolean: "bool",
  float64: "double",
};

function protoName(schema) {
  return schema.protoEquivalent ?? `foxglove.${schema.name}`;
}

function numberedFields(schema) {
  // The same numbering rule as @foxglove/schemas' generateProto.
  const explicit = new Set(schema.fields.map((f) => f.protobufFieldNumber).filter((n) => n != null));
  let next = 1;
  return schema.fields.map((f) => {
    if (f.protobufFieldNumber != null) return { ...f, number: f.protobufFieldNumber };
    while (explicit.has(next)) next += 1;
    return { ...f, number: next++ };
  });
}

const comparedTypes = new Set();
function compareSchema(type, reference) {
  const key = type.fullName;
  if (comparedTypes.has(key)) return;
  comparedTypes.add(key);
  const ours = new Map(type.fieldsArray.map((f) => [f.name, f]));
  for (const ref of numberedFields(reference)) {
    const field = ours.get(ref.name);
    const where = `${protoName(reference)}.${ref.name}`;
    if (field == null) {
      warnings.add(`schema ${where}: absent from the logged schema (older foxglove schemas)`);
      continue;
    }
    ours.delete(ref.name);
    field.resolve();
    if (field.id !== ref.number) error(`schema ${where}: field number ${field.id}, expected ${ref.number}`);
    if (Boolean(field.repeated) !== (ref.array != null)) {
      error(`schema ${where}: repeated=${field.repeated}, expected ${ref.array != null}`);
    }
    const t = ref.type;
    if (t.type === "primitive") {
      const expected = PRIMITIVE_TO_PROTO[t.name];
      if (field.type !== expected) error(`schema ${where}: type ${field.type}, expected ${expected}`);
    } else if (t.type === "enum") {
      const rt = field.resolvedType;
      if (!(rt instanceof protobufjs.Enum) || rt.name !== t.enum.protobufEnumName) {
        error(`schema ${where}: type ${field.type}, expected enum ${t.enum.protobufEnumName}`);
      } else {
        for (const v of t.enum.values) {
          if (rt.values[v.name] !== v.value) error(`schema ${where}: enum value ${v.name} != ${v.value}`);
        }
      }
    } else {
      const expected = protoName(t.schema);
      const rt = field.resolvedType;
      const got = rt == null ? field.type : rt.fullName.replace(/^\./, "");
      if (got !== expected) {
        error(`schema ${where}: type ${got}, expected ${expected}`);
      } else if (t.schema.protoEquivalent == null && rt instanceof protobufjs.Type) {
        compareSchema(rt, t.schema);
      }
    }
  }
  for (const name of ours.keys()) error(`schema ${key}.${name}: not a field of @foxglove/schemas`);
}

// --- value checks -------------------------------------------------------------------------

function timestampNs(obj) {
  return BigInt(obj.seconds ?? 0) * 1_000_000_000n + BigInt(obj.nanos ?? 0);
}

function fieldsFit(fields, stride, where) {
  const sizes = { 1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 8: 8 };
  if (fields.length === 0) error(`${where}: no fields`);
  for (const f of fields) {
    const size = sizes[f.type];
    if (size == null) error(`${where}: field ${f.name} has numeric type ${f.type}`);
    else if (f.offset + size > stride) error(`${where}: field ${f.name} exceeds the stride ${stride}`);
  }
}

function checkValue(type, obj, where, ctx) {
  const name = type.fullName;
  if (name === ".google.protobuf.Timestamp") {
    if (!(obj.nanos >= 0 && obj.nanos < 1e9)) error(`${where}: nanos ${obj.nanos} out of range`);
    const ns = timestampNs(obj);
    if (ns !== ctx.logTime) error(`${where}: timestamp ${ns} != log time ${ctx.logTime}`);
    return;
  }
  if (!ctx.foxglove) return;
  for (const field of type.fieldsArray) {
    const value = obj[field.name];
    const at = `${where}.${field.name}`;
    const rt = field.resolvedType;
    if (rt instanceof protobufjs.Type) {
      if (field.repeated) value.forEach((v, i) => checkValue(rt, v, `${at}[${i}]`, ctx));
      else if (value != null) checkValue(rt, value, at, ctx);
      else if (rt.fullName === ".foxglove.Pose" || rt.fullName === ".foxglove.Quaternion") {
        error(`${at}: missing (Foxglove needs a pose with a unit quaternion)`);
      }
    } else if ((field.type === "double" || field.type === "float") && value != null) {
      const values = field.repeated ? value : [value];
      if (!values.every(Number.isFinite)) error(`${at}: non-finite number`);
    }
  }
  switch (name) {
    case ".foxglove.Quaternion": {
      const n = Math.hypot(obj.x, obj.y, obj.z, obj.w);
      if (Math.abs(n - 1) > 1e-6) error(`${where}: quaternion norm ${n} (w=${obj.w}), not unit`);
      break;
    }
    case ".foxglove.Color":
      if (!(obj.a > 0)) error(`${where}: alpha ${obj.a}: invisible`);
      for (const c of ["r", "g", "b", "a"]) if (!(obj[c] >= 0 && obj[c] <= 1)) error(`${where}.${c} out of [0, 1]`);
      break;
    case ".foxglove.Vector3":
      break;
    case ".foxglove.LinePrimitive":
      if (obj.points.length < 2) error(`${where}: ${obj.points.length} points`);
      if (!(obj.thickness > 0)) error(`${where}: thickness ${obj.thickness}`);
      if (obj.colors.length !== 0 && obj.colors.length !== obj.points.length) error(`${where}: colors/points`);
      if (obj.color == null && obj.colors.length === 0) error(`${where}: no colour`);
      break;
    case ".foxglove.CylinderPrimitive":
    case ".foxglove.CubePrimitive":
    case ".foxglove.SpherePrimitive":
      if (obj.size == null || !(obj.size.x > 0 && obj.size.y > 0 && obj.size.z > 0)) error(`${where}: size not > 0`);
      if (obj.color == null) error(`${where}: no colour`);
      if (name === ".foxglove.CylinderPrimitive" && !(obj.bottom_scale > 0 || obj.top_scale > 0)) {
        error(`${where}: bottom_scale and top_scale both 0`);
      }
      break;
    case ".foxglove.SceneEntity":
      if (!obj.id) error(`${where}: empty id`);
      if (!obj.frame_id) error(`${where}: empty frame_id`);
      break;
    case ".foxglove.FrameTransform":
      if (!obj.parent_frame_id || !obj.child_frame_id || obj.parent_frame_id === obj.child_frame_id) {
        error(`${where}: frames '${obj.parent_frame_id}' -> '${obj.child_frame_id}'`);
      }
      if (obj.rotation == null) error(`${where}: no rotation`);
      break;
    case ".foxglove.Log":
      if (!(obj.level >= 1 && obj.level <= 5)) error(`${where}: level ${obj.level}`);
      break;
    case ".foxglove.LocationFix":
      if (!(Math.abs(obj.latitude) <= 90 && Math.abs(obj.longitude) <= 180)) error(`${where}: lat/lon out of range`);
      if (obj.position_covariance.length !== 9) error(`${where}: position_covariance has ${obj.position_covariance.length} values, not 9`);
      break;
    case ".foxglove.Grid": {
      const { column_count: cols, row_stride: rowStride, cell_stride: cellStride, data } = obj;
      if (!(cols > 0 && cellStride > 0 && rowStride >= cols * cellStride)) error(`${where}: strides ${cols}/${rowStride}/${cellStride}`);
      else if (data.length === 0 || data.length % rowStride !== 0) error(`${where}: data length ${data.length} not rows x ${rowStride}`);
      if (obj.cell_size == null || !(obj.cell_size.x > 0 && obj.cell_size.y > 0)) error(`${where}: cell_size not > 0`);
      fieldsFit(obj.fields, cellStride, where);
      if (!obj.frame_id) error(`${where}: empty frame_id`);
      break;
    }
    case ".foxglove.PointCloud":
      if (!(obj.point_stride > 0) || obj.data.length % obj.point_stride !== 0) error(`${where}: data/point_stride`);
      fieldsFit(obj.fields, obj.point_stride, where);
      if (!obj.frame_id) error(`${where}: empty frame_id`);
      break;
    default:
      break;
  }
}

// --- reading ------------------------------------------------------------------------------

const args = process.argv.slice(2);
const stream = args.includes("--stream");
const file = args.filter((a) => a !== "--stream")[0];
if (!file) {
  console.log(JSON.stringify({ ok: false, fatal: "usage: node check.mjs [--stream] LOG.mcap" }));
  process.exit(2);
}

const decoders = new Map(); // schema id -> { type, foxglove }
const channels = new Map(); // channel id -> summary
const schemaNames = {};
let messageCount = 0;
let decodeErrors = 0;
let minTime = null;
let maxTime = null;
const metadata = [];
const attachments = [];
let header = null;
let complete = false;
let bytesRemaining = 0;

function addSchema(schema) {
  if (decoders.has(schema.id)) return;
  schemaNames[schema.name] = schema.encoding;
  if (schema.encoding !== "protobuf") {
    error(`schema ${schema.name}: encoding ${schema.encoding}, expected protobuf`);
    decoders.set(schema.id, null);
    return;
  }
  try {
    const root = protobufFromBinaryDescriptor(schema.data);
    const type = root.lookupType(schema.name);
    type.resolveAll();
    const foxglove = schema.name.startsWith("foxglove.");
    if (foxglove) {
      const reference = foxgloveMessageSchemas[schema.name.slice("foxglove.".length)];
      if (reference == null) error(`schema ${schema.name}: unknown to @foxglove/schemas`);
      else compareSchema(type, reference);
    }
    decoders.set(schema.id, { type, foxglove });
  } catch (e) {
    error(`schema ${schema.name}: cannot build a protobufjs type: ${e.message}`);
    decoders.set(schema.id, null);
  }
}

function addChannel(channel, schemasById) {
  if (channels.has(channel.id)) return;
  const schema = schemasById.get(channel.schemaId);
  channels.set(channel.id, {
    topic: channel.topic,
    schema: schema?.name ?? "",
    schemaId: channel.schemaId,
    encoding: channel.messageEncoding,
    count: 0,
    first_ns: null,
    last_ns: null,
    lastTime: null,
  });
  if (channel.messageEncoding !== "protobuf") error(`channel ${channel.topic}: encoding ${channel.messageEncoding}`);
}

function onMessage(message) {
  messageCount += 1;
  const ch = channels.get(message.channelId);
  if (ch == null) {
    error(`message on unknown channel ${message.channelId}`);
    return;
  }
  const t = message.logTime;
  ch.count += 1;
  if (ch.first_ns == null) ch.first_ns = t;
  ch.last_ns = t;
  if (ch.lastTime != null && t < ch.lastTime) error(`${ch.topic}: log time goes back at message ${ch.count}`);
  ch.lastTime = t;
  if (message.publishTime !== t) error(`${ch.topic}: publish time != log time`);
  minTime = minTime == null || t < minTime ? t : minTime;
  maxTime = maxTime == null || t > maxTime ? t : maxTime;
  const decoder = decoders.get(ch.schemaId);
  if (decoder == null) {
    decodeErrors += 1;
    error(`${ch.topic}: no decoder`);
    return;
  }
  let obj;
  try {
    const decoded = decoder.type.decode(message.data);
    obj = decoder.type.toObject(decoded, { longs: String, enums: Number, defaults: true, arrays: true });
  } catch (e) {
    decodeErrors += 1;
    error(`${ch.topic}: decode error at message ${ch.count}: ${e.message}`);
    return;
  }
  checkValue(decoder.type, obj, `${ch.topic}#${ch.count}`, { logTime: t, foxglove: decoder.foxglove });
}

async function readIndexed() {
  const handle = await open(file, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle),
      decompressHandlers: await loadDecompressHandlers(),
    });
    header = reader.header;
    for (const schema of reader.schemasById.values()) addSchema(schema);
    for (const channel of reader.channelsById.values()) addChannel(channel, reader.schemasById);
    for await (const message of reader.readMessages({ validateCrcs: true })) onMessage(message);
    for await (const m of reader.readMetadata()) metadata.push(m.name);
    for await (const a of reader.readAttachments()) attachments.push(a.name);
    const stats = reader.statistics;
    if (stats != null && stats.messageCount !== BigInt(messageCount)) {
      error(`statistics say ${stats.messageCount} messages, read ${messageCount}`);
    }
    complete = true;
  } finally {
    await handle.close();
  }
}

async function readStreaming() {
  const data = await readFile(file);
  const reader = new McapStreamReader({ decompressHandlers: await loadDecompressHandlers(), validateCrcs: true });
  reader.append(data);
  const schemasById = new Map();
  for (let record; (record = reader.nextRecord()); ) {
    switch (record.type) {
      case "Header":
        header = record;
        break;
      case "Schema":
        schemasById.set(record.id, record);
        addSchema(record);
        break;
      case "Channel":
        addChannel(record, schemasById);
        break;
      case "Message":
        onMessage(record);
        break;
      case "Metadata":
        metadata.push(record.name);
        break;
      case "Attachment":
        attachments.push(record.name);
        break;
      default:
        break;
    }
  }
  complete = reader.done();
  bytesRemaining = reader.bytesRemaining();
}

try {
  if (stream) await readStreaming();
  else await readIndexed();
} catch (e) {
  console.log(JSON.stringify({ ok: false, reader: stream ? "stream" : "indexed", fatal: `${e.name}: ${e.message}` }));
  process.exit(2);
}

if (minTime != null && maxTime - minTime > MAX_SPAN_NS) error(`log times span more than 7 days: mixed clocks?`);
if (messageCount === 0) warnings.add("no messages");

const summary = {
  ok: errorCount === 0,
  reader: stream ? "stream" : "indexed",
  library: header?.library ?? null,
  profile: header?.profile ?? null,
  complete,
  bytes_remaining: bytesRemaining,
  messages: messageCount,
  decode_errors: decodeErrors,
  error_count: errorCount,
  errors,
  warnings: [...warnings].sort(),
  schemas: schemaNames,
  channels: [...channels.values()].map(({ topic, schema, count, first_ns, last_ns }) => ({
    topic,
    schema,
    count,
    first_ns: first_ns?.toString() ?? null,
    last_ns: last_ns?.toString() ?? null,
  })),
  start_ns: minTime?.toString() ?? null,
  end_ns: maxTime?.toString() ?? null,
  metadata,
  attachments,
};
console.log(JSON.stringify(summary));
process.exit(errorCount === 0 ? 0 : 1);
