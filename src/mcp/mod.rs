//! The face of the server: an MCP tool server over stdio (rmcp) with the ten handle-typed tools,
//! refusals as `isError` results, resources (`nav://question`, `nav://graph`, `nav://panorama`) and
//! the `challenge` prompt. Only this module derives `JsonSchema` for tool arguments and results.
//!
//! [`server::NavServer`] parses arguments inside the handler (so a bad argument is a result the model
//! can correct), then calls the navigation core ([`crate::nav::Navigator`]), which does the work,
//! and shapes its outcomes ([`results`]) and errors ([`refusal`]) into tool results.

pub mod args;
pub mod refusal;
pub mod results;
pub mod schemas;
pub mod server;
pub mod tools;

/// Serve over stdio until the client closes stdin or the process gets SIGTERM; then the robot is
/// left holding position (a waypoint at its current pose) before returning.
pub async fn serve_stdio(server: server::NavServer) -> anyhow::Result<()> {
    use rmcp::ServiceExt;
    let navigator = server.navigator();
    let shutdown = server.shutdown_flag();
    let running = server.serve(rmcp::transport::stdio()).await?;
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
    tokio::select! {
        r = running.waiting() => { r?; }
        _ = term.recv() => { tracing::info!("SIGTERM: holding position and exiting"); }
    }
    // A motion call in flight holds the navigator: the flag makes it stop the robot and return.
    shutdown.store(true, std::sync::atomic::Ordering::SeqCst);
    let mut s = navigator.lock().await;
    tokio::task::block_in_place(|| s.hold_position());
    Ok(())
}
