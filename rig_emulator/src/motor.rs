//! One emulated axis: the PMC-2(98)H pulse generator, the HS-330-05 drive with its
//! deviation counter, the DC servo, the ball screw and the member's mechanical limits.
//!
//! Model (all in encoder pulses, 0.012 mm each for the paper's rig):
//! - The pulse generator runs a trapezoidal move: it ramps its velocity toward the commanded
//!   speed at ACCEL, and brakes at DECEL along `v = sqrt(2 DECEL d)` so that it stops exactly
//!   on the target; a new MOVE replans from the current velocity (no jump).
//! - The servo follows the generator as a first-order lag of time constant `servo_time_constant_s`
//!   (so a steady following error of `v τ`). The encoder reads the physical position rounded to
//!   the nearest pulse, plus a counter offset (zero after homing; changed by a reboot, which
//!   resets the counter, by an encoder glitch, or by PRESET_POSITION).
//! - Overflow: |generator - encoder| beyond the following-error limit raises an alarm; an alarm
//!   stops the generator at once and switches the servo off until RESET_ALARM.
//! - Limits: the member cannot leave [lower limit, limiter]; reaching either stops the axis
//!   with stop cause LIMIT.
//! - A stuck axis (a fault) does not move whatever the servo does.

use bus_protocol::registers::{
    axis_flags, AlarmCode, AxisCommandBlock, AxisStatusRegs, Command, ExecResult, MotionState,
    StopCause, SPEED_SCALE,
};

/// Longest integration step of the axis model.
pub const MAX_SUBSTEP_S: f64 = 1e-3;
/// The servo settles (holds the commanded position exactly) once it is this close, in
/// pulses (1.2 nm): a real servo has no endless exponential tail, and the structure's truth
/// is then exactly still at rest (sub-nanometre creeping motion only makes noise in the
/// momentum audit of the truth).
pub const SERVO_SETTLED_PULSES: f64 = 1e-4;

/// Physical and drive parameters of one axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisParams {
    /// Actuator travel per encoder pulse.
    pub metres_per_pulse: f64,
    /// Actuator length at encoder count 0 (the homed reference).
    pub zero_length_m: f64,
    /// The member's retracted end stop.
    pub lower_limit_m: f64,
    /// The member's limiter.
    pub upper_limit_m: f64,
    /// Fastest the motor can drive the member (rated speed), pulses/s.
    pub max_speed_pulses_per_s: f64,
    /// Ramp used when a command carries none, pulses/s².
    pub default_accel_pulses_per_s2: f64,
    /// Overflow threshold of the deviation counter, pulses.
    pub following_error_limit_pulses: f64,
    /// Servo lag time constant, seconds.
    pub servo_time_constant_s: f64,
    /// In-position band, pulses.
    pub in_position_band_pulses: f64,
}

impl AxisParams {
    /// Parameters from the rig description.
    pub fn from_rig(
        rig: &controller::rig::Rig,
        servo_time_constant_s: f64,
        lower_margin_m: f64,
    ) -> Self {
        let mpp = rig.metres_per_pulse();
        Self {
            metres_per_pulse: mpp,
            zero_length_m: rig.actuator.min_length_m,
            lower_limit_m: rig.actuator.min_length_m - lower_margin_m,
            upper_limit_m: rig.actuator.mechanical_max_length_m,
            max_speed_pulses_per_s: rig.rated_actuator_speed_m_per_s() / mpp,
            default_accel_pulses_per_s2: rig.drive.acceleration_m_per_s2 / mpp,
            following_error_limit_pulses: rig.drive.following_error_limit_m / mpp,
            servo_time_constant_s,
            in_position_band_pulses: 1.0,
        }
    }

    /// Pulse position of a length (not rounded).
    pub fn pulses_of(&self, length_m: f64) -> f64 {
        (length_m - self.zero_length_m) / self.metres_per_pulse
    }

