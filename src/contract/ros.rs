//! ROS 2 message types the server and the simulator exchange with a ROS graph, in ROS 2 field order
//! (jazzy), as serde structs: one definition for DDS (ros2-client serialises them as CDR), for MCAP
//! recordings (CDR with the 4-byte encapsulation header, `platform::cdr`) and for the tests.
//!
//! Field order is the wire format: CDR has no field names, so a struct here must list its fields
//! exactly as the `.msg` file does. `uint8[]` fields are `serde_bytes` (one length, then the bytes);
//! fixed-size arrays (`float64[36]`) are tuples (no length on the wire).
//!
//! Decoding a message into the server's own types (a PointCloud2 by its field table, an image by
//! its `encoding`) is `platform::decode`'s job, not these structs'.

use serde::{Deserialize, Serialize};

/// A ROS 2 message type: its name as ROS 2 spells it (`sensor_msgs/msg/Image`) and its `.msg`
/// text, which recordings carry as the `ros2msg` schema.
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> + Send + 'static {
    /// `package/msg/Type`.
    const TYPE_NAME: &'static str;
    /// The `.msg` definition of this type alone (its fields, one a line).
    const DEFINITION: &'static str;
    /// The message types this one's fields use, directly or not, each once (for the `ros2msg`
    /// schema, which appends every dependency's definition after a separator line).
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        Vec::new()
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds to a ROS time (clamped at the i32 seconds range).
    pub fn from_ns(ns: u64) -> Self {
        let sec = (ns / 1_000_000_000).min(i32::MAX as u64) as i32;
        Time {
            sec,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
    /// Nanoseconds, or `None` for a negative time or a `nanosec` past one second.
    pub fn to_ns(self) -> Option<u64> {
        if self.sec < 0 || self.nanosec >= 1_000_000_000 {
            return None;
        }
        Some(self.sec as u64 * 1_000_000_000 + self.nanosec as u64)
    }
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/msg/Image`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: u8,
    pub step: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `sensor_msgs/msg/PointField`. `datatype` is one of the constants below.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

impl PointField {
    pub const INT8: u8 = 1;
    pub const UINT8: u8 = 2;
    pub const INT16: u8 = 3;
    pub const UINT16: u8 = 4;
    pub const INT32: u8 = 5;
    pub const UINT32: u8 = 6;
    pub const FLOAT32: u8 = 7;
    pub const FLOAT64: u8 = 8;
}

/// `sensor_msgs/msg/PointCloud2`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PointCloud2 {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
    pub is_dense: bool,
}

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `float64[36]`: a fixed-size array, no length on the wire (serde's arrays stop at 32).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Covariance([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64 values")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Covariance, A::Error> {
                let mut out = [0.0; 36];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(out))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Covariance,
}

/// `geometry_msgs/msg/Twist`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Covariance,
}

/// `nav_msgs/msg/Odometry`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// `geometry_msgs/msg/Pose2D`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2D {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

/// `std_msgs/msg/ColorRGBA`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ColorRgba {
    pub r: f32,
    pub g: f32,
    pub b: f32,
    pub a: f32,
}

/// `sensor_msgs/msg/CompressedImage` (only as `Marker::texture`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CompressedImage {
    pub header: Header,
    pub format: String,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/UVCoordinate`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UvCoordinate {
    pub u: f32,
    pub v: f32,
}

/// `visualization_msgs/msg/Marker` (jazzy: with the texture, UV and mesh-file fields).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Marker {
    pub header: Header,
    pub ns: String,
    pub id: i32,
    pub r#type: i32,
    pub action: i32,
    pub pose: Pose,
    pub scale: Vector3,
    pub color: ColorRgba,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub points: Vec<Point>,
    pub colors: Vec<ColorRgba>,
    pub texture_resource: String,
    pub texture: CompressedImage,
    pub uv_coordinates: Vec<UvCoordinate>,
    pub text: String,
    pub mesh_resource: String,
    pub mesh_file: MeshFile,
    pub mesh_use_embedded_materials: bool,
}

/// `visualization_msgs/msg/MeshFile` (only as `Marker::mesh_file`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MeshFile {
    pub filename: String,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

impl Marker {
    pub const CUBE: i32 = 1;
    pub const ADD: i32 = 0;
}

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

/// `std_msgs/msg/Int32`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Int32 {
    pub data: i32,
}

