#!/usr/bin/env python3
"""A pymodbus RTU server implementing the motor processor register map of docs/bus.md.

An independent implementation of the map, version 1.1 (simpler motion: constant speed, no
ramps, no servo lag) used to check that the actuator proxy speaks the documented protocol
and nothing private to the Rust emulator. Units 1..N, two axes each, broadcast (unit 0)
enabled. The step table (0x0200: a release, then one 16-register slice per unit id) is the
command blocks at 0x0100 and RELEASE seen from a frame that every processor hears.

Prints READY on stdout once the serial port is open. Runs until killed.
"""

import argparse
import logging
import sys
import time

from pymodbus import FramerType
from pymodbus.constants import ExcCodes
from pymodbus.server import ModbusSerialServer
from pymodbus.simulator import DataType, SimData, SimDevice

import asyncio

# The map (docs/bus.md).
PROCESSOR_ID = 0x2098
IR_IDENTITY_LEN = 5
IR_STATUS_BASE = 0x0010
IR_AXIS_BASE = 0x0014
IR_AXIS_STRIDE = 10
IR_RELEASE_AGE = IR_AXIS_BASE + 2 * IR_AXIS_STRIDE  # 0x28, map 1.2
IR_LEN = IR_RELEASE_AGE + 1
RELEASE_AGE_NONE = 0xFFFF
HR_WATCHDOG = 0x0000
HR_RELEASE = 0x0001
HR_AXIS_BASE = 0x0100
HR_AXIS_STRIDE = 8
HR_STEP_RELEASE = 0x0200
HR_STEP_SLICE_BASE = 0x0201
HR_STEP_SLICE_LEN = 2 * HR_AXIS_STRIDE
HR_STEP_UNITS = 24
HR_STEP_END = HR_STEP_SLICE_BASE + HR_STEP_UNITS * HR_STEP_SLICE_LEN

CMD_NONE, CMD_MOVE, CMD_CHANGE_SPEED, CMD_DECEL_STOP, CMD_STOP_NOW, CMD_RESET_ALARM, CMD_PRESET = range(7)
ST_STOPPED, ST_LOADED, ST_ACCEL, ST_CONST, ST_DECEL = range(5)
CAUSE_NONE, CAUSE_DONE, CAUSE_DECEL, CAUSE_IMMEDIATE, CAUSE_LIMIT, CAUSE_ALARM, CAUSE_WATCHDOG = range(7)
RES_NONE, RES_ACCEPTED, RES_RUNNING, RES_COMPLETED, RES_ABORTED = range(5)
RES_REJECTED_PARAMETER, RES_REJECTED_COMMAND, RES_REJECTED_STALE = 6, 7, 8
RES_REJECTED_NOT_CONFIGURED = 10
F_IN_POSITION, F_MOVING, F_WATCHDOG, F_LOADED = 1 << 0, 1 << 4, 1 << 5, 1 << 6
PF_CONFIGURED = 1 << 0


def split_i32(v):
    u = v & 0xFFFFFFFF
    return [(u >> 16) & 0xFFFF, u & 0xFFFF]


def join_i32(hi, lo):
    u = ((hi & 0xFFFF) << 16) | (lo & 0xFFFF)
    return u - (1 << 32) if u & 0x80000000 else u


class Axis:
    def __init__(self, pos):
        self.pos = float(pos)
        self.target = int(pos)
        self.speed = 0.0
        self.moving = False
        self.loaded = None  # (seq, target, speed)
        self.cause = CAUSE_NONE
        self.result = RES_NONE
        self.applied = 0
        self.watchdog = False

    def advance(self, dt):
        if not self.moving or dt <= 0:
            return
        d = self.target - self.pos
        step = self.speed * dt
        if abs(d) <= step:
            self.pos = float(self.target)
            self.moving = False
            self.cause = CAUSE_DONE
            self.result = RES_COMPLETED
        else:
            self.pos += step if d > 0 else -step

    def status(self):
        flags = 0
        if not self.moving:
            flags |= F_IN_POSITION
        else:
            flags |= F_MOVING
        if self.watchdog:
            flags |= F_WATCHDOG
        if self.loaded is not None:
            flags |= F_LOADED
        state = ST_CONST if self.moving else (ST_LOADED if self.loaded else ST_STOPPED)
        left = self.target - round(self.pos) if self.moving else 0
        return (
            split_i32(round(self.pos))
            + split_i32(left)
            + [state, self.cause, self.result, flags, self.applied, 0]
        )


