//! From ROS messages to the server's [`SensorFrame`]s, with no IO: decode each message
//! (`platform::decode`), pair every image and cloud with the sensor pose at its header stamp
//! (a stamp-indexed [`PoseHistory`] of the odometry), and keep each topic's health (messages,
//! rate, newest age, drops by reason) for `nav://status` and the staleness gate.
//!
//! Two clocks: frame stamps are the messages' header stamps (platform time); health and
//! staleness use `receipt_ns`, a monotonic receipt clock the caller chooses (the live backend's
//! wall clock since start, a replay's clock), so a publisher whose stamps jump cannot hide that
//! it stopped.
//!
//! Pairing: the challenge stamps each image with the odometry stamp of the pose it was rendered
//! from, but image and odometry travel on different topics and may arrive in either order. An
//! image (or cloud) stamped after the newest odometry waits until odometry catches up, bounded
//! by `queue_depth` per topic and by `pose_wait_s` of receipt time; then it gets
//! [`PoseHistory::pose_at`] its stamp, or is dropped as `no_pose`.

use std::collections::{BTreeMap, VecDeque};

use crate::contract::{
    self, PlatformError, RegisteredScan, Sensor, SensorFrame, SensorPayload, TerrainMap,
    TopicStatus, TraversableArea, ros,
};
use crate::geometry::{Pose, wrap_angle};
use crate::platform::RosParams;
use crate::platform::decode::{self, DecodeError};

fn s_to_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9).min(u64::MAX as f64) as u64
    } else {
        0
    }
}

/// Odometry poses by stamp, oldest first, covering at most `keep_ns` before the newest.
#[derive(Debug, Clone)]
pub struct PoseHistory {
    keep_ns: u64,
    tolerance_ns: u64,
    poses: VecDeque<(u64, Pose)>,
}

impl PoseHistory {
    /// Keep `keep_s` of poses; [`PoseHistory::pose_at`] answers within `tolerance_s` of a
    /// stored stamp.
    pub fn new(keep_s: f64, tolerance_s: f64) -> Self {
        PoseHistory {
            keep_ns: s_to_ns(keep_s),
            tolerance_ns: s_to_ns(tolerance_s),
            poses: VecDeque::new(),
        }
    }

    pub fn from_params(p: &RosParams) -> Self {
        Self::new(p.pose_history_s, p.pose_match_tolerance_s)
    }

    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The newest stamp and pose.
    pub fn newest(&self) -> Option<(u64, Pose)> {
        self.poses.back().copied()
    }

    /// The oldest stamp still kept.
    pub fn oldest_stamp(&self) -> Option<u64> {
        self.poses.front().map(|p| p.0)
    }

    /// Add a pose (in any order; a repeated stamp replaces the pose) and forget poses more than
    /// `keep_ns` older than the newest.
    pub fn insert(&mut self, stamp_ns: u64, pose: Pose) {
        let i = self.poses.partition_point(|(s, _)| *s < stamp_ns);
        match self.poses.get_mut(i) {
            Some(slot) if slot.0 == stamp_ns => slot.1 = pose,
            _ => self.poses.insert(i, (stamp_ns, pose)),
        }
        if let Some((newest, _)) = self.poses.back().copied() {
            let horizon = newest.saturating_sub(self.keep_ns);
            while self.poses.front().is_some_and(|(s, _)| *s < horizon) {
                self.poses.pop_front();
            }
        }
    }

