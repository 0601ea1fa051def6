//! The `embodied-nav-mcp` command line. stdout is reserved for the MCP channel of `serve`; every
//! log line goes to stderr through `tracing`.

use clap::{Parser, Subcommand};

use embodied_nav_mcp::sim;

#[derive(Parser)]
#[command(
    name = "embodied-nav-mcp",
    version,
    about = "MCP tool server for vision-language robot navigation, with an embedded simulator of the CMU VLA challenge platform"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The simulated challenge platform: import, generate, render, top-down maps, drive.
    #[command(subcommand)]
    Sim(sim::cli::SimCommand),
    /// Benchmarks that print figures (render, lidar sweep, terrain update, episode).
    Bench(sim::cli::BenchArgs),
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(cmd) => sim::cli::run(cmd),
        Command::Bench(args) => sim::cli::bench(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
