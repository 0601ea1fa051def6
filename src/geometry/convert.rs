//! The one place where the crate's geometry types meet nalgebra's and parry's.
//!
//! The domain API stays [`Vec2`], [`Vec3`], [`Pose`] and [`OrientedBox`] (f64, yaw-only, with the
//! units in the names); the libraries come in at the boundary:
//! - nalgebra 0.35 for frames: a [`Pose`] is an [`Isometry3`] about +z, and a full 3D orientation
//!   from outside (a ROS odometry quaternion) comes back as a [`Pose`] through its yaw;
//! - parry 0.31 (the `-f64` builds, so lidar ranges and IoUs keep f64 precision) for shape queries:
//!   a box's footprint as a parry2d convex polygon, a box as a parry3d cuboid at its pose.
//!
//! parry 0.31 is built on glam (through `glamx`), not nalgebra, so the two meet only here, through
//! the crate's own types.

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector2, Vector3};

use super::obb::OrientedBox;
use super::vec::{Pose, Vec2, Vec3};

impl From<Vec2> for Vector2<f64> {
    fn from(v: Vec2) -> Self {
        Vector2::new(v.x, v.y)
    }
}
impl From<Vector2<f64>> for Vec2 {
    fn from(v: Vector2<f64>) -> Self {
        Vec2::new(v.x, v.y)
    }
}
impl From<Vec2> for Point2<f64> {
    fn from(v: Vec2) -> Self {
        Point2::new(v.x, v.y)
    }
}
impl From<Point2<f64>> for Vec2 {
    fn from(p: Point2<f64>) -> Self {
        Vec2::new(p.x, p.y)
    }
}
impl From<Vec3> for Vector3<f64> {
    fn from(v: Vec3) -> Self {
        Vector3::new(v.x, v.y, v.z)
    }
}
impl From<Vector3<f64>> for Vec3 {
    fn from(v: Vector3<f64>) -> Self {
        Vec3::new(v.x, v.y, v.z)
    }
}
impl From<Vec3> for Point3<f64> {
    fn from(v: Vec3) -> Self {
        Point3::new(v.x, v.y, v.z)
    }
}
impl From<Point3<f64>> for Vec3 {
    fn from(p: Point3<f64>) -> Self {
        Vec3::new(p.x, p.y, p.z)
    }
}

impl Pose {
    /// The pose's orientation: a rotation of `yaw_rad` about +z.
    pub fn orientation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_rad)
    }
    /// The pose as the rigid transform from its own frame to the parent (map) frame.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.x, self.y, self.z),
            self.orientation(),
        )
    }
    /// A pose from a full 3D transform (a ROS `geometry_msgs/Pose`, an odometry message): its
    /// position and the yaw of its rotation. Roll and pitch are dropped: they are 0 on the
    /// challenge platform (`vehicleSimulator` with `adjustIncl false`).
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let t = iso.translation.vector;
        let (_roll, _pitch, yaw) = iso.rotation.euler_angles();
        Pose::new(t.x, t.y, t.z, yaw)
    }
}

/// A crate vector as parry2d's (glam) vector.
fn parry_vec2(v: Vec2) -> parry2d_f64::math::Vector {
    parry2d_f64::math::Vector::new(v.x, v.y)
}

/// A crate vector as parry3d's (glam) vector.
fn parry_vec3(v: Vec3) -> parry3d_f64::math::Vector {
    parry3d_f64::math::Vector::new(v.x, v.y, v.z)
}

impl OrientedBox {
    /// The footprint as a parry2d convex polygon (the corners, counter-clockwise).
    pub fn footprint_polygon(&self) -> [parry2d_f64::math::Vector; 4] {
        self.corners_xy().map(parry_vec2)
    }
    /// The footprint as a parry2d cuboid (a rectangle) and the pose that places it in the map frame.
    pub fn footprint_cuboid(&self) -> (parry2d_f64::math::Pose, parry2d_f64::shape::Cuboid) {
        (
            parry2d_f64::math::Pose::new(parry_vec2(self.centre.xy()), self.yaw_rad),
            parry2d_f64::shape::Cuboid::new(parry_vec2(Vec2::new(
                self.size.x / 2.0,
                self.size.y / 2.0,
            ))),
        )
    }
    /// The box as a parry3d cuboid and the pose that places it in the map frame.
    pub fn cuboid(&self) -> (parry3d_f64::math::Pose, parry3d_f64::shape::Cuboid) {
        let pose = parry3d_f64::math::Pose::from_parts(
            parry_vec3(self.centre),
            parry3d_f64::math::Rotation::from_rotation_z(self.yaw_rad),
        );
        (
            pose,
            parry3d_f64::shape::Cuboid::new(parry_vec3(self.size * 0.5)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_and_its_isometry_move_points_alike_and_round_trip() {
        let pose = Pose::new(1.5, -2.0, 0.75, 2.8);
        let iso = pose.isometry();
        let local = Vec3::new(0.3, -1.2, 0.4);
        let by_nalgebra: Vec3 = (iso * Point3::from(local)).into();
        assert!((by_nalgebra - pose.to_map(local)).norm() < 1e-12);
        let back = Pose::from_isometry(&iso);
        assert!((back.position() - pose.position()).norm() < 1e-12);
        assert!((back.yaw_rad - pose.yaw_rad).abs() < 1e-12, "{back:?}");
    }

    #[test]
    fn a_tilted_orientation_keeps_only_its_yaw() {
        let tilt = UnitQuaternion::from_euler_angles(0.05, -0.03, -1.1);
        let iso = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.75), tilt);
        assert!((Pose::from_isometry(&iso).yaw_rad + 1.1).abs() < 1e-12);
    }

    #[test]
    fn the_cuboid_holds_what_the_box_holds() {
        use parry3d_f64::query::PointQuery;
        let b = OrientedBox::new(Vec3::new(2.0, 1.0, 0.4), Vec3::new(1.2, 0.6, 0.8), 0.7);
        let (pose, cuboid) = b.cuboid();
        for p in [
            Vec3::new(2.0, 1.0, 0.4),
            Vec3::new(2.5, 1.4, 0.1),
            Vec3::new(2.0, 1.35, 0.7),
            Vec3::new(1.6, 0.9, 0.9),
        ] {
            assert_eq!(
                cuboid.contains_point(&pose, parry_vec3(p)),
                b.contains(p),
                "{p:?}"
            );
        }
        let poly = b.footprint_polygon().map(|v| Vec2::new(v.x, v.y));
        assert_eq!(poly, b.corners_xy());
    }
}
