//! `spg run --connect`: the recording streamed to a real rerun gRPC server — the `rerun` CLI of
//! the pip package `rerun-sdk==0.36.3` (`rerun --save FILE --port N` accepts SDK connections
//! and writes what arrives to FILE) — holds the same entities and rows as the file; a viewer
//! that is absent or goes away neither stops nor changes the run.
//!
//! The CLI must be on `PATH` (or named by `SPG_RERUN_CLI`): `.ci/run` installs it. Without it
//! these tests fail and say so.

mod common;

use std::collections::BTreeMap;
use std::net::{TcpListener, TcpStream};
use std::os::unix::process::CommandExt as _;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::*;

/// The tests take turns: a port one test found free could otherwise be the one another test's
/// server is about to listen on, and a run meant for nobody would stream into that server.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// A `rerun --save` server in its own process group (the pip `rerun` is a Python launcher
/// with the viewer binary as its child), stopped with the group when dropped.
struct Server {
    child: Child,
    port: u16,
}

/// The rerun CLI.
fn cli() -> String {
    std::env::var("SPG_RERUN_CLI").unwrap_or_else(|_| "rerun".into())
}

/// `rerun rrd verify` on a recording: rerun 0.36.3 loads and interprets every chunk. Footers are
/// not checked: the workbench writes a stream without the optional random-access footer
/// (its byte order is not reproducible), as rerun's own SDK streams are.
fn verify(path: &Path) {
    let o = Command::new(cli())
        .args(["rrd", "verify", "--check-footers", "false"])
        .arg(path)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}: {}{}",
        path.display(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

impl Server {
    fn start(save: &Path) -> Server {
        let cli = cli();
        let port = free_port();
        let child = Command::new(&cli)
            .args([
                "--save",
                save.to_str().unwrap(),
                "--port",
                &port.to_string(),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .unwrap_or_else(|e| {
                panic!(
                    "cannot start `{cli}` ({e}): the live-viewer tests need the rerun CLI of \
                     `pip install rerun-sdk==0.36.3` on PATH (or SPG_RERUN_CLI)"
                )
            });
        let server = Server { child, port };
        let deadline = Instant::now() + Duration::from_secs(60);
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(Instant::now() < deadline, "the rerun server never listened");
            std::thread::sleep(Duration::from_millis(50));
        }
        server
    }

    fn url(&self) -> String {
        format!("rerun+http://127.0.0.1:{}/proxy", self.port)
    }

    /// Stops the server (the whole process group).
    fn stop(&mut self) {
        let _ = Command::new("sh")
            .args([
                "-c",
                &format!("kill -TERM -{} 2>/dev/null", self.child.id()),
            ])
            .status();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}

/// `spg run SCENE --out OUT --quiet --connect URL`.
fn run_connected(scene: &str, out: &Path, url: &str) -> std::process::Output {
    spg(&[
        "run",
        scene,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--connect",
        url,
    ])
}

/// A port nobody listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn rows(path: &Path) -> BTreeMap<String, usize> {
    spg_record::read_contents(path)
        .unwrap()
        .into_iter()
        .map(|(entity, c)| (entity, c.rows))
        .collect()
}

/// Waits until `saved` holds at least the rows of every entity of `file` (the server writes as
/// messages arrive); returns what it holds then.
fn wait_for(saved: &Path, file: &BTreeMap<String, usize>) -> BTreeMap<String, usize> {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if saved.exists()
            && let Ok(contents) = spg_record::read_contents(saved)
        {
            let live: BTreeMap<String, usize> =
                contents.into_iter().map(|(e, c)| (e, c.rows)).collect();
            if file.iter().all(|(e, n)| live.get(e) >= Some(n)) || Instant::now() > deadline {
                return live;
            }
        }
        assert!(
            Instant::now() < deadline,
            "the server never wrote {}",
            saved.display()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn short_scene(dir: &Path) -> String {
    write_scene(
        dir,
        "live.toml",
        &with_duration(&scene_text("table1_c.toml"), 6.0),
    )
}

#[test]
fn a_live_viewer_receives_what_the_file_holds() {
    let _turn = one_at_a_time();
    let dir = temp_dir("live-viewer");
    let scene = short_scene(&dir);
    let saved = dir.join("received.rrd");
    let server = Server::start(&saved);
    let out = dir.join("out");
    let o = run_connected(&scene, &out, &server.url());
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains(&format!("live viewer {}:", server.url()))
            && stdout.contains("all delivered"),
        "{stdout}"
    );
    assert!(!stdout.contains("dropped"), "{stdout}");
    let file = rows(&out.join("live.rrd"));
    // The documented entities are there: both robots, the paths (one segment per 10 s), the
    // wrench arrows, the series.
    for entity in [
        "/world/robot/physical/link_7",
        "/world/robot/virtual/link_7",
        "/world/path/physical/0",
        "/world/wrench/contact",
        "/world/obstacles/table",
        "/plots/tank",
        "/plots/contact_force",
    ] {
        assert!(
            file.contains_key(entity),
            "the file lacks {entity}: {file:?}"
        );
    }
    verify(&out.join("live.rrd"));
    verify(&out.join("live.rbl"));
    let live = wait_for(&saved, &file);
    for (entity, n) in &file {
        assert_eq!(
            live.get(entity),
            Some(n),
            "{entity}: the viewer got {:?} rows, the file holds {n}",
            live.get(entity)
        );
    }
    // The viewer layout came along (its container and views are blueprint entities).
    assert!(
        live.keys()
            .any(|e| e.starts_with("/container") || e.starts_with("/view")),
        "no blueprint arrived: {:?}",
        live.keys().collect::<Vec<_>>()
    );
    drop(server);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_absent_or_vanishing_viewer_neither_stops_nor_changes_the_run() {
    let _turn = one_at_a_time();
    let dir = temp_dir("live-viewer-gone");
    let scene = short_scene(&dir);
    let plain = dir.join("plain");
    let o = spg(&["run", &scene, "--out", plain.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let expected = std::fs::read(plain.join("live.rrd")).unwrap();

    // Nobody listens: the run finishes, says so, and writes the same file.
    let port = free_port();
    let absent = dir.join("absent");
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let started = Instant::now();
    let o = run_connected(&scene, &absent, &url);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("not all delivered"), "{stdout}");
    assert!(
        started.elapsed() < Duration::from_secs(60),
        "the run waited {:?} for an absent viewer",
        started.elapsed()
    );
    assert!(std::fs::read(absent.join("live.rrd")).unwrap() == expected);

    // The viewer goes away while the run streams to it: the run goes on to its end.
    let long = write_scene(
        &dir,
        "long.toml",
        &with_duration(&scene_text("table1_c.toml"), 40.0),
    );
    let mut server = Server::start(&dir.join("received.rrd"));
    let gone = dir.join("gone");
    let run = Command::new(env!("CARGO_BIN_EXE_spg"))
        .args([
            "run",
            &long,
            "--out",
            gone.to_str().unwrap(),
            "--quiet",
            "--connect",
        ])
        .arg(server.url())
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Stop the server once the run is in its loop (its staged recording exists).
    let deadline = Instant::now() + Duration::from_secs(60);
    while !gone.join(".long.partial.rrd").exists() {
        assert!(Instant::now() < deadline, "the run never started");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    server.stop();
    let o = run.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("scene long: 40.0 s simulated"), "{stdout}");
    let recorded = spg_record::read_series(&gone.join("long.rrd")).unwrap();
    assert_eq!(recorded["/plots/tank"].rows.len(), 40 * 500);
    std::fs::remove_dir_all(&dir).unwrap();
}