    /// The pose at `stamp_ns`: the stored one at that stamp; else, when the nearest stored
    /// stamp is within the tolerance, interpolated between the two that bracket it (position
    /// linearly, yaw along the shorter arc) or, at either end of the history, the nearest.
    /// `None` when nothing is that close.
    pub fn pose_at(&self, stamp_ns: u64) -> Option<Pose> {
        let i = self.poses.partition_point(|(s, _)| *s < stamp_ns);
        let after = self.poses.get(i).copied();
        let before = i.checked_sub(1).and_then(|j| self.poses.get(j)).copied();
        if let Some((s, p)) = after
            && s == stamp_ns
        {
            return Some(p);
        }
        let gap_after = after.map(|(s, _)| s - stamp_ns);
        let gap_before = before.map(|(s, _)| stamp_ns - s);
        let nearest = match (gap_before, gap_after) {
            (Some(b), Some(a)) => b.min(a),
            (Some(b), None) => b,
            (None, Some(a)) => a,
            (None, None) => return None,
        };
        if nearest > self.tolerance_ns {
            return None;
        }
        match (before, after) {
            (Some((s0, p0)), Some((s1, p1))) => {
                let t = (stamp_ns - s0) as f64 / (s1 - s0) as f64;
                Some(interpolate(&p0, &p1, t))
            }
            (Some((_, p)), None) | (None, Some((_, p))) => Some(p),
            (None, None) => None,
        }
    }
}

/// `a` + t (`b` - `a`), yaw on the circle.
fn interpolate(a: &Pose, b: &Pose, t: f64) -> Pose {
    Pose::new(
        a.x + t * (b.x - a.x),
        a.y + t * (b.y - a.y),
        a.z + t * (b.z - a.z),
        wrap_angle(a.yaw_rad + t * wrap_angle(b.yaw_rad - a.yaw_rad)),
    )
}

/// One message from a subscription, before decoding.
///
/// The odometry variant is the large one (two 36-entry covariances, ~700 bytes); it is moved
/// once per message at 200 Hz, which costs nothing next to decoding, so it is not boxed.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Inbound {
    Image(ros::Image),
    Scan(ros::PointCloud2),
    Terrain(ros::PointCloud2),
    Traversable(ros::PointCloud2),
    Odometry(ros::Odometry),
}

impl Inbound {
    pub fn sensor(&self) -> Sensor {
        match self {
            Inbound::Image(_) => Sensor::Camera,
            Inbound::Scan(_) => Sensor::Scan,
            Inbound::Terrain(_) => Sensor::Terrain,
            Inbound::Traversable(_) => Sensor::Traversable,
            Inbound::Odometry(_) => Sensor::Odometry,
        }
    }
}

const SENSORS: [Sensor; 5] = [
    Sensor::Camera,
    Sensor::Scan,
    Sensor::Terrain,
    Sensor::Traversable,
    Sensor::Odometry,
];

fn index(s: Sensor) -> usize {
    match s {
        Sensor::Camera => 0,
        Sensor::Scan => 1,
        Sensor::Terrain => 2,
        Sensor::Traversable => 3,
        Sensor::Odometry => 4,
    }
}

/// The drop key for an image or cloud that found no pose.
pub const NO_POSE: &str = "no_pose";
/// The drop key counting cloud *points* (not messages) skipped for a non-finite value.
pub const NON_FINITE_POINTS: &str = "non_finite_points";

/// One topic's counters.
#[derive(Debug, Clone, Default)]
struct TopicStats {
    messages: u64,
    /// Receipt times of the messages decoded in the recent window, oldest first.
    recent: VecDeque<u64>,
    newest_ok_receipt: Option<u64>,
    drops: BTreeMap<String, u64>,
}

/// An image or cloud waiting for odometry to reach its stamp.
#[derive(Debug, Clone)]
struct Waiting {
    stamp_ns: u64,
    receipt_ns: u64,
    payload: SensorPayload,
}

/// Decodes messages into frames, pairs them with poses, and keeps topic health.
#[derive(Debug, Clone)]
pub struct FrameAssembler {
    params: RosParams,
    history: PoseHistory,
    newest_odometry: Option<(u64, contract::Odometry)>,
    waiting: [VecDeque<Waiting>; 5],
    stats: [TopicStats; 5],
    wait_ns: u64,
    window_ns: u64,
}

