//! The task levels each scenario stacks for the inverse kinematics (paper §III.B-C), in
//! actuator-rate coordinates: rows of Jacobians and the task rates they must produce.
//!
//! Every level is built in fixed storage; nothing here allocates.

use crate::linalg::{TaskMatrix, TaskVector, MAX_TASK_ROWS};
use crate::model::chain::ChainPose;
use crate::model::jacobian::FreeFloating;
use crate::model::port::{DockingState, Port, Reference};
use crate::scenario::{FinalDocking, IkSettings, Obstacle};
use nalgebra::Vector3;

/// One level under construction: `rows × 3N` Jacobian and its task rate.
#[derive(Clone, Debug, Default)]
pub struct Level {
    /// The level's Jacobian, `rows × 3N`, in governing-vector rates ḋ as built (the solve
    /// converts it to actuator rates l̇).
    pub jacobian: TaskMatrix,
    /// The task rate the level must produce, `rows × 1` (m/s for positions, rad/s for
    /// angles).
    pub rate: TaskVector,
    /// This level corrects the main task's motion (obstacle avoidance): it keeps the
    /// planes clear only at the full share of that motion, so the speed fit scales the two
    /// as one.
    pub fitted_with_main: bool,
}

impl Level {
    /// Empties this level for `joints` joint rates, reusing its storage.
    pub fn clear(&mut self, joints: usize) {
        self.jacobian.reset(0, joints);
        self.rate.reset(0, 1);
        self.fitted_with_main = false;
    }

    /// Number of rows so far.
    pub fn rows(&self) -> usize {
        self.jacobian.rows()
    }

    /// Appends `count` zero rows and returns the index of the first.
    fn grow(&mut self, count: usize) -> Option<usize> {
        let row0 = self.jacobian.rows();
        if row0 + count > MAX_TASK_ROWS {
            return None;
        }
        self.jacobian.resize(row0 + count, self.jacobian.cols());
        self.rate.resize(row0 + count, 1);
        Some(row0)
    }
}

/// How fast a port-bound plane is brought in: stage 2's pace (`[ik]`), or the slower one
/// of the final docking treatment inside its capture zone (`[final_docking]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pace {
    /// Errors shrink at this rate once close, 1/s: the time to go is at least 1/gain.
    pub gain_per_s: f64,
    /// Largest commanded centroid speed, m/s.
    pub max_speed_m_per_s: f64,
    /// Largest commanded rate of the normal's angles, rad/s.
    pub max_angular_speed_rad_per_s: f64,
}

impl Pace {
    /// Stage 2's pace.
    pub fn of(ik: &IkSettings) -> Self {
        Self {
            gain_per_s: ik.gain_per_s,
            max_speed_m_per_s: ik.max_speed_m_per_s,
            max_angular_speed_rad_per_s: ik.max_angular_speed_rad_per_s,
        }
    }

    /// The pace inside the final docking treatment's capture zone: the same gain, the final
    /// speed limits.
    pub fn final_docking(ik: &IkSettings, f: &FinalDocking) -> Self {
        Self {
            gain_per_s: ik.gain_per_s,
            max_speed_m_per_s: f.max_speed_m_per_s,
            max_angular_speed_rad_per_s: f.max_angular_speed_rad_per_s,
        }
    }
}

/// The commanded rate of a port-bound control vector: the centroid heads straight for the
/// port's centre and the angles shrink in proportion, so position and angle arrive together;
/// the time to go is at least 1/gain, which turns the end into an exponential approach.
pub fn port_rates(state: &DockingState, port: &Port, pace: &Pace) -> [f64; 5] {
    let to_port = port.centre - Vector3::new(state.control[0], state.control[1], state.control[2]);
    let (phi, theta) = (state.control[3], state.control[4]);
    let angle = phi.hypot(theta);
    let time_to_go = (to_port.norm() / pace.max_speed_m_per_s)
        .max(angle / pace.max_angular_speed_rad_per_s)
        .max(1.0 / pace.gain_per_s);
    let v = to_port / time_to_go;
    [v.x, v.y, v.z, -phi / time_to_go, -theta / time_to_go]
}

/// Appends the 5-row docking task of passive plane `plane` toward `port`; returns its state.
pub fn push_docking(
    level: &mut Level,
    chain: &ChainPose,
    free: &FreeFloating,
    plane: usize,
    port: &Port,
    pace: &Pace,
) -> Option<DockingState> {
    let row0 = level.grow(5)?;
    let state = port.task_jacobian(
        chain,
        free,
        plane,
        Reference::FreeFloating,
        &mut level.jacobian,
        row0,
    );
    for (i, r) in port_rates(&state, port, pace).into_iter().enumerate() {
        level.rate[(row0 + i, 0)] = r;
    }
    Some(state)
}

/// Appends 6 rows holding a plane still: its centroid velocity and angular velocity zero
/// ("kept static", §III.C.1). No pull back to the start pose: as a lower level it only
/// gets the freedom the higher ones leave, and chasing an old pose would spend that on
/// large corrections.
pub fn push_hold(
    level: &mut Level,
    chain: &ChainPose,
    free: &FreeFloating,
    plane: usize,
) -> Option<()> {
    let row0 = level.grow(6)?;
    free.point(chain, plane, chain.plane_origin(plane))
        .write_rows(&mut level.jacobian, row0);
    free.plane_angular(plane)
        .write_rows(&mut level.jacobian, row0 + 3);
    Some(())
}

/// Appends one row per passive plane that is inside an obstacle's influence zone: the
/// plane centroid's velocity along the outward direction from the obstacle (Eq. 19 with
/// T_ri picking that component), commanded outward the harder the closer. Returns the
/// smallest clearance (centroid to surface) over all planes and obstacles.
pub fn push_obstacles(
    level: &mut Level,
    chain: &ChainPose,
    free: &FreeFloating,
    obstacles: &[Obstacle],
    ik: &IkSettings,
) -> Option<f64> {
    let mut smallest = f64::INFINITY;
    for o in obstacles {
        let centre = Vector3::from(o.centre_m);
        for plane in 0..=chain.bays() {
            let offset = chain.plane_origin(plane) - centre;
            let gap = offset.norm() - o.radius_m;
            smallest = smallest.min(gap);
            if gap >= o.influence_m {
                continue;
            }
            let out = offset.normalize();
            let row0 = level.grow(1)?;
            let row = free.point(chain, plane, chain.plane_origin(plane));
            let map = nalgebra::RowVector3::new(out.x, out.y, out.z);
            row.write_mapped_rows(&map, &mut level.jacobian, row0);
            let depth = ((o.influence_m - gap) / (o.influence_m - o.clearance_m)).clamp(0.0, 2.0);
            level.rate[(row0, 0)] = ik.max_speed_m_per_s * depth * depth;
            level.fitted_with_main = true;
        }
    }
    Some(smallest)
}

/// Appends one row: passive plane `plane`'s centroid velocity along `axis` equals `speed`.
pub fn push_plane_component(
    level: &mut Level,
    chain: &ChainPose,
    free: &FreeFloating,
    plane: usize,
    axis: &Vector3<f64>,
    speed: f64,
) -> Option<()> {
    let row0 = level.grow(1)?;
    let a = axis.normalize();
    let map = nalgebra::RowVector3::new(a.x, a.y, a.z);
    free.point(chain, plane, chain.plane_origin(plane))
        .write_mapped_rows(&map, &mut level.jacobian, row0);
    level.rate[(row0, 0)] = speed;
    Some(())
}
