//! The DDS participant and the ROS 2 node both the server (`RosPlatform`) and the simulator's node
//! (`sim ros`) use, and the QoS profiles of every topic they touch.
//!
//! **Invariant 7 (loopback only)**: the participant is built here from a RustDDS
//! `DomainParticipantBuilder`, never with `Context::new()` (which would use every interface and
//! domain 0): [`RosParams::interfaces`] (default `["127.0.0.1"]`) is handed to
//! `with_only_networks`, so multicast joins, multicast sends and the unicast locators announced
//! in discovery use those addresses only. (RustDDS still binds its unicast sockets to the wildcard
//! address; nothing is announced or sent on another interface, which `tests/it/ros2_isolation.rs`
//! checks by counting packets.) The domain comes from [`RosParams::domain_id`], which the
//! configuration fills from `ROS_DOMAIN_ID`; ros2-client itself reads no environment.
//!
//! ## QoS, and why it matches both the challenge and rclpy
//! DDS matches a reader and a writer only when the writer offers at least what the reader asks
//! (request-offered): a *reliable* reader does not match a *best-effort* writer, a
//! *transient-local* reader does not match a *volatile* writer; the other combinations match.
//! So:
//! - **sensor subscriptions** (camera, scan, terrain, traversable area, odometry, question):
//!   best effort + volatile + keep last [`SENSOR_DEPTH`]. They match every writer, whatever it
//!   offers (rclpy's default reliable, the `sensor_data` profile's best effort, a latched
//!   transient-local `/traversable_area`). The traversable area is re-published at 1 Hz by the
//!   challenge's `waypointConverter`, so a volatile reader loses at most a second of it; a
//!   transient-local reader would refuse a volatile publisher and never get it at all.
//! - **sensor publishers** (`sim ros`): reliable + volatile + keep last [`SENSOR_DEPTH`]: they
//!   match best-effort readers (ours, `sensor_data`) and rclpy's default reliable readers. A
//!   reliable writer never waits here: keep-last replaces the unacknowledged sample.
//! - **`/traversable_area` publisher** (`sim ros`): reliable + transient local + keep last 1, as
//!   a latched topic is offered, so a late reliable/transient-local reader still gets it.
//! - **outputs** (`/way_point_with_heading`, `/selected_object_marker`, `/numerical_response`):
//!   reliable + volatile + keep last [`OUTPUT_DEPTH`], rclpy's default profile, which matches a
//!   default rclpy subscriber and a best-effort one. Not transient local: a restarted waypoint
//!   converter must not receive an old waypoint. `sim ros` reads them reliable (the server offers
//!   reliable), so no answer is lost on a busy loopback.
//!
//! ## Logs
//! RustDDS logs through the `log` crate under the target `rustdds`, and some of it spuriously at
//! error level when a participant shuts down (sockets closing under the event loop). The binary's
//! default filter (`main.rs`) turns the `rustdds` target off; set `RUST_LOG=rustdds=warn` to see it.

use std::net::IpAddr;
use std::thread::JoinHandle;

use anyhow::{Context as _, anyhow};
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};
use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, NodeOptions};
use ros2_client::{Publisher, Subscription};

use crate::contract::ros::RosMessage;
use crate::platform::params::RosParams;

/// Keep-last depth of sensor topics, both sides: only the newest messages matter, and a deep
/// queue of 3.7 MB images would only hold memory (the platform's own bounded queues, not DDS,
/// decide what the server keeps: [`RosParams::queue_depth`]).
pub const SENSOR_DEPTH: usize = 5;
/// Keep-last depth of the outputs: rclpy's default (`qos_profile_default`, depth 10).
pub const OUTPUT_DEPTH: usize = 10;
/// How long a reliable output publish may wait for send-window space before it fails (ms): the
/// outputs are tiny and rare, so waiting at all means a peer is not acknowledging.
pub const OUTPUT_MAX_BLOCKING_MS: u64 = 100;

