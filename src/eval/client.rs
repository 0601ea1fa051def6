//! An MCP client over a child process's stdio: launches `embodied-nav-mcp serve ...` and speaks
//! MCP to it through rmcp, as any agent would.

use std::path::Path;
use std::process::Stdio;

use anyhow::Context;
use rmcp::model::{CallToolRequestParams, CallToolResult, ContentBlock};
use rmcp::service::RunningService;
use rmcp::{RoleClient, ServiceExt};
use serde_json::Value;

/// A served child process and the client connected to it.
pub struct SpawnedServer {
    pub client: RunningService<RoleClient, ()>,
    pub child: tokio::process::Child,
}

impl SpawnedServer {
    /// Launch `binary` with `args` (e.g. `["serve", "--sim", scene]`) and connect.
    pub async fn launch(binary: &Path, args: &[String]) -> anyhow::Result<SpawnedServer> {
        let mut command = tokio::process::Command::new(binary);
        command.args(args);
        Self::launch_command(command)
            .await
            .with_context(|| format!("launching {}", binary.display()))
    }

    /// Launch a prepared command whose stdio is the server's (e.g. the server inside a private
    /// network namespace, `unshare -rn ... exec embodied-nav-mcp serve --ros`) and connect.
    pub async fn launch_command(
        mut command: tokio::process::Command,
    ) -> anyhow::Result<SpawnedServer> {
        let mut child = command
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .kill_on_drop(true)
            .spawn()
            .context("spawning the server")?;
        let stdout = child.stdout.take().context("child stdout")?;
        let stdin = child.stdin.take().context("child stdin")?;
        let client = ().serve((stdout, stdin)).await.context("MCP initialisation")?;
        Ok(SpawnedServer { client, child })
    }

    /// Call a tool with JSON arguments.
    pub async fn call(&self, tool: &str, arguments: Value) -> anyhow::Result<CallToolResult> {
        let mut p = CallToolRequestParams::new(tool.to_string());
        if let Value::Object(m) = arguments {
            p = p.with_arguments(m);
        }
        Ok(self.client.call_tool(p).await?)
    }

    /// The text of a resource (`nav://status`, `nav://graph`, `nav://question`).
    pub async fn read_text(&self, uri: &str) -> anyhow::Result<String> {
        let r = self
            .client
            .read_resource(rmcp::model::ReadResourceRequestParams::new(uri))
            .await?;
        let text = r
            .contents
            .iter()
            .filter_map(|c| match c {
                rmcp::model::ResourceContents::TextResourceContents { text, .. } => {
                    Some(text.as_str())
                }
                _ => None,
            })
            .collect::<Vec<_>>()
            .join("");
        Ok(text)
    }

    /// A JSON resource, parsed.
    pub async fn read_json(&self, uri: &str) -> anyhow::Result<Value> {
        Ok(serde_json::from_str(&self.read_text(uri).await?)?)
    }

    /// Close stdin and wait for the server to exit.
    pub async fn shutdown(self) -> anyhow::Result<std::process::ExitStatus> {
        let SpawnedServer { client, mut child } = self;
        client.cancel().await.ok();
        Ok(child.wait().await?)
    }
}

/// The text of a result's text blocks, joined.
pub fn result_text(r: &CallToolResult) -> String {
    r.content
        .iter()
        .filter_map(|c| c.as_text().map(|t| t.text.clone()))
        .collect::<Vec<_>>()
        .join("\n")
}

/// How many image blocks a result carries.
pub fn image_count(r: &CallToolResult) -> usize {
    r.content
        .iter()
        .filter(|c| matches!(c, ContentBlock::Image(_)))
        .count()
}