impl FrameAssembler {
    pub fn new(params: &RosParams) -> Self {
        FrameAssembler {
            params: params.clone(),
            history: PoseHistory::from_params(params),
            newest_odometry: None,
            waiting: Default::default(),
            stats: Default::default(),
            wait_ns: s_to_ns(params.pose_wait_s),
            window_ns: s_to_ns(params.rate_window_s),
        }
    }

    /// The pose history (for tests and for a backend that needs poses at other stamps).
    pub fn history(&self) -> &PoseHistory {
        &self.history
    }

    /// The topic name of `sensor` from the parameters.
    pub fn topic(&self, sensor: Sensor) -> &str {
        match sensor {
            Sensor::Camera => &self.params.camera_topic,
            Sensor::Scan => &self.params.scan_topic,
            Sensor::Terrain => &self.params.terrain_topic,
            Sensor::Traversable => &self.params.traversable_topic,
            Sensor::Odometry => &self.params.odometry_topic,
        }
    }

    fn limit_s(&self, sensor: Sensor) -> f64 {
        match sensor {
            Sensor::Camera => self.params.camera_stale_s,
            Sensor::Scan | Sensor::Terrain => self.params.scan_stale_s,
            Sensor::Traversable => self.params.traversable_stale_s,
            Sensor::Odometry => self.params.odometry_stale_s,
        }
    }

    /// Count a message of `sensor` that was dropped before it could be pushed (a CDR failure
    /// the transport saw, a full queue): it counts as received and as dropped for `reason`.
    pub fn count_drop(&mut self, sensor: Sensor, reason: &str) {
        let st = &mut self.stats[index(sensor)];
        st.messages += 1;
        *st.drops.entry(reason.to_string()).or_insert(0) += 1;
    }

    fn drop_only(&mut self, sensor: Sensor, reason: &str, n: u64) {
        if n > 0 {
            *self.stats[index(sensor)]
                .drops
                .entry(reason.to_string())
                .or_insert(0) += n;
        }
    }

    fn received_ok(&mut self, sensor: Sensor, receipt_ns: u64) {
        let window = self.window_ns;
        let st = &mut self.stats[index(sensor)];
        st.newest_ok_receipt = Some(
            st.newest_ok_receipt
                .map_or(receipt_ns, |r| r.max(receipt_ns)),
        );
        st.recent.push_back(receipt_ns);
        let horizon = receipt_ns.saturating_sub(window);
        while st.recent.front().is_some_and(|r| *r < horizon) {
            st.recent.pop_front();
        }
    }

    /// Decode `msg`, received at `receipt_ns`, and return the frames it completes, in stamp
    /// order: the odometry frame itself, and for odometry also the images and clouds that were
    /// waiting for it; for an image or cloud, its frame when a pose is at hand. A message that
    /// does not decode, or finds no pose, is counted as a drop by its reason.
    pub fn push(&mut self, msg: Inbound, receipt_ns: u64) -> Vec<SensorFrame> {
        let sensor = msg.sensor();
        self.stats[index(sensor)].messages += 1;
        let decoded = self.decode(msg);
        let mut out = Vec::new();
        match decoded {
            Err(e) => {
                tracing::debug!(topic = %self.topic(sensor), "dropped: {e}");
                self.drop_only(sensor, e.reason(), 1);
            }
            Ok((stamp_ns, SensorPayload::Odometry(o))) => {
                self.received_ok(sensor, receipt_ns);
                self.history.insert(stamp_ns, o.pose);
                if self.newest_odometry.is_none_or(|(s, _)| stamp_ns >= s) {
                    self.newest_odometry = Some((stamp_ns, o));
                }
                out.push(SensorFrame {
                    stamp_ns,
                    pose: o.pose,
                    payload: SensorPayload::Odometry(o),
                });
            }
            Ok((stamp_ns, payload)) => {
                self.received_ok(sensor, receipt_ns);
                let w = Waiting {
                    stamp_ns,
                    receipt_ns,
                    payload,
                };
                if self.odometry_reached(stamp_ns) {
                    out.extend(self.pair(sensor, w));
                } else {
                    let q = &mut self.waiting[index(sensor)];
                    q.push_back(w);
                    let mut overflow = 0;
                    while q.len() > self.params.queue_depth.max(1) {
                        q.pop_front();
                        overflow += 1;
                    }
                    self.drop_only(sensor, NO_POSE, overflow);
                }
            }
        }
        out.extend(self.release(receipt_ns));
        out.sort_by_key(|f| f.stamp_ns);
        out
    }

