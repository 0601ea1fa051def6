#!/usr/bin/env python3
"""Count every packet on one interface, and the RTPS (DDS) ones among them (issue #15).

Evidence for ARCHITECTURE invariant 7 (DDS stays on loopback): tests/it/ros2_isolation.rs makes a
veth pair v0/v1 inside a private network namespace, runs a DDS participant there, and counts with
this script what arrives on v1 (everything sent out of v0 arrives there). Zero RTPS packets with
the default `[ros] interfaces`; some when the participant is told to use v0's address (the positive
control, so that this counter can fail).

It opens an AF_PACKET socket (ETH_P_ALL) bound to --iface: root in the namespace's user namespace
has CAP_NET_RAW there, so no real root is needed. The socket sees packets arriving on the interface
and packets the kernel sends out of it (counted apart: `incoming`, `outgoing`).

A packet is RTPS when it is UDP (over IPv4, or IPv6 without extension headers) and its payload
starts with the 4 bytes "RTPS" (the RTPS 2.x message header's protocol id). Others are counted by
kind (`ipv4_udp`, `ipv4_other`, `ipv6_icmp` (router solicitations, MLD when a link comes up),
`arp`, ...), so a test can print what it saw.

Output (stdout, one JSON object a line, flushed):
  {"event":"listening","iface":...}     once the socket is bound (a test waits for this line)
  {"event":"done","packets":n,"rtps":n,"incoming":n,"outgoing":n,"kinds":{...},
   "rtps_flows":{"src>dst:port":n,...},"reason":...}
at the end: after --duration-s, on SIGTERM/SIGINT, or when --stop-file exists.
"""

import argparse
import json
import os
import select
import signal
import socket
import struct
import sys
import time

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4
RTPS_MAGIC = b"RTPS"


def emit(obj):
    sys.stdout.write(json.dumps(obj, sort_keys=True) + "\n")
    sys.stdout.flush()


def classify(frame):
    """(kind, rtps flow or None) of one Ethernet frame. Never raises on short or odd frames."""
    if len(frame) < 14:
        return "short", None
    (ethertype,) = struct.unpack_from("!H", frame, 12)
    off = 14
    if ethertype == 0x8100 and len(frame) >= 18:  # one VLAN tag
        (ethertype,) = struct.unpack_from("!H", frame, 16)
        off = 18
    if ethertype == 0x0806:
        return "arp", None
    if ethertype == 0x0800:
        if len(frame) < off + 20:
            return "ipv4_short", None
        ihl = (frame[off] & 0x0F) * 4
        proto = frame[off + 9]
        src = socket.inet_ntoa(frame[off + 12 : off + 16])
        dst = socket.inet_ntoa(frame[off + 16 : off + 20])
        if proto != 17:
            return "ipv4_proto_%d" % proto, None
        udp = off + ihl
        if ihl < 20 or len(frame) < udp + 8:
            return "ipv4_udp_short", None
        (dport,) = struct.unpack_from("!H", frame, udp + 2)
        if frame[udp + 8 : udp + 12] == RTPS_MAGIC:
            return "ipv4_rtps", "%s>%s:%d" % (src, dst, dport)
        return "ipv4_udp", None
    if ethertype == 0x86DD:
        if len(frame) < off + 40:
            return "ipv6_short", None
        nxt = frame[off + 6]
        if nxt == 58:
            return "ipv6_icmp", None
        if nxt == 0:
            return "ipv6_hop_by_hop", None  # MLD reports carry a hop-by-hop header
        if nxt != 17:
            return "ipv6_next_%d" % nxt, None
        udp = off + 40
        if len(frame) < udp + 8:
            return "ipv6_udp_short", None
        (dport,) = struct.unpack_from("!H", frame, udp + 2)
        if frame[udp + 8 : udp + 12] == RTPS_MAGIC:
            src = socket.inet_ntop(socket.AF_INET6, frame[off + 8 : off + 24])
            dst = socket.inet_ntop(socket.AF_INET6, frame[off + 24 : off + 40])
            return "ipv6_rtps", "[%s]>[%s]:%d" % (src, dst, dport)
        return "ipv6_udp", None
    return "ethertype_%04x" % ethertype, None


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--iface", required=True)
    p.add_argument("--duration-s", type=float, default=10.0, help="0 = until a signal or --stop-file")
    p.add_argument("--stop-file", default=None, help="stop soon after this path exists")
    args = p.parse_args()

    stop = {"reason": None}

    def on_signal(signum, _frame):
        stop["reason"] = signal.Signals(signum).name

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    try:
        s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        s.bind((args.iface, 0))
    except OSError as e:
        emit({"event": "error", "iface": args.iface, "error": str(e)})
        return 2
    s.setblocking(False)
    emit({"event": "listening", "iface": args.iface, "pid": os.getpid()})

    counts = {"packets": 0, "rtps": 0, "incoming": 0, "outgoing": 0}
    kinds = {}
    flows = {}

    def take(frame, addr):
        counts["packets"] += 1
        pkttype = addr[2] if len(addr) > 2 else 0
        counts["outgoing" if pkttype == PACKET_OUTGOING else "incoming"] += 1
        kind, flow = classify(frame)
        kinds[kind] = kinds.get(kind, 0) + 1
        if flow is not None:
            counts["rtps"] += 1
            flows[flow] = flows.get(flow, 0) + 1

    deadline = None if args.duration_s <= 0 else time.monotonic() + args.duration_s
    while stop["reason"] is None:
        if deadline is not None and time.monotonic() >= deadline:
            stop["reason"] = "duration"
            break
        if args.stop_file and os.path.exists(args.stop_file):
            stop["reason"] = "stop_file"
            break
        try:
            ready, _, _ = select.select([s], [], [], 0.05)
        except InterruptedError:
            continue
        if not ready:
            continue
        while True:
            try:
                frame, addr = s.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            take(frame, addr)
    # Drain what already arrived, so a stop right after the participant exits loses nothing.
    while True:
        try:
            frame, addr = s.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            break
        take(frame, addr)
    s.close()
    out = {"event": "done", "iface": args.iface, "reason": stop["reason"], "kinds": kinds, "rtps_flows": flows}
    out.update(counts)
    emit(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
