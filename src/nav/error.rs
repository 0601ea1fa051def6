//! [`NavError`]: every way the navigation core declines a request. Each has a stable snake_case
//! [`NavError::code`] and a [`NavError::hint`] a model can act on; the message is its `Display`.
//! The codes and hints are part of the tool contract (ARCHITECTURE invariant 3): a face (the MCP
//! server, an agent) shows them as they are, so never rename a code or reword a hint casually.

use crate::contract::{DetectorError, PlatformError};
use crate::handle::{Handle, HandleError};
use crate::perception::ground::GroundStageError;
use crate::perception::grounder::GroundError;
use crate::world::comparative::ComparativeError;

/// What an object without a measured box was wanted for (each reads its own message and hint).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnmeasuredUse {
    /// `publish`: the Marker answer needs a box.
    Publish,
    /// `orbit`: the arc of viewpoints is laid round the box.
    Orbit,
    /// `avoid`: the keep-out is the footprint grown by a margin.
    Avoid,
}

/// Why the navigation core declined.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NavError {
    /// A handle that is malformed, unknown, stale or of the wrong kind.
    #[error(transparent)]
    Handle(#[from] HandleError),
    #[error("no odometry has arrived from the robot yet")]
    NoOdometry,
    #[error("no camera image has arrived yet")]
    NoCameraFrame,
    /// The image that arrived was not kept (the world holds none).
    #[error("no camera image is held")]
    NoCameraImage,
    #[error("no lidar scan has arrived yet, so nothing can be measured")]
    NoScan,
    /// The panorama could not be cut into faces.
    #[error("{0}")]
    BadCameraFrame(String),
    /// A face could not be encoded for the VLM.
    #[error("{0}")]
    FaceEncoding(String),
    /// The VLM failed (its own code and hint).
    #[error(transparent)]
    Vlm(GroundError),
    #[error("no \"{phrase}\" is visible from here and none was seen before")]
    NothingFound { phrase: String },
    #[error("the traversable area has not arrived yet")]
    NoTraversableArea,
    #[error("{0}")]
    Comparative(ComparativeMessage),
    #[error("{a} and {b} are the same object")]
    SameObject { a: String, b: String },
    #[error("{}", unmeasured_message(*.handle, *.wanted_for))]
    Unmeasured {
        handle: Handle,
        wanted_for: UnmeasuredUse,
    },
    /// An object handle with neither a box nor a bearing: nothing to drive towards.
    #[error("{handle} has neither a box nor a bearing")]
    NoBearing { handle: String },
    /// The platform refused a waypoint.
    #[error("{0}")]
    WaypointRefused(PlatformError),
    /// The platform refused the answer (Marker or count).
    #[error("{0}")]
    AnswerRefused(PlatformError),
    #[error("this server runs without a background detector")]
    PerceptionOff,
    /// The detector could not take the expanded vocabulary (its own code).
    #[error("{0}")]
    VocabularyRejected(DetectorError),
    #[error(
        "the detector's vocabulary was fixed when its model was exported and has no class close to \"{phrase}\""
    )]
    VocabFixed { phrase: String },
    /// The detector's vocabulary could not return to its prior at a new question.
    #[error("{0}")]
    VocabularyReset(DetectorError),
    #[error(
        "the navigation cutoff ({cutoff_s} s of platform time since the question began) has passed"
    )]
    NavigationCutoff { cutoff_s: f64 },
    #[error("the question's budget ({budget_s} s of platform time) is spent")]
    QuestionBudgetSpent { budget_s: f64 },
    /// A sensor this tool needs has gone quiet (live ROS): its newest message is too old.
    #[error("{0}")]
    SensorStale(PlatformError),
    /// The platform is a recording: it can be looked at, not moved.
    #[error("this server replays a recording: the robot cannot be moved")]
    ReadOnly,
}

/// A [`ComparativeError`] with the words the core says it in (the world's own `Display` is terser).
#[derive(Debug, Clone, PartialEq)]
pub struct ComparativeMessage(pub ComparativeError);