    fn odometry_reached(&self, stamp_ns: u64) -> bool {
        self.history.newest().is_some_and(|(s, _)| s >= stamp_ns)
    }

    fn pair(&mut self, sensor: Sensor, w: Waiting) -> Option<SensorFrame> {
        match self.history.pose_at(w.stamp_ns) {
            Some(pose) => Some(SensorFrame {
                stamp_ns: w.stamp_ns,
                pose,
                payload: w.payload,
            }),
            None => {
                tracing::debug!(topic = %self.topic(sensor), stamp_ns = w.stamp_ns, "no pose");
                self.drop_only(sensor, NO_POSE, 1);
                None
            }
        }
    }

    /// The waiting items odometry has reached, and those that waited too long.
    fn release(&mut self, now_receipt_ns: u64) -> Vec<SensorFrame> {
        let mut out = Vec::new();
        for sensor in SENSORS {
            let q = std::mem::take(&mut self.waiting[index(sensor)]);
            let mut keep = VecDeque::with_capacity(q.len());
            for w in q {
                let expired = now_receipt_ns.saturating_sub(w.receipt_ns) > self.wait_ns;
                if self.odometry_reached(w.stamp_ns) || expired {
                    out.extend(self.pair(sensor, w));
                } else {
                    keep.push_back(w);
                }
            }
            self.waiting[index(sensor)] = keep;
        }
        out
    }

    /// Pair what waited longer than `pose_wait_s` as of `now_receipt_ns` (or drop it), without
    /// a new message: a backend calls this when it drains frames, so an image does not wait for
    /// odometry that stopped.
    pub fn flush(&mut self, now_receipt_ns: u64) -> Vec<SensorFrame> {
        let mut out = self.release(now_receipt_ns);
        out.sort_by_key(|f| f.stamp_ns);
        out
    }

    fn decode(&mut self, msg: Inbound) -> Result<(u64, SensorPayload), DecodeError> {
        let sensor = msg.sensor();
        match msg {
            Inbound::Image(m) => Ok((
                decode::stamp_ns(&m.header)?,
                SensorPayload::Image(decode::image(&m)?),
            )),
            Inbound::Odometry(m) => Ok((
                decode::stamp_ns(&m.header)?,
                SensorPayload::Odometry(decode::odometry(&m)?),
            )),
            Inbound::Scan(m) | Inbound::Terrain(m) | Inbound::Traversable(m) => {
                let stamp = decode::stamp_ns(&m.header)?;
                let cloud = decode::points_counted(&m)?;
                self.drop_only(sensor, NON_FINITE_POINTS, cloud.skipped_non_finite as u64);
                let points = cloud.points;
                let payload = match sensor {
                    Sensor::Scan => SensorPayload::Scan(RegisteredScan { points }),
                    Sensor::Terrain => SensorPayload::Terrain(TerrainMap { points }),
                    _ => SensorPayload::Traversable(TraversableArea { points }),
                };
                Ok((stamp, payload))
            }
        }
    }

