#!/usr/bin/env python3
"""A pymodbus RTU client that reads and drives the rig emulator through the register map of
docs/bus.md only: identity of every processor (map 1.2), watchdog, a MOVE loaded on two axes
of two processors, one broadcast release, status polled until both axes are done; then one
broadcast of the step table (map 1.1) that loads and starts a MOVE on two axes of two other
processors in a single frame, polled until done.

Prints one JSON line with what it saw; exits 0 when every check passed, 1 otherwise.
"""

import argparse
import json
import sys
import time

from pymodbus import FramerType
from pymodbus.client import ModbusSerialClient

PROCESSOR_ID = 0x2098
MAP_VERSION = 0x0102
IR_STATUS_BASE = 0x0010
IR_STATUS_LEN = 25
RELEASE_AGE_NONE = 0xFFFF
HR_WATCHDOG = 0x0000
HR_RELEASE = 0x0001
HR_AXIS_BASE = 0x0100
HR_AXIS_STRIDE = 8
HR_STEP_RELEASE = 0x0200
SLICE_LEN = 16
CMD_MOVE = 1
CAUSE_DONE = 1
RES_COMPLETED = 3
F_IN_POSITION = 1 << 0
F_MOVING = 1 << 4
F_LOADED = 1 << 6


def fail(msg):
    print(f"client_drives_emulator: FAIL: {msg}", flush=True)
    sys.exit(1)


def split_i32(v):
    u = v & 0xFFFFFFFF
    return [(u >> 16) & 0xFFFF, u & 0xFFFF]


def join_i32(hi, lo):
    u = ((hi & 0xFFFF) << 16) | (lo & 0xFFFF)
    return u - (1 << 32) if u & 0x80000000 else u


def status(c, unit):
    r = c.read_input_registers(IR_STATUS_BASE, count=IR_STATUS_LEN, device_id=unit)
    if r.isError():
        fail(f"unit {unit}: status read failed: {r}")
    regs = r.registers
    axes = []
    for k in range(2):
        a = regs[4 + 10 * k : 14 + 10 * k]
        axes.append(
            {
                "position": join_i32(a[0], a[1]),
                "left": join_i32(a[2], a[3]),
                "state": a[4],
                "cause": a[5],
                "result": a[6],
                "flags": a[7],
                "applied": a[8],
                "alarm": a[9],
            }
        )
    return {
        "boot": regs[0],
        "release": regs[1],
        "proc_flags": regs[2],
        "axes": axes,
        "release_age": regs[24],
    }


