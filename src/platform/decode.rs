//! ROS 2 messages into the server's own types (`contract::sensors`, `contract::Marker`) and
//! back. Decoding checks everything a publisher could get wrong and answers a [`DecodeError`]
//! whose [`DecodeError::reason`] is the drop counter it lands in; it never panics.
//!
//! Choices, each documented where it is made:
//! - PointCloud2 is read by its field table, not by an assumed layout: `x`, `y`, `z` required
//!   (FLOAT32 or FLOAT64), `intensity` optional (any numeric datatype, 0 when absent), either byte
//!   order, rows `row_step` apart. A point whose x, y, z or intensity is NaN or infinite is
//!   skipped whatever `is_dense` says: a driver that claims `is_dense` and still sends a NaN is
//!   common enough that refusing the whole cloud would lose good scans; [`points_counted`] says
//!   how many were skipped.
//! - Images: `bgr8` and `rgb8` only (what the challenge's Unity, Habitat and real camera publish);
//!   anything else is refused by its name, never guessed at.
//! - Odometry: yaw from the normalised quaternion; a quaternion of (near) zero norm is refused.

use crate::contract::{self, PointXyzi, ros};
use crate::geometry::{OrientedBox, Pose, Vec3, wrap_angle};
use crate::platform::cdr::CdrError;

/// Why a message was dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The data is shorter than the layout says.
    #[error("data truncated: {have} bytes, layout needs {need}")]
    Truncated { need: usize, have: usize },
    /// The layout contradicts itself (a field past `point_step`, `step` shorter than a row, a
    /// datatype a coordinate cannot have, sizes that overflow, ...).
    #[error("bad layout: {0}")]
    BadLayout(String),
    /// A field the message must have (`x`, `y`, `z` of a cloud).
    #[error("missing field `{0}`")]
    MissingField(String),
    /// An image encoding other than bgr8/rgb8.
    #[error("unsupported image encoding `{0}` (bgr8 and rgb8 are)")]
    UnknownEncoding(String),
    /// A NaN or infinity where a number must be finite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// A header stamp with negative seconds or `nanosec` >= 1e9.
    #[error("bad stamp: sec {sec}, nanosec {nanosec}")]
    BadStamp { sec: i32, nanosec: u32 },
    /// An orientation quaternion of zero norm.
    #[error("orientation quaternion has no direction (norm {0})")]
    BadQuaternion(String),
    /// The bytes were not the message at all (see [`CdrError`]).
    #[error(transparent)]
    Cdr(#[from] CdrError),
}

impl DecodeError {
    /// A stable drop-counter key: `truncated`, `bad_layout`, `missing_field`,
    /// `unknown_encoding`, `non_finite`, `bad_stamp`, `bad_quaternion`, or the CDR error's own
    /// (`truncated`, `unknown_encapsulation`, `cdr`).
    pub fn reason(&self) -> &'static str {
        match self {
            DecodeError::Truncated { .. } => "truncated",
            DecodeError::BadLayout(_) => "bad_layout",
            DecodeError::MissingField(_) => "missing_field",
            DecodeError::UnknownEncoding(_) => "unknown_encoding",
            DecodeError::NonFinite(_) => "non_finite",
            DecodeError::BadStamp { .. } => "bad_stamp",
            DecodeError::BadQuaternion(_) => "bad_quaternion",
            DecodeError::Cdr(e) => e.reason(),
        }
    }
}

fn layout(msg: impl Into<String>) -> DecodeError {
    DecodeError::BadLayout(msg.into())
}

/// The header stamp in nanoseconds.
pub fn stamp_ns(h: &ros::Header) -> Result<u64, DecodeError> {
    h.stamp.to_ns().ok_or(DecodeError::BadStamp {
        sec: h.stamp.sec,
        nanosec: h.stamp.nanosec,
    })
}

/// A ROS header at `stamp_ns`.
pub fn header(frame_id: &str, stamp_ns: u64) -> ros::Header {
    ros::Header {
        stamp: ros::Time::from_ns(stamp_ns),
        frame_id: frame_id.to_string(),
    }
}

// ---------------------------------------------------------------------------------------------
// PointCloud2

/// Byte size of a PointField datatype, `None` for an unknown one.
pub fn datatype_size(datatype: u8) -> Option<usize> {
    match datatype {
        ros::PointField::INT8 | ros::PointField::UINT8 => Some(1),
        ros::PointField::INT16 | ros::PointField::UINT16 => Some(2),
        ros::PointField::INT32 | ros::PointField::UINT32 | ros::PointField::FLOAT32 => Some(4),
        ros::PointField::FLOAT64 => Some(8),
        _ => None,
    }
}

/// Where one field of a point lives.
#[derive(Debug, Clone, Copy)]
struct FieldAt {
    offset: usize,
    datatype: u8,
}

