//! Perception: turning what the platform sees into measured objects. [`lift`] is the ground ->
//! lift -> gate arithmetic (a 2D box on a gnomonic face -> a bearing -> the cone-median range from
//! the accumulated scan -> three refusal gates -> a box fitted to the scan points); [`size_prior`]
//! holds the noun size priors the implied-size gate checks against. All pure (invariant 5).

pub mod lift;
pub mod size_prior;
