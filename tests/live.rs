//! `ctl run --live`: a real Foxglove WebSocket client (tungstenite, subprotocol
//! `foxglove.sdk.v1`) connects to the run's server on localhost and is advertised the
//! run's channels with their JSON schemas; the run is paced at real time.

use std::io::ErrorKind;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

#[test]
fn live_run_serves_its_channels_to_a_foxglove_client() {
    // A free port on the loopback interface.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let out = tempfile::tempdir().unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_ctl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "run",
            "tasks/cassie_drop.toml",
            "--duration",
            "3",
            "--quiet",
            "--live",
        ])
        .args(["--live-port", &port.to_string(), "--out"])
        .arg(out.path())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let mut socket = loop {
        match tungstenite::connect(request.clone()) {
            Ok((s, _)) => break s,
            Err(_) if start.elapsed() < Duration::from_secs(20) => {
                std::thread::sleep(Duration::from_millis(50))
            }
            Err(e) => {
                let _ = child.kill();
                panic!("no live server on port {port}: {e}");
            }
        }
    };
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = socket.get_mut() {
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    }
    let mut topics = Vec::new();
    while start.elapsed() < Duration::from_secs(20)
        && !topics.iter().any(|t: &String| t == "/state")
    {
        match socket.read() {
            Ok(Message::Text(text)) => {
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                if v["op"] == "advertise" {
                    for ch in v["channels"].as_array().unwrap() {
                        assert_eq!(ch["encoding"], "json");
                        assert_eq!(ch["schemaEncoding"], "jsonschema");
                        topics.push(ch["topic"].as_str().unwrap().to_string());
                    }
                }
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::TimedOut => {}
            Err(e) => panic!("websocket: {e}"),
        }
    }
    let _ = socket.close(None);
    let status = child.wait().unwrap();
    assert!(status.success());
    for t in ["/state", "/tf", "/contacts", "/torque/applied"] {
        assert!(
            topics.iter().any(|x| x == t),
            "{t} not advertised: {topics:?}"
        );
    }
    // Paced at real time: 3 s of simulation took at least ~3 s of wall time.
    assert!(
        start.elapsed() >= Duration::from_millis(2900),
        "{:?}",
        start.elapsed()
    );
}
