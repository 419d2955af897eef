#!/usr/bin/env python3
"""Watch SABiR rigs on another host over Zenoh: their bridges' alarms, and each rig's bridge
coming and going.

Uses the official Zenoh Python package, at the Rust crate's version:

    pip install eclipse-zenoh==1.10.2
    python3 examples/python/sabir_zenoh_watch.py --connect tls/router.lab:7447 \\
        --tls-ca lab-ca.pem --tls-cert me.pem --tls-key me.key [--rig NAME] [--json]

It reads what `sabir-bridge run` publishes (docs/deployment.md has the key table): every
`sabir/<rig>/alarm` sample, a JSON object with the alarm's kind, severity, state, score,
threshold, cause and top variables; and the liveliness token `sabir/<rig>/bridge`, which
Zenoh withdraws when a bridge dies or its link drops. Human-readable lines by default; with
--json one JSON object per line, the alarm as the bridge sent it (what the CI test reads),
and `{"rig": ..., "bridge": "up" | "gone"}` for liveliness.

Over `tls/` endpoints the three certificate files are required: the peer is authenticated by
its certificate and must authenticate the far end, as the bridge's own clients do. A session
that cannot be opened (refused, untrusted, nothing listening) exits 4 with the reason.
"""

import argparse
import json
import queue
import sys
import time

EXIT_USAGE = 2
EXIT_CONNECT = 4


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--connect", required=True, action="append",
                   help="a Zenoh endpoint to connect to (tcp/HOST:PORT or tls/HOST:PORT); repeatable")
    p.add_argument("--rig", default="*", help="one rig's name (default: every rig)")
    p.add_argument("--tls-ca", help="the CA that signed the far end's certificate (PEM)")
    p.add_argument("--tls-cert", help="this client's certificate (PEM)")
    p.add_argument("--tls-key", help="this client's private key (PEM, owner-only)")
    p.add_argument("--seconds", type=float, default=0.0,
                   help="stop after this long (default: run until interrupted)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    args = p.parse_args()
    tls = [args.tls_ca, args.tls_cert, args.tls_key]
    if any(e.startswith("tls/") for e in args.connect) and not all(tls):
        missing = [n for n, v in zip(["--tls-ca", "--tls-cert", "--tls-key"], tls) if not v]
        p.error(f"a tls/ endpoint needs {', '.join(missing)}")
    if any(tls) and not all(tls):
        p.error("--tls-ca, --tls-cert and --tls-key go together")
    for e in args.connect:
        if not (e.startswith("tcp/") or e.startswith("tls/")):
            p.error(f"--connect {e}: expected tcp/HOST:PORT or tls/HOST:PORT")
    if "/" in args.rig:
        p.error(f"--rig {args.rig}: a rig's name has no '/'")
    return args


def session_config(zenoh, args):
    """A client session to the given endpoints, with mutual TLS when certificates are given."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    # The bridge's clients never scout: only the named endpoints are dialled.
    conf.insert_json5("scouting/multicast/enabled", "false")
    if args.tls_ca:
        tls = "transport/link/tls/"
        conf.insert_json5(tls + "root_ca_certificate", json.dumps(args.tls_ca))
        conf.insert_json5(tls + "connect_certificate", json.dumps(args.tls_cert))
        conf.insert_json5(tls + "connect_private_key", json.dumps(args.tls_key))
        conf.insert_json5(tls + "enable_mtls", "true")
        conf.insert_json5(tls + "verify_name_on_connect", "true")
    return conf


def describe(alarm):
    """One line for a person: what the monitor raised, how far over its threshold, and why."""
    score, threshold = alarm.get("score"), alarm.get("threshold")
    numbers = ""
    if score is not None and threshold is not None:
        numbers = f" (score {score:.4g}, threshold {threshold:.4g})"
    top = ", ".join(f"{c['variable']} {c['nats']:.3g}" for c in alarm.get("contributors", [])[:3]
                    if c.get("nats") is not None)
    unexplained = (None, "unexplained", "unknown")
    why = f" points at {alarm['cause']}" if alarm.get("cause") not in unexplained else ""
    forged = " NOT AUTHENTICATED" if alarm.get("authenticated") is False else ""
    line = (f"rig {alarm['rig']}: ALARM {alarm['state']} {alarm['severity']} {alarm['kind']} "
            f"#{alarm['alarm_id']} at tick {alarm['tick']}{numbers}{why}{forged}")
    return line + (f"; top: {top}" if top else "")


def main():
    args = parse_args()
    try:
        import zenoh
    except ImportError:
        print("the Zenoh Python package is not installed: pip install eclipse-zenoh==1.10.2",
              file=sys.stderr)
        return EXIT_USAGE
    zenoh.init_log_from_env_or("error")
    try:
        session = zenoh.open(session_config(zenoh, args))
    except zenoh.ZError as e:
        print(f"connecting to {', '.join(args.connect)}: {e}", file=sys.stderr)
        return EXIT_CONNECT

    # Zenoh calls back on its own threads; the main thread prints, in arrival order.
    events = queue.Queue()
    alarms = session.declare_subscriber(f"sabir/{args.rig}/alarm",
                                        lambda s: events.put(("alarm", s)))
    bridges = session.liveliness().declare_subscriber(f"sabir/{args.rig}/bridge",
                                                      lambda s: events.put(("bridge", s)),
                                                      history=True)
    deadline = time.monotonic() + args.seconds if args.seconds > 0 else None
    try:
        while True:
            timeout = None if deadline is None else deadline - time.monotonic()
            if timeout is not None and timeout <= 0:
                break
            try:
                what, sample = events.get(timeout=timeout)
            except queue.Empty:
                break
            if what == "alarm":
                try:
                    alarm = json.loads(sample.payload.to_string())
                except ValueError as e:
                    print(f"{sample.key_expr}: not a JSON alarm ({e}); skipped", file=sys.stderr)
                    continue
                print(json.dumps(alarm) if args.json else describe(alarm), flush=True)
            else:
                rig = str(sample.key_expr).split("/")[1]
                state = "up" if sample.kind == zenoh.SampleKind.PUT else "gone"
                print(json.dumps({"rig": rig, "bridge": state}) if args.json
                      else f"rig {rig}: bridge {state}", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        alarms.undeclare()
        bridges.undeclare()
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