/// `rosgraph_msgs/msg/Clock`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

// ---------------------------------------------------------------------------------------------
// `RosMessage` for every type: the jazzy `.msg` text without comments (constants kept), checked
// against `/work/venv-ros/share/<pkg>/msg/*.msg`; dependencies transitive, each once, in
// first-use order.

/// `(TYPE_NAME, DEFINITION)` of `T`, then its dependencies.
fn with_deps<T: RosMessage>() -> Vec<(&'static str, &'static str)> {
    let mut out = vec![(T::TYPE_NAME, T::DEFINITION)];
    out.extend(T::dependencies());
    out
}

/// The union of the listed lists, first occurrence kept.
fn union(lists: Vec<Vec<(&'static str, &'static str)>>) -> Vec<(&'static str, &'static str)> {
    let mut out: Vec<(&'static str, &'static str)> = Vec::new();
    for item in lists.into_iter().flatten() {
        if !out.iter().any(|(name, _)| *name == item.0) {
            out.push(item);
        }
    }
    out
}

macro_rules! ros_message {
    ($ty:ty, $name:literal, $def:expr $(, deps = [$($dep:ty),* $(,)?])?) => {
        impl RosMessage for $ty {
            const TYPE_NAME: &'static str = $name;
            const DEFINITION: &'static str = $def;
            $(
                fn dependencies() -> Vec<(&'static str, &'static str)> {
                    union(vec![$(with_deps::<$dep>()),*])
                }
            )?
        }
    };
}

ros_message!(
    Time,
    "builtin_interfaces/msg/Time",
    "int32 sec\nuint32 nanosec\n"
);
ros_message!(
    Duration,
    "builtin_interfaces/msg/Duration",
    "int32 sec\nuint32 nanosec\n"
);
ros_message!(
    Header,
    "std_msgs/msg/Header",
    "builtin_interfaces/Time stamp\nstring frame_id\n",
    deps = [Time]
);
ros_message!(
    Image,
    "sensor_msgs/msg/Image",
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
    deps = [Header]
);
ros_message!(
    PointField,
    "sensor_msgs/msg/PointField",
    "uint8 INT8    = 1\nuint8 UINT8   = 2\nuint8 INT16   = 3\nuint8 UINT16  = 4\nuint8 INT32   = 5\nuint8 UINT32  = 6\nuint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\nstring name\nuint32 offset\nuint8  datatype\nuint32 count\n"
);
ros_message!(
    PointCloud2,
    "sensor_msgs/msg/PointCloud2",
    "std_msgs/Header header\nuint32 height\nuint32 width\nPointField[] fields\nbool    is_bigendian\nuint32  point_step\nuint32  row_step\nuint8[] data\nbool is_dense\n",
    deps = [Header, PointField]
);
ros_message!(
    Point,
    "geometry_msgs/msg/Point",
    "float64 x\nfloat64 y\nfloat64 z\n"
);
ros_message!(
    Vector3,
    "geometry_msgs/msg/Vector3",
    "float64 x\nfloat64 y\nfloat64 z\n"
);
ros_message!(
    Quaternion,
    "geometry_msgs/msg/Quaternion",
    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
);
ros_message!(
    Pose,
    "geometry_msgs/msg/Pose",
    "Point position\nQuaternion orientation\n",
    deps = [Point, Quaternion]
);
ros_message!(
    PoseWithCovariance,
    "geometry_msgs/msg/PoseWithCovariance",
    "Pose pose\nfloat64[36] covariance\n",
    deps = [Pose]
);
ros_message!(
    Twist,
    "geometry_msgs/msg/Twist",
    "Vector3  linear\nVector3  angular\n",
    deps = [Vector3]
);
ros_message!(
    TwistWithCovariance,
    "geometry_msgs/msg/TwistWithCovariance",
    "Twist twist\nfloat64[36] covariance\n",
    deps = [Twist]
);
ros_message!(
    Odometry,
    "nav_msgs/msg/Odometry",
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    deps = [Header, PoseWithCovariance, TwistWithCovariance]
);
ros_message!(
    Pose2D,
    "geometry_msgs/msg/Pose2D",
    "float64 x\nfloat64 y\nfloat64 theta\n"
);
ros_message!(
    ColorRgba,
    "std_msgs/msg/ColorRGBA",
    "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n"
);
ros_message!(
    CompressedImage,
    "sensor_msgs/msg/CompressedImage",
    "std_msgs/Header header\nstring format\nuint8[] data\n",
    deps = [Header]
);
ros_message!(
    UvCoordinate,
    "visualization_msgs/msg/UVCoordinate",
    "float32 u\nfloat32 v\n"
);
ros_message!(
    MeshFile,
    "visualization_msgs/msg/MeshFile",
    "string filename\nuint8[] data\n"
);
ros_message!(
    Marker,
    "visualization_msgs/msg/Marker",
    "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\nstd_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials\n",
    deps = [
        Header,
        Pose,
        Vector3,
        ColorRgba,
        Duration,
        CompressedImage,
        UvCoordinate,
        MeshFile
    ]
);
ros_message!(StringMsg, "std_msgs/msg/String", "string data\n");
ros_message!(Int32, "std_msgs/msg/Int32", "int32 data\n");
ros_message!(
    Clock,
    "rosgraph_msgs/msg/Clock",
    "builtin_interfaces/Time clock\n",
    deps = [Time]
);

