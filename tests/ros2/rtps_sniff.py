#!/usr/bin/env python3
"""Capture every UDP datagram on every interface of the network namespace it runs in (an
AF_PACKET socket: root, no tcpdump needed) until SIGINT/SIGTERM or ``--seconds``, then write
a JSON summary to ``--out`` (used by tests/ros2/test_security.py; never imported by pytest).

Summary: ``datagrams`` (UDP), ``rtps`` (RTPS messages), ``protected`` (messages whose first
submessage is SRTPS_PREFIX: RTPS protection), ``plain`` (the rest) with ``plain_kinds``:
counts per (vendor id, submessage id, writer entity id) of the submessages in plain messages,
and ``needles``: how many datagrams contain each ``--needle`` (plaintext search).
"""
from __future__ import annotations

import argparse
import json
import select
import signal
import socket
import struct
import time
from collections import Counter

ETH_P_ALL = 0x0003
SRTPS_PREFIX = 0x33
# where readerId, writerId start in the body of the submessages that name endpoints (DATA and
# DATA_FRAG after extraFlags and octetsToInlineQos; HEARTBEAT, ACKNACK, GAP, NACK_FRAG,
# HEARTBEAT_FRAG at once)
ENDPOINT_AT = {0x15: 4, 0x16: 4, 0x07: 0, 0x06: 0, 0x08: 0, 0x12: 0, 0x13: 0}


def parse_rtps(p: bytes):
    """(first submessage id, [(submessage id, writer entity id hex)]) of one RTPS message."""
    vendor = p[6:8].hex()
    subs, first, i = [], None, 20
    while i + 4 <= len(p):
        sid, flags = p[i], p[i + 1]
        (length,) = struct.unpack("<H" if flags & 1 else ">H", p[i + 2:i + 4])
        body = p[i + 4:i + 4 + length] if length else p[i + 4:]
        if first is None:
            first = sid
        at = ENDPOINT_AT.get(sid)
        writer = body[at + 4:at + 8].hex() if at is not None and len(body) >= at + 8 else ""
        subs.append((sid, writer))
        if length == 0:
            break
        i += 4 + length
    return vendor, first, subs


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--needle", action="append", default=[])
    a = ap.parse_args()
    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.append(1))
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    needles = [n.encode() for n in a.needle]
    res = {"datagrams": 0, "rtps": 0, "protected": 0, "plain": 0}
    kinds, found = Counter(), Counter()
    print("capturing", flush=True)
    end = time.monotonic() + a.seconds
    while not stop and time.monotonic() < end:
        try:
            r, _, _ = select.select([sock], [], [], 0.2)
        except InterruptedError:
            continue
        if not r:
            continue
        frame, addr = sock.recvfrom(65535)
        if addr[2] == socket.PACKET_OUTGOING:      # each datagram once (lo shows both)
            continue
        if len(frame) < 14 + 20 or frame[12:14] != b"\x08\x00":
            continue
        ip = frame[14:]
        ihl = (ip[0] & 0x0F) * 4
        if ip[9] != 17:
            continue
        udp = ip[ihl:]
        payload = udp[8:]
        res["datagrams"] += 1
        for n in needles:
            if n in payload:
                found[n.decode()] += 1
        if payload[:4] != b"RTPS":
            continue
        res["rtps"] += 1
        vendor, first, subs = parse_rtps(payload)
        if first == SRTPS_PREFIX:
            res["protected"] += 1
        else:
            res["plain"] += 1
            for sid, writer in subs:
                kinds[f"{vendor} {sid:#04x} {writer}"] += 1
    res["plain_kinds"] = dict(kinds)
    res["needles"] = {n: found[n] for n in a.needle}
    with open(a.out, "w") as f:
        json.dump(res, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
