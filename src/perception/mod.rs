//! Perception: turning what the platform sees into measured objects. [`ground`] is the pipeline the
//! `ground` tool runs (faces -> VLM -> lift -> gates -> records); [`lift`] is its ground -> lift ->
//! gate arithmetic (a 2D box on a gnomonic face -> a bearing -> the cone-median range from the
//! accumulated scan -> three refusal gates -> a box fitted to the scan points); [`size_prior`]
//! holds the noun size priors the implied-size gate checks against. [`builder`] is the 2 Hz
//! perception process (detector -> [`segment`] (optional) -> mask lift -> fusion) over the mask
//! geometry of [`mask`]; [`onnx`] its models, [`matcher`] the label matchers, [`vocab`] the
//! vocabulary. All pure (invariant 5), except [`vlm_client`], the HTTP [`grounder::Grounder`]
//! that asks a VLM for boxes on [`faces`] (the pipeline reaches it only through that trait).

pub mod builder;
pub mod degrees;
pub mod faces;
pub mod ground;
pub mod grounder;
pub mod lift;
pub mod mask;
pub mod matcher;
pub mod onnx;
pub mod segment;
pub mod size_prior;
pub mod vlm_client;
pub mod vocab;
