#!/usr/bin/env node
// Independent MAVLink v2 decoder for flyvo's output tests (node-mavlink, generated from the
// official XML definitions). It listens on 127.0.0.1 at a free port, decodes every datagram it
// receives and writes one JSON object per line on stdout:
//   {"listening":PORT}                                        once, when ready
//   {"i":N,"msgid":..,"name":..,"seq":..,"sysid":..,"compid":..,"plen":..,<fields by XML name>}
//   {"i":N,"rejected":"crc"|"unknown"|"none"}                  datagram with no valid message
//   {"summary":true,"datagrams":..,"valid":..,"invalid":..,"unknown":..,"timeout":bool}
// uint64 fields are written as decimal strings and NaN floats as null. It exits after
// --expect datagrams (status 0) or after --timeout-ms without them (status 3).
'use strict';

const dgram = require('node:dgram');
const {
  MavLinkPacketSplitter, MavLinkPacketParser, minimal, common,
} = require('node-mavlink');

function arg(name, fallback) {
  const i = process.argv.indexOf(name);
  return i >= 0 && i + 1 < process.argv.length ? Number(process.argv[i + 1]) : fallback;
}
const expected = arg('--expect', 1);
const timeoutMs = arg('--timeout-ms', 20000);

const REGISTRY = { ...minimal.REGISTRY, ...common.REGISTRY };

function jsonValue(v) {
  if (typeof v === 'bigint') return v.toString();
  if (Array.isArray(v)) return v.map(jsonValue);
  if (typeof v === 'number' && Number.isNaN(v)) return null;
  return v;
}

// One splitter per datagram: a corrupt datagram must not make the stream parser swallow the
// start of the next one while it hunts for a start byte.
function decodeDatagram(buf) {
  return new Promise((resolve) => {
    const splitter = new MavLinkPacketSplitter();
    const parser = new MavLinkPacketParser();
    const packets = [];
    parser.on('data', (p) => packets.push(p));
    parser.on('end', () => resolve({
      packets,
      invalid: splitter.invalidPackages,
      unknown: splitter.unknownPackagesCount,
    }));
    splitter.pipe(parser);
    splitter.end(buf);
  });
}

let received = 0;
let valid = 0;
let invalid = 0;
let unknown = 0;
let queue = Promise.resolve();
const socket = dgram.createSocket('udp4');

function finish(timedOut) {
  process.stdout.write(JSON.stringify({
    summary: true, datagrams: received, valid, invalid, unknown, timeout: timedOut,
  }) + '\n');
  socket.close();
  process.exitCode = timedOut ? 3 : 0;
  clearTimeout(timer);
}

const timer = setTimeout(() => queue.then(() => finish(true)), timeoutMs);

socket.on('message', (msg) => {
  const index = received++;
  queue = queue.then(async () => {
    const r = await decodeDatagram(msg);
    invalid += r.invalid;
    unknown += r.unknown;
    if (r.packets.length === 0) {
      const why = r.invalid > 0 ? 'crc' : (r.unknown > 0 ? 'unknown' : 'none');
      process.stdout.write(JSON.stringify({ i: index, rejected: why }) + '\n');
    }
    for (const p of r.packets) {
      valid++;
      const h = p.header;
      const line = {
        i: index, msgid: h.msgid, seq: h.seq, sysid: h.sysid, compid: h.compid,
        plen: h.payloadLength, name: null,
      };
      const clazz = REGISTRY[h.msgid];
      if (clazz) {
        line.name = clazz.MSG_NAME;
        const data = p.protocol.data(p.payload, clazz);
        for (const f of clazz.FIELDS) line[f.source] = jsonValue(data[f.name]);
      }
      process.stdout.write(JSON.stringify(line) + '\n');
    }
    if (received >= expected && index === expected - 1) finish(false);
  });
});

socket.on('error', (err) => {
  process.stderr.write(`decoder socket error: ${err.message}\n`);
  process.exitCode = 4;
  socket.close();
  clearTimeout(timer);
});

socket.bind({ address: '127.0.0.1', port: 0 }, () => {
  process.stdout.write(JSON.stringify({ listening: socket.address().port }) + '\n');
});
