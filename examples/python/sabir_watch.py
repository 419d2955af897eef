#!/usr/bin/env python3
"""Watch a SABiR monitor from Python: print alarms as they arrive and a status line.

Uses the official iceoryx2 Python bindings, pinned to the Rust crate's version:

    pip install iceoryx2==0.10.0
    python3 examples/python/sabir_watch.py [--prefix sabir] [--seconds N] [--json]

Nothing about the wire is copied by hand: the payload structures (iceoryx2 type names, fields,
offsets), the enum values, the service names and the state vector's variable names all come
from protocol/protocol.json, which the Rust build generates from its types and a test keeps
current. Alarms name their contributing variables from it, without the model file.
`--check-layout` prints the ctypes layouts built from it; with --json every alarm is one JSON
object per line (what the CI test reads).
"""

import argparse
import ctypes
import json
import math
import os
import sys
import time

DEFAULT_PROTOCOL = os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                "..", "..", "protocol", "protocol.json")
SCALARS = {"u8": ctypes.c_uint8, "u16": ctypes.c_uint16, "u32": ctypes.c_uint32,
           "u64": ctypes.c_uint64, "f32": ctypes.c_float, "f64": ctypes.c_double}


class Protocol:
    """The wire protocol as protocol.json describes it: ctypes structures, enums, names."""

    def __init__(self, path):
        with open(path) as f:
            self.doc = json.load(f)
        self.version = self.doc["protocol_version"]
        self.structs = {}
        for name in self.doc["payloads"]:
            self.struct(name)
        self.enums = {name: {v: k for k, v in e["values"].items()}
                      for name, e in self.doc["enums"].items()}
        self.kinds = self.doc["enums"]["PayloadKind"]["values"]
        self.variables = self.doc["state_vector"]

    def struct(self, name):
        if name in self.structs:
            return self.structs[name]
        spec = self.doc["payloads"][name]
        fields = []
        for f in spec["fields"]:
            t = self.struct(f["type"]) if f["type"] in self.doc["payloads"] else SCALARS[f["type"]]
            fields.append((f["name"], t * f["count"] if f["count"] > 1 else t))
        attrs = {"_fields_": fields}
        if "type_name" in spec:
            attrs["type_name"] = staticmethod(lambda tn=spec["type_name"]: tn)
        cls = type(name, (ctypes.Structure,), attrs)
        if ctypes.sizeof(cls) != spec["size"]:
            raise SystemExit(f"{name}: ctypes size {ctypes.sizeof(cls)} != {spec['size']}")
        for f in spec["fields"]:
            if getattr(cls, f["name"]).offset != f["offset"]:
                raise SystemExit(f"{name}.{f['name']}: offset differs from protocol.json")
        self.structs[name] = cls
        return cls

    def service(self, topic, prefix):
        for s in self.doc["services"]:
            if s["name"].endswith("/" + topic):
                return s["name"].replace("<prefix>", prefix)
        raise KeyError(topic)

    def layout(self, name):
        cls = self.structs[name]
        return {"size": ctypes.sizeof(cls),
                "offsets": {f: getattr(cls, f).offset for f, _ in cls._fields_}}

    def alarm_dict(self, a):
        n = min(a.contributor_count, self.doc["constants"]["ALARM_CONTRIBUTORS"])
        contributors = []
        for i in range(n):
            index = a.contributor_index[i]
            v = self.variables[index] if index < len(self.variables) else None
            contributors.append({"index": index, "name": v["name"] if v else None,
                                 "unit": v["unit"] if v else None, "nll": a.contributor_nll[i]})
        return {"alarm_id": a.alarm_id, "kind": self.enums["AlarmKind"].get(a.kind, a.kind),
                "severity": self.enums["Severity"].get(a.severity, a.severity),
                "state": self.enums["AlarmState"].get(a.state, a.state), "tick": a.header.tick,
                "onset_tick": a.onset_tick, "score": a.score, "threshold": a.threshold,
                "horizon_ticks": a.horizon_ticks,
                "lead_time_s": None if math.isnan(a.lead_time_s) else a.lead_time_s,
                "predicted_deviation_mm": (None if math.isnan(a.predicted_deviation_mm)
                                           else a.predicted_deviation_mm),
                "cause": self.enums["Cause"].get(a.cause, a.cause),
                "contributors": contributors}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--prefix", default="sabir", help="service-name prefix (ipc.prefix)")
    p.add_argument(
        "--root-path",
        default="",
        help="iceoryx2's root directory (ipc.root-path; /run/sabir/iceoryx2 when installed)",
    )
    p.add_argument("--seconds", type=float, default=0, help="stop after this long (0: never)")
    p.add_argument("--json", action="store_true", help="one JSON object per alarm")
    p.add_argument("--protocol", default=DEFAULT_PROTOCOL, help="protocol.json to load")
    p.add_argument("--check-layout", action="store_true", help="print the ctypes layouts and exit")
    args = p.parse_args()
    proto = Protocol(args.protocol)
    if args.check_layout:
        print(json.dumps({name: proto.layout(name) for name in proto.structs}))
        return 0
    import iceoryx2 as iox2  # imported here so --check-layout works without the bindings

    # An explicit configuration, as the daemons use: the current directory cannot change it.
    config = iox2.config.default()
    if args.root_path:
        root = args.root_path if args.root_path.endswith("/") else args.root_path + "/"
        config.global_cfg.root_path = iox2.Path.new(root)
    node = iox2.NodeBuilder.new().config(config).create(iox2.ServiceType.Ipc)
    Alarm, MonitorStatus = proto.structs["Alarm"], proto.structs["MonitorStatus"]

    def subscriber(topic, payload):
        name = iox2.ServiceName.new(proto.service(topic, args.prefix))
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
            if a.header.version != proto.version or a.header.kind != proto.kinds["Alarm"]:
                print(f"refused a sample of protocol {a.header.version}, kind {a.header.kind}",
                      file=sys.stderr)
                continue
            d = proto.alarm_dict(a)
            if args.json:
                print(json.dumps(d), flush=True)
            else:
                top = ", ".join(f"{c['name']} {c['nll']:.1f}" for c in d["contributors"][:3])
                cause = f" points at {d['cause']}" if d["cause"] != "Unexplained" else ""
                print(f"ALARM {d['state']} {d['severity']} {d['kind']} at tick {d['tick']}: "
                      f"score {d['score']:.1f} / threshold {d['threshold']:.1f}{cause}"
                      + (f" ({top})" if top else ""), flush=True)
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