impl std::fmt::Display for ComparativeMessage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            e @ ComparativeError::OnlyAnchor => write!(f, "{e}"),
            ComparativeError::Unmeasured(h) => {
                write!(f, "{h} has no measured box, so distances to it are unknown")
            }
            ComparativeError::NoAccessibleMidpoint(m) => write!(
                f,
                "no traversable point lies within {m} m of the gap between them"
            ),
        }
    }
}

fn unmeasured_message(handle: Handle, wanted_for: UnmeasuredUse) -> String {
    match wanted_for {
        UnmeasuredUse::Publish => format!("{handle} has no measured box to publish"),
        UnmeasuredUse::Orbit => format!("{handle} has no measured box to orbit"),
        UnmeasuredUse::Avoid => {
            format!("{handle} has no measured box, so the area near it is unknown")
        }
    }
}

/// The hint of a handle that did not resolve: which tool gives a valid one.
pub fn handle_hint(e: &HandleError) -> &'static str {
    match e {
        HandleError::Malformed(_) => {
            "Use a handle exactly as a result gave it (obj_N or psg_N); call ground with a phrase to get object handles."
        }
        HandleError::Unknown(_) => {
            "Only handles this server returned are valid; call ground to find the object and use the handle it returns."
        }
        HandleError::Stale(_) => {
            "That handle belonged to an earlier question; call ground again to get a current handle."
        }
        HandleError::WrongKind { want_kind, .. } if *want_kind == "object" => {
            "This argument takes an object handle (obj_N) from ground, nearest or farthest."
        }
        HandleError::WrongKind { .. } => {
            "This argument takes a passage handle (psg_N) from between."
        }
    }
}

impl From<GroundStageError> for NavError {
    fn from(e: GroundStageError) -> Self {
        match e {
            GroundStageError::Faces(e) => NavError::BadCameraFrame(e.to_string()),
            GroundStageError::Encoding(e) => NavError::FaceEncoding(e.to_string()),
            GroundStageError::Vlm(e) => NavError::Vlm(e),
        }
    }
}

