//! `embodied-nav-mcp eval`: run a corpus (`eval --corpus DIR --out DIR ...`), join shards
//! (`eval merge`), rewrite the report (`eval report`). Reports go to files under `--out`; progress
//! and the wall time go to stderr.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::eval::agent::AgentKind;
use crate::eval::runner::{self, RunParams, Shard};

/// `eval`: without a subcommand, run episodes.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct EvalArgs {
    #[command(subcommand)]
    pub command: Option<EvalCommand>,
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// Join the output folders of `--shard` runs into one and write its report.
    Merge(MergeArgs),
    /// Rewrite report.md, episodes.csv and summary.png from the episodes already in --out.
    Report(ReportArgs),
    /// Read questions one a line on stdin; print the scripted agent's parse of each as one JSON
    /// line (the plan, or `{"error": ...}`); counts on stderr.
    Parse,
    /// Generate a corpus from scene geometry, deterministically from a seed (docs/corpus.md).
    Generate(crate::eval::corpus::generate::GenerateArgs),
}

/// Run every (question, arm, repeat) of a corpus as an episode of `serve --sim`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The corpus folder (one JSON file per scene, docs/corpus.md).
    #[arg(long, value_name = "DIR", required = true)]
    pub corpus: Option<PathBuf>,
    /// The agent: `scripted` (the grammar agent) or `llm` (a language model over its API).
    #[arg(long, default_value = "scripted")]
    pub agent: String,
    /// `--agent llm`: the model name the API knows.
    #[arg(long)]
    pub model: Option<String>,
    /// `--agent llm`: `anthropic` (Messages API, the default) or `openai` (chat completions).
    #[arg(long, value_name = "DIALECT")]
    pub llm_dialect: Option<String>,
    /// `--agent llm`: the API's base URL (default https://api.anthropic.com).
    #[arg(long, value_name = "URL")]
    pub llm_base_url: Option<String>,
    /// `--agent llm`: the environment variable holding the API key (`none`: no key).
    #[arg(long, value_name = "VAR")]
    pub llm_key_env: Option<String>,
    /// `--agent llm`: the most model turns an episode may take.
    #[arg(long, value_name = "N")]
    pub llm_max_turns: Option<u32>,
    /// Comma-separated arms: full, no_lift, no_platform_model, naive, model_metric, no_tools.
    #[arg(long, default_value = "full")]
    pub arms: String,
    /// Episodes of each question and arm, on different seeds.
    #[arg(long, default_value_t = 1)]
    pub repeats: u32,
    /// The run's seed (each episode's is derived from it, the question and the repeat).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (episodes, traces, PNGs, report); a run into a folder resumes it.
    #[arg(long, value_name = "DIR", required = true)]
    pub out: Option<PathBuf>,
    /// Episodes at once (default: the available cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run one slice K/N of the episode list (K from 1); join slices with `eval merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// The servers' configuration (TOML); each arm's overrides are merged over it, and its
    /// `[score]` section sets how episodes are scored.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Do not draw a top-down PNG per episode.
    #[arg(long)]
    pub no_png: bool,
    /// Record each episode to `OUT/mcap/<episode>.mcap` (ROS 2 profile: sensors decimated as
    /// `[record]` says, every output, the tool calls), for Foxglove or `serve --replay`.
    #[arg(long)]
    pub record: bool,
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The merged folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The shards' output folders.
    #[arg(value_name = "SHARD_DIR", required = true)]
    pub shards: Vec<PathBuf>,
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The output folder of a run.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// The agent the run arguments name.
pub fn parse_agent(a: &RunArgs) -> anyhow::Result<AgentKind> {
    match a.agent.as_str() {
        "scripted" => Ok(AgentKind::Scripted),
        "llm" => {
            let mut p = crate::eval::agent::llm::LlmParams::default();
            if let Some(d) = &a.llm_dialect {
                p.dialect = match d.as_str() {
                    "anthropic" => crate::config::VlmDialect::Anthropic,
                    "openai" => crate::config::VlmDialect::Openai,
                    other => anyhow::bail!(
                        "unknown --llm-dialect {other:?}; the dialects are: anthropic, openai"
                    ),
                };
            }
            if let Some(m) = &a.model {
                p.model = m.clone();
            }
            if let Some(u) = &a.llm_base_url {
                p.base_url = u.clone();
            }
            if let Some(k) = &a.llm_key_env {
                p.api_key_env = (k != "none").then(|| k.clone());
            }
            if let Some(n) = a.llm_max_turns {
                p.max_turns = n;
            }
            Ok(AgentKind::Llm(p))
        }
        other => anyhow::bail!("unknown agent {other:?}; the agents are: scripted, llm"),
    }
}

/// Run `eval`, launching `binary` as the server.
pub fn run_with_binary(args: EvalArgs, binary: PathBuf) -> anyhow::Result<()> {
    match args.command {
        Some(EvalCommand::Merge(m)) => {
            let n = runner::merge(&m.out, &m.shards)?;
            eprintln!(
                "merged {n} episodes from {} shards into {}; report: {}",
                m.shards.len(),
                m.out.display(),
                m.out.join("report.md").display()
            );
            Ok(())
        }
        Some(EvalCommand::Parse) => {
            let (ok, bad) = crate::eval::agent::parse::parse_lines(
                std::io::stdin().lock(),
                std::io::stdout().lock(),
            )?;
            eprintln!("{ok} parsed, {bad} not parsed");
            Ok(())
        }
        Some(EvalCommand::Generate(g)) => crate::eval::corpus::generate::run(&g),
        Some(EvalCommand::Report(r)) => {
            let n = super::report::write_report(&r.out)?;
            eprintln!(
                "report of {n} episodes: {}",
                r.out.join("report.md").display()
            );
            Ok(())
        }
        None => {
            let a = args.run;
            let agent = parse_agent(&a)?;
            let (Some(corpus), Some(out)) = (a.corpus, a.out) else {
                anyhow::bail!("eval needs --corpus DIR and --out DIR");
            };
            let jobs = a.jobs.unwrap_or_else(|| {
                std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
            });
            anyhow::ensure!(jobs >= 1, "--jobs must be at least 1");
            let params = RunParams {
                binary,
                corpus,
                agent,
                arms: super::arms::parse_arms(&a.arms)?,
                repeats: a.repeats,
                seed: a.seed,
                out: out.clone(),
                jobs,
                shard: a.shard,
                config: a.config,
                progress: true,
                pngs: !a.no_png,
                record: a.record,
            };
            let s = runner::run(&params)?;
            eprintln!(
                "{} episodes ({} in this shard): {} run, {} already done, {} failed; {} s wall with {} jobs; report: {}",
                s.planned,
                s.in_shard,
                s.ran,
                s.skipped,
                s.failed,
                s.wall_s,
                s.jobs,
                out.join("report.md").display()
            );
            Ok(())
        }
    }
}

/// Run `eval` with this executable as the server.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    let binary = std::env::current_exe()?;
    run_with_binary(args, binary)
}