class Processor:
    def __init__(self, unit, map_version, start_pulses):
        self.unit = unit
        self.map_version = map_version
        self.axes = [Axis(start_pulses), Axis(start_pulses)]
        self.watchdog_ms = 500
        self.configured = False
        self.release_seq = 0
        self.released_at = None
        self.last_cmd = [time.monotonic()] * 2
        self.last_t = time.monotonic()

    def advance(self):
        now = time.monotonic()
        dt = now - self.last_t
        self.last_t = now
        for i, a in enumerate(self.axes):
            a.advance(dt)
            if self.watchdog_ms and (a.moving or a.loaded) and now - self.last_cmd[i] > self.watchdog_ms / 1000:
                a.loaded = None
                if a.moving:
                    a.moving = False
                    a.cause = CAUSE_WATCHDOG
                    a.result = RES_ABORTED
                a.watchdog = True

    def input_registers(self):
        regs = [PROCESSOR_ID, self.map_version, 2, self.unit, 7] + [0] * (IR_STATUS_BASE - IR_IDENTITY_LEN)
        regs += [1, self.release_seq, PF_CONFIGURED if self.configured else 0, 0]
        for a in self.axes:
            regs += a.status()
        # The release age in 0.1 ms of this processor's clock.
        if self.released_at is None:
            regs.append(RELEASE_AGE_NONE)
        else:
            regs.append(min(round((time.monotonic() - self.released_at) * 1e4), RELEASE_AGE_NONE))
        return regs

    def command(self, k, block):
        a = self.axes[k]
        cmd, seq, thi, tlo, speed, accel, decel = block[:7]
        target = join_i32(thi, tlo)
        if cmd == CMD_NONE:
            return
        if cmd == CMD_MOVE:
            if speed == 0 or accel == 0 or decel == 0:
                a.result = RES_REJECTED_PARAMETER
                return
            a.loaded = (seq, target, speed / 100.0)
            a.watchdog = False
            a.result = RES_ACCEPTED
        elif cmd == CMD_CHANGE_SPEED:
            a.speed = speed / 100.0
            a.applied = seq
            a.result = RES_ACCEPTED
        elif cmd in (CMD_DECEL_STOP, CMD_STOP_NOW):
            a.loaded = None
            if a.moving:
                a.moving = False
                a.cause = CAUSE_DECEL if cmd == CMD_DECEL_STOP else CAUSE_IMMEDIATE
            a.applied = seq
            a.result = RES_ACCEPTED
        elif cmd == CMD_RESET_ALARM:
            a.watchdog = False
            a.applied = seq
            a.result = RES_ACCEPTED
        elif cmd == CMD_PRESET:
            if not a.moving:
                a.pos = float(target)
                a.target = target
                a.applied = seq
                a.result = RES_ACCEPTED
        else:
            a.result = RES_REJECTED_COMMAND

    def release(self, seq):
        self.release_seq = seq
        self.released_at = time.monotonic()
        for a in self.axes:
            if a.loaded is None:
                continue
            lseq, target, speed = a.loaded
            a.loaded = None
            if lseq != seq:
                a.result = RES_REJECTED_STALE
                continue
            a.target, a.speed = target, speed
            a.moving = True
            a.applied = lseq
            a.cause = CAUSE_NONE
            a.result = RES_RUNNING

    def own_slice(self):
        return HR_STEP_SLICE_BASE + (self.unit - 1) * HR_STEP_SLICE_LEN

    def translate(self, addr):
        """The register a holding address stands for on this processor: the step table's
        release is RELEASE, its own slice is its command blocks; None for another unit's
        slice (ignored)."""
        if addr == HR_STEP_RELEASE:
            return HR_RELEASE
        if HR_STEP_SLICE_BASE <= addr < HR_STEP_END:
            off = addr - self.own_slice()
            return HR_AXIS_BASE + off if 0 <= off < HR_STEP_SLICE_LEN else None
        return addr

    def table_value(self, addr, holding):
        """What a read of the step table at `addr` returns."""
        t = self.translate(addr)
        if t is None:
            return 0
        if t == HR_RELEASE:
            return self.release_seq
        return holding_value(holding, t)

    def write(self, address, values, holding):
        """Applies a write of `values` at `address`; `holding` is the register list (already
        holding the old values, pymodbus stores the new ones after this returns)."""
        now = time.monotonic()
        new = {}
        for i, v in enumerate(values):
            t = self.translate(address + i)
            if t is not None:
                new[t] = v
                if t >= HR_AXIS_BASE:
                    # A slice of the step table writes the command blocks themselves.
                    holding[t - HR_START] = v
        commanded = set()
        release = None
        for addr in new:
            if addr == HR_WATCHDOG:
                self.watchdog_ms = new[addr]
                self.configured = True
                self.last_cmd = [now, now]
            elif addr == HR_RELEASE:
                release = new[addr]
                self.last_cmd = [now, now]
            elif HR_AXIS_BASE <= addr < HR_AXIS_BASE + 2 * HR_AXIS_STRIDE:
                k = (addr - HR_AXIS_BASE) // HR_AXIS_STRIDE
                self.last_cmd[k] = now
                if (addr - HR_AXIS_BASE) % HR_AXIS_STRIDE == 0:
                    commanded.add(k)
        for k in sorted(commanded):
            base = HR_AXIS_BASE + k * HR_AXIS_STRIDE
            block = [new.get(base + j, holding_value(holding, base + j)) for j in range(8)]
            if block[0] in (CMD_MOVE, CMD_CHANGE_SPEED, CMD_PRESET) and not self.configured:
                self.axes[k].result = RES_REJECTED_NOT_CONFIGURED
                continue
            self.command(k, block)
        if release is not None:
            self.release(release)