impl FieldAt {
    /// The value at `point[offset..]`; the caller has checked `offset + size <= point.len()`.
    fn read(self, point: &[u8], big_endian: bool) -> f64 {
        fn arr<const N: usize>(s: &[u8], o: usize) -> [u8; N] {
            let mut a = [0u8; N];
            if let Some(src) = s.get(o..o + N) {
                a.copy_from_slice(src);
            }
            a
        }
        let o = self.offset;
        macro_rules! num {
            ($t:ty, $n:literal) => {{
                let a = arr::<$n>(point, o);
                (if big_endian {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self.datatype {
            ros::PointField::INT8 => num!(i8, 1),
            ros::PointField::UINT8 => num!(u8, 1),
            ros::PointField::INT16 => num!(i16, 2),
            ros::PointField::UINT16 => num!(u16, 2),
            ros::PointField::INT32 => num!(i32, 4),
            ros::PointField::UINT32 => num!(u32, 4),
            ros::PointField::FLOAT32 => num!(f32, 4),
            ros::PointField::FLOAT64 => num!(f64, 8),
            _ => f64::NAN,
        }
    }
}

/// Find `name` in the field table and check it fits in `point_step`.
fn field(
    cloud: &ros::PointCloud2,
    name: &str,
    coordinate: bool,
) -> Result<Option<FieldAt>, DecodeError> {
    let Some(f) = cloud.fields.iter().find(|f| f.name == name) else {
        return Ok(None);
    };
    if coordinate
        && f.datatype != ros::PointField::FLOAT32
        && f.datatype != ros::PointField::FLOAT64
    {
        return Err(layout(format!(
            "field `{name}` has datatype {} (a coordinate must be FLOAT32 or FLOAT64)",
            f.datatype
        )));
    }
    let size = datatype_size(f.datatype).ok_or_else(|| {
        layout(format!(
            "field `{name}` has unknown datatype {}",
            f.datatype
        ))
    })?;
    // `count` > 1 is an array field; only its first element is read. `count` 0 (seen from some
    // ROS 1 publishers) is read as 1.
    let end = (f.offset as usize)
        .checked_add(size)
        .ok_or_else(|| layout("field offset overflows"))?;
    if end > cloud.point_step as usize {
        return Err(layout(format!(
            "field `{name}` ends at byte {end}, past point_step {}",
            cloud.point_step
        )));
    }
    Ok(Some(FieldAt {
        offset: f.offset as usize,
        datatype: f.datatype,
    }))
}

/// A decoded cloud and how many of its points were skipped for a non-finite value.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DecodedCloud {
    pub points: Vec<PointXyzi>,
    pub skipped_non_finite: usize,
}

/// The points of a cloud (see the module notes for what is checked and skipped).
pub fn points(cloud: &ros::PointCloud2) -> Result<Vec<PointXyzi>, DecodeError> {
    points_counted(cloud).map(|c| c.points)
}

/// [`points`], also saying how many points were skipped for a non-finite coordinate or
/// intensity.
pub fn points_counted(cloud: &ros::PointCloud2) -> Result<DecodedCloud, DecodeError> {
    let height = cloud.height as usize;
    let width = cloud.width as usize;
    let count = height
        .checked_mul(width)
        .ok_or_else(|| layout("height * width overflows"))?;
    let x = field(cloud, "x", true)?.ok_or_else(|| DecodeError::MissingField("x".into()))?;
    let y = field(cloud, "y", true)?.ok_or_else(|| DecodeError::MissingField("y".into()))?;
    let z = field(cloud, "z", true)?.ok_or_else(|| DecodeError::MissingField("z".into()))?;
    let intensity = field(cloud, "intensity", false)?;
    if count == 0 {
        return Ok(DecodedCloud::default());
    }
    let step = cloud.point_step as usize;
    let row_bytes = width
        .checked_mul(step)
        .ok_or_else(|| layout("width * point_step overflows"))?;
    let row_step = cloud.row_step as usize;
    if row_step < row_bytes {
        return Err(layout(format!(
            "row_step {row_step} is shorter than width {width} * point_step {step}"
        )));
    }
    // The last row needs only its points, not a full row_step.
    let need = (height - 1)
        .checked_mul(row_step)
        .and_then(|n| n.checked_add(row_bytes))
        .ok_or_else(|| layout("height * row_step overflows"))?;
    if cloud.data.len() < need {
        return Err(DecodeError::Truncated {
            need,
            have: cloud.data.len(),
        });
    }
    let be = cloud.is_bigendian;
    let mut out = DecodedCloud {
        points: Vec::with_capacity(count),
        skipped_non_finite: 0,
    };
    for r in 0..height {
        let row = &cloud.data[r * row_step..r * row_step + row_bytes];
        for p in row.chunks_exact(step) {
            let (px, py, pz) = (x.read(p, be), y.read(p, be), z.read(p, be));
            let pi = intensity.map_or(0.0, |f| f.read(p, be));
            let point = PointXyzi {
                x: px as f32,
                y: py as f32,
                z: pz as f32,
                intensity: pi as f32,
            };
            if point.x.is_finite()
                && point.y.is_finite()
                && point.z.is_finite()
                && point.intensity.is_finite()
            {
                out.points.push(point);
            } else {
                out.skipped_non_finite += 1;
            }
        }
    }
    Ok(out)
}

/// A cloud in the PCL padded `PointXYZI` layout the challenge publishes: x, y, z, intensity
/// FLOAT32 at offsets 0, 4, 8, 16, point_step 32 (padding zero), height 1, little endian;
/// `is_dense` unless a point is non-finite.
pub fn encode_points(points: &[PointXyzi], frame_id: &str, stamp_ns: u64) -> ros::PointCloud2 {
    const STEP: usize = 32;
    let mut data = vec![0u8; points.len() * STEP];
    for (p, chunk) in points.iter().zip(data.chunks_exact_mut(STEP)) {
        chunk[0..4].copy_from_slice(&p.x.to_le_bytes());
        chunk[4..8].copy_from_slice(&p.y.to_le_bytes());
        chunk[8..12].copy_from_slice(&p.z.to_le_bytes());
        chunk[16..20].copy_from_slice(&p.intensity.to_le_bytes());
    }
    let field = |name: &str, offset: u32| ros::PointField {
        name: name.into(),
        offset,
        datatype: ros::PointField::FLOAT32,
        count: 1,
    };
    let is_dense = points
        .iter()
        .all(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite());
    ros::PointCloud2 {
        header: header(frame_id, stamp_ns),
        height: 1,
        width: points.len() as u32,
        fields: vec![
            field("x", 0),
            field("y", 4),
            field("z", 8),
            field("intensity", 16),
        ],
        is_bigendian: false,
        point_step: STEP as u32,
        row_step: (points.len() * STEP) as u32,
        data,
        is_dense,
    }
}

// ---------------------------------------------------------------------------------------------
// Image

/// An image as row-major RGB8 (`bgr8` and `rgb8`; rows `step` apart, `step >= width * 3`).
pub fn image(img: &ros::Image) -> Result<contract::Image, DecodeError> {
    let swap = match img.encoding.as_str() {
        "bgr8" => true,
        "rgb8" => false,
        other => return Err(DecodeError::UnknownEncoding(other.to_string())),
    };
    let width = img.width as usize;
    let height = img.height as usize;
    if width == 0 || height == 0 {
        return Err(layout(format!("image is {width}x{height}")));
    }
    let row = width
        .checked_mul(3)
        .ok_or_else(|| layout("width * 3 overflows"))?;
    let step = img.step as usize;
    if step < row {
        return Err(layout(format!(
            "step {step} is shorter than width {width} * 3"
        )));
    }
    let need = (height - 1)
        .checked_mul(step)
        .and_then(|n| n.checked_add(row))
        .ok_or_else(|| layout("height * step overflows"))?;
    if img.data.len() < need {
        return Err(DecodeError::Truncated {
            need,
            have: img.data.len(),
        });
    }
    let mut rgb = Vec::with_capacity(row * height);
    for r in 0..height {
        let src = &img.data[r * step..r * step + row];
        if swap {
            for px in src.chunks_exact(3) {
                rgb.extend_from_slice(&[px[2], px[1], px[0]]);
            }
        } else {
            rgb.extend_from_slice(src);
        }
    }
    Ok(contract::Image {
        width: img.width,
        height: img.height,
        rgb,
    })
}

/// An RGB8 image as the challenge publishes it: `bgr8`, `step = width * 3`.
pub fn encode_image(img: &contract::Image, frame_id: &str, stamp_ns: u64) -> ros::Image {
    let mut data = Vec::with_capacity(img.rgb.len());
    for px in img.rgb.chunks_exact(3) {
        data.extend_from_slice(&[px[2], px[1], px[0]]);
    }
    ros::Image {
        header: header(frame_id, stamp_ns),
        height: img.height,
        width: img.width,
        encoding: "bgr8".into(),
        is_bigendian: 0,
        step: img.width.saturating_mul(3),
        data,
    }
}

// ---------------------------------------------------------------------------------------------
// Odometry, Pose2D, Marker

fn finite(v: f64, what: &'static str) -> Result<f64, DecodeError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DecodeError::NonFinite(what))
    }
}

/// Below this norm a quaternion has no usable direction (normalising it would amplify noise).
const MIN_QUATERNION_NORM: f64 = 1e-6;

/// The yaw (rad, in (-pi, pi]) of an orientation quaternion, normalised first.
pub fn yaw_of(q: &ros::Quaternion) -> Result<f64, DecodeError> {
    let (x, y, z, w) = (
        finite(q.x, "orientation.x")?,
        finite(q.y, "orientation.y")?,
        finite(q.z, "orientation.z")?,
        finite(q.w, "orientation.w")?,
    );
    let n = (x * x + y * y + z * z + w * w).sqrt();
    if n.is_nan() || n < MIN_QUATERNION_NORM {
        return Err(DecodeError::BadQuaternion(format!("{n:e}")));
    }
    let (x, y, z, w) = (x / n, y / n, z / n, w / n);
    Ok(wrap_angle(
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)),
    ))
}

/// The yaw-only quaternion of `yaw_rad`.
pub fn yaw_quaternion(yaw_rad: f64) -> ros::Quaternion {
    let h = yaw_rad / 2.0;
    ros::Quaternion {
        x: 0.0,
        y: 0.0,
        z: h.sin(),
        w: h.cos(),
    }
}

/// The sensor pose and the commanded speed and yaw rate (`twist.linear.x`, `twist.angular.z`).
/// Roll and pitch are dropped (zero on the challenge platform).
pub fn odometry(o: &ros::Odometry) -> Result<contract::Odometry, DecodeError> {
    let p = &o.pose.pose.position;
    let pose = Pose::new(
        finite(p.x, "position.x")?,
        finite(p.y, "position.y")?,
        finite(p.z, "position.z")?,
        yaw_of(&o.pose.pose.orientation)?,
    );
    Ok(contract::Odometry {
        pose,
        speed_mps: finite(o.twist.twist.linear.x, "twist.linear.x")?,
        yaw_rate_rps: finite(o.twist.twist.angular.z, "twist.angular.z")?,
    })
}

/// The challenge's odometry: pose, yaw quaternion, speed in `linear.x`, yaw rate in `angular.z`.
pub fn encode_odometry(
    o: &contract::Odometry,
    frame_id: &str,
    child_frame_id: &str,
    stamp_ns: u64,
) -> ros::Odometry {
    ros::Odometry {
        header: header(frame_id, stamp_ns),
        child_frame_id: child_frame_id.to_string(),
        pose: ros::PoseWithCovariance {
            pose: ros::Pose {
                position: ros::Point {
                    x: o.pose.x,
                    y: o.pose.y,
                    z: o.pose.z,
                },
                orientation: yaw_quaternion(o.pose.yaw_rad),
            },
            covariance: ros::Covariance::default(),
        },
        twist: ros::TwistWithCovariance {
            twist: ros::Twist {
                linear: ros::Vector3 {
                    x: o.speed_mps,
                    y: 0.0,
                    z: 0.0,
                },
                angular: ros::Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: o.yaw_rate_rps,
                },
            },
            covariance: ros::Covariance::default(),
        },
    }
}