#[cfg(test)]
mod tests {
    use super::*;

    /// Every definition against the jazzy `.msg` file it came from (comments and blank lines
    /// stripped), when the ROS venv is there (`EMBODIED_NAV_ROS_PYTHON` names its python).
    #[test]
    fn definitions_match_the_jazzy_msg_files() {
        let Ok(python) = std::env::var("EMBODIED_NAV_ROS_PYTHON") else {
            eprintln!("skipped: EMBODIED_NAV_ROS_PYTHON is unset (no jazzy .msg files to compare)");
            return;
        };
        let share = std::path::Path::new(&python)
            .parent()
            .and_then(|bin| bin.parent())
            .map(|venv| venv.join("share"))
            .unwrap();
        let all = union(vec![
            with_deps::<Marker>(),
            with_deps::<Odometry>(),
            with_deps::<PointCloud2>(),
            with_deps::<Image>(),
            with_deps::<Pose2D>(),
            with_deps::<StringMsg>(),
            with_deps::<Int32>(),
            with_deps::<Clock>(),
        ]);
        assert_eq!(all.len(), 23);
        for (name, definition) in all {
            let path = share.join(format!("{name}.msg"));
            let text = std::fs::read_to_string(&path).unwrap();
            let stripped: String = text
                .lines()
                .map(|l| match l.find('#') {
                    Some(i) => &l[..i],
                    None => l,
                })
                .map(str::trim_end)
                .filter(|l| !l.trim().is_empty())
                .map(|l| format!("{l}\n"))
                .collect();
            assert_eq!(definition, stripped, "{name}");
        }
    }

    #[test]
    fn dependencies_are_transitive_and_unique() {
        let deps: Vec<&str> = Odometry::dependencies().iter().map(|d| d.0).collect();
        assert_eq!(
            deps,
            vec![
                "std_msgs/msg/Header",
                "builtin_interfaces/msg/Time",
                "geometry_msgs/msg/PoseWithCovariance",
                "geometry_msgs/msg/Pose",
                "geometry_msgs/msg/Point",
                "geometry_msgs/msg/Quaternion",
                "geometry_msgs/msg/TwistWithCovariance",
                "geometry_msgs/msg/Twist",
                "geometry_msgs/msg/Vector3",
            ]
        );
        assert!(Int32::dependencies().is_empty());
    }
}
