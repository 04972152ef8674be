//! `spg run --connect`: the recording streamed to a real rerun gRPC server — `spg serve`, which
//! runs rerun's own server crate (the server the `rerun --save FILE --port N` CLI runs, same
//! version) and writes what arrives to FILE — holds the same entities and rows as the file; a
//! viewer that is absent or goes away neither stops nor changes the run. Nothing outside the
//! workspace is needed (`.ci/run` also checks the saved file with the rerun CLI).

mod common;

use std::collections::BTreeMap;
use std::io::{BufRead as _, BufReader};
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

/// An `spg serve --save FILE --port 0` server, stopped when dropped.
struct Server {
    child: Child,
    url: String,
    /// Its standard output, kept open until it exits.
    _stdout: BufReader<std::process::ChildStdout>,
}

/// A recording rerun reads back whole: every message decodes and every chunk is interpreted
/// (the workbench writes a stream without the optional random-access footer, as rerun's own
/// SDK streams are).
fn verify(path: &Path) {
    if let Err(e) = spg_record::read_contents(path) {
        panic!("{}: {e}", path.display());
    }
}

impl Server {
    fn start(save: &Path) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_spg"))
            .args(["serve", "--save", save.to_str().unwrap(), "--port", "0"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        // Its first line names the address it listens on.
        let mut line = String::new();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        stdout.read_line(&mut line).unwrap();
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("rerun+http://"))
            .unwrap_or_else(|| panic!("spg serve did not say where it listens: {line:?}"))
            .to_string();
        Server {
            child,
            url,
            _stdout: stdout,
        }
    }

    fn url(&self) -> String {
        self.url.clone()
    }

    /// Stops the server (SIGTERM: it closes its file and exits).
    fn stop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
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
    // A time-out, not a measurement: the run takes a second or two; one that waited for the
    // viewer would never end.
    let run = spawn_spg(&[
        "run",
        &scene,
        "--out",
        absent.to_str().unwrap(),
        "--quiet",
        "--connect",
        &url,
    ]);
    let o = wait_within(
        run,
        Duration::from_secs(60),
        "a run streaming to an absent viewer",
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("not all delivered"), "{stdout}");
    assert!(std::fs::read(absent.join("live.rrd")).unwrap() == expected);

    // The viewer goes away while the run streams to it: the run goes on to its end.
    let long = write_scene(
        &dir,
        "long.toml",
        &with_duration(&scene_text("table1_c.toml"), 15.0),
    );
    let mut server = Server::start(&dir.join("received.rrd"));
    let gone = dir.join("gone");
    let url = server.url();
    let run = spawn_spg(&[
        "run",
        &long,
        "--out",
        gone.to_str().unwrap(),
        "--quiet",
        "--connect",
        &url,
    ]);
    // Stop the server once the run is in its loop (its staged recording exists).
    wait_for_start(&gone, "long");
    std::thread::sleep(Duration::from_millis(300));
    server.stop();
    let o = run.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("scene long: 15.0 s simulated"), "{stdout}");
    let recorded = spg_record::read_series(&gone.join("long.rrd")).unwrap();
    assert_eq!(recorded["/plots/tank"].rows.len(), 15 * 500);
    std::fs::remove_dir_all(&dir).unwrap();
}