/// A waypoint; every component must be finite.
pub fn pose2d(p: &ros::Pose2D) -> Result<contract::Pose2D, DecodeError> {
    Ok(contract::Pose2D {
        x: finite(p.x, "pose2d.x")?,
        y: finite(p.y, "pose2d.y")?,
        theta: finite(p.theta, "pose2d.theta")?,
    })
}

pub fn encode_pose2d(p: &contract::Pose2D) -> ros::Pose2D {
    ros::Pose2D {
        x: p.x,
        y: p.y,
        theta: p.theta,
    }
}

/// A marker as the challenge reads it: a CUBE (ADD or MODIFY, which share the value 0) with a
/// box centre, a yaw orientation and a non-negative finite scale. Anything else is `bad_layout`.
pub fn marker(m: &ros::Marker) -> Result<contract::Marker, DecodeError> {
    if m.r#type != ros::Marker::CUBE {
        return Err(layout(format!("marker type {} is not CUBE", m.r#type)));
    }
    if m.action != ros::Marker::ADD {
        return Err(layout(format!("marker action {} is not ADD", m.action)));
    }
    let p = &m.pose.position;
    let centre = Vec3::new(
        finite(p.x, "marker.position.x")?,
        finite(p.y, "marker.position.y")?,
        finite(p.z, "marker.position.z")?,
    );
    let size = Vec3::new(
        finite(m.scale.x, "marker.scale.x")?,
        finite(m.scale.y, "marker.scale.y")?,
        finite(m.scale.z, "marker.scale.z")?,
    );
    if size.x < 0.0 || size.y < 0.0 || size.z < 0.0 {
        return Err(layout("marker scale is negative"));
    }
    Ok(contract::Marker {
        ns: m.ns.clone(),
        id: m.id,
        bbox: OrientedBox::new(centre, size, yaw_of(&m.pose.orientation)?),
    })
}

/// The challenge's answer marker: CUBE, ADD, `ns` = label, `id`, box centre, yaw quaternion,
/// scale = (length, width, height), red at alpha 0.5.
pub fn encode_marker(m: &contract::Marker, frame_id: &str, stamp_ns: u64) -> ros::Marker {
    let b = &m.bbox;
    ros::Marker {
        header: header(frame_id, stamp_ns),
        ns: m.ns.clone(),
        id: m.id,
        r#type: ros::Marker::CUBE,
        action: ros::Marker::ADD,
        pose: ros::Pose {
            position: ros::Point {
                x: b.centre.x,
                y: b.centre.y,
                z: b.centre.z,
            },
            orientation: yaw_quaternion(b.yaw_rad),
        },
        scale: ros::Vector3 {
            x: b.size.x,
            y: b.size.y,
            z: b.size.z,
        },
        color: ros::ColorRgba {
            r: 1.0,
            g: 0.0,
            b: 0.0,
            a: 0.5,
        },
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pf(name: &str, offset: u32, datatype: u8) -> ros::PointField {
        ros::PointField {
            name: name.into(),
            offset,
            datatype,
            count: 1,
        }
    }

    fn cloud(
        fields: Vec<ros::PointField>,
        point_step: u32,
        data: Vec<u8>,
        n: u32,
    ) -> ros::PointCloud2 {
        ros::PointCloud2 {
            header: header("map", 1),
            height: 1,
            width: n,
            fields,
            is_bigendian: false,
            point_step,
            row_step: point_step * n,
            data,
            is_dense: true,
        }
    }

    fn sample() -> Vec<PointXyzi> {
        vec![
            PointXyzi {
                x: 1.0,
                y: 2.0,
                z: 3.0,
                intensity: 4.0,
            },
            PointXyzi {
                x: -1.5,
                y: 0.25,
                z: 7.0,
                intensity: 0.5,
            },
        ]
    }

    #[test]
    fn pcl_padded_cloud_round_trips() {
        let c = encode_points(&sample(), "map", 5);
        assert_eq!(c.point_step, 32);
        assert_eq!(c.row_step, 64);
        assert_eq!(c.data.len(), 64);
        let offsets: Vec<(String, u32)> = c
            .fields
            .iter()
            .map(|f| (f.name.clone(), f.offset))
            .collect();
        assert_eq!(
            offsets,
            vec![
                ("x".into(), 0),
                ("y".into(), 4),
                ("z".into(), 8),
                ("intensity".into(), 16)
            ]
        );
        assert_eq!(points(&c).unwrap(), sample());
        // And through CDR.
        let back: ros::PointCloud2 =
            crate::platform::cdr::decode(&crate::platform::cdr::encode(&c)).unwrap();
        assert_eq!(points(&back).unwrap(), sample());
    }

    #[test]
    fn packed_xyz_without_intensity_reads_zero_intensity() {
        let mut data = Vec::new();
        for v in [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0] {
            data.extend_from_slice(&v.to_le_bytes());
        }
        let c = cloud(
            vec![pf("x", 0, 7), pf("y", 4, 7), pf("z", 8, 7)],
            12,
            data,
            2,
        );
        let p = points(&c).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(
            p[1],
            PointXyzi {
                x: 4.0,
                y: 5.0,
                z: 6.0,
                intensity: 0.0
            }
        );
    }

    #[test]
    fn float64_cloud_with_uint16_intensity() {
        let mut data = Vec::new();
        for v in [1.25f64, -2.5, 3.75] {
            data.extend_from_slice(&v.to_le_bytes());
        }
        data.extend_from_slice(&300u16.to_le_bytes());
        data.extend_from_slice(&[0; 6]);
        let c = cloud(
            vec![
                pf("x", 0, 8),
                pf("y", 8, 8),
                pf("z", 16, 8),
                pf("intensity", 24, 4),
            ],
            32,
            data,
            1,
        );
        assert_eq!(
            points(&c).unwrap(),
            vec![PointXyzi {
                x: 1.25,
                y: -2.5,
                z: 3.75,
                intensity: 300.0
            }]
        );
    }

    #[test]
    fn big_endian_cloud() {
        let mut data = Vec::new();
        for v in [1.0f32, 2.0, 3.0, 9.0] {
            data.extend_from_slice(&v.to_be_bytes());
        }
        let mut c = cloud(
            vec![
                pf("x", 0, 7),
                pf("y", 4, 7),
                pf("z", 8, 7),
                pf("intensity", 12, 7),
            ],
            16,
            data,
            1,
        );
        c.is_bigendian = true;
        assert_eq!(
            points(&c).unwrap(),
            vec![PointXyzi {
                x: 1.0,
                y: 2.0,
                z: 3.0,
                intensity: 9.0
            }]
        );
        c.is_bigendian = false;
        assert_ne!(points(&c).unwrap()[0].x, 1.0);
    }

    #[test]
    fn organised_cloud_with_row_padding() {
        // 2 rows of 1 point (12 bytes) padded to row_step 16.
        let mut data = Vec::new();
        for row in [[1.0f32, 2.0, 3.0], [4.0, 5.0, 6.0]] {
            for v in row {
                data.extend_from_slice(&v.to_le_bytes());
            }
            data.extend_from_slice(&[0xff; 4]);
        }
        let mut c = cloud(
            vec![pf("x", 0, 7), pf("y", 4, 7), pf("z", 8, 7)],
            12,
            data,
            1,
        );
        c.height = 2;
        c.row_step = 16;
        let p = points(&c).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!((p[1].x, p[1].z), (4.0, 6.0));
    }

    #[test]
    fn truncated_data_and_bad_layouts_are_refused() {
        let mut c = encode_points(&sample(), "map", 5);
        c.data.truncate(40);
        let e = points(&c).unwrap_err();
        assert_eq!(e, DecodeError::Truncated { need: 64, have: 40 });
        assert_eq!(e.reason(), "truncated");

        // point_step smaller than its fields: intensity at 16..20 with a step of 16.
        let mut c = encode_points(&sample(), "map", 5);
        c.point_step = 16;
        c.row_step = 32;
        assert_eq!(points(&c).unwrap_err().reason(), "bad_layout");

        // row_step shorter than a row.
        let mut c = encode_points(&sample(), "map", 5);
        c.row_step = 10;
        assert_eq!(points(&c).unwrap_err().reason(), "bad_layout");

        // A coordinate that is not a float.
        let mut c = encode_points(&sample(), "map", 5);
        c.fields[1].datatype = ros::PointField::UINT32;
        assert_eq!(points(&c).unwrap_err().reason(), "bad_layout");

        // An unknown datatype for intensity.
        let mut c = encode_points(&sample(), "map", 5);
        c.fields[3].datatype = 42;
        assert_eq!(points(&c).unwrap_err().reason(), "bad_layout");

        // No z.
        let mut c = encode_points(&sample(), "map", 5);
        c.fields.remove(2);
        assert_eq!(
            points(&c).unwrap_err(),
            DecodeError::MissingField("z".into())
        );

        // Overflowing sizes.
        let mut c = encode_points(&sample(), "map", 5);
        c.height = u32::MAX;
        c.width = u32::MAX;
        assert!(points(&c).is_err());
    }

    #[test]
    fn non_finite_points_are_skipped_and_counted() {
        let mut pts = sample();
        pts.push(PointXyzi {
            x: f32::NAN,
            y: 0.0,
            z: 0.0,
            intensity: 0.0,
        });
        pts.push(PointXyzi {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            intensity: f32::INFINITY,
        });
        let c = encode_points(&pts, "map", 5);
        assert!(!c.is_dense);
        let d = points_counted(&c).unwrap();
        assert_eq!(d.points, sample());
        assert_eq!(d.skipped_non_finite, 2);
    }

    #[test]
    fn empty_cloud_is_empty() {
        let c = encode_points(&[], "map", 5);
        assert_eq!(points(&c).unwrap(), vec![]);
    }

    fn rgb_image() -> contract::Image {
        contract::Image {
            width: 2,
            height: 2,
            rgb: (0..12).collect(),
        }
    }

    #[test]
    fn image_round_trips_through_bgr8() {
        let ros_img = encode_image(&rgb_image(), "camera", 9);
        assert_eq!(ros_img.encoding, "bgr8");
        assert_eq!(ros_img.step, 6);
        assert_eq!(&ros_img.data[0..3], &[2, 1, 0]);
        assert_eq!(image(&ros_img).unwrap(), rgb_image());
        let mut rgb8 = ros_img.clone();
        rgb8.encoding = "rgb8".into();
        assert_eq!(image(&rgb8).unwrap().rgb[0..3], [2, 1, 0]);
    }

    #[test]
    fn image_rows_are_step_apart() {
        let img = ros::Image {
            header: header("camera", 1),
            height: 2,
            width: 1,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 4,
            data: vec![1, 2, 3, 99, 4, 5, 6],
        };
        assert_eq!(image(&img).unwrap().rgb, vec![1, 2, 3, 4, 5, 6]);
    }

    #[test]
    fn bad_images_are_refused_by_reason() {
        let mut m = encode_image(&rgb_image(), "camera", 9);
        m.encoding = "mono8".into();
        assert_eq!(
            image(&m).unwrap_err(),
            DecodeError::UnknownEncoding("mono8".into())
        );
        assert_eq!(image(&m).unwrap_err().reason(), "unknown_encoding");
        let mut m = encode_image(&rgb_image(), "camera", 9);
        m.step = 5;
        assert_eq!(image(&m).unwrap_err().reason(), "bad_layout");
        let mut m = encode_image(&rgb_image(), "camera", 9);
        m.data.pop();
        assert_eq!(
            image(&m).unwrap_err(),
            DecodeError::Truncated { need: 12, have: 11 }
        );
        let mut m = encode_image(&rgb_image(), "camera", 9);
        m.width = 0;
        assert_eq!(image(&m).unwrap_err().reason(), "bad_layout");
    }

    #[test]
    fn odometry_round_trips_and_normalises() {
        let o = contract::Odometry {
            pose: Pose::new(1.0, -2.0, 0.75, 2.5),
            speed_mps: 0.8,
            yaw_rate_rps: -0.3,
        };
        let r = encode_odometry(&o, "map", "sensor", 1_500_000_000);
        assert_eq!(
            r.header.stamp,
            ros::Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
        assert_eq!(r.child_frame_id, "sensor");
        let back = odometry(&r).unwrap();
        assert!((back.pose.yaw_rad - 2.5).abs() < 1e-12);
        assert_eq!(
            (back.pose.x, back.speed_mps, back.yaw_rate_rps),
            (1.0, 0.8, -0.3)
        );
        // A scaled quaternion gives the same yaw; past pi wraps.
        let mut scaled = r.clone();
        let q = &mut scaled.pose.pose.orientation;
        q.z *= 3.0;
        q.w *= 3.0;
        assert!((odometry(&scaled).unwrap().pose.yaw_rad - 2.5).abs() < 1e-12);
        let wrapped = encode_odometry(
            &contract::Odometry {
                pose: Pose::new(0.0, 0.0, 0.0, 4.0),
                ..o
            },
            "map",
            "sensor",
            0,
        );
        let yaw = odometry(&wrapped).unwrap().pose.yaw_rad;
        assert!((yaw - (4.0 - std::f64::consts::TAU)).abs() < 1e-12);
    }

    #[test]
    fn nan_pose_and_zero_quaternion_are_refused() {
        let o = contract::Odometry::default();
        let mut r = encode_odometry(&o, "map", "sensor", 0);
        r.pose.pose.position.y = f64::NAN;
        assert_eq!(
            odometry(&r).unwrap_err(),
            DecodeError::NonFinite("position.y")
        );
        let mut r = encode_odometry(&o, "map", "sensor", 0);
        r.twist.twist.linear.x = f64::INFINITY;
        assert_eq!(odometry(&r).unwrap_err().reason(), "non_finite");
        let mut r = encode_odometry(&o, "map", "sensor", 0);
        r.pose.pose.orientation = ros::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert_eq!(odometry(&r).unwrap_err().reason(), "bad_quaternion");
        assert_eq!(
            pose2d(&ros::Pose2D {
                x: 1.0,
                y: f64::NAN,
                theta: 0.0
            })
            .unwrap_err(),
            DecodeError::NonFinite("pose2d.y")
        );
    }

    #[test]
    fn stamps() {
        assert_eq!(
            stamp_ns(&header("m", 3_000_000_007)).unwrap(),
            3_000_000_007
        );
        let bad = ros::Header {
            stamp: ros::Time {
                sec: -1,
                nanosec: 0,
            },
            frame_id: String::new(),
        };
        assert_eq!(stamp_ns(&bad).unwrap_err().reason(), "bad_stamp");
        let bad = ros::Header {
            stamp: ros::Time {
                sec: 1,
                nanosec: 1_000_000_000,
            },
            frame_id: String::new(),
        };
        assert_eq!(stamp_ns(&bad).unwrap_err().reason(), "bad_stamp");
    }

    #[test]
    fn marker_as_the_challenge_reads_it() {
        let m = contract::Marker {
            ns: "chair".into(),
            id: 17,
            bbox: OrientedBox::new(Vec3::new(1.0, 2.0, 0.5), Vec3::new(0.6, 0.5, 1.0), 0.7),
        };
        let r = encode_marker(&m, "map", 42);
        assert_eq!((r.r#type, r.action), (ros::Marker::CUBE, ros::Marker::ADD));
        assert_eq!(r.header.frame_id, "map");
        assert_eq!((r.ns.as_str(), r.id), ("chair", 17));
        assert_eq!((r.scale.x, r.scale.y, r.scale.z), (0.6, 0.5, 1.0));
        assert_eq!(
            r.color,
            ros::ColorRgba {
                r: 1.0,
                g: 0.0,
                b: 0.0,
                a: 0.5
            }
        );
        assert_eq!(r.pose.orientation.w, (0.35f64).cos());
        let back = marker(&r).unwrap();
        assert_eq!((back.ns.as_str(), back.id), ("chair", 17));
        assert!((back.bbox.yaw_rad - 0.7).abs() < 1e-12);
        assert_eq!(back.bbox.centre, m.bbox.centre);
        let mut sphere = r.clone();
        sphere.r#type = 2;
        assert_eq!(marker(&sphere).unwrap_err().reason(), "bad_layout");
        // Through CDR.
        let bytes = crate::platform::cdr::encode(&r);
        let again: ros::Marker = crate::platform::cdr::decode(&bytes).unwrap();
        assert_eq!(again, r);
    }
}

/// Arbitrary bytes and arbitrary message structs never panic the decoders; what they accept is
/// consistent with the layout.
#[cfg(test)]
mod fuzz {
    use super::*;
    use crate::platform::cdr;
    use proptest::prelude::*;

    fn field() -> impl Strategy<Value = ros::PointField> {
        (
            prop::sample::select(vec!["x", "y", "z", "intensity", "rgb", ""]),
            0u32..48,
            0u8..10,
            0u32..3,
        )
            .prop_map(|(name, offset, datatype, count)| ros::PointField {
                name: name.into(),
                offset,
                datatype,
                count,
            })
    }

    fn cloud() -> impl Strategy<Value = ros::PointCloud2> {
        (
            0u32..6,
            0u32..40,
            prop::collection::vec(field(), 0..6),
            any::<bool>(),
            0u32..48,
            0u32..400,
            prop::collection::vec(any::<u8>(), 0..600),
            any::<bool>(),
        )
            .prop_map(
                |(height, width, fields, is_bigendian, point_step, row_step, data, is_dense)| {
                    ros::PointCloud2 {
                        header: header("map", 0),
                        height,
                        width,
                        fields,
                        is_bigendian,
                        point_step,
                        row_step,
                        data,
                        is_dense,
                    }
                },
            )
    }

    fn any_image() -> impl Strategy<Value = ros::Image> {
        (
            0u32..12,
            0u32..12,
            prop::sample::select(vec!["bgr8", "rgb8", "mono8", "BGR8", ""]),
            0u32..50,
            prop::collection::vec(any::<u8>(), 0..500),
        )
            .prop_map(|(height, width, enc, step, data)| ros::Image {
                header: header("camera", 0),
                height,
                width,
                encoding: enc.into(),
                is_bigendian: 0,
                step,
                data,
            })
    }

    fn finite_point() -> impl Strategy<Value = PointXyzi> {
        (-1e6f32..1e6, -1e6f32..1e6, -1e3f32..1e3, -1e3f32..1e3)
            .prop_map(|(x, y, z, intensity)| PointXyzi { x, y, z, intensity })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn cdr_decode_of_arbitrary_bytes_never_panics(
            le in any::<bool>(),
            body in prop::collection::vec(any::<u8>(), 0..400),
        ) {
            let mut b = vec![0, u8::from(le), 0, 0];
            b.extend_from_slice(&body);
            let _ = cdr::decode::<ros::PointCloud2>(&b);
            let _ = cdr::decode::<ros::Image>(&b);
            let _ = cdr::decode::<ros::Odometry>(&b);
            let _ = cdr::decode::<ros::Marker>(&b);
            let _ = cdr::decode::<ros::StringMsg>(&b);
            let _ = cdr::decode::<ros::Pose2D>(&b);
            let _ = cdr::decode::<ros::Marker>(&body);
        }

        #[test]
        fn cdr_decode_of_damaged_messages_never_panics(
            pts in prop::collection::vec(finite_point(), 0..8),
            cut in any::<prop::sample::Index>(),
            flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        ) {
            let mut b = cdr::encode(&encode_points(&pts, "map", 7));
            for (i, v) in flips {
                let i = i.index(b.len());
                b[i] = v;
            }
            let n = cut.index(b.len() + 1);
            if let Ok(c) = cdr::decode::<ros::PointCloud2>(&b[..n]) {
                let _ = points(&c);
            }
            let m = cdr::encode(&encode_marker(
                &contract::Marker {
                    ns: "a".into(),
                    id: 1,
                    bbox: OrientedBox::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 1.0), 0.0),
                },
                "map",
                0,
            ));
            let k = cut.index(m.len() + 1);
            if let Ok(mk) = cdr::decode::<ros::Marker>(&m[..k]) {
                let _ = marker(&mk);
            }
        }

        #[test]
        fn points_of_arbitrary_clouds_never_panic(c in cloud()) {
            if let Ok(d) = points_counted(&c) {
                prop_assert_eq!(
                    d.points.len() + d.skipped_non_finite,
                    c.height as usize * c.width as usize
                );
                prop_assert!(d.points.iter().all(|p| p.x.is_finite() && p.intensity.is_finite()));
            }
        }

        #[test]
        fn images_of_arbitrary_structs_never_panic(i in any_image()) {
            if let Ok(out) = image(&i) {
                prop_assert!(i.encoding == "bgr8" || i.encoding == "rgb8");
                prop_assert_eq!(out.rgb.len(), i.width as usize * i.height as usize * 3);
            }
        }

        #[test]
        fn finite_clouds_round_trip_through_cdr(pts in prop::collection::vec(finite_point(), 0..50)) {
            let b = cdr::encode(&encode_points(&pts, "map", 123));
            let back: ros::PointCloud2 = cdr::decode(&b).unwrap();
            prop_assert_eq!(points(&back).unwrap(), pts);
        }

        #[test]
        fn odometry_yaw_round_trips(yaw in -10.0f64..10.0, x in -1e3f64..1e3) {
            let o = contract::Odometry { pose: Pose::new(x, -x, 0.75, yaw), speed_mps: 0.1, yaw_rate_rps: 0.2 };
            let b = cdr::encode(&encode_odometry(&o, "map", "sensor", 99));
            let back = odometry(&cdr::decode(&b).unwrap()).unwrap();
            prop_assert!(wrap_angle(back.pose.yaw_rad - yaw).abs() < 1e-9);
            prop_assert!(back.pose.yaw_rad > -std::f64::consts::PI - 1e-12);
            prop_assert!(back.pose.yaw_rad <= std::f64::consts::PI + 1e-12);
            prop_assert_eq!(back.pose.x, x);
        }
    }
}