/// Best effort, volatile, keep last [`SENSOR_DEPTH`]: every subscription of ours to a sensor.
pub fn sensor_subscription_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: SENSOR_DEPTH,
        })
}

/// Reliable, volatile, keep last [`SENSOR_DEPTH`]: `sim ros`'s sensor publishers.
pub fn sensor_publisher_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: SENSOR_DEPTH,
        })
}

/// Reliable, transient local, keep last 1: a latched topic (`sim ros`'s `/traversable_area`).
pub fn latched_publisher_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// Reliable, volatile, keep last [`OUTPUT_DEPTH`]: the outputs, published by the server and read
/// by `sim ros` (rclpy's default profile).
pub fn output_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(std::time::Duration::from_millis(OUTPUT_MAX_BLOCKING_MS)),
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: OUTPUT_DEPTH,
        })
}

/// The addresses of [`RosParams::interfaces`], parsed; an empty list or a bad address is an error
/// (an empty filter would make the participant invisible, and no filter at all is not allowed).
pub fn interface_addresses(params: &RosParams) -> anyhow::Result<Vec<IpAddr>> {
    anyhow::ensure!(
        !params.interfaces.is_empty(),
        "[ros] interfaces is empty: name at least one address (default 127.0.0.1)"
    );
    params
        .interfaces
        .iter()
        .map(|s| {
            s.trim()
                .parse::<IpAddr>()
                .with_context(|| format!("[ros] interfaces: {s:?} is not an IP address"))
        })
        .collect()
}

/// `package/msg/Type` (or `package/Type`) as ros2-client names it.
pub fn message_type_name(type_name: &str) -> anyhow::Result<MessageTypeName> {
    let mut parts = type_name.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(pkg), Some("msg"), Some(ty), None) | (Some(pkg), Some(ty), None, None)
            if !pkg.is_empty() && !ty.is_empty() =>
        {
            Ok(MessageTypeName::new(pkg, ty))
        }
        _ => Err(anyhow!("{type_name:?} is not a ROS 2 message type name")),
    }
}

/// A ROS 2 node on its own loopback-bound participant, with its spinner (ros2-client's discovery
/// and graph bookkeeping) on a thread of its own. Dropping it stops the spinner and leaves the
/// graph (RustDDS tells its peers).
pub struct RosNode {
    // `Drop` drops the node first (its drop tells the spinner to stop), then joins the spinner
    // thread; the context (the participant) goes last.
    node: Option<Node>,
    spinner: Option<JoinHandle<()>>,
    context: Context,
    domain_id: u16,
}