impl NavError {
    /// The stable snake_case code (part of the tool contract; never rename).
    pub fn code(&self) -> &'static str {
        match self {
            NavError::Handle(e) => e.code(),
            NavError::NoOdometry => "no_odometry",
            NavError::NoCameraFrame | NavError::NoCameraImage => "no_camera_frame",
            NavError::NoScan => "no_scan",
            NavError::BadCameraFrame(_) | NavError::FaceEncoding(_) => "bad_camera_frame",
            NavError::Vlm(e) => e.code(),
            NavError::NothingFound { .. } => "nothing_found",
            NavError::NoTraversableArea => "no_traversable_area",
            NavError::Comparative(ComparativeMessage(e)) => match e {
                ComparativeError::OnlyAnchor => "no_candidates",
                ComparativeError::Unmeasured(_) => "unmeasured",
                ComparativeError::NoAccessibleMidpoint(_) => "no_accessible_midpoint",
            },
            NavError::SameObject { .. } => "same_object",
            NavError::Unmeasured { .. } | NavError::NoBearing { .. } => "unmeasured",
            NavError::WaypointRefused(_) | NavError::AnswerRefused(_) => "platform_error",
            NavError::PerceptionOff => "perception_off",
            NavError::VocabularyRejected(e) => e.code(),
            NavError::VocabFixed { .. } => "vocab_fixed",
            NavError::VocabularyReset(_) => "detector_error",
            NavError::NavigationCutoff { .. } => "navigation_cutoff",
            NavError::QuestionBudgetSpent { .. } => "question_budget_spent",
            NavError::SensorStale(_) => "sensor_stale",
            NavError::ReadOnly => "platform_read_only",
        }
    }

    /// What the caller (a model) can do about it.
    pub fn hint(&self) -> String {
        let s = |t: &str| t.to_string();
        match self {
            NavError::Handle(e) => s(handle_hint(e)),
            NavError::NoOdometry => {
                s("Wait a moment and call again; the platform may still be starting.")
            }
            NavError::NoCameraFrame | NavError::NoCameraImage | NavError::NoScan => {
                s("Wait a moment and call ground again.")
            }
            NavError::BadCameraFrame(_) => {
                s("The camera image could not be used; call ground again.")
            }
            NavError::FaceEncoding(_) => s("Call ground again."),
            NavError::Vlm(e) => s(e.hint()),
            NavError::NothingFound { .. } => s(
                "Call explore to look elsewhere, or rephrase with a more common name for the object (\"sofa\" rather than \"settee\").",
            ),
            NavError::NoTraversableArea => s("Wait a moment and call again."),
            NavError::Comparative(ComparativeMessage(e)) => match e {
                ComparativeError::OnlyAnchor => s(
                    "Pass the candidates' handles from ground; the anchor is never its own answer.",
                ),
                ComparativeError::Unmeasured(h) => {
                    format!("Call drive_to {h} to get closer, then ground it again.")
                }
                ComparativeError::NoAccessibleMidpoint(_) => s(
                    "The two objects leave no drivable gap; choose another pair or drive to one of them.",
                ),
            },
            NavError::SameObject { .. } => s("Pass two different objects."),
            NavError::Unmeasured { handle, wanted_for } => match wanted_for {
                UnmeasuredUse::Publish | UnmeasuredUse::Orbit => {
                    format!("Call drive_to {handle} and ground it again, so the lidar measures it.")
                }
                UnmeasuredUse::Avoid => format!(
                    "Call ground from where {handle} is in view so the lidar measures it, then drive_to again."
                ),
            },
            NavError::NoBearing { .. } => s("Call ground to find it again."),
            NavError::WaypointRefused(_) => {
                s("The robot is not reachable; check the platform and call again.")
            }
            NavError::AnswerRefused(_) => s("Call publish again."),
            NavError::PerceptionOff | NavError::VocabularyRejected(_) => {
                s("Use ground with the phrase: it asks the vision model directly.")
            }
            NavError::VocabFixed { .. } => s(
                "Use ground with the phrase: the vision model is not limited to the detector's classes.",
            ),
            NavError::VocabularyReset(_) => {
                s("The detector's vocabulary could not be reset; call expand_vocab again.")
            }
            NavError::NavigationCutoff { .. } => {
                s("Do not move any more: publish your answer now with the handles you have.")
            }
            NavError::QuestionBudgetSpent { .. } => {
                s("Publish your answer now; no other tool is served any more.")
            }
            NavError::SensorStale(PlatformError::Stale { topic, .. }) => format!(
                "The robot's {topic} stopped arriving; wait a few seconds and call again. If it persists, the robot's driver for {topic} needs attention."
            ),
            NavError::SensorStale(_) => s("Wait a few seconds and call again."),
            NavError::ReadOnly => s(
                "Answer from what the recording shows: ground, verify_present, the comparatives and publish work; drive_to, explore and orbit do not.",
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_and_hints_name_the_handle_they_are_about() {
        let h = Handle::parse("obj_3").expect("a handle");
        let e = NavError::Unmeasured {
            handle: h,
            wanted_for: UnmeasuredUse::Avoid,
        };
        assert_eq!(e.code(), "unmeasured");
        assert_eq!(
            e.to_string(),
            "obj_3 has no measured box, so the area near it is unknown"
        );
        assert!(e.hint().contains("obj_3 is in view"), "{}", e.hint());
        let e = NavError::Comparative(ComparativeMessage(ComparativeError::Unmeasured(h)));
        assert_eq!(
            e.to_string(),
            "obj_3 has no measured box, so distances to it are unknown"
        );
        assert_eq!(
            e.hint(),
            "Call drive_to obj_3 to get closer, then ground it again."
        );
        let e = NavError::NavigationCutoff { cutoff_s: 540.0 };
        assert_eq!(
            e.to_string(),
            "the navigation cutoff (540 s of platform time since the question began) has passed"
        );
    }
}
