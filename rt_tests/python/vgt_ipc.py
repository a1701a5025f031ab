"""ctypes mirrors of the VGT IPC contract (Rust crate `shared_types`), for iceoryx2's Python
bindings (PyPI `iceoryx2`).

docs/ipc.md is the reference: byte layouts, service names, QoS, version rule. Everything here
must match `CONTRACT_VERSION` below; the Rust tests check the layouts and QoS tables of this
file against the Rust definitions.

How the bindings match a Rust payload type: a service's payload type is identified by
(type name, size, alignment). The bindings take the name from the class's static
`type_name()` method and size/alignment from `ctypes.sizeof`/`ctypes.alignment`; the Rust side
names its types with `#[type_name("vgt::...")]`. Without the method the bindings would use the
class name ("ActuatorState") and opening the service would fail with an incompatible payload.
"""

import ctypes
import math

import iceoryx2 as iox2

CONTRACT_VERSION = 3
CONTRACT_VERSION_ATTRIBUTE = "vgt.contract_version"

MAX_BAYS = 16
MAX_AXES = 48
MAX_NODES = 99
TASK_DIM = 5

# Header.payload values.
PAYLOAD_IDS = {
    "actuator_state": 1,
    "joint_rates": 2,
    "verdict": 3,
    "supervisor_status": 4,
    "ground_truth": 5,
    "control": 6,
    "run_info": 7,
    "fault_request": 8,
    "simulator_checkpoint": 9,
}

VERDICT_KINDS = {1: "approved", 2: "scaled", 3: "held", 4: "emergency_stop"}
SUPERVISOR_MODES = {
    1: "starting",
    2: "running",
    3: "holding",
    4: "emergency_stop",
    5: "stopping",
}
SCENARIO_STAGES = {1: "idle", 2: "approach", 3: "docking", 4: "docked", 5: "aborted"}
CONTROL_COMMANDS = {1: "reset", 2: "emergency_stop", 3: "shutdown"}
RUN_STATES = {1: "starting", 2: "running", 3: "stopping"}
BUS_KINDS = {1: "emulator", 2: "device"}
FAULT_KINDS = {
    1: "crc",
    2: "noise",
    3: "drop",
    4: "late",
    5: "silent",
    6: "stuck",
    7: "alarm",
    8: "glitch",
    9: "reboot",
    10: "garbage",
    11: "clear",
}
FAULT_OUTCOMES = {1: "applied", 2: "refused", 3: "unanswered"}
RUN_OUTCOMES = {
    1: "docked",
    2: "pattern-completed",
    3: "singular",
    4: "unreachable",
    5: "limit",
    6: "timeout",
}
NOTIFICATIONS = {
    1: "sample",
    2: "port_created",
    3: "port_dropped",
    4: "peer_died",
    5: "emergency_stop",
}
EVENT_ID_MAX_VALUE = 15

# Bit sets: name of bit i.
AXIS_STATUS_BITS = [
    "enabled",
    "moving",
    "in_position",
    "holding",
    "stopped_by_estop",
    "at_min",
    "at_max",
    "following_error",
    "overflow",
    "alarm",
    "comm_timeout",
    "stale",
]
REASON_BITS = [
    "sigma_task_low",
    "sigma_jd_low",
    "manipulability_low",
    "stroke_min",
    "stroke_max",
    "rate_limit",
    "non_finite",
    "stale_command",
    "out_of_sequence",
    "no_command",
    "following_error",
    "simulator_silent",
    "proxy_silent",
    "contract_violation",
    "axis_fault",
    "bus_fault",
    "operator_estop",
    "latched",
    "foreign_publisher",
    "latch_timeout",
    "restarted",
]

u8 = ctypes.c_uint8
u32 = ctypes.c_uint32
u64 = ctypes.c_uint64
f64 = ctypes.c_double


