//! A headless rerun gRPC server that writes what SDKs stream to it into a `.rrd` file — the
//! server `rerun --save FILE --port N` runs (rerun's own `re_grpc_server`, the same version as
//! the SDK), without the pip package. `spg serve` runs it; the live-viewer tests stream to it.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use re_log_channel::DataSourceMessage;

use crate::RecordError;

/// A running server: listening on [`SaveServer::address`], appending every message it receives
/// to its file as it arrives (the file reads as a recording at any time). Stops when dropped or
/// on [`SaveServer::stop`].
pub struct SaveServer {
    address: SocketAddr,
    path: PathBuf,
    stop: Arc<AtomicBool>,
    messages: Arc<AtomicU64>,
    writer: Option<std::thread::JoinHandle<Result<(), RecordError>>>,
    runtime: Option<tokio::runtime::Runtime>,
    signal: re_grpc_server::shutdown::Signal,
}

impl SaveServer {
    /// Starts a server on `address` (port 0: any free port) saving to `path`, which must not
    /// exist yet: a recording a user already has is never overwritten.
    pub fn start(address: SocketAddr, path: &Path) -> Result<SaveServer, RecordError> {
        let io = |e: &dyn std::fmt::Display| RecordError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        // `create_new`: fails if the file exists, atomically.
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    io(&"the file exists; the server saves only to a new file")
                } else {
                    io(&e)
                }
            })?;
        // The server task only logs a failure to bind; bind here first so that a port in use
        // is an error now, and a port 0 becomes the one the server gets.
        let listener = std::net::TcpListener::bind(address).map_err(|e| RecordError::Address {
            url: address.to_string(),
            reason: format!("cannot listen: {e}"),
        })?;
        let address = listener.local_addr().map_err(|e| io(&e))?;
        drop(listener);

        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("spg-serve")
            .enable_all()
            .build()
            .map_err(|e| io(&e))?;
        let (signal, shutdown) = re_grpc_server::shutdown::shutdown();
        let (receiver, _handle) = {
            let _entered = runtime.enter();
            re_grpc_server::spawn_with_recv(
                address,
                re_grpc_server::ServerOptions::default(),
                shutdown,
            )
        };

        let stop = Arc::new(AtomicBool::new(false));
        let messages = Arc::new(AtomicU64::new(0));
        let name = path.display().to_string();
        let writer = {
            let stop = stop.clone();
            let messages = messages.clone();
            std::thread::Builder::new()
                .name("spg-serve-writer".into())
                .spawn(move || write_incoming(&receiver, file, &name, &stop, &messages))
                .map_err(|e| io(&e))?
        };
        Ok(SaveServer {
            address,
            path: path.to_path_buf(),
            stop,
            messages,
            writer: Some(writer),
            runtime: Some(runtime),
            signal,
        })
    }

    /// The address it listens on.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// The address an SDK connects to (`spg run --connect URL`).
    pub fn url(&self) -> String {
        format!("rerun+http://{}/proxy", self.address)
    }

    /// The file it saves to.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages.load(Ordering::Relaxed)
    }

    /// Stops listening, writes what has arrived and closes the file.
    pub fn stop(mut self) -> Result<u64, RecordError> {
        self.shut_down()?;
        Ok(self.messages())
    }

    fn shut_down(&mut self) -> Result<(), RecordError> {
        self.signal.stop();
        self.stop.store(true, Ordering::Relaxed);
        let written = match self.writer.take() {
            Some(writer) => writer
                .join()
                .unwrap_or_else(|_| Err(RecordError::Data("the writer thread panicked".into()))),
            None => Ok(()),
        };
        if let Some(runtime) = self.runtime.take() {
            // Open connections are dropped, not waited for.
            runtime.shutdown_timeout(Duration::from_millis(200));
        }
        written
    }
}

impl Drop for SaveServer {
    fn drop(&mut self) {
        let _ = self.shut_down();
    }
}

/// Appends every log message the server receives to `file` until `stop` is set.
fn write_incoming(
    receiver: &re_log_channel::LogReceiver,
    file: std::fs::File,
    name: &str,
    stop: &AtomicBool,
    messages: &AtomicU64,
) -> Result<(), RecordError> {
    let bad = |e: &dyn std::fmt::Display| RecordError::Io {
        path: name.to_string(),
        message: e.to_string(),
    };
    let mut encoder = re_log_encoding::Encoder::new_eager(
        re_build_info::CrateVersion::LOCAL,
        re_log_encoding::EncodingOptions::PROTOBUF_COMPRESSED,
        file,
    )
    .map_err(|e| bad(&e))?;
    while !stop.load(Ordering::Relaxed) {
        let message = match receiver.recv_timeout(Duration::from_millis(50)) {
            Ok(message) => message,
            // Nothing yet: look at `stop` again.
            Err(re_log_channel::RecvTimeoutError::Timeout) => continue,
            // The server is gone (its task ended): wait for `stop`.
            Err(_) => {
                std::thread::sleep(Duration::from_millis(50));
                continue;
            }
        };
        if let Some(DataSourceMessage::LogMsg(msg)) = message.into_data() {
            encoder.append(&msg).map_err(|e| bad(&e))?;
            messages.fetch_add(1, Ordering::Relaxed);
        }
    }
    encoder.finish().map_err(|e| bad(&e))?;
    Ok(())
}
