//! A Foxglove WebSocket client as a viewer is one (protocol `foxglove.sdk.v1`): it reads the
//! server's channel advertisements, subscribes to topics, and decodes the binary message
//! frames (`0x01`, subscription id u32, log time u64, payload; little-endian) of JSON channels.

use std::collections::BTreeMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

/// The subprotocol the client asks for.
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// An advertised channel.
#[derive(Debug, Clone)]
pub struct Channel {
    /// The server's id for it.
    pub id: u64,
    /// Its topic.
    pub topic: String,
    /// Its message encoding (`json` here).
    pub encoding: String,
    /// Its schema's name (`foxglove.Log`, ...).
    pub schema_name: String,
}

/// A connected viewer.
pub struct FoxgloveClient {
    socket: WebSocket<TcpStream>,
    /// Every channel advertised so far, by id.
    pub channels: BTreeMap<u64, Channel>,
    /// The topic of each subscription, by subscription id.
    subscriptions: BTreeMap<u32, String>,
}

impl FoxgloveClient {
    /// Connects to `ws://127.0.0.1:PORT/`, retrying for up to `timeout` while the server
    /// comes up.
    pub fn connect(port: u16, timeout: Duration) -> Result<Self, String> {
        let deadline = Instant::now() + timeout;
        let stream = loop {
            match TcpStream::connect(("127.0.0.1", port)) {
                Ok(s) => break s,
                Err(e) if Instant::now() > deadline => return Err(format!("connect: {e}")),
                Err(_) => std::thread::sleep(Duration::from_millis(50)),
            }
        };
        stream
            .set_read_timeout(Some(Duration::from_millis(200)))
            .map_err(|e| e.to_string())?;
        let mut request = format!("ws://127.0.0.1:{port}/")
            .into_client_request()
            .map_err(|e| e.to_string())?;
        request.headers_mut().insert(
            "sec-websocket-protocol",
            HeaderValue::from_static(SUBPROTOCOL),
        );
        let (socket, response) =
            tungstenite::client(request, stream).map_err(|e| format!("handshake: {e}"))?;
        let agreed = response
            .headers()
            .get("sec-websocket-protocol")
            .and_then(|v| v.to_str().ok());
        if agreed != Some(SUBPROTOCOL) {
            return Err(format!("the server agreed to {agreed:?}"));
        }
        Ok(Self {
            socket,
            channels: BTreeMap::new(),
            subscriptions: BTreeMap::new(),
        })
    }

    /// Reads one frame within `timeout`: text frames update the channel table, binary message
    /// frames are returned as (topic, payload).
    fn read(&mut self, timeout: Duration) -> Option<Frame> {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            match self.socket.read() {
                Ok(Message::Text(t)) => {
                    let v: Value = serde_json::from_str(t.as_str()).ok()?;
                    if v["op"] == "advertise" {
                        for c in v["channels"].as_array().into_iter().flatten() {
                            let channel = Channel {
                                id: c["id"].as_u64().unwrap_or(0),
                                topic: c["topic"].as_str().unwrap_or("").to_owned(),
                                encoding: c["encoding"].as_str().unwrap_or("").to_owned(),
                                schema_name: c["schemaName"].as_str().unwrap_or("").to_owned(),
                            };
                            self.channels.insert(channel.id, channel);
                        }
                    }
                    return Some(Frame::Control);
                }
                Ok(Message::Binary(b)) if b.len() >= 13 && b[0] == 0x01 => {
                    // Bytes 5..13 are the log time, which these tests do not need.
                    let sub = u32::from_le_bytes(b[1..5].try_into().ok()?);
                    let topic = self.subscriptions.get(&sub).cloned().unwrap_or_default();
                    return Some(Frame::Message(topic, b[13..].to_vec()));
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(_) => return None,
            }
        }
        None
    }

    /// Waits until every one of `topics` is advertised (up to `timeout`).
    pub fn wait_for_channels(&mut self, topics: &[&str], timeout: Duration) -> Result<(), String> {
        let deadline = Instant::now() + timeout;
        loop {
            let missing: Vec<&&str> = topics
                .iter()
                .filter(|t| !self.channels.values().any(|c| c.topic == **t))
                .collect();
            if missing.is_empty() {
                return Ok(());
            }
            if Instant::now() > deadline {
                return Err(format!("not advertised: {missing:?}"));
            }
            self.read(Duration::from_millis(200));
        }
    }

    /// Subscribes to `topics` (each must be advertised).
    pub fn subscribe(&mut self, topics: &[&str]) -> Result<(), String> {
        let mut subscriptions = Vec::new();
        for topic in topics {
            let channel = self
                .channels
                .values()
                .find(|c| c.topic == *topic)
                .ok_or_else(|| format!("{topic} is not advertised"))?;
            let id = self.subscriptions.len() as u32 + 1;
            self.subscriptions.insert(id, (*topic).to_owned());
            subscriptions.push(json!({ "id": id, "channelId": channel.id }));
        }
        let request = json!({ "op": "subscribe", "subscriptions": subscriptions });
        self.socket
            .send(Message::text(request.to_string()))
            .map_err(|e| format!("subscribe: {e}"))
    }

    /// Reads for `duration`; how many messages arrived (on any subscribed topic).
    pub fn count_messages(&mut self, duration: Duration) -> u64 {
        let deadline = Instant::now() + duration;
        let mut n = 0;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.read(left) {
                Some(Frame::Message(..)) => n += 1,
                Some(Frame::Control) => {}
                None => break,
            }
        }
        n
    }

    /// Closes the connection with the WebSocket closing handshake, as a viewer that is shut
    /// does.
    pub fn close(mut self) {
        let _ = self.socket.close(None);
        let _ = self.socket.flush();
    }

    /// The first JSON message on `topic` for which `wanted` holds, within `timeout`.
    pub fn message_where(
        &mut self,
        topic: &str,
        timeout: Duration,
        mut wanted: impl FnMut(&Value) -> bool,
    ) -> Option<Value> {
        let deadline = Instant::now() + timeout;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            if let Some(Frame::Message(t, payload)) = self.read(left)
                && t == topic
                && let Ok(v) = serde_json::from_slice::<Value>(&payload)
                && wanted(&v)
            {
                return Some(v);
            }
        }
        None
    }
}

/// One frame from the server.
enum Frame {
    /// A text (JSON) control message (the channel table is updated from it).
    Control,
    /// A message on a subscribed topic: topic, payload.
    Message(String, Vec<u8>),
}
