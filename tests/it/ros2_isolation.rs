//! Evidence that DDS stays on loopback (ARCHITECTURE invariant 7), measured on the wire.
//!
//! Inside a private network namespace ([`super::netns`]) the harness adds a veth pair `v0`/`v1`
//! (v0 has the address [`V0_ADDR`], v1 none; the multicast route stays on `lo`), starts
//! `tests/python/count_packets.py` on `v1` (everything sent out of v0 arrives there) and on `lo`,
//! runs a DDS participant for a few seconds, and reads both counts. A participant that keeps to
//! loopback puts zero RTPS packets on v1 while the `lo` counter sees its RTPS traffic (so it did
//! run and talk); the same participant told to use v0's address puts RTPS on v1 (the positive
//! control: the counter can fail).
//!
//! Participants: our `RosPlatform` (the test binary re-runs itself inside the namespace as the
//! ignored test [`participant_child`], so the platform is the library's, configured through
//! `RosParams` like `serve --ros`), and rclpy (`tests/python/ros2_peer.py` with
//! `ROS_AUTOMATIC_DISCOVERY_RANGE` LOCALHOST vs SUBNET: the peer the other ROS tests use keeps to
//! loopback too, and the counter's positive control does not depend on our code).

#![allow(dead_code)]

use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use super::netns;

/// v0's address inside the namespace (a private range that exists nowhere else: no route leaves).
pub const V0_ADDR: &str = "10.99.0.1";

/// How long a participant runs while the counters listen (s). RustDDS announces itself at start
/// and answers discovery at once; a few seconds also cover SEDP and user data with a peer.
const PARTICIPANT_S: &str = "3";

/// Hang guard for one whole namespace run (s): never a timed assertion, only a kill.
pub const RUN_LIMIT: Duration = Duration::from_secs(120);

/// The interpreter for the Python helpers: the ROS venv's (`EMBODIED_NAV_ROS_PYTHON`, which
/// `scripts/test.sh` exports), `None` when unset (the test says so and skips).
pub fn ros_python() -> Option<String> {
    std::env::var("EMBODIED_NAV_ROS_PYTHON").ok()
}

/// count_packets.py needs only the standard library: the ROS venv's python when set, else the
/// machine's `python3`.
fn counter_python() -> String {
    ros_python().unwrap_or_else(|| "python3".into())
}