impl RosNode {
    /// A participant on `domain_id` restricted to `params.interfaces`, and a node `/name` on it.
    pub fn new(name: &str, params: &RosParams, domain_id: u16) -> anyhow::Result<RosNode> {
        let addrs = interface_addresses(params)?;
        anyhow::ensure!(
            domain_id <= 232,
            "ROS domain id {domain_id} is out of range (0..=232: the RTPS port formula)"
        );
        let participant = DomainParticipantBuilder::new(domain_id)
            .with_only_networks(addrs.clone())
            .build()
            .map_err(|e| anyhow!("creating the DDS participant on domain {domain_id}: {e:?}"))?;
        let context = Context::from_domain_participant(participant)
            .map_err(|e| anyhow!("creating the ROS 2 context: {e:?}"))?;
        let node_name =
            NodeName::new("/", name).map_err(|e| anyhow!("node name {name:?}: {e:?}"))?;
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| anyhow!("creating ROS 2 node {name:?}: {e:?}"))?;
        let spinner = node
            .spinner()
            .map_err(|e| anyhow!("creating the node's spinner: {e:?}"))?;
        let thread = std::thread::Builder::new()
            .name(format!("ros2-spin-{name}"))
            .spawn(move || {
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    tracing::warn!(error = ?e, "ROS 2 spinner stopped");
                }
            })
            .context("starting the ROS 2 spinner thread")?;
        tracing::info!(node = name, domain_id, interfaces = ?addrs, "ROS 2 node up");
        Ok(RosNode {
            node: Some(node),
            spinner: Some(thread),
            context,
            domain_id,
        })
    }

    pub fn domain_id(&self) -> u16 {
        self.domain_id
    }

    /// The underlying ros2-client node (e.g. for `publisher_count`).
    pub fn node(&self) -> Option<&Node> {
        self.node.as_ref()
    }

    fn node_mut(&mut self) -> anyhow::Result<&mut Node> {
        self.node
            .as_mut()
            .ok_or_else(|| anyhow!("the ROS 2 node is shut down"))
    }

    pub fn context(&self) -> &Context {
        &self.context
    }

    fn topic<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> anyhow::Result<ros2_client::dds::rustdds::Topic> {
        let name = Name::parse(topic).map_err(|e| anyhow!("topic name {topic:?}: {e:?}"))?;
        anyhow::ensure!(name.is_absolute(), "topic {topic:?} must be absolute");
        let type_name = message_type_name(M::TYPE_NAME)?;
        self.node_mut()?
            .create_topic(&name, type_name, qos)
            .map_err(|e| anyhow!("creating topic {topic}: {e:?}"))
    }

    /// A publisher of `M` on `topic` with `qos`.
    pub fn publisher<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> anyhow::Result<Publisher<M>> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node_mut()?
            .create_publisher(&t, Some(qos))
            .map_err(|e| anyhow!("creating publisher on {topic}: {e:?}"))
    }

    /// A subscription to `M` on `topic` with `qos`.
    pub fn subscription<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> anyhow::Result<Subscription<M>> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node_mut()?
            .create_subscription(&t, Some(qos))
            .map_err(|e| anyhow!("creating subscription to {topic}: {e:?}"))
    }
}

impl Drop for RosNode {
    fn drop(&mut self) {
        drop(self.node.take());
        if let Some(t) = self.spinner.take()
            && t.join().is_err()
        {
            tracing::warn!("the ROS 2 spinner thread panicked");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_split_into_package_and_type() {
        let t = message_type_name("sensor_msgs/msg/Image").unwrap();
        assert_eq!((t.package_name(), t.type_name()), ("sensor_msgs", "Image"));
        assert_eq!(t.dds_msg_type(), "sensor_msgs::msg::dds_::Image_");
        let t = message_type_name("std_msgs/Int32").unwrap();
        assert_eq!(t.dds_msg_type(), "std_msgs::msg::dds_::Int32_");
        assert!(message_type_name("Image").is_err());
        assert!(message_type_name("a/srv/B/C").is_err());
        assert!(message_type_name("/msg/B").is_err());
    }

    #[test]
    fn interfaces_default_to_loopback_and_bad_ones_are_refused() {
        let p = RosParams::default();
        assert_eq!(
            interface_addresses(&p).unwrap(),
            vec![IpAddr::from([127, 0, 0, 1])]
        );
        let bad = RosParams {
            interfaces: vec!["eth0".into()],
            ..RosParams::default()
        };
        assert!(interface_addresses(&bad).is_err());
        let empty = RosParams {
            interfaces: vec![],
            ..RosParams::default()
        };
        assert!(interface_addresses(&empty).is_err());
    }

    #[test]
    fn qos_profiles_match_by_request_offered_rules() {
        // Our sensor readers ask for the least, so every writer satisfies them.
        let r = sensor_subscription_qos();
        assert_eq!(r.reliability, Reliability::BestEffort);
        assert_eq!(r.durability, Durability::Volatile);
        // The outputs are reliable and volatile: rclpy's default subscriber matches them.
        let o = output_qos();
        assert!(matches!(o.reliability, Reliability::Reliable { .. }));
        assert_eq!(o.durability, Durability::Volatile);
        assert_eq!(
            latched_publisher_qos().durability,
            Durability::TransientLocal
        );
    }
}
