//! Ablation arms (ARCHITECTURE "Ablation arms"): each is server configuration or an agent option,
//! never a code fork. `full` is the default configuration; `no_lift` ranges objects with the
//! model's own distance instead of the lift (`[lift] range_source = "model"`); `no_platform_model`
//! sends the target itself instead of the controller model's prediction (`[motion]
//! controller_model = "null"`); `naive` is both. The agent-side arms: `model_metric` (the agent
//! answers with its own cube where the model put the object, on the `no_lift` server) and
//! `no_tools` (no explore / expand_vocab / verify_present).
//!
//! An arm's server configuration is the user's `--config` file (if any) with the arm's overrides
//! merged over it, written to `OUT/arms/<arm>.toml` and passed to `serve --config`.

use std::path::{Path, PathBuf};

use crate::eval::agent::session::AgentOptions;

/// Every arm, in the order the report lists them.
pub const ARM_NAMES: [&str; 6] = [
    "full",
    "no_lift",
    "no_platform_model",
    "naive",
    "model_metric",
    "no_tools",
];

/// The arm every other is compared with.
pub const BASELINE_ARM: &str = "full";

/// One arm: what it changes on the server and in the agent.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    pub name: String,
    /// Configuration overrides, merged over the user's configuration (sections are tables).
    pub server: toml::Table,
    pub agent: AgentOptions,
}

/// Why an arm list was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ArmError {
    #[error("unknown arm {name:?}; the arms are: {}", ARM_NAMES.join(", "))]
    Unknown { name: String },
    #[error("arm {name:?} is listed twice")]
    Duplicate { name: String },
    #[error("no arms given; the arms are: {}", ARM_NAMES.join(", "))]
    Empty,
}

/// `[section] key = value` as a table of one table.
fn set(table: &mut toml::Table, section: &str, key: &str, value: &str) {
    let entry = table
        .entry(section.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let toml::Value::Table(t) = entry {
        t.insert(key.to_string(), toml::Value::String(value.to_string()));
    }
}

/// The server setting of `no_lift` (the integrator adds `[lift] range_source` to the config; the
/// runner only writes it).
fn no_lift(t: &mut toml::Table) {
    set(t, "lift", "range_source", "model");
}

fn no_platform_model(t: &mut toml::Table) {
    set(t, "motion", "controller_model", "null");
}

/// The arm called `name`.
pub fn arm(name: &str) -> Result<Arm, ArmError> {
    let mut server = toml::Table::new();
    let mut agent = AgentOptions::default();
    match name {
        "full" => {}
        "no_lift" => no_lift(&mut server),
        "no_platform_model" => no_platform_model(&mut server),
        "naive" => {
            no_lift(&mut server);
            no_platform_model(&mut server);
        }
        "model_metric" => {
            no_lift(&mut server);
            agent.model_metric = true;
        }
        "no_tools" => agent.no_tools = true,
        _ => {
            return Err(ArmError::Unknown {
                name: name.to_string(),
            });
        }
    }
    Ok(Arm {
        name: name.to_string(),
        server,
        agent,
    })
}

/// A comma-separated arm list (`full,no_platform_model`), in the order given.
pub fn parse_arms(list: &str) -> Result<Vec<Arm>, ArmError> {
    let mut out: Vec<Arm> = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if out.iter().any(|a| a.name == name) {
            return Err(ArmError::Duplicate {
                name: name.to_string(),
            });
        }
        out.push(arm(name)?);
    }
    if out.is_empty() {
        return Err(ArmError::Empty);
    }
    Ok(out)
}

/// Merge `over` into `base`: tables merge key by key, anything else replaces.
pub fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The arm's server configuration: `user` (the `--config` file's table) with the arm's overrides.
pub fn server_config(user: Option<&toml::Table>, arm: &Arm) -> toml::Table {
    let mut t = user.cloned().unwrap_or_default();
    merge(&mut t, &arm.server);
    t
}

/// Read a configuration file as a TOML table (not validated against `Config`: the server does).
pub fn read_table(path: &Path) -> anyhow::Result<toml::Table> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
    toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// The file an arm's configuration is written to under `out`.
pub fn config_path(out: &Path, arm: &str) -> PathBuf {
    out.join("arms").join(format!("{arm}.toml"))
}