pub fn python_script(name: &str) -> String {
    format!("{}/tests/python/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// A fresh scratch directory under the system temp dir, removed on drop.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Scratch {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let p =
            std::env::temp_dir().join(format!("embodied-nav-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&p).expect("scratch dir");
        Scratch(p)
    }
    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
    pub fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.path(name)).unwrap_or_default()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Run `cmd` to completion with stdout/stderr captured, killing it after `limit` (a hang guard:
/// the test then fails on the missing results, with what was captured).
pub fn output_within(mut cmd: Command, limit: Duration) -> (Output, bool) {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn (unshare must exist)");
    // Read both pipes on threads so a chatty child cannot block on a full pipe.
    let mut so = child.stdout.take().expect("stdout piped");
    let mut se = child.stderr.take().expect("stderr piped");
    let to = std::thread::spawn(move || {
        let mut b = Vec::new();
        let _ = so.read_to_end(&mut b);
        b
    });
    let te = std::thread::spawn(move || {
        let mut b = Vec::new();
        let _ = se.read_to_end(&mut b);
        b
    });
    let start = Instant::now();
    let mut killed = false;
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            killed = true;
            break child.wait().expect("wait after kill");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let stdout = to.join().unwrap_or_default();
    let stderr = te.join().unwrap_or_default();
    (
        Output {
            status,
            stdout,
            stderr,
        },
        killed,
    )
}

/// The namespace script: veth pair, two counters (v1, lo), then `"$@"` (the participant), then
/// the counters are stopped and their files are left in the scratch dir (`v1.json`, `lo.json`).
/// `$1` python, `$2` count_packets.py, `$3` scratch dir; the participant command follows.
const VETH_SCRIPT: &str = r#"
py="$1"; counter="$2"; dir="$3"; shift 3
ip link add v0 type veth peer name v1 || exit 96
ip addr add 10.99.0.1/24 dev v0 || exit 96
ip link set v0 up && ip link set v1 up || exit 96
"$py" "$counter" --iface v1 --duration-s 90 --stop-file "$dir/stop" > "$dir/v1.json" 2> "$dir/v1.err" &
c1=$!
"$py" "$counter" --iface lo --duration-s 90 --stop-file "$dir/stop" > "$dir/lo.json" 2> "$dir/lo.err" &
c2=$!
n=0
until grep -q listening "$dir/v1.json" 2>/dev/null && grep -q listening "$dir/lo.json" 2>/dev/null; do
  n=$((n+1)); [ $n -gt 200 ] && { echo "counters never listened" >&2; exit 95; }
  sleep 0.05
done
ip -o addr > "$dir/addrs.txt"
"$@"
rc=$?
sleep 0.5
touch "$dir/stop"
wait $c1 $c2
echo "participant rc=$rc"
exit $rc
"#;

/// What one counter saw.
#[derive(Debug)]
pub struct Count {
    pub packets: u64,
    pub rtps: u64,
    pub flows: serde_json::Map<String, Value>,
    pub raw: Value,
}

impl Count {
    fn parse(text: &str, which: &str) -> Count {
        let done = text
            .lines()
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .find(|v| v["event"] == "done")
            .unwrap_or_else(|| panic!("no `done` line from the {which} counter: {text:?}"));
        Count {
            packets: done["packets"].as_u64().unwrap_or(0),
            rtps: done["rtps"].as_u64().unwrap_or(0),
            flows: done["rtps_flows"].as_object().cloned().unwrap_or_default(),
            raw: done,
        }
    }
    /// RTPS packets whose IPv4 source is `addr`.
    pub fn rtps_from(&self, addr: &str) -> u64 {
        self.flows
            .iter()
            .filter(|(k, _)| k.starts_with(&format!("{addr}>")))
            .map(|(_, n)| n.as_u64().unwrap_or(0))
            .sum()
    }
}

/// The result of one run: both counts and the participant's output.
pub struct Run {
    pub v1: Count,
    pub lo: Count,
    pub stdout: String,
    pub stderr: String,
    pub scratch: Scratch,
}

/// Run `participant` (program and args, already fully formed) inside a namespace with the veth
/// pair and both counters; panics with the captured output if the script fails.
pub fn counted(tag: &str, participant: &[&str], env: &[(&str, &str)]) -> Run {
    let scratch = Scratch::new(tag);
    let py = counter_python();
    let counter = python_script("count_packets.py");
    let dir = scratch.0.to_string_lossy().to_string();
    let mut args: Vec<&str> = vec![py.as_str(), counter.as_str(), dir.as_str()];
    args.extend_from_slice(participant);
    let mut cmd = netns::script(VETH_SCRIPT, &args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let (out, killed) = output_within(cmd, RUN_LIMIT);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        !killed && out.status.success(),
        "namespace run {tag} failed ({}, killed by the hang guard: {killed})\n--- stdout ---\n{stdout}\n--- stderr ---\n{}\n--- v1 ---\n{}\n--- lo ---\n{}",
        out.status,
        tail(&stderr, 6000),
        scratch.read("v1.json") + &scratch.read("v1.err"),
        scratch.read("lo.json") + &scratch.read("lo.err"),
    );
    let v1 = Count::parse(&scratch.read("v1.json"), "v1");
    let lo = Count::parse(&scratch.read("lo.json"), "lo");
    eprintln!("{tag}: v1 {} / lo {}", v1.raw, lo.raw);
    Run {
        v1,
        lo,
        stdout,
        stderr,
        scratch,
    }
}

pub fn tail(s: &str, n: usize) -> &str {
    let mut start = s.len().saturating_sub(n);
    while !s.is_char_boundary(start) {
        start += 1;
    }
    &s[start..]
}

fn peer_args<'a>(py: &'a str, peer: &'a str) -> Vec<&'a str> {
    vec![
        py,
        peer,
        "--duration-s",
        PARTICIPANT_S,
        "--report-every-s",
        "0",
    ]
}

#[test]
fn rclpy_on_localhost_puts_no_rtps_on_v1_and_on_subnet_it_does() {
    let Some(py) = ros_python() else {
        eprintln!(
            "skipping ros2_isolation (rclpy): EMBODIED_NAV_ROS_PYTHON is unset (scripts/test.sh sets it to a venv with the ROS 2 wheels)"
        );
        return;
    };
    let peer = python_script("ros2_peer.py");
    let args = peer_args(&py, &peer);

    let local = counted(
        "iso-rclpy-local",
        &args,
        &[
            ("ROS_DOMAIN_ID", "61"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        ],
    );
    assert_eq!(local.v1.rtps, 0, "rclpy LOCALHOST leaked: {}", local.v1.raw);
    assert!(
        local.lo.rtps > 0,
        "the lo counter saw no RTPS: the participant did not run? {}\n{}",
        local.lo.raw,
        tail(&local.stderr, 3000)
    );

    let subnet = counted(
        "iso-rclpy-subnet",
        &args,
        &[
            ("ROS_DOMAIN_ID", "62"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
        ],
    );
    assert!(
        subnet.v1.rtps_from(V0_ADDR) > 0,
        "positive control: rclpy SUBNET should announce itself out of v0: {}\n{}",
        subnet.v1.raw,
        subnet.scratch.read("addrs.txt")
    );
}

/// The test binary, re-run inside a namespace as `test` (an ignored child test of this suite).
pub fn child_args(test: &str) -> Vec<String> {
    let me = std::env::current_exe().expect("test binary path");
    vec![
        me.to_string_lossy().to_string(),
        test.to_string(),
        "--exact".into(),
        "--ignored".into(),
        "--nocapture".into(),
        "--test-threads".into(),
        "1".into(),
    ]
}

/// Our participant, with the rclpy peer beside it when the ROS venv is there (so discovery goes
/// on to SEDP and user data on loopback, not only announcements). `interfaces`: `None` = the
/// default `[ros] interfaces`.
fn ours(tag: &str, domain: &str, interfaces: Option<&str>) -> (Run, serde_json::Value) {
    let scratch_for_child = Scratch::new(&format!("{tag}-child"));
    let child_dir = scratch_for_child.0.to_string_lossy().to_string();
    let child = child_args("ros2_isolation::participant_child");
    let py = ros_python();
    let peer = python_script("ros2_peer.py");
    // sh -c 'peer & child; wait': the peer is optional.
    let body = "if [ -n \"$1\" ]; then \"$1\" \"$2\" --duration-s 4 --report-every-s 0 \
                --width 64 --height 32 --scan-points 100 > /dev/null 2>&1 & fi; \
                shift 2; \"$@\"; rc=$?; wait; exit $rc";
    let mut args: Vec<&str> = vec![
        "sh",
        "-c",
        body,
        "sh",
        py.as_deref().unwrap_or(""),
        peer.as_str(),
    ];
    args.extend(child.iter().map(String::as_str));
    let mut env = vec![
        ("ROS_DOMAIN_ID", domain),
        ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        ("EMBODIED_NAV_CHILD_DIR", child_dir.as_str()),
        ("RUST_LOG", "warn,rustdds=off"),
    ];
    if let Some(i) = interfaces {
        env.push(("EMBODIED_NAV_ISO_INTERFACES", i));
    }
    let run = counted(tag, &args, &env);
    let report: serde_json::Value = serde_json::from_str(&scratch_for_child.read("child.json"))
        .unwrap_or_else(|e| {
            panic!(
                "no child report ({e})\n--- stdout ---\n{}\n--- stderr ---\n{}",
                run.stdout,
                tail(&run.stderr, 4000)
            )
        });
    (run, report)
}

#[test]
fn our_platform_keeps_dds_on_loopback_by_default_and_uses_v0_only_when_configured() {
    let (run, report) = ours("iso-ours-default", "63", None);
    assert_eq!(
        report["interfaces"],
        serde_json::json!(["127.0.0.1"]),
        "the default [ros] interfaces"
    );
    assert_eq!(
        run.v1.rtps, 0,
        "RTPS reached v1 with the default interfaces: {}",
        run.v1.raw
    );
    assert!(
        run.lo.rtps_from("127.0.0.1") > 0,
        "the lo counter saw no RTPS: did the participant run? {}\n{}",
        run.lo.raw,
        tail(&run.stderr, 3000)
    );
    if ros_python().is_some() {
        // With the peer beside it the platform received user data over loopback.
        let n = report["topics"]["/state_estimation"]["messages"]
            .as_u64()
            .unwrap_or(0);
        assert!(n > 0, "no odometry from the peer over lo: {report}");
    }

    // Positive control: the same participant told to use v0's address is seen on v1.
    let (run, report) = ours("iso-ours-v0", "64", Some(V0_ADDR));
    assert_eq!(report["interfaces"], serde_json::json!([V0_ADDR]));
    assert!(
        run.v1.rtps_from(V0_ADDR) > 0,
        "positive control: with interfaces = [{V0_ADDR}] RTPS should leave by v0: {}\n{}",
        run.v1.raw,
        tail(&run.stderr, 3000)
    );
}

/// The participant half of the test above, run inside its namespace: `RosPlatform::connect` with
/// `RosParams` defaults except the domain (and `interfaces` from `EMBODIED_NAV_ISO_INTERFACES`,
/// comma-separated, when set), alive for [`PARTICIPANT_S`] seconds; writes `child.json`.
#[test]
#[ignore = "the child half of ros2_isolation::our_platform_keeps_dds_on_loopback_by_default_and_uses_v0_only_when_configured"]
fn participant_child() {
    use embodied_nav_mcp::contract::Platform;
    use embodied_nav_mcp::platform::params::RosParams;
    use embodied_nav_mcp::platform::ros2::RosPlatform;

    let Some(dir) = std::env::var_os("EMBODIED_NAV_CHILD_DIR") else {
        eprintln!("participant_child runs inside the namespace of its parent test only");
        return;
    };
    let dir = PathBuf::from(dir);
    let domain: u16 = std::env::var("ROS_DOMAIN_ID")
        .ok()
        .and_then(|s| s.parse().ok())
        .expect("the parent sets ROS_DOMAIN_ID");
    let mut params = RosParams {
        domain_id: Some(domain),
        ..RosParams::default()
    };
    if let Ok(i) = std::env::var("EMBODIED_NAV_ISO_INTERFACES") {
        params.interfaces = i.split(',').map(str::to_string).collect();
    }
    let mut platform = RosPlatform::connect(&params, None).expect("RosPlatform::connect");
    let seconds: f64 = PARTICIPANT_S.parse().unwrap_or(3.0);
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < seconds {
        platform.advance(100_000_000);
        let _ = platform.drain_frames();
    }
    let topics: serde_json::Map<String, Value> = platform
        .topics()
        .into_iter()
        .map(|t| {
            (
                t.topic.clone(),
                serde_json::json!({ "messages": t.messages }),
            )
        })
        .collect();
    let report = serde_json::json!({ "interfaces": params.interfaces, "topics": topics });
    std::fs::write(dir.join("child.json"), report.to_string()).expect("write child.json");
    drop(platform);
}