    /// Each topic's health at `now_receipt_ns`: messages received (decoded or not), the rate of
    /// the decoded ones over the last `rate_window_s` ((n - 1) / their span; 0 below two), the
    /// age of the newest decoded one, drops by reason.
    pub fn status(&self, now_receipt_ns: u64) -> Vec<TopicStatus> {
        SENSORS
            .iter()
            .map(|&sensor| {
                let st = &self.stats[index(sensor)];
                let horizon = now_receipt_ns.saturating_sub(self.window_ns);
                let recent: Vec<u64> = st
                    .recent
                    .iter()
                    .copied()
                    .filter(|r| *r >= horizon && *r <= now_receipt_ns)
                    .collect();
                let rate_hz = match (recent.first(), recent.last()) {
                    (Some(a), Some(b)) if recent.len() >= 2 && b > a => {
                        (recent.len() - 1) as f64 / ((b - a) as f64 * 1e-9)
                    }
                    _ => 0.0,
                };
                TopicStatus {
                    topic: self.topic(sensor).to_string(),
                    messages: st.messages,
                    rate_hz,
                    newest_age_s: st
                        .newest_ok_receipt
                        .map(|r| now_receipt_ns.saturating_sub(r) as f64 * 1e-9),
                    drops: st.drops.clone(),
                }
            })
            .collect()
    }

    /// `Err(Stale)` when the newest decoded message of `sensor` is older than its limit at
    /// `now_receipt_ns`, or none came.
    pub fn check_fresh(&self, sensor: Sensor, now_receipt_ns: u64) -> Result<(), PlatformError> {
        let limit_s = self.limit_s(sensor);
        let age_s = self.stats[index(sensor)]
            .newest_ok_receipt
            .map(|r| now_receipt_ns.saturating_sub(r) as f64 * 1e-9);
        match age_s {
            Some(a) if a <= limit_s => Ok(()),
            _ => Err(PlatformError::Stale {
                topic: self.topic(sensor).to_string(),
                age_s,
                limit_s,
            }),
        }
    }

