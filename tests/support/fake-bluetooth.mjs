// A fake `navigator.bluetooth` whose nodes stream real wire-format packets, encoded by
// the Rust core: `encodePackets` is the wasm build's (tests/support/wasm-packets.mjs).
// Used by the unit tests (Node) and, injected with `page.addInitScript`, by the browser
// tests. Self-contained: `fakeBluetooth.toString()` must work in a page, so it takes the
// encoder (packets in the `decodePackets` shape → Uint8Array) as an argument.
//
// Control from a test: `fake.drop(node, downMs)` cuts a link (the device is unreachable
// for downMs, then accepts connections again), `fake.stop()` / `fake.start()` pause the
// stream, `fake.sent[node]` counts IMU and UWB packets sent per node (the kinds whose
// sequence numbers a receiver counts; status packets are not), `fake.skipped[node]` the IMU
// packets deliberately left out (dropImuEvery) that a receiver can notice, `fake.commands` lists control
// writes as {device, command}. `fake.setMotion('still')` makes every node hold still
// (accelerometer reading `cfg.stillAccCounts[node]`, a constant gyro bias) until
// `fake.setMotion('moving')` (the default: every node swings).

export function fakeBluetooth(config, encodePackets) {
  const SERVICE = '752f0001-e205-4f95-959b-f08186f1b9c5';
  const PACKETS = '752f0002-e205-4f95-959b-f08186f1b9c5';
  const CONTROL = '752f0003-e205-4f95-959b-f08186f1b9c5';
  const NODES = ['left_wrist', 'right_wrist', 'left_knee', 'right_knee', 'head', 'pelvis']; // node ids 0-5
  const cfg = {
    mode: 'gateway', // which device set to offer: one gateway or one device per node
    nodes: NODES, // nodes that exist
    periodMs: 20, // one stream round (two IMU samples per node at 100 Hz)
    dropImuEvery: 0, // skip every n-th IMU packet of `dropNode` (seq still advances): packet loss
    dropNode: 'left_knee',
    rememberGranted: true, // whether getDevices() exists
    stillAccCounts: {}, // node -> accelerometer counts (±16 g range) while still; default 1 g on -y
    ...config,
  };
  let motion = 'moving';

  const sent = Object.fromEntries(NODES.map((n) => [n, 0]));
  // Skipped IMU packets a receiver can notice: those followed by a packet that was sent
  // (a skip at the very end of the stream leaves no gap to see yet).
  const skipped = Object.fromEntries(NODES.map((n) => [n, 0]));
  const pendingSkips = Object.fromEntries(NODES.map((n) => [n, 0]));
  const commands = [];
  const seq = {};
  const nextSeq = (node, kind) => {
    const k = `${node}/${kind}`;
    const s = seq[k] ?? 0;
    seq[k] = (s + 1) & 0xffff;
    return s;
  };
  let round = 0;

  class FakeCharacteristic extends EventTarget {
    constructor(device, uuid) {
      super();
      this.device = device;
      this.uuid = uuid;
      this.value = null;
      this.notifying = false;
    }
    async startNotifications() {
      if (!this.device.gatt.connected) throw new DOMException('GATT Server is disconnected.', 'NetworkError');
      this.notifying = true;
      return this;
    }
    async stopNotifications() {
      this.notifying = false;
      return this;
    }
    async writeValueWithResponse(value) {
      if (!this.device.gatt.connected) throw new DOMException('GATT Server is disconnected.', 'NetworkError');
      const command = new Uint8Array(value.buffer ?? value, value.byteOffset ?? 0, 1)[0];
      commands.push({ device: this.device.name, command });
      this.device.streaming = command === 1 || command === 2 ? command : 0;
    }
    notify(bytes) {
      if (!this.notifying) return;
      this.value = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
      this.dispatchEvent(new Event('characteristicvaluechanged'));
    }
  }

  class FakeServer {
    constructor(device) {
      this.device = device;
      this.connected = false;
      this.connects = 0;
    }
    async connect() {
      await new Promise((r) => setTimeout(r, 5));
      if (!this.device.reachable) throw new DOMException('Bluetooth Device is no longer in range.', 'NetworkError');
      this.connected = true;
      this.connects += 1;
      return this;
    }
    disconnect() {
      const was = this.connected;
      this.connected = false;
      this.device.streaming = 0;
      this.device.packets.notifying = false;
      if (was) this.device.dispatchEvent(new Event('gattserverdisconnected'));
    }
    async getPrimaryService(uuid) {
      if (!this.connected) throw new DOMException('GATT Server is disconnected.', 'NetworkError');
      if (uuid !== SERVICE) throw new DOMException('No Services matching UUID found in Device.', 'NotFoundError');
      const device = this.device;
      return {
        uuid,
        async getCharacteristic(c) {
          if (c === PACKETS) return device.packets;
          if (c === CONTROL) return device.control;
          throw new DOMException('No Characteristics matching UUID found in Service.', 'NotFoundError');
        },
      };
    }
  }

  class FakeDevice extends EventTarget {
    constructor(node) {
      super();
      this.node = node;
      this.id = `fake-${node}`;
      this.name = `UIP-${node}`;
      this.reachable = true;
      this.streaming = 0;
      this.gatt = new FakeServer(this);
      this.packets = new FakeCharacteristic(this, PACKETS);
      this.control = new FakeCharacteristic(this, CONTROL);
    }
  }

  const devices = cfg.mode === 'gateway' ? [new FakeDevice('pelvis')] : cfg.nodes.map((n) => new FakeDevice(n));
  const granted = [];

  // --- packets of one round -----------------------------------------------------------
  const t0 = 1_000_000;
  function imuPacket(node, r) {
    const s = nextSeq(node, 'imu');
    if (cfg.dropImuEvery && node === cfg.dropNode && s % cfg.dropImuEvery === cfg.dropImuEvery - 1) {
      pendingSkips[node] += 1;
      return null;
    }
    skipped[node] += pendingSkips[node];
    pendingSkips[node] = 0;
    const phase = r * 0.05 + NODES.indexOf(node);
    const still = cfg.stillAccCounts[node] ?? [0, -2048, 0];
    const samples = [0, 1].map((i) => motion === 'still' ? [i * 1000, ...still.map(Math.round), 3, -2, 1] : [
      i * 1000,
      Math.round(400 * Math.sin(phase)),
      Math.round(-2048 + 100 * Math.cos(phase)),
      Math.round(200 * Math.sin(2 * phase)),
      Math.round(3000 * Math.cos(phase)),
      -40,
      25,
    ]);
    const body = { kind: 'imu', t0_us: (t0 + r * cfg.periodMs * 1000) >>> 0, accel_range_g: 16, gyro_range_dps: 2000, fifo_overflow: false, samples };
    return { node, seq: s, body };
  }
  function distancesPacket(node, r) {
    const ranges = NODES.filter((p) => p !== node).map((peer, i) => ({
      peer,
      distance_mm: 400 + 150 * i + Math.round(50 * Math.sin(r * 0.02)),
      quality: peer === 'head' ? 120 : 230,
    }));
    return { node, seq: nextSeq(node, 'uwb_distances'), body: { kind: 'uwb_distances', round: r & 0xffff, ranges } };
  }
  function statusPacket(node, r) {
    return {
      node,
      seq: nextSeq(node, 'status'),
      body: { kind: 'status', battery_mv: 3900 - NODES.indexOf(node) * 10, battery_percent: 80 - NODES.indexOf(node), temperature_centi_c: 3120, firmware: '0.1.0', flags: 0, uptime_ms: r * cfg.periodMs },
    };
  }
  /** Packets of one round per node: IMU every round, distances every 2nd, status every 50th. */
  function roundPackets(node, r) {
    const out = [];
    const imu = imuPacket(node, r);
    if (imu) out.push(imu);
    if (r % 2 === 0) out.push(distancesPacket(node, r >> 1));
    if (r % 50 === 0) out.push(statusPacket(node, r));
    return out;
  }

  function streamRound() {
    const r = round++;
    if (cfg.mode === 'gateway') {
      const gw = devices[0];
      if (!gw.gatt.connected || gw.streaming !== 2) return;
      // Two nodes per gateway frame keeps a notification within a 244-byte ATT payload.
      for (let g = 0; g < cfg.nodes.length; g += 2) {
        const group = cfg.nodes.slice(g, g + 2);
        const packets = group.flatMap((n) => roundPackets(n, r));
        if (packets.length === 0) continue;
        const frame = { node: gw.node, seq: nextSeq(gw.node, 'gateway'), body: { kind: 'gateway', round: r & 0xffff, packets } };
        for (const p of packets) if (p.body.kind !== 'status') sent[p.node] += 1;
        gw.packets.notify(encodePackets([frame]));
      }
      return;
    }
    for (const d of devices) {
      if (!d.gatt.connected || d.streaming !== 1) continue;
      const packets = roundPackets(d.node, r);
      if (packets.length === 0) continue;
      sent[d.node] += packets.filter((p) => p.body.kind !== 'status').length;
      d.packets.notify(encodePackets(packets));
    }
  }

  // Node clocks run in real time, as a real node's do: each timer tick sends every round
  // that has come due (a late tick catches up), so sample times never drift from the host.
  let clockStartMs = 0;
  function streamDue() {
    const due = Math.floor((performance.now() - clockStartMs) / cfg.periodMs);
    for (let n = 0; round <= due && n < 50; n++) streamRound();
    if (round <= due) clockStartMs = performance.now() - round * cfg.periodMs; // far behind: skip ahead
  }

  let timer = null;
  const fake = {
    sent,
    skipped,
    commands,
    devices,
    granted,
    start() {
      if (timer) return;
      clockStartMs = performance.now() - round * cfg.periodMs;
      timer = setInterval(streamDue, cfg.periodMs);
    },
    stop() {
      clearInterval(timer);
      timer = null;
    },
    /** 'still' (every node at rest) or 'moving'. */
    setMotion(m) {
      motion = m;
    },
    /** Cuts `node`'s link (gateway mode: the gateway's); unreachable for `downMs`. */
    drop(node, downMs = 300) {
      const d = cfg.mode === 'gateway' ? devices[0] : devices.find((x) => x.node === node);
      d.reachable = false;
      d.gatt.disconnect();
      setTimeout(() => (d.reachable = true), downMs);
    },
    bluetooth: {
      async getAvailability() {
        return true;
      },
      async requestDevice(options) {
        const wanted = (options?.filters ?? []).some(
          (f) => f.services?.includes(SERVICE) || (f.namePrefix && 'UIP-'.startsWith(f.namePrefix)),
        );
        if (!wanted) throw new TypeError('fake: requestDevice without our service or name prefix');
        // Each prompt grants one device: the first one not granted yet.
        const d = devices.find((x) => !granted.includes(x));
        if (!d) throw new DOMException('User cancelled the requestDevice() chooser.', 'NotFoundError');
        granted.push(d);
        return d;
      },
      ...(cfg.rememberGranted ? { getDevices: async () => [...granted] } : {}),
    },
  };
  fake.start();
  return fake;
}
