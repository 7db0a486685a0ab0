//! `track --serve` through the binary, from a Foxglove WebSocket client built on
//! `tungstenite` (a WebSocket implementation nobody here wrote: it checks the server's
//! handshake, the subprotocol it answers and its framing): a viewer subscribes to a stream
//! being tracked, receives the installation and the estimates, disconnects mid-stream
//! without a goodbye, a second viewer connects, receives the latched installation at once
//! and the estimates from then on, and the JSON lines of the run equal those of the same
//! recording tracked without the live view, byte for byte.

mod common;

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use serde_json::{Value, json};
use tungstenite::{ClientRequestBuilder, Message, WebSocket};

const SUBPROTOCOL: &str = "foxglove.websocket.v1";

fn fixtures() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../python/tests/fixtures")
}

/// A viewer: the socket, the channel ids by topic from `advertise`.
struct Viewer {
    ws: WebSocket<TcpStream>,
    channels: HashMap<String, u64>,
}

impl Viewer {
    /// Connects with the subprotocol and reads `serverInfo` and `advertise`.
    fn connect(addr: SocketAddr) -> Self {
        let stream = TcpStream::connect(addr).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(60)))
            .unwrap();
        let uri: tungstenite::http::Uri = format!("ws://{addr}/").parse().unwrap();
        let request = ClientRequestBuilder::new(uri).with_sub_protocol(SUBPROTOCOL);
        let (ws, response) = tungstenite::client(request, stream).unwrap();
        assert_eq!(
            response.headers()["sec-websocket-protocol"],
            SUBPROTOCOL,
            "{response:?}"
        );
        let mut v = Self {
            ws,
            channels: HashMap::new(),
        };
        let info = v.text();
        assert_eq!(info["op"], "serverInfo", "{info}");
        assert_eq!(info["name"], "ultrapose track", "{info}");
        let advertise = v.text();
        assert_eq!(advertise["op"], "advertise", "{advertise}");
        for c in advertise["channels"].as_array().unwrap() {
            assert_eq!(c["encoding"], "json", "{c}");
            assert!(
                c["schemaName"].as_str().is_some_and(|s| !s.is_empty()),
                "{c}"
            );
            v.channels.insert(
                c["topic"].as_str().unwrap().to_string(),
                c["id"].as_u64().unwrap(),
            );
        }
        v
    }

    fn text(&mut self) -> Value {
        match self.ws.read().unwrap() {
            Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
            other => panic!("expected a text message, got {other:?}"),
        }
    }

    /// Subscribes to `topics`, subscription id = 100 + the topic's place in `topics`.
    fn subscribe(&mut self, topics: &[&str]) {
        let subscriptions: Vec<Value> = topics
            .iter()
            .enumerate()
            .map(|(i, t)| json!({"id": 100 + i, "channelId": self.channels[*t]}))
            .collect();
        let m = json!({"op": "subscribe", "subscriptions": subscriptions});
        self.ws.send(Message::text(m.to_string())).unwrap();
    }

    /// The next message-data message: (subscription id, time ns, JSON).
    fn message(&mut self) -> (u32, u64, Value) {
        loop {
            match self.ws.read().unwrap() {
                Message::Binary(b) => {
                    assert!(b.len() > 13 && b[0] == 0x01, "{b:?}");
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                    let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
                    return (sub, t, serde_json::from_slice(&b[13..]).unwrap());
                }
                Message::Ping(_) | Message::Pong(_) => {}
                other => panic!("expected a binary message, got {other:?}"),
            }
        }
    }
}

/// Writes `lines` to the tracker's standard input.
fn feed(stdin: &mut ChildStdin, lines: &[&str]) {
    for l in lines {
        writeln!(stdin, "{l}").unwrap();
    }
    stdin.flush().unwrap();
}

fn xyz(v: &Value) -> [f64; 3] {
    ["x", "y", "z"].map(|k| v[k].as_f64().unwrap())
}

