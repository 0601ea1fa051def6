//! The ten tools: names, descriptions a model can act on, annotations, input and output schemas.

use std::sync::Arc;

use rmcp::model::{Tool, ToolAnnotations};

use super::args::*;
use super::results::*;

/// Tool names, in the order `tools/list` gives them.
pub const TOOL_NAMES: [&str; 10] = [
    "ground",
    "expand_vocab",
    "verify_present",
    "nearest",
    "farthest",
    "between",
    "drive_to",
    "explore",
    "orbit",
    "publish",
];

fn tool<A: schemars::JsonSchema + 'static, R: schemars::JsonSchema + 'static>(
    name: &'static str,
    description: &'static str,
    annotations: ToolAnnotations,
) -> Tool {
    Tool::new(name, description, Arc::new(serde_json::Map::new()))
        .with_input_schema::<A>()
        .with_output_schema::<R>()
        .with_annotations(annotations)
}

fn read_only(title: &str) -> ToolAnnotations {
    ToolAnnotations::with_title(title)
        .read_only(true)
        .destructive(false)
        .idempotent(true)
        .open_world(false)
}

fn motion(title: &str) -> ToolAnnotations {
    ToolAnnotations::with_title(title)
        .read_only(false)
        .destructive(false)
        .idempotent(false)
        .open_world(true)
}

/// Every tool's definition.
pub fn all() -> Vec<Tool> {
    vec![
        tool::<PhraseArgs, GroundResult>(
            "ground",
            "Find objects matching a phrase in the robot's current camera view. The camera image is split into faces, a vision model boxes the phrase, and the lidar measures each box's range and size. Returns a handle (obj_N) for every candidate with its label, confidence, whether it was measured, range and bearing from the robot, and its map-frame box; plus, separately, objects of the same class seen earlier and no longer in view. An unmeasured candidate (a gate refused its lift) still gets a handle: drive_to it and ground again. Refuses with nothing_found when nothing matches: then explore or rephrase.",
            read_only("Ground a phrase"),
        ),
        tool::<PhraseArgs, VocabResult>(
            "expand_vocab",
            "Add the classes of a phrase to the background detector's vocabulary for the rest of the question, so that objects of that class are recorded whenever they come into view. Call it at the start for every object class the question names.",
            read_only("Expand the detector vocabulary"),
        ),
        tool::<PhraseArgs, VerifyResult>(
            "verify_present",
            "Check harder whether a phrase's object is in recent views: lowers the detector's admission threshold for that class (for the rest of the question) and re-checks the recent frames. Returns found with the best handle (from the re-check, else the nearest record of the class seen earlier), or found false. Use it before answering that something is absent, and for small objects ground misses.",
            read_only("Verify an object is present"),
        ),
        tool::<ComparativeArgs, ComparativeResult>(
            "nearest",
            "Of the candidate objects, the one whose box centre is nearest the anchor object's. The anchor is never the answer. Use it for 'the X closest to the Y': ground X and Y first, then pass X's handles as candidates and Y's handle as anchor.",
            read_only("Nearest to an anchor"),
        ),
        tool::<ComparativeArgs, ComparativeResult>(
            "farthest",
            "Of the candidate objects, the one whose box centre is farthest from the anchor object's. The anchor is never the answer.",
            read_only("Farthest from an anchor"),
        ),
        tool::<BetweenArgs, BetweenResult>(
            "between",
            "The passage between two objects: a passage handle (psg_N) for the gap joining their facing edges, at the traversable point nearest its middle. drive_to a passage to go through it; pass it in avoid to keep out of it.",
            read_only("Passage between two objects"),
        ),
        tool::<DriveToArgs, DriveResult>(
            "drive_to",
            "Drive the robot to an object (until within 1.25 m of its footprint) or through a passage. The server chooses the waypoint; you only name the target. Returns arrived, moved (the step budget ran out: call again) or stalled (no free path), with the pose reached. On an unmeasured object it steps a short way along its bearing: then ground again.",
            motion("Drive to a handle"),
        ),
        tool::<ExploreArgs, HandlesResult>(
            "explore",
            "Drive to unseen parts of the scene, choosing where by what the object graph lacks, and return the handles of objects newly seen. Use it when ground finds nothing.",
            motion("Explore"),
        ),
        tool::<OrbitArgs, HandlesResult>(
            "orbit",
            "Circle a reached object to see it from several sides, refining its box. Returns the same handle with its extent before and after.",
            motion("Orbit an object"),
        ),
        tool::<PublishArgs, PublishResult>(
            "publish",
            "Publish the answer. mode object (default): one object handle, sent as the object-reference marker with its measured box. mode count: the number of distinct objects among the handles (the server counts; merged duplicates count once), sent as the numerical answer. For instruction following, the path driven is the answer and nothing needs publishing.",
            ToolAnnotations::with_title("Publish the answer")
                .read_only(false)
                .destructive(true)
                .idempotent(false)
                .open_world(true),
        ),
    ]
}

/// Usage lines for argument refusals.
pub fn usage(name: &str) -> &'static str {
    match name {
        "ground" | "expand_vocab" | "verify_present" => "{\"phrase\": \"the blue chair\"}",
        "nearest" | "farthest" => "{\"candidates\": [\"obj_1\", \"obj_2\"], \"anchor\": \"obj_3\"}",
        "between" => "{\"a\": \"obj_1\", \"b\": \"obj_2\"}",
        "drive_to" => "{\"handle\": \"obj_1\", \"avoid\": [\"psg_1\"]}",
        "explore" => "{\"avoid\": []}",
        "orbit" => "{\"handle\": \"obj_1\"}",
        "publish" => {
            "{\"handles\": [\"obj_1\"], \"mode\": \"object\"} or {\"handles\": [\"obj_1\", \"obj_4\"], \"mode\": \"count\"}"
        }
        _ => "",
    }
}