    /// Length of a pulse position.
    pub fn length_of(&self, pulses: f64) -> f64 {
        self.zero_length_m + pulses * self.metres_per_pulse
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    Idle,
    Moving,
    Stopping(StopCause),
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Planned {
    seq: u16,
    target: i32,
    speed: f64,
    accel: f64,
    decel: f64,
}

/// One axis: generator, servo, encoder, limits, alarms.
#[derive(Clone, Debug)]
pub struct Axis {
    p: AxisParams,
    gen_pos: f64,
    gen_vel: f64,
    mode: Mode,
    plan: Planned,
    loaded: Option<Planned>,
    motor_pos: f64,
    count_offset: i64,
    servo_on: bool,
    stuck: bool,
    alarm: AlarmCode,
    overflow: bool,
    limit: bool,
    watchdog: bool,
    stop_cause: StopCause,
    result: ExecResult,
    applied_seq: u16,
    trend: i8,
}

impl Axis {
    /// An axis at rest at `length_m` (snapped to the pulse grid), homed (count 0 at
    /// `zero_length_m`), servo on.
    pub fn new(p: AxisParams, length_m: f64) -> Self {
        let pos = p.pulses_of(length_m).round();
        Self {
            p,
            gen_pos: pos,
            gen_vel: 0.0,
            mode: Mode::Idle,
            plan: Planned {
                seq: 0,
                target: pos as i32,
                speed: 0.0,
                accel: p.default_accel_pulses_per_s2,
                decel: p.default_accel_pulses_per_s2,
            },
            loaded: None,
            motor_pos: pos,
            count_offset: 0,
            servo_on: true,
            stuck: false,
            alarm: AlarmCode::None,
            overflow: false,
            limit: false,
            watchdog: false,
            stop_cause: StopCause::None,
            result: ExecResult::None,
            applied_seq: 0,
            trend: 0,
        }
    }

    /// The axis's parameters.
    pub fn params(&self) -> &AxisParams {
        &self.p
    }

    /// Encoder count (what the drive reports).
    pub fn encoder(&self) -> i32 {
        let c = self.motor_pos.round() as i64 + self.count_offset;
        c.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
    }

    /// The member's true length (ground truth, not quantised).
    pub fn true_length_m(&self) -> f64 {
        self.p.length_of(self.motor_pos)
    }

    /// True velocity of the generator, pulses/s.
    pub fn generator_velocity(&self) -> f64 {
        self.gen_vel
    }

    /// True when the generator is running.
    pub fn is_moving(&self) -> bool {
        self.mode != Mode::Idle
    }

    /// True when the generator runs or a MOVE waits for release (what the watchdog guards).
    pub fn is_active(&self) -> bool {
        self.is_moving() || self.loaded.is_some()
    }

    /// Sequence number of the loaded MOVE, if any.
    pub fn loaded_seq(&self) -> Option<u16> {
        self.loaded.map(|l| l.seq)
    }

    fn validate_move(&self, b: &AxisCommandBlock) -> bool {
        let speed = f64::from(b.speed) / SPEED_SCALE;
        speed > 0.0
            && speed <= self.p.max_speed_pulses_per_s * (1.0 + 1e-9) + 0.01
            && b.accel > 0
            && b.decel > 0
    }

    /// Executes (or, for MOVE, loads) a command block. Returns the result it leaves in the
    /// RESULT register (`None`: COMMAND 0, nothing done).
    pub fn command(&mut self, b: &AxisCommandBlock) -> Option<ExecResult> {
        let Some(cmd) = Command::from_code(b.command) else {
            self.result = ExecResult::RejectedCommand;
            return Some(self.result);
        };
        let r = match cmd {
            Command::None => return None,
            Command::Move => {
                if self.alarm != AlarmCode::None {
                    ExecResult::RejectedAlarm
                } else if !self.validate_move(b) {
                    ExecResult::RejectedParameter
                } else {
                    self.loaded = Some(Planned {
                        seq: b.seq,
                        target: b.target_pulses,
                        speed: f64::from(b.speed) / SPEED_SCALE,
                        accel: f64::from(b.accel),
                        decel: f64::from(b.decel),
                    });
                    self.watchdog = false;
                    ExecResult::Accepted
                }
            }
            Command::ChangeSpeed => {
                let speed = f64::from(b.speed) / SPEED_SCALE;
                if self.alarm != AlarmCode::None {
                    ExecResult::RejectedAlarm
                } else if !(speed > 0.0 && speed <= self.p.max_speed_pulses_per_s + 0.01) {
                    ExecResult::RejectedParameter
                } else {
                    self.plan.speed = speed;
                    self.applied_seq = b.seq;
                    ExecResult::Accepted
                }
            }
            Command::DecelStop => {
                if b.decel > 0 {
                    self.plan.decel = f64::from(b.decel);
                }
                self.loaded = None;
                if self.mode != Mode::Idle {
                    self.mode = Mode::Stopping(StopCause::Decelerated);
                }
                self.applied_seq = b.seq;
                ExecResult::Accepted
            }
            Command::StopNow => {
                self.loaded = None;
                if self.mode != Mode::Idle {
                    self.halt(StopCause::Immediate);
                }
                self.applied_seq = b.seq;
                ExecResult::Accepted
            }
            Command::ResetAlarm => {
                self.alarm = AlarmCode::None;
                self.overflow = false;
                self.watchdog = false;
                self.gen_pos = f64::from(self.encoder());
                self.gen_vel = 0.0;
                self.servo_on = true;
                self.applied_seq = b.seq;
                ExecResult::Accepted
            }
            Command::PresetPosition => {
                if self.mode != Mode::Idle {
                    ExecResult::RejectedMoving
                } else {
                    self.count_offset += i64::from(b.target_pulses) - i64::from(self.encoder());
                    self.gen_pos = f64::from(b.target_pulses);
                    self.plan.target = b.target_pulses;
                    self.applied_seq = b.seq;
                    ExecResult::Accepted
                }
            }
        };
        self.result = r;
        Some(r)
    }

    /// Refuses a command without executing it (the processor's interlocks).
    pub fn reject(&mut self, r: ExecResult) {
        self.result = r;
    }

    /// The processor's RELEASE: starts a loaded MOVE whose SEQ equals `seq`, discards any other.
    /// Returns true when a MOVE started.
    pub fn release(&mut self, seq: u16) -> bool {
        let Some(l) = self.loaded.take() else {
            return false;
        };
        if l.seq != seq {
            self.result = ExecResult::RejectedStale;
            return false;
        }
        self.plan = l;
        self.mode = Mode::Moving;
        self.applied_seq = l.seq;
        self.result = ExecResult::Running;
        self.stop_cause = StopCause::None;
        true
    }

    /// The communication watchdog expired: decelerate to a stop, drop a loaded MOVE.
    /// Returns true when it changed anything.
    pub fn watchdog_expire(&mut self) -> bool {
        let mut acted = self.loaded.take().is_some();
        if self.mode == Mode::Moving {
            self.mode = Mode::Stopping(StopCause::Watchdog);
            acted = true;
        }
        if acted {
            self.watchdog = true;
        }
        acted
    }

    /// Fault: raise a drive alarm now.
    pub fn raise_alarm(&mut self, code: AlarmCode) {
        self.alarm = code;
        if code == AlarmCode::FollowingError {
            self.overflow = true;
        }
        self.loaded = None;
        self.servo_on = false;
        if self.mode != Mode::Idle {
            self.result = ExecResult::Aborted;
        }
        self.halt(StopCause::Alarm);
    }

    /// Fault: the axis is mechanically stuck (or free again).
    pub fn set_stuck(&mut self, stuck: bool) {
        self.stuck = stuck;
    }

    /// True when the axis is stuck.
    pub fn stuck(&self) -> bool {
        self.stuck
    }

    /// Fault: the encoder counter jumps by `pulses` (the physical position does not).
    pub fn glitch(&mut self, pulses: i32) {
        self.count_offset += i64::from(pulses);
    }

    /// Power loss of the processor: the generator stops, the counter restarts at 0 at the
    /// current physical position, every register returns to its boot value.
    pub fn power_cycle(&mut self) {
        let pos = self.motor_pos;
        let p = self.p;
        *self = Axis::new(p, p.length_of(pos));
        self.motor_pos = pos;
        self.count_offset = -(pos.round() as i64);
        self.gen_pos = 0.0;
        self.plan.target = 0;
    }

    fn halt(&mut self, cause: StopCause) {
        self.gen_vel = 0.0;
        self.mode = Mode::Idle;
        self.stop_cause = cause;
        self.trend = 0;
    }

    /// Advances the axis by `dt_s` seconds (in sub-steps of at most [`MAX_SUBSTEP_S`]).
    pub fn advance(&mut self, dt_s: f64) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let n = (dt_s / MAX_SUBSTEP_S).ceil().max(1.0) as usize;
        let h = dt_s / n as f64;
        for _ in 0..n {
            self.substep(h);
        }
    }

    fn substep(&mut self, h: f64) {
        let v0 = self.gen_vel;
        match self.mode {
            Mode::Idle => {}
            Mode::Moving => self.step_move(h),
            Mode::Stopping(cause) => {
                let dv = self.plan.decel * h;
                if self.gen_vel.abs() <= dv {
                    self.gen_pos += self.gen_vel * h * 0.5;
                    self.halt(cause);
                    if cause == StopCause::Watchdog {
                        self.result = ExecResult::Aborted;
                    }
                } else {
                    self.gen_vel -= dv * self.gen_vel.signum();
                    self.gen_pos += self.gen_vel * h;
                }
            }
        }
        if self.mode != Mode::Idle {
            let a0 = v0.abs();
            let a1 = self.gen_vel.abs();
            self.trend = if a1 > a0 + 1e-9 {
                1
            } else if a1 < a0 - 1e-9 {
                -1
            } else {
                0
            };
        }
        // Servo and mechanics.
        if self.servo_on && !self.stuck {
            let k = 1.0 - (-h / self.p.servo_time_constant_s).exp();
            let goal = self.gen_pos - self.count_offset as f64;
            if (goal - self.motor_pos).abs() <= SERVO_SETTLED_PULSES {
                self.motor_pos = goal;
            } else {
                self.motor_pos += (goal - self.motor_pos) * k;
            }
        }
        let lo = self.p.pulses_of(self.p.lower_limit_m);
        let hi = self.p.pulses_of(self.p.upper_limit_m);
        if self.motor_pos >= hi || self.motor_pos <= lo {
            self.motor_pos = self.motor_pos.clamp(lo, hi);
            let pushing_out = (self.motor_pos >= hi && self.gen_vel > 0.0)
                || (self.motor_pos <= lo && self.gen_vel < 0.0)
                || !self.limit;
            self.limit = true;
            if pushing_out && self.mode != Mode::Idle {
                self.result = ExecResult::Aborted;
                self.halt(StopCause::Limit);
                self.gen_pos = f64::from(self.encoder());
            } else if pushing_out {
                self.gen_pos = f64::from(self.encoder());
            }
        } else {
            self.limit = false;
        }
        // Deviation counter.
        if self.servo_on && self.alarm == AlarmCode::None {
            let fe = self.gen_pos - f64::from(self.encoder());
            if fe.abs() > self.p.following_error_limit_pulses {
                self.raise_alarm(AlarmCode::FollowingError);
            }
        }
    }

    fn step_move(&mut self, h: f64) {
        let pl = self.plan;
        let d = f64::from(pl.target) - self.gen_pos;
        let s = if d > 0.0 {
            1.0
        } else if d < 0.0 {
            -1.0
        } else {
            0.0
        };
        let v_brake = (2.0 * pl.decel * d.abs()).sqrt();
        let v_des = s * pl.speed.min(v_brake);
        let same_dir_faster = v_des * self.gen_vel >= 0.0 && v_des.abs() >= self.gen_vel.abs();
        let rate = if same_dir_faster { pl.accel } else { pl.decel };
        let dv = (v_des - self.gen_vel).clamp(-rate * h, rate * h);
        self.gen_vel += dv;
        let step = self.gen_vel * h;
        // Arrive when this step reaches the target while on a feasible braking curve.
        let reaches = s != 0.0 && step * s >= d.abs() && self.gen_vel * s > 0.0;
        let feasible = self.gen_vel.abs() <= v_brake + pl.decel * h * 2.0;
        if (reaches && feasible) || (d.abs() < 1e-9 && self.gen_vel.abs() <= pl.decel * h * 2.0) {
            self.gen_pos = f64::from(pl.target);
            self.result = ExecResult::Completed;
            self.halt(StopCause::Done);
        } else {
            self.gen_pos += step;
        }
    }

    /// The axis's status registers.
    pub fn status(&self) -> AxisStatusRegs {
        let enc = self.encoder();
        let motion_state = match self.mode {
            Mode::Idle if self.loaded.is_some() => MotionState::Loaded,
            Mode::Idle => MotionState::Stopped,
            _ => match self.trend {
                1 => MotionState::Accelerating,
                -1 => MotionState::Decelerating,
                _ => MotionState::ConstantSpeed,
            },
        };
        let pulses_left = if self.mode == Mode::Moving {
            (i64::from(self.plan.target) - self.gen_pos.round() as i64)
                .clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
        } else {
            0
        };
        let mut flags = 0;
        if self.mode == Mode::Idle
            && self.alarm == AlarmCode::None
            && (self.gen_pos - f64::from(enc)).abs() <= self.p.in_position_band_pulses
        {
            flags |= axis_flags::IN_POSITION;
        }
        if self.overflow {
            flags |= axis_flags::OVERFLOW;
        }
        if self.alarm != AlarmCode::None {
            flags |= axis_flags::ALARM;
        }
        if self.limit {
            flags |= axis_flags::LIMIT;
        }
        if self.mode != Mode::Idle {
            flags |= axis_flags::MOVING;
        }
        if self.watchdog {
            flags |= axis_flags::WATCHDOG;
        }
        if self.loaded.is_some() {
            flags |= axis_flags::LOADED;
        }
        AxisStatusRegs {
            position_pulses: enc,
            pulses_left,
            motion_state: motion_state.code(),
            stop_cause: self.stop_cause.code(),
            result: self.result.code(),
            flags,
            applied_seq: self.applied_seq,
            alarm_code: self.alarm.code(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::rig::Rig;

    fn axis(len: f64) -> Axis {
        Axis::new(
            AxisParams::from_rig(&Rig::paper_default(), 0.02, 2.4e-5),
            len,
        )
    }

    fn mv(a: &mut Axis, seq: u16, target: i32, speed_pps: f64) -> Option<ExecResult> {
        a.command(&AxisCommandBlock {
            command: Command::Move.code(),
            seq,
            target_pulses: target,
            speed: (speed_pps * SPEED_SCALE) as u16,
            accel: 167,
            decel: 167,
        })
    }

    #[test]
    fn rig_parameters() {
        let p = AxisParams::from_rig(&Rig::paper_default(), 0.02, 0.0);
        assert!((p.max_speed_pulses_per_s - 1.1e-3 / 1.2e-5).abs() < 1e-6);
        assert!((p.following_error_limit_pulses - 0.0005 / 1.2e-5).abs() < 1e-9);
        assert!((p.pulses_of(0.651) - 20_916.666).abs() < 1e-2);
    }

    #[test]
    fn move_waits_for_release_then_reaches_target() {
        let mut a = axis(0.5);
        let start = a.encoder();
        assert_eq!(mv(&mut a, 1, start + 50, 80.0), Some(ExecResult::Accepted));
        a.advance(0.5);
        assert_eq!(
            a.encoder(),
            start,
            "a loaded move must not start before release"
        );
        assert_eq!(a.status().motion_state, MotionState::Loaded.code());
        assert!(
            !a.release(2),
            "a release with another seq must not start it"
        );
        assert_eq!(a.status().result, ExecResult::RejectedStale.code());
        mv(&mut a, 3, start + 50, 80.0);
        assert!(a.release(3));
        a.advance(0.2);
        let s = a.status();
        assert!(s.flag(axis_flags::MOVING));
        assert_eq!(s.applied_seq, 3);
        a.advance(3.0);
        let s = a.status();
        assert_eq!(s.position_pulses, start + 50);
        assert_eq!(s.stop_cause, StopCause::Done.code());
        assert_eq!(s.result, ExecResult::Completed.code());
        assert!(s.flag(axis_flags::IN_POSITION));
    }

    /// The proxy's speed rule (controller::rig::SpeedRule) against these drives: a step's
    /// MOVE from rest at the speed the step needs on average ends short of its target at the
    /// next boundary; at the rule's speed it ends on it.
    #[test]
    fn a_move_from_rest_at_the_speed_rules_speed_ends_its_step_on_target() {
        let rig = Rig::paper_default();
        let period = rig.control.period_s;
        let travel = rig.commanded_speed_limit_m_per_s() * period;
        let short_by = |speed_m_per_s: f64| {
            let mut a = axis(0.5);
            let p = *a.params();
            let target = a.encoder() + p.pulses_of(0.5 + travel).round() as i32
                - p.pulses_of(0.5).round() as i32;
            a.command(&AxisCommandBlock {
                command: Command::Move.code(),
                seq: 1,
                target_pulses: target,
                speed: (speed_m_per_s / p.metres_per_pulse * SPEED_SCALE) as u16,
                accel: (rig.drive.acceleration_m_per_s2 / p.metres_per_pulse).round() as u16,
                decel: (rig.drive.acceleration_m_per_s2 / p.metres_per_pulse).round() as u16,
            });
            assert!(a.release(1));
            a.advance(period);
            p.length_of(f64::from(target)) - a.true_length_m()
        };
        // 27.6 µm short at the average speed; 4.7 µm at the rule's, within half a pulse.
        let average = short_by(travel / period);
        let ruled = short_by(rig.speed_rule().speed_m_per_s(travel, 0.0));
        assert!(average > 20e-6, "{average}");
        assert!(ruled.abs() < rig.metres_per_pulse() / 2.0, "{ruled}");
    }

    #[test]
    fn speed_limited_to_rated() {
        let mut a = axis(0.5);
        assert_eq!(mv(&mut a, 1, 0, 200.0), Some(ExecResult::RejectedParameter));
        assert_eq!(mv(&mut a, 1, 0, 0.0), Some(ExecResult::RejectedParameter));
        let start = a.encoder();
        mv(&mut a, 2, start + 10_000, 91.0);
        a.release(2);
        a.advance(2.0);
        let v = a.generator_velocity();
        assert!((v - 91.0).abs() < 1e-6, "cruise speed {v}");
    }

    #[test]
    fn stuck_axis_overflows() {
        let mut a = axis(0.5);
        a.set_stuck(true);
        let start = a.encoder();
        mv(&mut a, 1, start + 1000, 90.0);
        a.release(1);
        a.advance(2.0);
        let s = a.status();
        assert!(s.flag(axis_flags::OVERFLOW) && s.flag(axis_flags::ALARM));
        assert_eq!(s.stop_cause, StopCause::Alarm.code());
        assert_eq!(s.alarm_code, AlarmCode::FollowingError.code());
        assert_eq!(mv(&mut a, 2, start, 10.0), Some(ExecResult::RejectedAlarm));
        a.set_stuck(false);
        a.command(&AxisCommandBlock {
            command: Command::ResetAlarm.code(),
            seq: 3,
            ..Default::default()
        });
        assert_eq!(a.status().flags & axis_flags::ALARM, 0);
    }

    #[test]
    fn limiter_stops_the_member() {
        let mut a = axis(0.645);
        let beyond = a.params().pulses_of(0.660) as i32;
        mv(&mut a, 1, beyond, 90.0);
        a.release(1);
        a.advance(10.0);
        let s = a.status();
        assert_eq!(s.stop_cause, StopCause::Limit.code());
        assert!(s.flag(axis_flags::LIMIT));
        assert!(a.true_length_m() <= 0.651 + 1e-12);
        // Moving away from the limit works.
        let back = a.params().pulses_of(0.640) as i32;
        mv(&mut a, 2, back, 90.0);
        a.release(2);
        a.advance(15.0);
        assert_eq!(a.status().stop_cause, StopCause::Done.code());
        assert!(!a.status().flag(axis_flags::LIMIT));
    }

    #[test]
    fn watchdog_decelerates() {
        let mut a = axis(0.5);
        let start = a.encoder();
        mv(&mut a, 1, start + 5000, 90.0);
        a.release(1);
        a.advance(1.0);
        assert!(a.watchdog_expire());
        a.advance(2.0);
        let s = a.status();
        assert_eq!(s.stop_cause, StopCause::Watchdog.code());
        assert!(s.flag(axis_flags::WATCHDOG));
        assert!(!s.flag(axis_flags::MOVING));
    }

    #[test]
    fn power_cycle_loses_the_reference() {
        let mut a = axis(0.5);
        let len = a.true_length_m();
        a.power_cycle();
        assert_eq!(a.encoder(), 0);
        assert!((a.true_length_m() - len).abs() < 1e-12);
        a.advance(1.0);
        assert!(
            (a.true_length_m() - len).abs() < 1e-9,
            "no motion after a power cycle"
        );
    }
}