    /// The newest odometry by stamp, with its stamp.
    pub fn newest_odometry(&self) -> Option<(u64, contract::Odometry)> {
        self.newest_odometry
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::PointXyzi;
    use crate::platform::decode::{encode_image, encode_odometry, encode_points};

    const MS: u64 = 1_000_000;

    fn params() -> RosParams {
        RosParams::default()
    }

    fn odom(stamp_ns: u64, x: f64, yaw: f64) -> Inbound {
        Inbound::Odometry(encode_odometry(
            &contract::Odometry {
                pose: Pose::new(x, 0.0, 0.75, yaw),
                speed_mps: 0.5,
                yaw_rate_rps: 0.0,
            },
            "map",
            "sensor",
            stamp_ns,
        ))
    }

    fn img(stamp_ns: u64) -> Inbound {
        Inbound::Image(encode_image(
            &contract::Image {
                width: 2,
                height: 1,
                rgb: vec![1, 2, 3, 4, 5, 6],
            },
            "camera",
            stamp_ns,
        ))
    }

    fn scan(stamp_ns: u64) -> Inbound {
        let p = PointXyzi {
            x: 1.0,
            y: 2.0,
            z: 0.5,
            intensity: 3.0,
        };
        Inbound::Scan(encode_points(&[p, p], "map", stamp_ns))
    }

    #[test]
    fn pose_history_exact_interpolated_nearest_and_none() {
        let mut h = PoseHistory::new(10.0, 0.05);
        h.insert(1000 * MS, Pose::new(0.0, 0.0, 0.0, 3.0));
        h.insert(1100 * MS, Pose::new(1.0, 2.0, 0.0, -3.0));
        assert_eq!(h.pose_at(1000 * MS), Some(Pose::new(0.0, 0.0, 0.0, 3.0)));
        // Bracketed: a quarter of the way, yaw across +-pi along the short arc.
        let p = h.pose_at(1025 * MS).unwrap();
        assert!((p.x - 0.25).abs() < 1e-12 && (p.y - 0.5).abs() < 1e-12);
        let short_arc = std::f64::consts::TAU - 6.0; // from 3.0 up through pi to -3.0
        let want = wrap_angle(3.0 + 0.25 * short_arc);
        assert!((p.yaw_rad - want).abs() < 1e-12, "{} vs {want}", p.yaw_rad);
        assert!(
            p.yaw_rad > 3.0,
            "interpolated the long way round: {}",
            p.yaw_rad
        );
        // Past the newest but within tolerance: the nearest.
        assert_eq!(h.pose_at(1140 * MS).unwrap().x, 1.0);
        // Too far from everything.
        assert_eq!(h.pose_at(1200 * MS), None);
        assert_eq!(h.pose_at(900 * MS), None);
    }

    #[test]
    fn pose_history_is_bounded_and_accepts_out_of_order() {
        let mut h = PoseHistory::new(1.0, 0.0);
        for k in [3u64, 1, 2, 0, 2] {
            h.insert(k * 400 * MS, Pose::new(k as f64, 0.0, 0.0, 0.0));
        }
        // 1.2 s newest, keep 1 s: 0 dropped, 0.4 .. 1.2 kept, the duplicate 0.8 replaced.
        assert_eq!(h.len(), 3);
        assert_eq!(h.oldest_stamp(), Some(400 * MS));
        assert_eq!(h.newest().unwrap().0, 1200 * MS);
        // Inserting something older than the horizon does not stay.
        h.insert(10 * MS, Pose::default());
        assert_eq!(h.oldest_stamp(), Some(400 * MS));
        // Zero tolerance: only exact stamps.
        assert_eq!(h.pose_at(800 * MS).unwrap().x, 2.0);
        assert_eq!(h.pose_at(801 * MS), None);
    }

    #[test]
    fn image_after_its_odometry_pairs_at_once() {
        let mut a = FrameAssembler::new(&params());
        let f = a.push(odom(100 * MS, 1.0, 0.2), 1);
        assert_eq!(f.len(), 1);
        assert!(matches!(f[0].payload, SensorPayload::Odometry(_)));
        let f = a.push(img(100 * MS), 2);
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].stamp_ns, 100 * MS);
        assert_eq!(f[0].pose.x, 1.0);
        match &f[0].payload {
            SensorPayload::Image(i) => assert_eq!(i.rgb, vec![1, 2, 3, 4, 5, 6]),
            other => panic!("{other:?}"),
        }
        assert_eq!(a.newest_odometry().unwrap().0, 100 * MS);
    }

    #[test]
    fn image_before_its_odometry_waits_then_pairs_interpolated() {
        let mut a = FrameAssembler::new(&params());
        a.push(odom(100 * MS, 1.0, 0.0), 1);
        // The image is stamped 110 ms; odometry so far reaches 100 ms: it waits.
        assert!(a.push(img(110 * MS), 2).is_empty());
        assert!(a.push(scan(105 * MS), 3).is_empty());
        let f = a.push(odom(120 * MS, 3.0, 0.0), 4);
        assert_eq!(f.len(), 3);
        // In stamp order: the scan (105), the image (110), the odometry (120).
        assert_eq!(f[0].stamp_ns, 105 * MS);
        assert!((f[0].pose.x - 1.5).abs() < 1e-12);
        assert!(matches!(f[0].payload, SensorPayload::Scan(_)));
        assert_eq!(f[1].stamp_ns, 110 * MS);
        assert!((f[1].pose.x - 2.0).abs() < 1e-12);
        assert!(matches!(f[2].payload, SensorPayload::Odometry(_)));
        assert!(a.status(5)[0].drops.is_empty());
    }

    #[test]
    fn waiting_is_bounded_by_time_and_depth() {
        let p = RosParams {
            queue_depth: 2,
            ..params()
        };
        let mut a = FrameAssembler::new(&p);
        // No odometry at all: images wait, the oldest beyond the depth are dropped.
        for k in 0..4 {
            assert!(a.push(img(k * 10 * MS), k).is_empty());
        }
        assert_eq!(a.status(10)[0].drops.get(NO_POSE), Some(&2));
        // After pose_wait_s of receipt time with still no pose: dropped too.
        assert!(
            a.flush(p.pose_wait_s as u64 * 1_000_000_000 + 10 * 1_000_000_000)
                .is_empty()
        );
        assert_eq!(a.status(10)[0].drops.get(NO_POSE), Some(&4));
        // An image slightly past the last odometry, which then stops: paired with the nearest
        // pose once the wait is over.
        a.push(odom(1000 * MS, 7.0, 0.0), 20 * 1_000_000_000);
        assert!(a.push(img(1010 * MS), 20 * 1_000_000_000).is_empty());
        let f = a.flush(21 * 1_000_000_000);
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].pose.x, 7.0);
    }

    #[test]
    fn late_image_beyond_tolerance_is_no_pose() {
        let mut a = FrameAssembler::new(&params());
        a.push(odom(1000 * MS, 1.0, 0.0), 1);
        a.push(odom(2000 * MS, 2.0, 0.0), 2);
        assert!(a.push(img(1500 * MS), 3).is_empty());
        let st = &a.status(3)[0];
        assert_eq!(st.drops.get(NO_POSE), Some(&1));
        assert_eq!(st.messages, 1);
    }

    #[test]
    fn decode_failures_are_counted_by_reason() {
        let mut a = FrameAssembler::new(&params());
        let Inbound::Image(mut mono) = img(0) else {
            unreachable!()
        };
        mono.encoding = "mono8".into();
        assert!(a.push(Inbound::Image(mono), 1).is_empty());
        let Inbound::Odometry(mut bad) = odom(0, 0.0, 0.0) else {
            unreachable!()
        };
        bad.pose.pose.position.x = f64::NAN;
        assert!(a.push(Inbound::Odometry(bad), 1).is_empty());
        let Inbound::Scan(mut cut) = scan(0) else {
            unreachable!()
        };
        cut.data.truncate(10);
        assert!(a.push(Inbound::Terrain(cut), 1).is_empty());
        a.count_drop(Sensor::Scan, "cdr");
        let st = a.status(2);
        assert_eq!(st[0].drops.get("unknown_encoding"), Some(&1));
        assert_eq!(st[4].drops.get("non_finite"), Some(&1));
        assert_eq!(st[2].drops.get("truncated"), Some(&1));
        assert_eq!(st[1].drops.get("cdr"), Some(&1));
        assert_eq!(st[1].messages, 1);
        // Dropped messages do not make a topic fresh.
        assert!(a.check_fresh(Sensor::Camera, 2).is_err());
        assert!(a.check_fresh(Sensor::Odometry, 2).is_err());
    }

    #[test]
    fn non_finite_points_are_counted_as_points() {
        let mut a = FrameAssembler::new(&params());
        a.push(odom(0, 0.0, 0.0), 0);
        let good = PointXyzi::default();
        let bad = PointXyzi {
            z: f32::NAN,
            ..good
        };
        let f = a.push(Inbound::Scan(encode_points(&[good, bad, bad], "map", 0)), 0);
        match &f[0].payload {
            SensorPayload::Scan(s) => assert_eq!(s.points.len(), 1),
            other => panic!("{other:?}"),
        }
        assert_eq!(a.status(0)[1].drops.get(NON_FINITE_POINTS), Some(&2));
    }

    #[test]
    fn status_rates_ages_and_staleness() {
        let p = params();
        let mut a = FrameAssembler::new(&p);
        let before = a.check_fresh(Sensor::Camera, 0).unwrap_err();
        assert_eq!(
            before,
            PlatformError::Stale {
                topic: "/camera/image".into(),
                age_s: None,
                limit_s: p.camera_stale_s,
            }
        );
        // Odometry at 100 Hz for one second of receipt time.
        for k in 0..=100u64 {
            a.push(odom(k * 10 * MS, 0.0, 0.0), k * 10 * MS);
        }
        let st = a.status(1000 * MS);
        let o = &st[4];
        assert_eq!(o.topic, "/state_estimation");
        assert_eq!(o.messages, 101);
        assert!((o.rate_hz - 100.0).abs() < 1e-6, "{}", o.rate_hz);
        assert_eq!(o.newest_age_s, Some(0.0));
        assert_eq!(st[0].rate_hz, 0.0);
        assert_eq!(st[0].newest_age_s, None);
        assert!(a.check_fresh(Sensor::Odometry, 1000 * MS).is_ok());
        // 0.6 s later, odometry (limit 0.5 s) is stale, with its age.
        let later = 1600 * MS;
        match a.check_fresh(Sensor::Odometry, later) {
            Err(PlatformError::Stale {
                topic,
                age_s,
                limit_s,
            }) => {
                assert_eq!(topic, "/state_estimation");
                assert!((age_s.unwrap() - 0.6).abs() < 1e-9);
                assert_eq!(limit_s, 0.5);
            }
            other => panic!("{other:?}"),
        }
        // The window forgets: 10 s later no rate.
        assert_eq!(a.status(11_000 * MS)[4].rate_hz, 0.0);
        // Topic names follow the parameters.
        let renamed = RosParams {
            camera_topic: "/cam".into(),
            ..p
        };
        let b = FrameAssembler::new(&renamed);
        assert_eq!(b.status(0)[0].topic, "/cam");
    }

    #[test]
    fn traversable_and_terrain_become_their_payloads() {
        let mut a = FrameAssembler::new(&params());
        a.push(odom(0, 0.0, 0.0), 0);
        let Inbound::Scan(c) = scan(0) else {
            unreachable!()
        };
        let t = a.push(Inbound::Terrain(c.clone()), 0);
        assert!(matches!(&t[0].payload, SensorPayload::Terrain(m) if m.points.len() == 2));
        let t = a.push(Inbound::Traversable(c), 0);
        assert!(matches!(&t[0].payload, SensorPayload::Traversable(m) if m.points.len() == 2));
    }
}

