//! CDR with the 4-byte encapsulation header, as rosbag2 and the MCAP `ros2` profile store a
//! message (`message_encoding = "cdr"`), and the `ros2msg` schema text that goes with it.
//!
//! Layout (OMG CDR, XCDR version 1, what every ROS 2 rmw puts on the wire):
//! - bytes 0-1: the representation identifier, `00 01` = CDR little endian, `00 00` = CDR big
//!   endian; bytes 2-3: options (ignored on read, written as `00 00`);
//! - then the body: each primitive aligned to its own size (u8 1, u16 2, u32/i32/f32 4, u64/f64 8)
//!   counted from the first byte after the header; a string is a u32 length that includes the
//!   terminating NUL, then the bytes and the NUL; a sequence is a u32 count, then the elements;
//!   a fixed array (`float64[36]`) is the elements only; a struct is its fields in order.
//!
//! The body is cdr-encoding's (the same crate ros2-client uses on DDS), so a message recorded here
//! has the bytes the DDS side would have sent. Checked against `rosbags.serde` in the tests below
//! and in `tests/it/recording.rs`.

use byteorder::{BigEndian, LittleEndian};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::contract::ros::RosMessage;

/// `00 01 00 00`: CDR, little endian, no options.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The separator line `ros2msg` schemas put before each dependency's definition (80 `=`).
pub const SCHEMA_SEPARATOR: &str =
    "================================================================================";

/// Why bytes could not be decoded as a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// Fewer than the 4 bytes of the encapsulation header.
    #[error("{0} bytes: shorter than the 4-byte CDR encapsulation header")]
    NoHeader(usize),
    /// A representation other than plain CDR (`00 00` / `00 01`), e.g. PL_CDR or XCDR2.
    #[error(
        "CDR encapsulation {0:02x} {1:02x} is not supported (plain CDR only: 00 01 little endian, 00 00 big endian)"
    )]
    Encapsulation(u8, u8),
    /// The body ended before the message did.
    #[error("CDR body truncated")]
    Truncated,
    /// Anything else the body got wrong (a bool other than 0/1, a string that is not UTF-8, ...).
    #[error("malformed CDR: {0}")]
    Malformed(String),
}

impl CdrError {
    /// A stable drop-counter key.
    pub fn reason(&self) -> &'static str {
        match self {
            CdrError::NoHeader(_) | CdrError::Truncated => "truncated",
            CdrError::Encapsulation(..) => "unknown_encapsulation",
            CdrError::Malformed(_) => "cdr",
        }
    }
}

impl From<cdr_encoding::Error> for CdrError {
    fn from(e: cdr_encoding::Error) -> Self {
        match e {
            cdr_encoding::Error::Eof => CdrError::Truncated,
            other => CdrError::Malformed(other.to_string()),
        }
    }
}

/// The CDR body alone (little endian, no header): what a DDS sample carries after RTPS's own
/// encapsulation header.
pub fn try_encode_body<M: Serialize>(m: &M) -> Result<Vec<u8>, CdrError> {
    Ok(cdr_encoding::to_vec::<M, LittleEndian>(m)?)
}

/// `m` as rosbag2 stores it: `00 01 00 00`, then the little-endian CDR body.
pub fn try_encode<M: Serialize>(m: &M) -> Result<Vec<u8>, CdrError> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&CDR_LE_HEADER);
    cdr_encoding::to_writer::<M, LittleEndian, _>(&mut out, m)?;
    Ok(out)
}

/// [`try_encode`] for the crate's own message types, which always serialise (every sequence
/// knows its length, no maps); should a caller's type not, the error is logged and the bytes are
/// the header alone, which any reader refuses as truncated rather than misreads.
pub fn encode<M: Serialize>(m: &M) -> Vec<u8> {
    match try_encode(m) {
        Ok(bytes) => bytes,
        Err(e) => {
            tracing::error!("CDR encoding failed: {e}");
            CDR_LE_HEADER.to_vec()
        }
    }
}

/// A message from its stored bytes: the encapsulation header (`00 01` little endian or `00 00`
/// big endian; options ignored), then the body. Trailing bytes after the message are allowed
/// (writers may pad the sample to a multiple of 4); a body that ends early is
/// [`CdrError::Truncated`].
pub fn decode<M: DeserializeOwned>(b: &[u8]) -> Result<M, CdrError> {
    if b.len() < 4 {
        return Err(CdrError::NoHeader(b.len()));
    }
    let body = &b[4..];
    match (b[0], b[1]) {
        (0x00, 0x01) => decode_body_le(body),
        (0x00, 0x00) => Ok(cdr_encoding::from_bytes::<M, BigEndian>(body)?.0),
        (x, y) => Err(CdrError::Encapsulation(x, y)),
    }
}

