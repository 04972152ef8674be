//! Finds rerun's web viewer (the wasm, its JS and its page) for `spg view`.
//!
//! `re_web_viewer_server` 0.36.3 ships the viewer's files in its crate package, but its own
//! code cannot embed them (the package lacks three small files its `include_bytes!` names), so
//! the workspace depends on it with its "external viewer" setting — only so that cargo brings
//! the package — and this script asks cargo where the package is and points
//! `src/view/assets.rs` at its files (`SPG_WEB_VIEWER_DIR`). The viewer is then part of the
//! program: nothing to download or install at run time.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The files `spg view` serves, all in the package's `web_viewer/` folder.
const FILES: [&str; 5] = [
    "index.html",
    "re_viewer.js",
    "re_viewer_bg.wasm",
    "favicon.ico",
    "apple-touch-icon.png",
];

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-changed=../../Cargo.lock");
    match viewer_dir() {
        Ok(dir) => {
            for f in FILES {
                println!("cargo::rerun-if-changed={}", dir.join(f).display());
            }
            println!("cargo::rustc-env=SPG_WEB_VIEWER_DIR={}", dir.display());
        }
        Err(why) => {
            println!(
                "cargo::error=spg-record: cannot find rerun's web viewer files for `spg view`: \
                 {why}"
            );
        }
    }
}

/// The `web_viewer/` folder of the `re_web_viewer_server` package this build resolved.
///
/// Asked of cargo offline — the build has brought every package it needs — about a probe
/// package that depends on the viewer alone, resolved with the workspace's lock file: the
/// workspace's own metadata would need its dev-dependencies' packages too, which `cargo build`
/// never downloads (on a fresh machine it failed for want of criterion's `alloca`).
fn viewer_dir() -> Result<PathBuf, String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = std::env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?;
    let out = std::env::var("OUT_DIR").map_err(|e| e.to_string())?;
    let probe = write_probe(Path::new(&manifest), &Path::new(&out).join("viewer-probe"))?;
    // This build's target only (the packages of other platforms were never downloaded).
    let target = std::env::var("TARGET").map_err(|e| e.to_string())?;
    // Run from this package's folder, so that cargo reads the project's configuration (a
    // source replacement, a vendored registry) as the build did.
    let output = Command::new(cargo)
        .current_dir(&manifest)
        .args(["metadata", "--format-version", "1", "--offline"])
        .args(["--filter-platform", &target])
        .arg("--manifest-path")
        .arg(&probe)
        .output()
        .map_err(|e| format!("`cargo metadata` did not start: {e}"))?;
    if !output.status.success() {
        return Err(format!(
            "`cargo metadata` failed: {}",
            String::from_utf8_lossy(&output.stderr).trim()
        ));
    }
    let json = String::from_utf8_lossy(&output.stdout);
    // Every package's `"manifest_path":"…/Cargo.toml"`; the one beside a `web_viewer/` folder
    // holding the files is the viewer's (a JSON string: only `\\` and `\"` can occur in a path).
    let key = "\"manifest_path\":\"";
    let mut rest = json.as_ref();
    while let Some(at) = rest.find(key) {
        rest = &rest[at + key.len()..];
        let end = rest
            .find("\",")
            .or_else(|| rest.find("\"}"))
            .unwrap_or(rest.len());
        let path = rest[..end].replace("\\\\", "\\").replace("\\\"", "\"");
        let Some(package) = Path::new(&path).parent() else {
            continue;
        };
        let is_viewer = package
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("re_web_viewer_server"));
        let dir = package.join("web_viewer");
        if is_viewer && FILES.iter().all(|f| dir.join(f).is_file()) {
            return Ok(dir);
        }
    }
    Err(
        "no re_web_viewer_server package with a complete web_viewer/ folder among the \
         dependencies"
            .into(),
    )
}

/// Writes the probe package into `dir` (its manifest, an empty library, the workspace's lock
/// file where there is one, so that it resolves to the versions this build uses) and returns
/// its manifest's path.
fn write_probe(manifest_dir: &Path, dir: &Path) -> Result<PathBuf, String> {
    let write = |name: &str, text: &[u8]| {
        std::fs::write(dir.join(name), text)
            .map_err(|e| format!("cannot write {}: {e}", dir.join(name).display()))
    };
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    write(
        "Cargo.toml",
        b"[package]\nname = \"spg-web-viewer-probe\"\nversion = \"0.0.0\"\nedition = \"2024\"\n\
          [lib]\npath = \"lib.rs\"\n\
          [dependencies]\nre_web_viewer_server = { version = \"*\", default-features = false, \
          features = [\"__external_web_viewer\"] }\n\
          [workspace]\n",
    )?;
    write("lib.rs", b"")?;
    if let Some(lock) = manifest_dir
        .ancestors()
        .map(|d| d.join("Cargo.lock"))
        .find(|l| l.is_file())
    {
        let text =
            std::fs::read(&lock).map_err(|e| format!("cannot read {}: {e}", lock.display()))?;
        write("Cargo.lock", &text)?;
    }
    Ok(dir.join("Cargo.toml"))
}
