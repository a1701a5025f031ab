"""Subscribes to a VGT run's actuator states and verdicts with iceoryx2's Python bindings and
prints every decoded sample as one JSON line (the Rust test `ipc_python` checks them).

usage: subscribe.py --prefix P [--domain D] (--period-ms N | --period-ns N) --count N
                    [--payloads state,verdict] [--timeout-s 30]

Output lines (JSON objects, field "type"):
  layout          sizes, alignments, offsets and QoS of the ctypes mirrors
  ready           the subscribers exist (start publishing now)
  sample          a decoded, validated payload: {"service", "payload": {...}}
  invalid         a payload that broke the contract: {"service", "error"}
  missed_deadline no event on a service within its deadline: {"service"}
  done            the requested count arrived for every service: {"received"}
Exit status: 0 done, 3 timeout, 2 bad arguments.
"""

import argparse
import importlib.metadata
import json
import sys
import time

import iceoryx2 as iox2
import vgt_ipc


def say(obj):
    print(json.dumps(obj, allow_nan=True), flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--prefix", required=True)
    ap.add_argument("--domain")
    ap.add_argument("--period-ms", type=int)
    ap.add_argument("--period-ns", type=int, help="the wall period in ns, when not whole ms")
    ap.add_argument("--count", type=int, required=True)
    ap.add_argument("--payloads", default="state,verdict")
    ap.add_argument("--timeout-s", type=float, default=30.0)
    args = ap.parse_args()

    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)

    wanted = [p for p in args.payloads.split(",") if p]
    classes = {"state": vgt_ipc.ActuatorState, "verdict": vgt_ipc.Verdict}
    try:
        chosen = [classes[p] for p in wanted]
    except KeyError as e:
        print(f"unknown payload {e}", file=sys.stderr)
        return 2

    say(
        {
            "type": "layout",
            "bindings": importlib.metadata.version("iceoryx2"),
            "contract_version": vgt_ipc.CONTRACT_VERSION,
            "structs": vgt_ipc.layout(),
            "pubsub_qos": vgt_ipc.PUBSUB_QOS,
            "event_qos": vgt_ipc.EVENT_QOS,
        }
    )

    node = vgt_ipc.create_node(args.prefix, "python", args.domain)
    if (args.period_ms is None) == (args.period_ns is None):
        ap.error("give exactly one of --period-ms and --period-ns")
    period_ns = args.period_ns if args.period_ns is not None else args.period_ms * 1_000_000
    waitset = iox2.WaitSetBuilder.new().create(iox2.ServiceType.Ipc)

    ports = []
    for cls in chosen:
        # Listener before subscriber: no sample's notification is missed.
        event = vgt_ipc.open_event(node, args.prefix, cls.SERVICE, period_ns)
        listener = event.listener_builder().create()
        subscriber = vgt_ipc.open_pubsub(node, args.prefix, cls).subscriber_builder().create()
        deadline = listener.deadline
        guard = (
            waitset.attach_deadline(listener, deadline)
            if deadline is not None
            else waitset.attach_notification(listener)
        )
        ports.append((cls, listener, subscriber, guard))

    received = {cls.SERVICE: 0 for cls in chosen}
    deadlines = [p[1].deadline for p in ports]
    say({"type": "ready", "deadline_ns": [d.as_nanos() if d else None for d in deadlines]})

    def drain(cls, subscriber):
        while True:
            sample = subscriber.receive()
            if sample is None:
                return
            payload = sample.payload().contents
            try:
                vgt_ipc.validate(payload)
            except vgt_ipc.ContractError as e:
                say({"type": "invalid", "service": cls.SERVICE, "error": str(e)})
            else:
                plain = vgt_ipc.to_plain(payload)
                say({"type": "sample", "service": cls.SERVICE, "payload": plain})
                received[cls.SERVICE] += 1
            # Release the shared-memory sample at once (max borrowed samples is 2).
            del payload
            sample.delete()

    end = time.monotonic() + args.timeout_s
    while min(received.values()) < args.count:
        left = end - time.monotonic()
        if left <= 0:
            say({"type": "timeout", "received": received})
            return 3
        attachments, result = waitset.wait_and_process_with_timeout(
            iox2.Duration.from_secs_f64(min(left, 1.0))
        )
        if result in (iox2.WaitSetRunResult.TerminationRequest, iox2.WaitSetRunResult.Interrupt):
            return 3
        for attachment in attachments:
            for cls, listener, subscriber, guard in ports:
                if attachment.has_event_from(guard):
                    # Take the events, or the WaitSet wakes again at once.
                    listener.try_wait()
                    drain(cls, subscriber)
                elif attachment.has_missed_deadline(guard):
                    say({"type": "missed_deadline", "service": cls.SERVICE})
        # Samples can be pending without a notification yet (history, a raw send).
        for cls, _listener, subscriber, _guard in ports:
            drain(cls, subscriber)

    say({"type": "done", "received": received})
    return 0


if __name__ == "__main__":
    sys.exit(main())