class Header(ctypes.Structure):
    """The first 32 bytes of every payload."""

    _fields_ = [
        ("version", u32),
        ("payload", u32),
        ("sequence", u64),
        ("step", u64),
        ("stamp_ns", u64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::Header"


class BusHealth(ctypes.Structure):
    """Serial bus counters, part of ActuatorState."""

    _fields_ = [
        ("frames_sent", u64),
        ("frames_received", u64),
        ("crc_errors", u64),
        ("timeouts", u64),
        ("retries", u64),
        ("max_round_trip_ns", u64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::BusHealth"


class StepCounters(ctypes.Structure):
    """The actuator proxy's step counters, part of ActuatorState."""

    _fields_ = [
        ("steps", u64),
        ("executed", u64),
        ("held", u64),
        ("hold_episodes", u64),
        ("missed_deadlines", u64),
        ("overruns", u64),
        ("skipped", u64),
        ("max_bus_cycle_ns", u64),
        ("bus_cycle_ns", u64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::StepCounters"


class ActuatorState(ctypes.Structure):
    """`{prefix}/actuator_state`, 1144 bytes."""

    SERVICE = "actuator_state"
    _fields_ = [
        ("header", Header),
        ("axis_count", u32),
        ("latched", u32),
        ("executed_verdict", u64),
        ("foreign_verdicts", u64),
        ("lengths_m", f64 * MAX_AXES),
        ("executed_rates_mps", f64 * MAX_AXES),
        ("axis_status", u32 * MAX_AXES),
        ("bus", BusHealth),
        ("counters", StepCounters),
        ("release_lead_s", f64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::ActuatorState"


class JointRates(ctypes.Structure):
    """`{prefix}/joint_rates`, 888 bytes."""

    SERVICE = "joint_rates"
    _fields_ = [
        ("header", Header),
        ("axis_count", u32),
        ("stage", u32),
        ("source_step", u64),
        ("period_s", f64),
        ("rates_mps", f64 * MAX_AXES),
        ("predicted_lengths_m", f64 * MAX_AXES),
        ("task_error", f64 * TASK_DIM),
        ("sigma_min_task", f64),
        ("sigma_min_jd", f64),
        ("manipulability", f64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::JointRates"


class Verdict(ctypes.Structure):
    """`{prefix}/verdict`, 448 bytes."""

    SERVICE = "verdict"
    _fields_ = [
        ("header", Header),
        ("kind", u32),
        ("reasons", u32),
        ("axis_count", u32),
        ("_reserved", u32),
        ("command_sequence", u64),
        ("scale", f64),
        ("rates_mps", f64 * MAX_AXES),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::Verdict"


class SupervisorStatus(ctypes.Structure):
    """`{prefix}/supervisor_status`, 136 bytes."""

    SERVICE = "supervisor_status"
    _fields_ = [
        ("header", Header),
        ("mode", u32),
        ("latched_faults", u32),
        ("last_reasons", u32),
        ("proxy_latched", u32),
        ("commands_checked", u64),
        ("approved", u64),
        ("scaled", u64),
        ("held", u64),
        ("emergency_stops", u64),
        ("missed_deadlines_simulator", u64),
        ("missed_deadlines_proxy", u64),
        ("contract_violations", u64),
        ("resets", u64),
        ("foreign_samples", u64),
        ("proxy_foreign_verdicts", u64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::SupervisorStatus"


class GroundTruth(ctypes.Structure):
    """`{prefix}/ground_truth`, 2424 bytes."""

    SERVICE = "ground_truth"
    _fields_ = [
        ("header", Header),
        ("node_count", u32),
        ("_reserved", u32),
        ("time_s", f64),
        ("nodes_m", (f64 * 3) * MAX_NODES),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::GroundTruth"


class Control(ctypes.Structure):
    """`{prefix}/control`, 48 bytes."""

    SERVICE = "control"
    _fields_ = [
        ("header", Header),
        ("command", u32),
        ("origin_pid", u32),
        ("reasons", u32),
        ("_reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::Control"


class EmulatorFaults(ctypes.Structure):
    """The emulator's faults in force, part of RunInfo."""

    _fields_ = [
        ("crc_rate", f64),
        ("noise_rate", f64),
        ("drop_rate", f64),
        ("late_rate", f64),
        ("late_delay_s", f64),
        ("stuck_axes", u64),
        ("silent_units", u32),
        ("_reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::EmulatorFaults"


class RunJudgement(ctypes.Structure):
    """The run judged by the truth where there is one, part of RunInfo."""

    _fields_ = [
        ("known", u32),
        ("_reserved", u32),
        ("estimate_position_m", f64),
        ("estimate_angle_rad", f64),
        ("truth_position_m", f64),
        ("truth_angle_rad", f64),
        ("gap_position_m", f64),
        ("gap_angle_rad", f64),
        ("step_gap_m", f64),
        ("fastest_true_m_per_s", f64),
        ("gap_bound_m", f64),
        ("outcome", u8 * 32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::RunJudgement"


class RunInfo(ctypes.Structure):
    """`{prefix}/run_info`, 1072 bytes. Text fields: UTF-8, zero padded (`text()`)."""

    SERVICE = "run_info"
    _fields_ = [
        ("header", Header),
        ("launcher_pid", u32),
        ("state", u32),
        ("axis_count", u32),
        ("bus_kind", u32),
        ("baud", u32),
        ("simulator_restarts", u32),
        ("time_scale", f64),
        ("period_s", f64),
        ("wall_period_ns", u64),
        ("started_unix_ns", u64),
        ("pids", u32 * 4),
        ("faults_injected", u64),
        ("last_fault_stamp_ns", u64),
        ("last_fault_origin_pid", u32),
        ("last_fault_outcome", u32),
        ("faults", EmulatorFaults),
        ("scenario", u8 * 64),
        ("rig", u8 * 256),
        ("rig_sha256", u8 * 32),
        ("bus", u8 * 128),
        ("record", u8 * 256),
        ("software", u8 * 32),
        ("judgement", RunJudgement),
        ("supervisor_restarts", u32),
        ("proxy_restarts", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::RunInfo"


class FaultRequest(ctypes.Structure):
    """`{prefix}/fault_request`, 72 bytes."""

    SERVICE = "fault_request"
    _fields_ = [
        ("header", Header),
        ("kind", u32),
        ("origin_pid", u32),
        ("target", u32),
        ("on", u32),
        ("rate", f64),
        ("seconds", f64),
        ("amount", f64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::FaultRequest"


class SimulatorCheckpoint(ctypes.Structure):
    """`{prefix}/simulator_checkpoint` (a blackboard, key 0), 912 bytes."""

    SERVICE = "simulator_checkpoint"
    _fields_ = [
        ("header", Header),
        ("axis_count", u32),
        ("stage", u32),
        ("scenario_id", u64),
        ("controller_steps", u64),
        ("singular_steps", u32),
        ("outcome", u32),
        ("attitude", f64 * 4),
        ("centre_m", f64 * 3),
        ("progress_best", f64),
        ("progress_at_s", f64),
        ("model_lengths_m", f64 * MAX_AXES),
        ("start_lengths_m", f64 * MAX_AXES),
        ("approach_leg", u32),
        ("_reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vgt::SimulatorCheckpoint"


def text(field):
    """A text field's value: its bytes up to the first zero, as UTF-8."""
    raw = bytes(field)
    return raw.split(b"\0", 1)[0].decode("utf-8")


PAYLOADS = [
    ActuatorState,
    JointRates,
    Verdict,
    SupervisorStatus,
    GroundTruth,
    Control,
    RunInfo,
    FaultRequest,
    SimulatorCheckpoint,
]
STRUCTS = [Header, BusHealth, StepCounters, EmulatorFaults, RunJudgement] + PAYLOADS


def _periodic(history_size, subscriber_max_buffer_size):
    return {
        "max_publishers": 1,
        "max_subscribers": 8,
        "max_nodes": 16,
        "history_size": history_size,
        "subscriber_max_buffer_size": subscriber_max_buffer_size,
        "subscriber_max_borrowed_samples": 2,
        "enable_safe_overflow": True,
    }


# The services' static configuration: must equal the Rust contract's, or opening fails.
PUBSUB_QOS = {
    "actuator_state": _periodic(1, 64),
    "joint_rates": _periodic(0, 64),
    "verdict": _periodic(0, 64),
    "supervisor_status": _periodic(1, 4),
    "ground_truth": _periodic(1, 16),
    "control": {
        "max_publishers": 8,
        "max_subscribers": 4,
        "max_nodes": 16,
        "history_size": 0,
        "subscriber_max_buffer_size": 8,
        "subscriber_max_borrowed_samples": 2,
        "enable_safe_overflow": True,
    },
    "run_info": {
        "max_publishers": 1,
        "max_subscribers": 8,
        "max_nodes": 16,
        "history_size": 1,
        "subscriber_max_buffer_size": 2,
        "subscriber_max_borrowed_samples": 2,
        "enable_safe_overflow": True,
    },
    "fault_request": {
        "max_publishers": 8,
        "max_subscribers": 4,
        "max_nodes": 16,
        "history_size": 0,
        "subscriber_max_buffer_size": 8,
        "subscriber_max_borrowed_samples": 2,
        "enable_safe_overflow": True,
    },
}

DEADLINE_PERIODS = 2


def _event(max_notifiers, max_listeners, deadline_periods):
    return {
        "max_notifiers": max_notifiers,
        "max_listeners": max_listeners,
        "max_nodes": 16,
        "event_id_max_value": EVENT_ID_MAX_VALUE,
        "deadline_periods": deadline_periods,
        "notifier_created_event": 2,
        "notifier_dropped_event": 3,
        "notifier_dead_event": 4,
    }


EVENT_QOS = {
    "actuator_state": _event(1, 8, DEADLINE_PERIODS),
    "joint_rates": _event(1, 8, DEADLINE_PERIODS),
    "verdict": _event(1, 8, DEADLINE_PERIODS),
    "supervisor_status": _event(1, 8, DEADLINE_PERIODS),
    "ground_truth": _event(1, 8, None),
    "control": _event(8, 4, None),
    "estop": _event(8, 8, None),
    "run_info": _event(1, 8, None),
    "fault_request": _event(8, 4, None),
}


class ContractError(ValueError):
    """A payload breaks the contract."""


def _finite(name, values, count, ok=lambda v: True):
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise ContractError(f"{name}[{i}] is NaN or infinite")
        if i < count:
            if not ok(v):
                raise ContractError(f"{name}[{i}] is outside its allowed range")
        elif v != 0.0:
            raise ContractError(f"{name}[{i}] is beyond the count but not zero")


def _bits(name, value, names):
    unknown = value & ~((1 << len(names)) - 1)
    if unknown:
        raise ContractError(f"{name} has undefined bits set: {unknown:#010x}")


def _axis_count(n):
    if n < 3 or n > MAX_AXES or n % 3:
        raise ContractError(f"axis_count = {n} is outside 3..=48 or not a multiple of 3")
    return n


def validate(p):
    """The Rust `validate()` rules for the payloads decoded here (raises ContractError)."""
    h = p.header
    if h.version != CONTRACT_VERSION:
        raise ContractError(f"contract version {h.version}, expected {CONTRACT_VERSION}")
    expected = PAYLOAD_IDS[type(p).SERVICE]
    if h.payload != expected:
        raise ContractError(f"payload id {h.payload} where {expected} was expected")
    if isinstance(p, ActuatorState):
        n = _axis_count(p.axis_count)
        _bits("Reasons", p.latched, REASON_BITS)
        _finite("lengths_m", p.lengths_m, n, lambda v: v > 0.0)
        _finite("executed_rates_mps", p.executed_rates_mps, n)
        if not math.isfinite(p.release_lead_s) or p.release_lead_s < 0.0:
            raise ContractError("release_lead_s is NaN, infinite or negative")
        if p.executed_verdict == 0 and any(r != 0.0 for r in p.executed_rates_mps):
            raise ContractError("executed rates without an executed verdict")
        for i, raw in enumerate(p.axis_status):
            _bits("AxisStatus", raw, AXIS_STATUS_BITS)
            if i >= n and raw:
                raise ContractError(f"axis_status[{i}] is beyond the count but not zero")
        c = p.counters
        if c.executed + c.held != c.steps:
            raise ContractError("executed + held steps is not the step count")
        if c.hold_episodes > c.held or c.missed_deadlines > c.held or c.bus_cycle_ns > c.max_bus_cycle_ns:
            raise ContractError(
                "more hold episodes or missed deadlines than held steps, or a bus cycle above the longest"
            )
    elif isinstance(p, Verdict):
        if p.kind not in VERDICT_KINDS:
            raise ContractError(f"{p.kind} is not a valid VerdictKind")
        _bits("Reasons", p.reasons, REASON_BITS)
        n = _axis_count(p.axis_count)
        if p._reserved:
            raise ContractError("reserved field _reserved is not zero")
        if not math.isfinite(p.scale) or not 0.0 <= p.scale <= 1.0:
            raise ContractError("scale is NaN, infinite or outside 0..=1")
        _finite("rates_mps", p.rates_mps, n)
        kind = VERDICT_KINDS[p.kind]
        if kind == "approved" and (p.scale != 1.0 or p.reasons):
            raise ContractError("an approved verdict must have scale 1 and no reasons")
        if kind == "scaled" and (not 0.0 < p.scale < 1.0 or not p.reasons):
            raise ContractError("a scaled verdict must have 0 < scale < 1 and reasons")
        if kind in ("held", "emergency_stop") and (
            p.scale != 0.0 or any(r != 0.0 for r in p.rates_mps) or not p.reasons
        ):
            raise ContractError("a held/e-stop verdict must have scale 0, zero rates, reasons")
    # The other payloads: see shared_types/src/payloads.rs (not decoded by these tests).


def to_plain(value):
    """A ctypes structure or array as dicts and lists of Python numbers."""
    if isinstance(value, ctypes.Structure):
        return {name: to_plain(getattr(value, name)) for name, _ in value._fields_}
    if isinstance(value, ctypes.Array):
        return [to_plain(v) for v in value]
    return value


def bit_names(value, names):
    return [n for i, n in enumerate(names) if value & (1 << i)]


def layout():
    """Size, alignment and field offsets of every mirror (checked by the Rust tests)."""
    out = {}
    for cls in STRUCTS:
        out[cls.__name__] = {
            "type_name": cls.type_name(),
            "size": ctypes.sizeof(cls),
            "align": ctypes.alignment(cls),
            "offsets": {name: getattr(cls, name).offset for name, _ in cls._fields_},
        }
    return out


def make_config(domain=None):
    """The iceoryx2 config, with the run's domain (iceoryx2 `global.prefix`) if any."""
    config = iox2.config.global_config()
    if domain:
        config.global_cfg.prefix = iox2.FileName.new(domain)
    return config


def create_node(prefix, role, domain=None):
    """The node `{prefix}/{role}`."""
    return (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(f"{prefix}/{role}"))
        .config(make_config(domain))
        .create(iox2.ServiceType.Ipc)
    )


def version_verifier():
    return iox2.AttributeVerifier.new().require(
        iox2.AttributeKey.new(CONTRACT_VERSION_ATTRIBUTE),
        iox2.AttributeValue.new(str(CONTRACT_VERSION)),
    )


def service_name(prefix, service):
    return iox2.ServiceName.new(f"{prefix}/{service}")


def open_pubsub(node, prefix, cls):
    """Opens (or creates) the publish-subscribe service of payload class `cls`."""
    q = PUBSUB_QOS[cls.SERVICE]
    return (
        node.service_builder(service_name(prefix, cls.SERVICE))
        .publish_subscribe(cls)
        .max_publishers(q["max_publishers"])
        .max_subscribers(q["max_subscribers"])
        .max_nodes(q["max_nodes"])
        .history_size(q["history_size"])
        .subscriber_max_buffer_size(q["subscriber_max_buffer_size"])
        .subscriber_max_borrowed_samples(q["subscriber_max_borrowed_samples"])
        .enable_safe_overflow(q["enable_safe_overflow"])
        .open_or_create_with_attributes(version_verifier())
    )


def open_event(node, prefix, service, period_ns):
    """Opens (or creates) the event service `service`; the deadline is
    DEADLINE_PERIODS x the control period, which must equal the Rust processes' value."""
    q = EVENT_QOS[service]
    builder = (
        node.service_builder(service_name(prefix, service))
        .event()
        .max_notifiers(q["max_notifiers"])
        .max_listeners(q["max_listeners"])
        .max_nodes(q["max_nodes"])
        .event_id_max_value(q["event_id_max_value"])
        .notifier_created_event(iox2.EventId.new(q["notifier_created_event"]))
        .notifier_dropped_event(iox2.EventId.new(q["notifier_dropped_event"]))
        .notifier_dead_event(iox2.EventId.new(q["notifier_dead_event"]))
    )
    if q["deadline_periods"] is None:
        builder = builder.disable_deadline()
    else:
        builder = builder.deadline(iox2.Duration.from_nanos(q["deadline_periods"] * period_ns))
    return builder.open_or_create_with_attributes(version_verifier())