#[cfg(test)]
mod fuzz {
    use super::*;
    use crate::platform::decode::{encode_image, encode_odometry};
    use proptest::prelude::*;

    proptest! {
        /// Any interleaving of odometry and images, stamps and receipt times in any order:
        /// no panic, every image is either a frame or a counted drop or still waiting, and a
        /// paired image's pose lies within the odometry's range of x.
        #[test]
        fn assembler_accounts_for_every_image(
            events in prop::collection::vec((any::<bool>(), 0u64..2_000, 0u64..5_000), 1..80),
        ) {
            let p = RosParams::default();
            let mut a = FrameAssembler::new(&p);
            let mut images = 0u64;
            let mut paired = 0u64;
            for (is_odom, stamp_ms, receipt_ms) in events {
                let stamp = stamp_ms * 1_000_000;
                let msg = if is_odom {
                    Inbound::Odometry(encode_odometry(
                        &contract::Odometry {
                            pose: Pose::new(stamp_ms as f64, 0.0, 0.0, 0.0),
                            ..Default::default()
                        },
                        "map",
                        "sensor",
                        stamp,
                    ))
                } else {
                    images += 1;
                    Inbound::Image(encode_image(
                        &contract::Image { width: 1, height: 1, rgb: vec![1, 2, 3] },
                        "camera",
                        stamp,
                    ))
                };
                for f in a.push(msg, receipt_ms * 1_000_000) {
                    if let SensorPayload::Image(_) = f.payload {
                        paired += 1;
                        prop_assert!(f.pose.x >= 0.0 && f.pose.x < 2_000.0);
                        // The pose is the odometry's x at (about) the image's stamp.
                        prop_assert!((f.pose.x - f.stamp_ns as f64 / 1e6).abs() <= p.pose_match_tolerance_s * 1e3 + 1e-6);
                    }
                }
            }
            let waiting = a.waiting[index(Sensor::Camera)].len() as u64;
            let dropped = a.status(0)[0].drops.get(NO_POSE).copied().unwrap_or(0);
            prop_assert_eq!(paired + dropped + waiting, images);
        }
    }
}
