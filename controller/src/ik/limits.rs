//! Actuator stroke and speed limits: a null-space rate that pushes lengths away from their
//! soft limits, rated-speed scaling, and a one-step range check.
//!
//! The push is the negative gradient of a barrier that is zero in the interior and grows
//! cubically inside a margin of each soft limit, `B(l) = g·μ/3 · (s_lo³ + s_hi³)`,
//! `s_lo = max(0, (lo + μ − l)/μ)`, `s_hi = max(0, (l − hi + μ)/μ)`, so
//! `−∂B/∂l = g (s_lo² − s_hi²)`: zero (and C¹) where no limit is near, so it leaves the
//! lower-priority tasks alone until it is needed, equal to the gain g at a soft limit and
//! finite beyond it (no singular barrier to blow up on a measured length past the limit).
//! It is in actuator-rate coordinates; `to_joint_rates` maps it through `l̇ = L ḋ` by the
//! chain rule (`∇_d B = Lᵀ ∇_l B`) when the IK variables are not the lengths themselves.

use super::error::{expect_dim, expect_finite, IkError};
use crate::linalg::{ops, BoundedMatrix, BoundedVector};

/// Soft stroke range [lo, hi] of one actuator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrokeRange {
    /// Lower soft limit.
    pub lo: f64,
    /// Upper soft limit (> lo).
    pub hi: f64,
}

/// Parameters of the limit-avoidance push.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrokeAvoidance {
    /// Width μ of the band inside each soft limit where the push acts (> 0, length).
    pub margin: f64,
    /// Push rate g at a soft limit (≥ 0, length per time).
    pub gain: f64,
}

fn check_ranges(ranges: &[StrokeRange], n: usize) -> Result<(), IkError> {
    expect_dim("stroke ranges", n, ranges.len())?;
    if ranges
        .iter()
        .any(|r| !(r.lo.is_finite() && r.hi.is_finite() && r.lo < r.hi))
    {
        return Err(IkError::InvalidParameter {
            what: "stroke range",
        });
    }
    Ok(())
}

/// The limit-avoidance rate `−∇_l B` (actuator coordinates), one entry per length.
pub fn stroke_limit_rate<const C: usize>(
    lengths: &BoundedVector<C>,
    ranges: &[StrokeRange],
    params: &StrokeAvoidance,
) -> Result<BoundedVector<C>, IkError> {
    check_ranges(ranges, lengths.len())?;
    expect_finite("lengths", lengths)?;
    let (mu, g) = (params.margin, params.gain);
    if !(mu.is_finite() && mu > 0.0) {
        return Err(IkError::InvalidParameter {
            what: "stroke margin",
        });
    }
    if !(g.is_finite() && g >= 0.0) {
        return Err(IkError::InvalidParameter {
            what: "stroke gain",
        });
    }
    let mut out = BoundedVector::<C>::zeros(lengths.len(), 1);
    for ((o, &l), r) in out
        .as_mut_slice()
        .iter_mut()
        .zip(lengths.as_slice())
        .zip(ranges)
    {
        let s_lo = ((r.lo + mu - l) / mu).max(0.0);
        let s_hi = ((l - r.hi + mu) / mu).max(0.0);
        *o = g * (s_lo * s_lo - s_hi * s_hi);
    }
    Ok(out)
}

/// Maps an actuator-space gradient rate to joint space: `ḋ_r = Lᵀ r` for `l̇ = L ḋ`.
pub fn to_joint_rates<const R: usize, const C: usize>(
    l_jacobian: &BoundedMatrix<R, C>,
    actuator_rate: &BoundedVector<R>,
) -> Result<BoundedVector<C>, IkError> {
    expect_dim("actuator rate rows", l_jacobian.rows(), actuator_rate.len())?;
    expect_finite("actuator rate", actuator_rate)?;
    expect_finite("length jacobian", l_jacobian)?;
    let mut out = BoundedVector::<C>::zeros(0, 1);
    ops::tr_mul_into(&mut out, l_jacobian, actuator_rate)?;
    Ok(out)
}

/// Scales `rates` uniformly so that no |rate| exceeds `rated` (> 0), keeping the
/// direction; returns the factor applied (1 when already within).
pub fn scale_to_rated_speed<const C: usize>(
    rates: &mut BoundedVector<C>,
    rated: f64,
) -> Result<f64, IkError> {
    if !(rated.is_finite() && rated > 0.0) {
        return Err(IkError::InvalidParameter {
            what: "rated speed",
        });
    }
    expect_finite("rates", rates)?;
    let peak = rates.max_abs();
    if peak <= rated {
        return Ok(1.0);
    }
    let s = rated / peak;
    for x in rates.as_mut_slice() {
        // The clamp removes the last-ulp overshoot of `x·s` at the peak entry.
        *x = (*x * s).clamp(-rated, rated);
    }
    Ok(s)
}

/// Outcome of the one-step range check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LengthCheck {
    /// Every predicted length is inside its range.
    InRange,
    /// The worst offender.
    OutOfRange {
        /// Actuator index.
        index: usize,
        /// Its predicted length l + h·l̇.
        predicted: f64,
        /// Its range.
        range: StrokeRange,
    },
}

/// Checks that `l + h·l̇` stays in each range for a step `h ≥ 0`; reports the length that
/// leaves its range by the most.
pub fn check_predicted_lengths<const C: usize>(
    lengths: &BoundedVector<C>,
    rates: &BoundedVector<C>,
    h: f64,
    ranges: &[StrokeRange],
) -> Result<LengthCheck, IkError> {
    if !(h.is_finite() && h >= 0.0) {
        return Err(IkError::InvalidParameter { what: "step h" });
    }
    check_ranges(ranges, lengths.len())?;
    expect_dim("rates rows", lengths.len(), rates.len())?;
    expect_finite("lengths", lengths)?;
    expect_finite("rates", rates)?;
    let mut worst = LengthCheck::InRange;
    let mut worst_excess = 0.0;
    for (index, ((&l, &v), r)) in lengths
        .as_slice()
        .iter()
        .zip(rates.as_slice())
        .zip(ranges)
        .enumerate()
    {
        let predicted = l + h * v;
        let excess = (r.lo - predicted).max(predicted - r.hi);
        if excess > worst_excess {
            worst_excess = excess;
            worst = LengthCheck::OutOfRange {
                index,
                predicted,
                range: *r,
            };
        }
    }
    Ok(worst)
}