HR_START = 0
HR_SIZE = HR_STEP_END


def holding_valid(a):
    return a in (HR_WATCHDOG, HR_RELEASE) or HR_AXIS_BASE <= a < HR_AXIS_BASE + 2 * HR_AXIS_STRIDE or HR_STEP_RELEASE <= a < HR_STEP_END


def holding_value(holding, addr):
    return holding[addr - HR_START]


def make_device(proc):
    async def action(func_code, start_address, address, count, registers, set_values):
        proc.advance()
        if func_code == 4:
            regs = proc.input_registers()
            registers[: len(regs)] = regs
            return None
        if func_code in (6, 16) and set_values is not None:
            end = address + len(set_values)
            if not all(holding_valid(a) for a in range(address, end)):
                return ExcCodes.ILLEGAL_ADDRESS
            proc.write(address, list(set_values), registers)
        elif func_code == 3:
            for a in range(address, address + count):
                if not holding_valid(a):
                    return ExcCodes.ILLEGAL_ADDRESS
            for a in range(max(address, HR_STEP_RELEASE), min(address + count, HR_STEP_END)):
                registers[a - HR_START] = proc.table_value(a, registers)
        return None

    coils = [SimData(0, count=16, values=False, datatype=DataType.BITS)]
    discretes = [SimData(0, count=16, values=False, datatype=DataType.BITS)]
    holding = [SimData(HR_START, count=HR_SIZE, values=0, datatype=DataType.REGISTERS)]
    inputs = [SimData(0, count=IR_LEN, values=0, datatype=DataType.REGISTERS)]
    return SimDevice(
        id=proc.unit,
        simdata=(coils, discretes, holding, inputs),
        action=action,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--port", required=True, help="serial device to serve")
    ap.add_argument("--baud", type=int, default=115200)
    ap.add_argument("--parity", default="N", choices=["N", "E", "O"])
    ap.add_argument("--stopbits", type=int, default=2, choices=[1, 2])
    ap.add_argument("--units", type=int, default=6)
    ap.add_argument("--map-version", type=lambda s: int(s, 0), default=0x0102)
    ap.add_argument("--start-pulses", type=int, default=9167)
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)

    procs = [Processor(u, args.map_version, args.start_pulses) for u in range(1, args.units + 1)]
    devices = [make_device(p) for p in procs]

    def on_connect(connected):
        if connected:
            print("READY", flush=True)

    async def run():
        server = ModbusSerialServer(
            devices,
            framer=FramerType.RTU,
            port=args.port,
            baudrate=args.baud,
            parity=args.parity,
            stopbits=args.stopbits,
            bytesize=8,
            broadcast_enable=True,
            trace_connect=on_connect,
        )
        await server.serve_forever()

    asyncio.run(run())


if __name__ == "__main__":
    sys.exit(main())
