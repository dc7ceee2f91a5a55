//! The signal future every lookout daemon waits on for a graceful shutdown.

use std::future::Future;

use tokio::signal::unix::{signal, SignalKind};
use tracing::warn;

/// A future that resolves with `"SIGINT"` or `"SIGTERM"` when the process receives that
/// signal. The handlers are installed when this is called (inside a tokio runtime), not when
/// the future is first polled, so a signal that arrives while the worker is still starting is
/// not lost to the default action. A handler that cannot be installed is logged, and that
/// signal then never resolves the future.
pub fn shutdown_signal() -> impl Future<Output = &'static str> {
    let listen = |kind: SignalKind, name: &'static str| {
        let stream = signal(kind);
        async move {
            match stream {
                Ok(mut stream) => {
                    stream.recv().await;
                }
                Err(err) => {
                    warn!(cause = %err, "cannot listen for {name}");
                    std::future::pending::<()>().await;
                }
            }
            name
        }
    };
    let (interrupt, terminate) = (
        listen(SignalKind::interrupt(), "SIGINT"),
        listen(SignalKind::terminate(), "SIGTERM"),
    );
    async move {
        tokio::select! {
            name = interrupt => name,
            name = terminate => name,
        }
    }
}