/// The time of `t` s in ns, as the log stamps it.
fn ns(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// Reads estimates (subscription 101) until `n` have arrived; checks that the times rise.
fn estimates(v: &mut Viewer, n: usize) -> Vec<(u64, [f64; 3])> {
    let mut out: Vec<(u64, [f64; 3])> = Vec::new();
    while out.len() < n {
        let (sub, t, m) = v.message();
        if sub == 101 {
            assert_eq!(m["frame_id"], "base", "{m}");
            if let Some(&(last, _)) = out.last() {
                assert!(t > last, "{t} after {last}");
            }
            out.push((t, xyz(&m["pose"]["position"])));
        } else {
            assert_eq!(sub, 100, "{m}");
        }
    }
    out
}

#[test]
fn a_viewer_follows_a_stream_leaves_mid_stream_and_another_joins_without_changing_the_output() {
    let d = common::TempDir::new("track-serve");
    let fx = fixtures();
    let (mics, reference) = (fx.join("mics.toml"), fx.join("ref.toml"));
    let text = std::fs::read_to_string(fx.join("measurements.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() > 280);
    let plain = d.join("plain.jsonl");
    let o = common::ultrapose(&[
        "track",
        "--mics",
        mics.to_str().unwrap(),
        "--reference",
        reference.to_str().unwrap(),
        "--input",
        fx.join("measurements.csv").to_str().unwrap(),
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let live = d.join("live.jsonl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .args(["track", "--mics"])
        .arg(&mics)
        .arg("--reference")
        .arg(&reference)
        .args(["--input", "-", "--format", "csv", "--out"])
        .arg(&live)
        .args(["--serve", "127.0.0.1:0"])
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let reader = std::thread::spawn(move || {
        for l in stderr.lines() {
            if tx.send(l.unwrap()).is_err() {
                break;
            }
        }
    });
    // The run (and with it the live view) starts once the input's format line and column
    // header have been read: no record yet.
    assert!(lines[0].starts_with("# ultrapose-measurements") && lines[1].starts_with("time_s,"));
    feed(&mut stdin, &lines[..2]);
    let mut said = Vec::new();
    let addr: SocketAddr = loop {
        let l = rx.recv_timeout(Duration::from_secs(60)).unwrap();
        said.push(l.clone());
        if let Some(rest) = l.strip_prefix("live view on ws://") {
            break rest.split_whitespace().next().unwrap().parse().unwrap();
        }
    };
    assert!(addr.ip().is_loopback());

    // The first viewer subscribes before any record, then the stream's first third flows.
    let topics = ["/scene/installation", "/estimate/pose"];
    let mut a = Viewer::connect(addr);
    for t in [
        "/scene/rays",
        "/scene/ellipsoid",
        "/plot/channels",
        "/log",
        "/summary",
    ] {
        assert!(a.channels.contains_key(t), "{t}: {:?}", a.channels);
    }
    a.subscribe(&topics);
    std::thread::sleep(Duration::from_millis(500));
    feed(&mut stdin, &lines[2..100]);
    let first = estimates(&mut a, 20);
    // Gone without a close frame, while the stream goes on.
    drop(a);
    feed(&mut stdin, &lines[100..180]);

    // The second viewer gets the installation at once (before any further record), then
    // the estimates of the records that follow.
    let mut b = Viewer::connect(addr);
    b.subscribe(&topics);
    let (sub, _, scene) = b.message();
    assert_eq!(sub, 100, "{scene}");
    let names: Vec<&str> = scene["entities"][0]["texts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["text"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["M1", "M2", "M3", "R1"]);
    std::thread::sleep(Duration::from_millis(500));
    feed(&mut stdin, &lines[180..]);
    let second = estimates(&mut b, 20);
    assert!(second[0].0 > first[first.len() - 1].0);
    drop(stdin);
    let status = child.wait().unwrap();
    reader.join().unwrap();
    said.extend(rx.try_iter());
    let said = said.join("\n");
    assert!(status.success(), "{said}");
    assert!(said.contains("live view: 2 viewer connection(s)"), "{said}");

    // The run's output is that of the run without the live view, and what the viewers saw
    // are its positions at its times.
    let out = std::fs::read_to_string(&live).unwrap();
    assert_eq!(out, std::fs::read_to_string(&plain).unwrap());
    let by_time: HashMap<u64, [f64; 3]> = out
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|l| l.get("position_m").is_some())
        .map(|l| {
            let p = common::floats(&l["position_m"]);
            (ns(l["time_s"].as_f64().unwrap()), [p[0], p[1], p[2]])
        })
        .collect();
    for (t, p) in first.iter().chain(&second) {
        assert_eq!(by_time.get(t), Some(p), "at {t} ns");
    }
}
