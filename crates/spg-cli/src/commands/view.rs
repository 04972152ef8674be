//! `spg view`: a recording (or a live run) in the browser — rerun's web viewer, built into the
//! program, served from this machine with the recording and its viewer layout.

use std::net::IpAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use spg_record::{ViewServer, ViewSource};

use crate::interrupt::{STOP, install_interrupt_handler_saying};

/// The viewer page's port unless told otherwise.
pub const DEFAULT_PORT: u16 = 9090;
/// A live view's gRPC port unless told otherwise: rerun's own, which `spg run --connect`
/// streams to when given no address.
pub const DEFAULT_GRPC_PORT: u16 = re_sdk::DEFAULT_SERVER_PORT;

/// Arguments of `spg view`.
#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// The recording (`.rrd`); its viewer layout, the `.rbl` of the same name beside it, is
    /// served with it. Leave out with `--live`.
    pub recording: Option<PathBuf>,
    /// Show a live run instead: serve a gRPC proxy that `spg run --connect` streams to (on
    /// `--grpc-port`), and the viewer subscribed to it.
    #[arg(long, conflicts_with = "recording")]
    pub live: bool,
    /// With `--live`: the proxy's port (rerun's default, which `spg run --connect` streams to
    /// when given no address; 0: any free port).
    #[arg(long, default_value_t = DEFAULT_GRPC_PORT, requires = "live")]
    pub grpc_port: u16,
    /// The port of the viewer's page (0: any free port).
    #[arg(long, default_value_t = DEFAULT_PORT)]
    pub port: u16,
    /// The address to listen on: this machine only unless told otherwise (e.g. 0.0.0.0 to be
    /// reached from other machines — anyone who can reach the port sees the recording).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Do not open a browser; only print the address.
    #[arg(long)]
    pub no_open: bool,
}

impl ViewArgs {
    /// `spg view FILE` with the defaults.
    pub fn of_recording(path: PathBuf) -> ViewArgs {
        ViewArgs {
            recording: Some(path),
            live: false,
            grpc_port: DEFAULT_GRPC_PORT,
            port: DEFAULT_PORT,
            bind: IpAddr::from([127, 0, 0, 1]),
            no_open: false,
        }
    }
}

/// The line a command prints after writing a recording: how to look at it.
pub fn hint(rrd: &Path) -> String {
    let rbl = rrd.with_extension("rbl");
    format!(
        "  look at it in the browser: spg view {} (or in rerun's desktop viewer: rerun {} {})\n",
        rrd.display(),
        rrd.display(),
        rbl.display()
    )
}

/// Serves until SIGINT / SIGTERM.
pub fn run(args: &ViewArgs) -> Result<()> {
    let server = start(args)?;
    serve_until_interrupted(&server, args.no_open);
    Ok(())
}

/// Starts the server `args` describe (printing nothing).
pub fn start(args: &ViewArgs) -> Result<ViewServer> {
    let source = match (&args.recording, args.live) {
        (Some(path), false) => ViewSource::Recording(path.clone()),
        (None, true) => ViewSource::Live {
            grpc_port: args.grpc_port,
        },
        (None, false) => bail!("spg view: name a recording (FILE.rrd), or --live"),
        (Some(_), true) => bail!("spg view: a recording or --live, not both"),
    };
    ViewServer::start(&source, args.bind, args.port).context("spg view")
}

/// Prints where the viewer is, opens a browser unless told not to (or where there is no
/// display), and serves until interrupted.
pub fn serve_until_interrupted(server: &ViewServer, no_open: bool) {
    install_interrupt_handler_saying("interrupted: the viewer's server stops");
    let address = server.address();
    let reach = if address.ip().is_loopback() {
        "this machine only; --bind 0.0.0.0 serves other machines too"
    } else {
        "reachable from other machines"
    };
    println!("serving rerun's web viewer on {address} ({reach})");
    if let Some(layout) = server.blueprint() {
        println!("  with its viewer layout {}", layout.display());
    }
    if let Some(url) = server.live_url() {
        println!("  streams to show: spg run SCENE --connect {url}");
    }
    println!("  open {}", server.page_url());
    if !no_open {
        match open_browser(server.page_url()) {
            Ok(()) => println!("  (opened in the browser)"),
            Err(why) => println!("  (no browser opened: {why})"),
        }
    }
    println!("Ctrl-C stops");
    while !STOP.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let served = server.served();
    println!(
        "stopped: the viewer loaded {} time(s), the recording fetched {} time(s)",
        served.wasm.load(Ordering::Relaxed),
        served.recordings.load(Ordering::Relaxed)
    );
}

/// Opens `url` in the user's browser, where there is a display to show one on.
fn open_browser(url: &str) -> Result<(), String> {
    #[cfg(all(unix, not(target_os = "macos")))]
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        return Err("no display".into());
    }
    let options = {
        let mut o = webbrowser::BrowserOptions::new();
        o.with_suppress_output(true);
        o
    };
    webbrowser::open_browser_with_options(webbrowser::Browser::Default, url, &options)
        .map_err(|e| e.to_string())
}
