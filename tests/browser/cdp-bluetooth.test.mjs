// The app's real Web Bluetooth path against Chromium's own fake adapter, driven over
// CDP: `BluetoothEmulation` (browser-level session) simulates the adapter, peripherals
// and their GATT answers; `DeviceAccess` (page session) answers the device chooser.
//
// What this Chromium's domain allows (see docs/web.md, "Testing with Chromium's
// Bluetooth emulation"): adapter state, pre-connected and advertising peripherals,
// GATT connection and discovery responses, services/characteristics/descriptors,
// characteristic read/write/subscribe responses and GATT disconnection. It has no
// command to push a notification, so the test makes the peripheral answer reads
// instead: a read fires `characteristicvaluechanged` on the same characteristic object
// the app listens to, which carries real packets through the app's notification path.
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { test } from 'node:test';
import { loadEncodePackets } from '../support/wasm-packets.mjs';
import { recordStates, until, useApp, watchErrors } from './support/browser.mjs';

const SERVICE = '752f0001-e205-4f95-959b-f08186f1b9c5';
const PACKETS = '752f0002-e205-4f95-959b-f08186f1b9c5';
const CONTROL = '752f0003-e205-4f95-959b-f08186f1b9c5';
const CCCD = '00002902-0000-1000-8000-00805f9b34fb';
const HEART_RATE = '0000180d-0000-1000-8000-00805f9b34fb';
const GATEWAY = { address: '0A:00:00:00:00:05', name: 'UIP-pelvis' };
const ADVERTISER = { address: '0A:00:00:00:00:04', name: 'UIP-head' };
const STRANGER = { address: '0B:00:00:00:00:01', name: 'HR-strap' };

const app = useApp();

/** Plays the peripherals' side of GATT over a browser-level CDP session. */
class EmulatedPeripherals {
  constructor(cdp) {
    this.cdp = cdp;
    this.log = [];
    this.writes = [];
    this.reads = []; // queue of Uint8Array answers to reads of the packets characteristic
    this.characteristics = {};
    this.failures = [];
    cdp.on('BluetoothEmulation.gattOperationReceived', (e) => this.#guard(() => this.#gatt(e)));
    cdp.on('BluetoothEmulation.characteristicOperationReceived', (e) => this.#guard(() => this.#characteristic(e)));
  }

  async #guard(f) {
    try {
      await f();
    } catch (e) {
      this.failures.push(e.message);
    }
  }

  async #gatt({ address, type }) {
    this.log.push(`${type} ${address}`);
    if (type === 'discovery') {
      // Our GATT table: the service, its notify characteristic (with its CCCD) and the
      // control one. A GATT disconnection drops the fake device's attributes, so every
      // discovery (first connection and each reconnection) adds them again.
      const { serviceId } = await this.cdp.send('BluetoothEmulation.addService', { address, serviceUuid: SERVICE });
      const packets = await this.cdp.send('BluetoothEmulation.addCharacteristic', {
        serviceId,
        characteristicUuid: PACKETS,
        properties: { notify: true, read: true },
      });
      await this.cdp.send('BluetoothEmulation.addDescriptor', { characteristicId: packets.characteristicId, descriptorUuid: CCCD });
      const control = await this.cdp.send('BluetoothEmulation.addCharacteristic', {
        serviceId,
        characteristicUuid: CONTROL,
        properties: { write: true },
      });
      this.characteristics[packets.characteristicId] = 'packets';
      this.characteristics[control.characteristicId] = 'control';
    }
    await this.cdp.send('BluetoothEmulation.simulateGATTOperationResponse', { address, type, code: 0 });
  }

  async #characteristic({ characteristicId, type, data }) {
    const which = this.characteristics[characteristicId];
    this.log.push(`${type} ${which}`);
    const answer = { characteristicId, type, code: 0 };
    if (type === 'write') this.writes.push([...Buffer.from(data, 'base64')]);
    if (type === 'read') {
      const next = this.reads.shift();
      if (!next) throw new Error('read with nothing queued');
      answer.data = Buffer.from(next).toString('base64');
    }
    await this.cdp.send('BluetoothEmulation.simulateCharacteristicOperationResponse', answer);
  }
}

/** Answers the app's device chooser with `pick` once it lists it; records what it listed. */
async function answerChooser(page, pick) {
  const session = await page.context().newCDPSession(page);
  await session.send('DeviceAccess.enable');
  const listed = [];
  let chosen = false;
  session.on('DeviceAccess.deviceRequestPrompted', async ({ id, devices }) => {
    listed.push(devices.map((d) => d.id));
    if (chosen || !devices.some((d) => d.id === pick)) return;
    chosen = true;
    await session.send('DeviceAccess.selectPrompt', { id, deviceId: pick });
  });
  return listed;
}