def wait_done(c, moves, start, seq):
    """Polls until every (unit, axis, delta) of `moves` completed its MOVE `seq`."""
    deadline = time.monotonic() + 15
    final = {}
    while time.monotonic() < deadline:
        done = True
        for unit, axis, delta in moves:
            a = status(c, unit)["axes"][axis]
            final[f"{unit}.{axis}"] = a
            if not (
                a["cause"] == CAUSE_DONE
                and a["result"] == RES_COMPLETED
                and a["flags"] & F_IN_POSITION
                and a["position"] == start[(unit, axis)] + delta
            ):
                done = False
        if done:
            break
        time.sleep(0.1)
    else:
        fail(f"moves did not complete: {final}")
    for unit, axis, _ in moves:
        if final[f"{unit}.{axis}"]["applied"] != seq:
            fail(f"unit {unit} axis {axis}: applied seq {final[f'{unit}.{axis}']['applied']}")
    return final


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--port", required=True)
    ap.add_argument("--baud", type=int, default=115200)
    ap.add_argument("--parity", default="N")
    ap.add_argument("--stopbits", type=int, default=2, choices=[1, 2])
    args = ap.parse_args()

    c = ModbusSerialClient(
        args.port,
        framer=FramerType.RTU,
        baudrate=args.baud,
        parity=args.parity,
        stopbits=args.stopbits,
        bytesize=8,
        timeout=1,
        retries=2,
    )
    if not c.connect():
        fail(f"cannot open {args.port}")

    seen = {"identity": {}}
    for unit in range(1, 7):
        r = c.read_input_registers(0, count=5, device_id=unit)
        if r.isError():
            fail(f"unit {unit}: identity read failed: {r}")
        pid, ver, axes, uid, fw = r.registers
        if pid != PROCESSOR_ID or ver != MAP_VERSION or axes != 2 or uid != unit:
            fail(f"unit {unit}: bad identity {r.registers}")
        seen["identity"][unit] = r.registers
        w = c.write_register(HR_WATCHDOG, 5000, device_id=unit)
        if w.isError():
            fail(f"unit {unit}: watchdog write failed: {w}")

    # An illegal address must give a Modbus exception, not data.
    r = c.read_input_registers(0x0200, count=2, device_id=1)
    if not r.isError():
        fail("reading an unmapped input register did not raise an exception")

    moves = [(1, 0, +100), (3, 1, -50)]  # (unit, axis, delta pulses)
    start = {}
    seq = 7
    for unit, axis, delta in moves:
        s = status(c, unit)
        pos = s["axes"][axis]["position"]
        start[(unit, axis)] = pos
        block = [CMD_MOVE, seq] + split_i32(pos + delta) + [8000, 167, 167]
        w = c.write_registers(HR_AXIS_BASE + HR_AXIS_STRIDE * axis, block, device_id=unit)
        if w.isError():
            fail(f"unit {unit} axis {axis}: load failed: {w}")
        hr = c.read_holding_registers(HR_AXIS_BASE + HR_AXIS_STRIDE * axis, count=7, device_id=unit)
        if hr.isError() or hr.registers != block:
            fail(f"unit {unit} axis {axis}: command block reads back {hr}")
        s = status(c, unit)
        if not s["axes"][axis]["flags"] & F_LOADED:
            fail(f"unit {unit} axis {axis}: not loaded after the write: {s}")

    time.sleep(0.3)
    for unit, axis, _ in moves:
        s = status(c, unit)
        if s["axes"][axis]["position"] != start[(unit, axis)] or s["axes"][axis]["flags"] & F_MOVING:
            fail(f"unit {unit} axis {axis}: moved before the release: {s}")

    unit = moves[0][0]
    if status(c, unit)["release_age"] != RELEASE_AGE_NONE:
        fail(f"unit {unit}: a release age before any release")
    # One broadcast releases both.
    c.write_register(HR_RELEASE, seq, device_id=0, no_response_expected=True)
    time.sleep(0.05)
    age = status(c, unit)["release_age"]
    if age == RELEASE_AGE_NONE or age > 30000:
        fail(f"unit {unit}: release age {age} (0.1 ms) just after the release")

    final = wait_done(c, moves, start, seq)
    if not age < status(c, unit)["release_age"] < RELEASE_AGE_NONE:
        fail(f"unit {unit}: the release age did not grow from {age}")

    # The step table: one broadcast frame, the release first, then one slice per unit
    # (both command blocks with their reserved words); units without a move get COMMAND 0.
    table_moves = [(2, 0, +40), (6, 1, -30)]
    table_seq = 8
    table = [table_seq] + [0] * (6 * SLICE_LEN)
    for unit, axis, delta in table_moves:
        pos = status(c, unit)["axes"][axis]["position"]
        start[(unit, axis)] = pos
        at = 1 + (unit - 1) * SLICE_LEN + HR_AXIS_STRIDE * axis
        table[at : at + 7] = [CMD_MOVE, table_seq] + split_i32(pos + delta) + [8000, 167, 167]
    c.write_registers(HR_STEP_RELEASE, table, device_id=0, no_response_expected=True)
    time.sleep(0.05)
    final.update(wait_done(c, table_moves, start, table_seq))
    seen["start"] = {f"{u}.{a}": p for (u, a), p in start.items()}
    seen["final"] = final
    c.close()
    print(json.dumps(seen), flush=True)
    print("client_drives_emulator: OK", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
