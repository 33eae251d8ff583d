//! `ctl run --live`: the run's channels served on a Foxglove WebSocket server on localhost
//! (the `foxglove` crate's server, subprotocol `foxglove.sdk.v1`), so Foxglove shows the
//! run as it happens. Every channel and message of the [`super::Recorder`] is mirrored with the
//! same JSON encoding and JSON Schema as in `run.mcap`; log times are simulated time (ns).

use super::recorder::Mirror;
use super::LogError;
use std::sync::Arc;

/// A live Foxglove WebSocket server mirroring a recorder.
pub struct LiveServer {
    context: Arc<foxglove::Context>,
    handle: Option<foxglove::WebSocketServerHandle>,
    channels: Vec<Option<Arc<foxglove::RawChannel>>>,
    port: u16,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("port", &self.port)
            .finish()
    }
}

impl LiveServer {
    /// Starts a server on `127.0.0.1:port` (0: any free port).
    pub fn start(port: u16) -> Result<Self, LogError> {
        let context = foxglove::Context::new();
        let handle = foxglove::WebSocketServer::new()
            .name("ctl")
            .context(&context)
            .bind("127.0.0.1", port)
            .start_blocking()
            .map_err(|e| LogError::Options(format!("live server: {e}")))?;
        let port = handle.port();
        Ok(Self {
            context,
            handle: Some(handle),
            channels: Vec::new(),
            port,
        })
    }

    /// The port the server listens on.
    pub fn port(&self) -> u16 {
        self.port
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
    }
}

impl Mirror for LiveServer {
    fn advertise(&mut self, slot: usize, topic: &str, schema_name: &str, schema: &[u8]) {
        let ch = self
            .context
            .channel_builder(topic)
            .message_encoding("json")
            .schema(foxglove::Schema::new(
                schema_name,
                "jsonschema",
                schema.to_vec(),
            ))
            .build_raw()
            .ok();
        if self.channels.len() <= slot {
            self.channels.resize(slot + 1, None);
        }
        self.channels[slot] = ch;
    }

    fn message(&mut self, slot: usize, t_ns: u64, data: &[u8]) {
        if let Some(Some(ch)) = self.channels.get(slot) {
            ch.log_with_meta(
                data,
                foxglove::PartialMetadata {
                    log_time: Some(t_ns),
                },
            );
        }
    }
}