test('adapter, discovery, chooser, GATT connect, command, packets and reconnect via CDP BluetoothEmulation', async () => {
  const context = await app.browser.newContext();
  const page = await context.newPage();
  const errors = watchErrors(page);
  const cdp = await app.browser.newBrowserCDPSession();
  // The spec's "simulate adapter" replaces any previous one: disable first.
  await cdp.send('BluetoothEmulation.disable');
  await cdp.send('BluetoothEmulation.enable', { state: 'powered-on', leSupported: true });
  const peripherals = new EmulatedPeripherals(cdp);
  try {
    await page.goto(`${app.server.url}?demo=0`);
    assert.equal(await page.evaluate(() => navigator.bluetooth.getAvailability()), true, 'the emulated adapter is present');
    assert.equal(await page.getByTestId('ble-missing').isVisible(), false);

    // One pre-connected node, one advertising node, one stranger with another service.
    await cdp.send('BluetoothEmulation.simulatePreconnectedPeripheral', { ...GATEWAY, manufacturerData: [], knownServiceUuids: [SERVICE] });
    const advertise = (p, uuids) =>
      cdp.send('BluetoothEmulation.simulateAdvertisement', {
        // Every ScanRecord field must be present, or the fake central rejects the message.
        entry: { deviceAddress: p.address, rssi: -55, scanRecord: { name: p.name, uuids, appearance: 0, txPower: 0, manufacturerData: [] } },
      });
    const listed = await answerChooser(page, GATEWAY.address);

    await page.click('#source-gateway');
    await advertise(ADVERTISER, [SERVICE]);
    await advertise(STRANGER, [HEART_RATE]);
    await until(page, () => document.querySelector('[data-link=gateway]')?.dataset.state === 'connected', null, {
      what: 'gateway connected through the emulated adapter',
    });
    // requestDevice's filter (our service or the UIP- prefix) kept the stranger out.
    const seen = new Set(listed.flat());
    assert.ok(seen.has(GATEWAY.address), 'the pre-connected node is offered');
    assert.ok(!seen.has(STRANGER.address), 'a device without our service or name is not offered');
    assert.deepEqual(peripherals.writes, [[2]], 'the app asked for gateway streaming (command 2)');
    assert.ok(peripherals.log.includes(`connection ${GATEWAY.address}`));
    assert.ok(peripherals.log.includes('subscribe-to-notifications packets'), 'the app subscribed to packets');

    // Packets: queue real gateway frames as read answers and read from the page.
    const encodePackets = await loadEncodePackets();
    const vectors = JSON.parse(readFileSync(new URL('../vectors/protocol.json', import.meta.url), 'utf8'));
    const gatewayVector = vectors.valid.find((v) => v.name === 'gateway_three_packets').packets[0];
    // Sequence-counted packets per frame (status packets are not counted, only shown).
    const inner = gatewayVector.body.packets.filter((p) => p.body.kind !== 'status').map((p) => p.node);
    // The k-th frame: the vector's frame with every sequence number advanced by k.
    const frame = (k) =>
      encodePackets([
        {
          ...gatewayVector,
          seq: gatewayVector.seq + k,
          body: { ...gatewayVector.body, packets: gatewayVector.body.packets.map((p) => ({ ...p, seq: p.seq + k })) },
        },
      ]);
    const readThroughApp = (n) =>
      page.evaluate(
        async ({ n, SERVICE, PACKETS }) => {
          const [device] = await navigator.bluetooth.getDevices();
          const c = await (await device.gatt.getPrimaryService(SERVICE)).getCharacteristic(PACKETS);
          for (let i = 0; i < n; i++) await c.readValue();
        },
        { n, SERVICE, PACKETS },
      );
    peripherals.reads.push(frame(0));
    await readThroughApp(1);
    // The vector's frame carries pelvis IMU, left-knee UWB timestamps and pelvis status.
    const counted = (node) => page.$eval(`tr[data-node=${node}] [data-col=packets]`, (c) => Number(c.dataset.value || 0));
    await until(page, () => Number(document.querySelector('tr[data-node=left_knee] [data-col=packets]')?.dataset.value) === 1, null, {
      what: 'the read packets counted',
    });
    for (const node of new Set(inner)) assert.equal(await counted(node), inner.filter((n) => n === node).length, node);
    assert.match(await page.textContent('tr[data-node=pelvis] [data-col=battery]'), /81 % · 3\.91 V/, 'status packet decoded');

    // Disconnection from the peripheral's side: the app reconnects by itself.
    const gatewayStates = await recordStates(page, '[data-link=gateway]', 'data-state');
    await cdp.send('BluetoothEmulation.simulateGATTDisconnection', { address: GATEWAY.address });
    await until(
      page,
      () => {
        const li = document.querySelector('[data-link=gateway]');
        return li?.dataset.state === 'connected' && li.dataset.reconnects === '1';
      },
      null,
      { what: 'reconnected' },
    );
    assert.ok((await gatewayStates()).some((st) => st.value === 'reconnecting'), 'reconnecting was shown');
    assert.deepEqual(peripherals.writes, [[2], [2]], 'streaming requested again after reconnecting');
    assert.equal(peripherals.log.filter((l) => l === `connection ${GATEWAY.address}`).length, 2);

    // Packets flow again after the reconnection, through the same path.
    peripherals.reads.push(frame(1), frame(2));
    await readThroughApp(2);
    await until(page, () => Number(document.querySelector('tr[data-node=pelvis] [data-col=packets]')?.dataset.value) === 3, null, {
      what: 'packets after reconnecting',
    });
    assert.deepEqual(peripherals.failures, []);
    assert.deepEqual(errors.filter((e) => !/Web Bluetooth is experimental/.test(e)), []);
  } catch (e) {
    // What the peripherals saw, to tell a GATT step that never came from one that failed.
    console.log('peripheral log:', peripherals.log.join(' | '), 'failures:', peripherals.failures);
    console.log('links:', await page.textContent('.link-list').catch(() => '?'));
    throw e;
  } finally {
    await cdp.send('BluetoothEmulation.disable').catch(() => undefined);
    await context.close();
  }
});
