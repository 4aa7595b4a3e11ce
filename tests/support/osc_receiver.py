"""An independent OSC receiver for the Stream out end-to-end test: python-osc parses what
`uip relay` sends (nothing of ours is used to read it).

Listens on two UDP ports on 127.0.0.1 (VMC protocol, VRChat OSC trackers), prints
`ready <vmc port> <vrchat port>`, then one JSON line per OSC bundle:
  {"proto": "vmc", "at": <receive time, s>, "t": <VMC/Ext/T>, "ok": ..., "root": [...],
   "bones": {"Hips": [px, py, pz, qx, qy, qz, qw], ...}}
  {"proto": "vrchat", "at": ..., "trackers": {"1": {"position": [...], "rotation": [...]}, ...}}
Runs until stdin closes or it is killed. Ports come from argv (0 = any free one).
"""
import json
import selectors
import socket
import sys
import time

from pythonosc.osc_packet import OscPacket, ParseError


def vmc_line(messages):
    out = {"proto": "vmc", "bones": {}}
    for m in messages:
        a, p = m.address, list(m.params)
        if a == "/VMC/Ext/T":
            out["t"] = p[0]
        elif a == "/VMC/Ext/OK":
            out["ok"] = p[0]
        elif a == "/VMC/Ext/Root/Pos":
            out["root"] = p[1:]
        elif a == "/VMC/Ext/Bone/Pos":
            out["bones"][p[0]] = p[1:]
    return out


def vrchat_line(messages):
    trackers = {}
    for m in messages:
        parts = m.address.split("/")  # ['', 'tracking', 'trackers', '<n>', 'position']
        if parts[1:3] == ["tracking", "trackers"] and len(parts) == 5:
            trackers.setdefault(parts[3], {})[parts[4]] = list(m.params)
    return {"proto": "vrchat", "trackers": trackers}


def main():
    ports = [int(a) for a in sys.argv[1:3]] if len(sys.argv) >= 3 else [0, 0]
    sel = selectors.DefaultSelector()
    socks = {}
    for proto, port in zip(("vmc", "vrchat"), ports):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", port))
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, proto)
        socks[proto] = s
    sel.register(sys.stdin, selectors.EVENT_READ, "stdin")
    print("ready", socks["vmc"].getsockname()[1], socks["vrchat"].getsockname()[1], flush=True)
    while True:
        for key, _ in sel.select(timeout=1.0):
            if key.data == "stdin":
                if not sys.stdin.readline():
                    return
                continue
            data = key.fileobj.recv(65536)
            at = time.time()
            try:
                messages = [tm.message for tm in OscPacket(data).messages]
            except ParseError as e:
                print(json.dumps({"proto": key.data, "at": at, "error": str(e)}), flush=True)
                continue
            line = vmc_line(messages) if key.data == "vmc" else vrchat_line(messages)
            line["at"] = at
            print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
