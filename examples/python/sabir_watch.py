#!/usr/bin/env python3
"""Watch a SABiR monitor from Python: print alarms as they arrive and a status line.

Uses the official iceoryx2 Python bindings, pinned to the Rust crate's version:

    pip install iceoryx2==0.10.0
    python3 examples/python/sabir_watch.py [--prefix sabir] [--seconds N] [--json]

The payloads are ctypes mirrors of the byte layouts documented in protocol/src/payload/
(alarm.rs, status.rs) and protocol/src/header.rs; protocol/tests/layout.rs holds the Rust side to
the same offsets, and `--check-layout` prints this side's sizes and offsets for comparison.
With --json every alarm is one JSON object per line (what the CI test reads).
"""

import argparse
import ctypes
import json
import math
import sys
import time

PROTOCOL_VERSION = 1
KIND_ALARM = 5
KIND_STATUS = 6
ALARM_KINDS = {1: "Detection", 2: "Prediction", 3: "StaleInput", 4: "InvalidSample",
               5: "ModelMismatch", 6: "MonitorOverload"}
SEVERITIES = {1: "Info", 2: "Warning", 3: "Critical"}
STATES = {1: "Raised", 2: "Updated", 3: "Cleared"}


class MessageHeader(ctypes.Structure):
    """32 bytes: protocol/src/header.rs."""
    _fields_ = [("version", ctypes.c_uint16), ("kind", ctypes.c_uint16),
                ("flags", ctypes.c_uint32), ("tick", ctypes.c_uint64),
                ("sim_time_ns", ctypes.c_uint64), ("mono_ns", ctypes.c_uint64)]


class Alarm(ctypes.Structure):
    """176 bytes: protocol/src/payload/alarm.rs."""
    _fields_ = [("header", MessageHeader), ("alarm_id", ctypes.c_uint64),
                ("onset_tick", ctypes.c_uint64), ("kind", ctypes.c_uint32),
                ("severity", ctypes.c_uint32), ("state", ctypes.c_uint32),
                ("horizon_ticks", ctypes.c_uint32), ("score", ctypes.c_double),
                ("threshold", ctypes.c_double), ("lead_time_s", ctypes.c_double),
                ("contributor_index", ctypes.c_uint16 * 8), ("contributor_count", ctypes.c_uint32),
                ("reserved", ctypes.c_uint32), ("contributor_nll", ctypes.c_double * 8)]

    @staticmethod
    def type_name():
        return "sabir::Alarm"


class MonitorStatus(ctypes.Structure):
    """152 bytes: protocol/src/payload/status.rs."""
    _fields_ = [("header", MessageHeader), ("samples_seen", ctypes.c_uint64),
                ("samples_lost", ctypes.c_uint64), ("invalid_samples", ctypes.c_uint64),
                ("model_hash", ctypes.c_uint64), ("score", ctypes.c_double),
                ("threshold", ctypes.c_double), ("prediction_score", ctypes.c_double),
                ("prediction_threshold", ctypes.c_double), ("prediction_lead_s", ctypes.c_double),
                ("prediction_refresh_s", ctypes.c_double), ("proc_p50_ns", ctypes.c_uint32),
                ("proc_p99_ns", ctypes.c_uint32), ("proc_p999_ns", ctypes.c_uint32),
                ("proc_max_ns", ctypes.c_uint32), ("active_alarms", ctypes.c_uint32),
                ("reserved", ctypes.c_uint32), ("ticks_behind", ctypes.c_uint64),
                ("uptime_ms", ctypes.c_uint64)]

    @staticmethod
    def type_name():
        return "sabir::MonitorStatus"


def layout(cls):
    return {"size": ctypes.sizeof(cls),
            "offsets": {name: getattr(cls, name).offset for name, _ in cls._fields_}}


def alarm_dict(a):
    n = min(a.contributor_count, 8)
    return {"alarm_id": a.alarm_id, "kind": ALARM_KINDS.get(a.kind, a.kind),
            "severity": SEVERITIES.get(a.severity, a.severity),
            "state": STATES.get(a.state, a.state), "tick": a.header.tick,
            "onset_tick": a.onset_tick, "score": a.score, "threshold": a.threshold,
            "horizon_ticks": a.horizon_ticks,
            "lead_time_s": None if math.isnan(a.lead_time_s) else a.lead_time_s,
            "contributors": [[a.contributor_index[i], a.contributor_nll[i]] for i in range(n)]}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--prefix", default="sabir", help="service-name prefix (ipc.prefix)")
    p.add_argument("--seconds", type=float, default=0, help="stop after this long (0: never)")
    p.add_argument("--json", action="store_true", help="one JSON object per alarm")
    p.add_argument("--check-layout", action="store_true", help="print the ctypes layouts and exit")
    args = p.parse_args()
    if args.check_layout:
        print(json.dumps({"Alarm": layout(Alarm), "MonitorStatus": layout(MonitorStatus)}))
        return 0
    import iceoryx2 as iox2  # imported here so --check-layout works without the bindings

    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)

    def subscriber(topic, payload):
        name = iox2.ServiceName.new(f"{args.prefix}/{topic}")
        while True:
            try:
                svc = node.service_builder(name).publish_subscribe(payload).open()
                return svc.subscriber_builder().create()
            except Exception as e:  # the monitor may not run yet: wait for its services
                if args.seconds and time.monotonic() - started > args.seconds:
                    raise SystemExit(f"no {name} service: {e}")
                time.sleep(0.2)

    started = time.monotonic()
    alarms = subscriber("monitor/alarm", Alarm)
    status = subscriber("monitor/status", MonitorStatus)
    last_line = 0.0
    while not args.seconds or time.monotonic() - started < args.seconds:
        while True:
            s = alarms.receive()
            if s is None:
                break
            a = s.payload().contents
            if a.header.version != PROTOCOL_VERSION or a.header.kind != KIND_ALARM:
                print(f"refused a sample of protocol {a.header.version}, kind {a.header.kind}",
                      file=sys.stderr)
                continue
            d = alarm_dict(a)
            if args.json:
                print(json.dumps(d), flush=True)
            else:
                print(f"ALARM {d['state']} {d['severity']} {d['kind']} at tick {d['tick']}: "
                      f"score {d['score']:.1f} / threshold {d['threshold']:.1f}", flush=True)
        newest = None
        while True:
            s = status.receive()
            if s is None:
                break
            newest = s.payload().contents
        if newest is not None and not args.json and time.monotonic() - last_line > 1.0:
            last_line = time.monotonic()
            print(f"status: score {newest.score:.1f} / {newest.threshold:.1f}, "
                  f"seen {newest.samples_seen}, lost {newest.samples_lost}, "
                  f"p99 {newest.proc_p99_ns / 1000:.1f} us", flush=True)
        time.sleep(0.01)
    return 0


if __name__ == "__main__":
    sys.exit(main())