/// A little-endian CDR body without the header.
pub fn decode_body_le<M: DeserializeOwned>(body: &[u8]) -> Result<M, CdrError> {
    Ok(cdr_encoding::from_bytes::<M, LittleEndian>(body)?.0)
}

/// `pkg/msg/Type` -> `pkg/Type`, as `ros2msg` schemas name dependencies.
pub fn short_type_name(type_name: &str) -> String {
    match type_name.split_once("/msg/") {
        Some((pkg, ty)) => format!("{pkg}/{ty}"),
        None => type_name.to_string(),
    }
}

/// The MCAP `ros2msg` schema of `M` (schema name = `M::TYPE_NAME`): its definition, then for
/// each dependency a line of 80 `=`, `MSG: pkg/Type`, and that type's definition, as rosbag2
/// writes it.
pub fn ros2msg_schema<M: RosMessage>() -> String {
    let mut out = String::new();
    push_definition(&mut out, M::DEFINITION);
    for (name, definition) in M::dependencies() {
        out.push_str(SCHEMA_SEPARATOR);
        out.push('\n');
        out.push_str("MSG: ");
        out.push_str(&short_type_name(name));
        out.push('\n');
        push_definition(&mut out, definition);
    }
    out
}

fn push_definition(out: &mut String, definition: &str) {
    out.push_str(definition.trim_end_matches('\n'));
    out.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::ros;

    #[test]
    fn header_and_body_of_a_known_message() {
        let s = ros::StringMsg { data: "hi".into() };
        // 4-byte header, u32 length 3 (incl. NUL), 'h' 'i' NUL.
        assert_eq!(encode(&s), vec![0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
        let back: ros::StringMsg = decode(&encode(&s)).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn doubles_align_to_eight_after_the_header() {
        // Header: stamp (8 bytes), frame_id "m" (4 + 2 = 6 bytes) -> 14; child "c" -> 14 + 4 + 2 =
        // 20; the first float64 of the pose then pads to 24.
        let o = ros::Odometry {
            header: ros::Header {
                stamp: ros::Time { sec: 1, nanosec: 2 },
                frame_id: "m".into(),
            },
            child_frame_id: "c".into(),
            ..Default::default()
        };
        let b = encode(&o);
        let body = &b[4..];
        assert_eq!(&body[0..8], &[1, 0, 0, 0, 2, 0, 0, 0]);
        assert_eq!(&body[8..14], &[2, 0, 0, 0, b'm', 0]);
        assert_eq!(&body[14..16], &[0, 0]); // pad to 4 for the next length
        assert_eq!(&body[16..22], &[2, 0, 0, 0, b'c', 0]);
        assert_eq!(&body[22..24], &[0, 0]); // pad to 8 for position.x
        // Pose: 7 f64, covariance 36, twist 6, covariance 36 = 85 f64.
        assert_eq!(body.len(), 24 + 85 * 8);
        let back: ros::Odometry = decode(&b).unwrap();
        assert_eq!(back, o);
    }

    #[test]
    fn big_endian_header_is_read_big_endian() {
        let mut b = vec![0x00, 0x00, 0x00, 0x00];
        b.extend_from_slice(&[0x00, 0x00, 0x01, 0x02]);
        let v: ros::Int32 = decode(&b).unwrap();
        assert_eq!(v.data, 0x0102);
        let mut le = CDR_LE_HEADER.to_vec();
        le.extend_from_slice(&[0x02, 0x01, 0x00, 0x00]);
        let v: ros::Int32 = decode(&le).unwrap();
        assert_eq!(v.data, 0x0102);
    }

    #[test]
    fn refuses_other_encapsulations_and_short_input() {
        assert_eq!(
            decode::<ros::Int32>(&[0, 3, 0, 0, 1, 0, 0, 0]),
            Err(CdrError::Encapsulation(0, 3))
        );
        assert_eq!(decode::<ros::Int32>(&[0, 1]), Err(CdrError::NoHeader(2)));
        assert_eq!(
            decode::<ros::Int32>(&[0, 1, 0, 0, 1, 0]),
            Err(CdrError::Truncated)
        );
        assert_eq!(CdrError::Truncated.reason(), "truncated");
        assert_eq!(
            CdrError::Encapsulation(0, 3).reason(),
            "unknown_encapsulation"
        );
    }

    #[test]
    fn every_truncation_of_a_cloud_is_an_error() {
        let c = ros::PointCloud2 {
            header: ros::Header {
                stamp: ros::Time { sec: 3, nanosec: 4 },
                frame_id: "map".into(),
            },
            height: 1,
            width: 1,
            fields: vec![ros::PointField {
                name: "x".into(),
                offset: 0,
                datatype: ros::PointField::FLOAT32,
                count: 1,
            }],
            is_bigendian: false,
            point_step: 4,
            row_step: 4,
            data: vec![0, 0, 128, 63],
            is_dense: true,
        };
        let b = encode(&c);
        assert_eq!(decode::<ros::PointCloud2>(&b).unwrap(), c);
        for n in 0..b.len() {
            assert!(decode::<ros::PointCloud2>(&b[..n]).is_err(), "cut at {n}");
        }
    }

    #[test]
    fn schema_lists_dependencies_after_separators() {
        let s = ros2msg_schema::<ros::Header>();
        assert_eq!(
            s,
            format!(
                "builtin_interfaces/Time stamp\nstring frame_id\n{SCHEMA_SEPARATOR}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
            )
        );
        let m = ros2msg_schema::<ros::Marker>();
        assert!(m.starts_with("int32 ARROW=0\n"));
        for dep in [
            "MSG: std_msgs/Header\n",
            "MSG: builtin_interfaces/Time\n",
            "MSG: geometry_msgs/Pose\n",
            "MSG: geometry_msgs/Point\n",
            "MSG: geometry_msgs/Quaternion\n",
            "MSG: geometry_msgs/Vector3\n",
            "MSG: std_msgs/ColorRGBA\n",
            "MSG: builtin_interfaces/Duration\n",
            "MSG: sensor_msgs/CompressedImage\n",
            "MSG: visualization_msgs/UVCoordinate\n",
            "MSG: visualization_msgs/MeshFile\n",
        ] {
            assert_eq!(m.matches(dep).count(), 1, "{dep}");
        }
        assert_eq!(m.matches(SCHEMA_SEPARATOR).count(), 11);
    }

    /// Our bytes against rosbags' own CDR (jazzy typestore): rosbags deserialises what we
    /// wrote and serialises it again; the bytes must be the same (alignment, lengths, NULs),
    /// and a few values must come through. Also parses our `ros2msg` schemas with rosbags and
    /// mcap-ros2-support. Skipped when `EMBODIED_NAV_ROS_PYTHON` is unset.
    #[test]
    fn bytes_match_rosbags() {
        let Ok(python) = std::env::var("EMBODIED_NAV_ROS_PYTHON") else {
            eprintln!("skipped: EMBODIED_NAV_ROS_PYTHON is unset (no rosbags to compare with)");
            return;
        };
        use crate::contract::{self, PointXyzi};
        use crate::geometry::{OrientedBox, Pose, Vec3};
        use crate::platform::decode;
        let pts = [
            PointXyzi {
                x: 1.0,
                y: 2.0,
                z: 3.0,
                intensity: 4.0,
            },
            PointXyzi {
                x: -1.0,
                y: 0.5,
                z: 0.25,
                intensity: 9.0,
            },
        ];
        let cloud = decode::encode_points(&pts, "map", 1_000_000_123);
        let img = decode::encode_image(
            &contract::Image {
                width: 3,
                height: 1,
                rgb: (1..=9).collect(),
            },
            "camera",
            7,
        );
        let odom = decode::encode_odometry(
            &contract::Odometry {
                pose: Pose::new(1.5, -2.0, 0.75, 0.3),
                speed_mps: 0.5,
                yaw_rate_rps: 0.1,
            },
            "map",
            "sensor",
            2_000_000_000,
        );
        let marker = decode::encode_marker(
            &contract::Marker {
                ns: "sofa".into(),
                id: 3,
                bbox: OrientedBox::new(Vec3::new(1.0, 2.0, 0.4), Vec3::new(2.0, 0.9, 0.8), 1.0),
            },
            "map",
            5,
        );
        let cases: Vec<(&str, Vec<u8>, String)> = vec![
            (
                ros::PointCloud2::TYPE_NAME,
                encode(&cloud),
                ros2msg_schema::<ros::PointCloud2>(),
            ),
            (
                ros::Image::TYPE_NAME,
                encode(&img),
                ros2msg_schema::<ros::Image>(),
            ),
            (
                ros::Odometry::TYPE_NAME,
                encode(&odom),
                ros2msg_schema::<ros::Odometry>(),
            ),
            (
                ros::Marker::TYPE_NAME,
                encode(&marker),
                ros2msg_schema::<ros::Marker>(),
            ),
            (
                ros::Pose2D::TYPE_NAME,
                encode(&ros::Pose2D {
                    x: 1.0,
                    y: 2.0,
                    theta: 3.0,
                }),
                ros2msg_schema::<ros::Pose2D>(),
            ),
            (
                ros::Int32::TYPE_NAME,
                encode(&ros::Int32 { data: -7 }),
                ros2msg_schema::<ros::Int32>(),
            ),
            (
                ros::StringMsg::TYPE_NAME,
                encode(&ros::StringMsg {
                    data: "how many chairs?".into(),
                }),
                ros2msg_schema::<ros::StringMsg>(),
            ),
            (
                ros::Clock::TYPE_NAME,
                encode(&ros::Clock {
                    clock: ros::Time { sec: 4, nanosec: 5 },
                }),
                ros2msg_schema::<ros::Clock>(),
            ),
        ];
        let input: Vec<serde_json::Value> = cases
            .iter()
            .map(|(t, b, s)| {
                let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
                serde_json::json!({"type": t, "hex": hex, "schema": s})
            })
            .collect();
        let script = r#"
import json, sys
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from mcap_ros2.decoder import DecoderFactory
class Schema:
    def __init__(self, name, data):
        self.name, self.encoding, self.data, self.id = name, "ros2msg", data, 1
ts = get_typestore(Stores.ROS2_JAZZY)
out = []
for case in json.load(sys.stdin):
    t, raw = case["type"], bytes.fromhex(case["hex"])
    msg = ts.deserialize_cdr(raw, t)
    again = ts.serialize_cdr(msg, t).hex()
    # Our schema: rosbags must parse the first definition; mcap-ros2-support must decode with it.
    first = case["schema"].split("=" * 80)[0]
    get_types_from_msg(first, t)
    dec = DecoderFactory().decoder_for("cdr", Schema(t, case["schema"].encode()))(raw)
    row = {"type": t, "same": again == case["hex"], "rosbags": again}
    if t.endswith("PointCloud2"):
        row["v"] = [msg.width, msg.point_step, [f.offset for f in msg.fields], dec.header.frame_id, msg.header.stamp.nanosec]
    elif t.endswith("Image"):
        row["v"] = [msg.encoding, msg.step, list(msg.data), list(dec.data)]
    elif t.endswith("Odometry"):
        row["v"] = [msg.pose.pose.position.x, msg.child_frame_id, msg.twist.twist.angular.z, dec.pose.pose.position.y]
    elif t.endswith("Marker"):
        row["v"] = [msg.ns, msg.id, msg.type, msg.scale.y, msg.color.a, dec.ns]
    elif t.endswith("String"):
        row["v"] = [msg.data, dec.data]
    elif t.endswith("Int32"):
        row["v"] = [msg.data, dec.data]
    else:
        row["v"] = []
    out.append(row)
print(json.dumps(out, default=lambda o: o.item() if hasattr(o, "item") else str(o)))
"#;
        let mut child = std::process::Command::new(&python)
            .args(["-c", script])
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        {
            use std::io::Write;
            let mut stdin = child.stdin.take().unwrap();
            stdin
                .write_all(serde_json::to_string(&input).unwrap().as_bytes())
                .unwrap();
        }
        let output = child.wait_with_output().unwrap();
        assert!(output.status.success(), "rosbags script failed");
        let rows: Vec<serde_json::Value> = serde_json::from_slice(&output.stdout).unwrap();
        assert_eq!(rows.len(), cases.len());
        for (row, (t, b, _)) in rows.iter().zip(&cases) {
            let ours: String = b.iter().map(|x| format!("{x:02x}")).collect();
            assert_eq!(
                row["rosbags"].as_str().unwrap(),
                ours,
                "{t}: rosbags re-serialised differently"
            );
            assert_eq!(row["same"], true, "{t}");
        }
        use serde_json::json;
        assert_eq!(rows[0]["v"], json!([2, 32, [0, 4, 8, 16], "map", 123]));
        assert_eq!(
            rows[1]["v"],
            json!([
                "bgr8",
                9,
                [3, 2, 1, 6, 5, 4, 9, 8, 7],
                [3, 2, 1, 6, 5, 4, 9, 8, 7]
            ])
        );
        assert_eq!(rows[2]["v"], json!([1.5, "sensor", 0.1, -2.0]));
        assert_eq!(rows[3]["v"], json!(["sofa", 3, 1, 0.9, 0.5, "sofa"]));
        assert_eq!(rows[5]["v"], json!([-7, -7]));
        assert_eq!(
            rows[6]["v"],
            json!(["how many chairs?", "how many chairs?"])
        );
    }
}
