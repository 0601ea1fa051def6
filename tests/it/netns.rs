//! Private network namespaces for every test that opens DDS (ours or rclpy's): invariant 7 and the
//! machine's rule that DDS never leaves loopback. A command runs under `unshare -rn` (a new user
//! and network namespace, so no root is needed) with only `lo`, brought up with multicast on and a
//! multicast route, which is all SPDP discovery needs. Nothing a test starts inside can reach a
//! real interface: there is none.
//!
//! Several processes that must meet (the simulator's node and the server, or rclpy and the server)
//! run inside one namespace: [`script`] starts a shell there that launches them.

use std::process::Command;

/// The set-up run first in every namespace.
const SETUP: &str = "ip link set lo up && ip link set lo multicast on && \
                     ip route add 224.0.0.0/4 dev lo";

/// A shell script inside a fresh namespace, after the set-up; `$1`, `$2`... are `args`.
pub fn script(body: &str, args: &[&str]) -> Command {
    let mut c = Command::new("unshare");
    c.args(["-rn", "--", "sh", "-c"])
        .arg(format!("{SETUP} || exit 97\n{body}"))
        .arg("netns-script")
        .args(args);
    c
}

#[test]
fn a_namespace_has_only_loopback_and_it_is_up() {
    let out = script("ip -o link; ip route show table all type multicast", &[])
        .output()
        .expect("unshare -rn must work on this machine (user namespaces)");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let links: Vec<&str> = text.lines().filter(|l| l.contains(": <")).collect();
    assert_eq!(links.len(), 1, "only lo: {text}");
    assert!(
        links[0].contains("lo:") && links[0].contains("UP"),
        "{text}"
    );
    assert!(links[0].contains("MULTICAST"), "{text}");
}