/// Write the arm's configuration to `OUT/arms/<arm>.toml`; returns the path.
pub fn write_config(out: &Path, user: Option<&toml::Table>, arm: &Arm) -> anyhow::Result<PathBuf> {
    let path = config_path(out, &arm.name);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let text = format!(
        "# Server configuration of arm {} (written by `eval`).\n{}",
        arm.name,
        toml::to_string(&server_config(user, arm))?
    );
    std::fs::write(&path, text).map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn get<'a>(t: &'a toml::Table, section: &str, key: &str) -> Option<&'a toml::Value> {
        t.get(section)?.as_table()?.get(key)
    }

    #[test]
    fn every_arm_sets_what_the_design_says() {
        let full = arm("full").unwrap();
        assert!(full.server.is_empty());
        assert_eq!(full.agent, AgentOptions::default());
        let npm = arm("no_platform_model").unwrap();
        assert_eq!(
            get(&npm.server, "motion", "controller_model").and_then(|v| v.as_str()),
            Some("null")
        );
        assert!(get(&npm.server, "lift", "range_source").is_none());
        let naive = arm("naive").unwrap();
        assert_eq!(
            get(&naive.server, "motion", "controller_model").and_then(|v| v.as_str()),
            Some("null")
        );
        assert_eq!(
            get(&naive.server, "lift", "range_source").and_then(|v| v.as_str()),
            Some("model")
        );
        let mm = arm("model_metric").unwrap();
        assert!(mm.agent.model_metric && !mm.agent.no_tools);
        assert_eq!(
            get(&mm.server, "lift", "range_source").and_then(|v| v.as_str()),
            Some("model")
        );
        let nt = arm("no_tools").unwrap();
        assert!(nt.agent.no_tools && nt.server.is_empty());
        for name in ARM_NAMES {
            assert_eq!(arm(name).unwrap().name, name);
        }
    }

    #[test]
    fn an_unknown_arm_names_the_known_ones() {
        let e = parse_arms("full,no_lidar").unwrap_err();
        let text = e.to_string();
        assert!(text.contains("no_lidar"), "{text}");
        for name in ARM_NAMES {
            assert!(text.contains(name), "{text}");
        }
        assert_eq!(
            parse_arms("full, full").unwrap_err(),
            ArmError::Duplicate {
                name: "full".into()
            }
        );
        assert_eq!(parse_arms(" , ").unwrap_err(), ArmError::Empty);
        let arms = parse_arms("no_platform_model, full").unwrap();
        assert_eq!(arms[0].name, "no_platform_model");
        assert_eq!(arms[1].name, "full");
    }

    #[test]
    fn the_arm_overrides_the_users_file_and_keeps_the_rest() {
        let user: toml::Table = toml::from_str(
            "[motion]\ncontroller_model = \"cmu\"\nreach_m = 0.2\n[budget]\nquestion_s = 300.0\n",
        )
        .unwrap();
        let t = server_config(Some(&user), &arm("naive").unwrap());
        assert_eq!(
            get(&t, "motion", "controller_model").and_then(|v| v.as_str()),
            Some("null")
        );
        assert_eq!(
            get(&t, "motion", "reach_m").and_then(|v| v.as_float()),
            Some(0.2)
        );
        assert_eq!(
            get(&t, "budget", "question_s").and_then(|v| v.as_float()),
            Some(300.0)
        );
        assert_eq!(
            get(&t, "lift", "range_source").and_then(|v| v.as_str()),
            Some("model")
        );
        // `full` leaves the user's file as it is.
        assert_eq!(server_config(Some(&user), &arm("full").unwrap()), user);
    }

    #[test]
    fn the_written_config_of_no_platform_model_is_a_config_the_server_loads() {
        let dir = std::env::temp_dir().join(format!("eval-arms-{}", std::process::id()));
        let p = write_config(&dir, None, &arm("no_platform_model").unwrap()).unwrap();
        assert_eq!(p, dir.join("arms").join("no_platform_model.toml"));
        let c = crate::config::Config::load(&p).unwrap();
        assert_eq!(
            c.motion.controller_model,
            crate::motion::params::ControllerArm::Null
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
