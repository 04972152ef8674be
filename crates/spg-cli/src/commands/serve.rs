//! `spg serve`: a headless rerun gRPC server that saves what `spg run --connect` streams to it —
//! what `rerun --save FILE --port N` does, built from rerun's own server crate, so that a
//! machine without the rerun viewer can receive a live recording.

use std::io::Write as _;
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::{Context, Result};

use crate::interrupt::{STOP, install_interrupt_handler_saying};

/// Arguments of `spg serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// The `.rrd` file to write what arrives to (a new file: an existing one is not replaced).
    #[arg(long)]
    pub save: PathBuf,
    /// The port to listen on (0: any free port, printed).
    #[arg(long, default_value_t = 9876)]
    pub port: u16,
    /// The address to listen on (loopback unless said otherwise).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
}

/// Runs `spg serve` until SIGINT / SIGTERM; the file then holds every message that arrived.
pub fn run(args: &ServeArgs) -> Result<()> {
    let server = spg_record::SaveServer::start(SocketAddr::new(args.bind, args.port), &args.save)
        .context("spg serve")?;
    install_interrupt_handler_saying("interrupted: the server stops; the file keeps what arrived");
    println!(
        "listening on {} — saving to {} (Ctrl-C to stop)",
        server.url(),
        server.path().display()
    );
    while !STOP.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let path = server.path().display().to_string();
    let messages = server.stop().context("spg serve")?;
    // Said if anyone still reads (a closed pipe is not an error of the server's).
    let _ = writeln!(std::io::stdout(), "saved {messages} messages to {path}");
    Ok(())
}
