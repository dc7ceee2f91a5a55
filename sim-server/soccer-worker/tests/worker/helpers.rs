//! Starting real `lookout-worker` processes for the wire tests, and connecting to them.
//!
//! Every worker gets its own namespace and a free `tcp/127.0.0.1` port, with multicast
//! scouting off, so tests running in parallel never see each other. A [`Worker`] is killed
//! when dropped, so a failing test leaves no process behind.

use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use lookout_node::ZenohArgs;
use lookout_client::Client;

/// How long a worker may take to start listening and show its token.
pub const START_TIMEOUT: Duration = Duration::from_secs(20);

/// The `lookout-worker` binary under test.
pub const WORKER_BIN: &str = env!("CARGO_BIN_EXE_lookout-worker");

static NEXT: AtomicU32 = AtomicU32::new(0);

/// A name unique to this test process and call, e.g. `t4711-3-fuzz`.
pub fn unique(tag: &str) -> String {
    format!(
        "t{}-{}-{tag}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// A TCP port nobody listened on a moment ago.
pub fn free_port() -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind an ephemeral port");
    listener.local_addr().expect("local address").port()
}

/// The workers' log level: `LOOKOUT_TEST_LOG` (e.g. `info`), else `warn`.
pub fn log_level() -> String {
    std::env::var("LOOKOUT_TEST_LOG").unwrap_or_else(|_| "warn".to_owned())
}

/// A running worker process; killed on drop.
pub struct Worker {
    /// The child process.
    pub child: Child,
    /// Its namespace.
    pub namespace: String,
    /// Its worker id.
    pub id: String,
    /// The endpoint it listens on, e.g. `tcp/127.0.0.1:40123`.
    pub endpoint: String,
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Worker {
    /// Starts a worker in a fresh namespace with `extra` flags (e.g. `["--capacity", "8"]`)
    /// and waits until it accepts connections.
    pub fn start(tag: &str, extra: &[&str]) -> Worker {
        Worker::start_in(&unique(tag), extra)
    }

    /// Like [`start`](Self::start), in `namespace`.
    pub fn start_in(namespace: &str, extra: &[&str]) -> Worker {
        let (namespace, id, port) = (namespace.to_owned(), unique("w"), free_port());
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let child = Command::new(WORKER_BIN)
            .args(["--namespace", &namespace, "--id", &id, "--listen", &endpoint])
            .args([
                "--no-multicast-scouting",
                "--threads",
                "1",
                "--log-level",
                &log_level(),
            ])
            .args(extra)
            .stdin(Stdio::null())
            .spawn()
            .expect("spawn lookout-worker");
        let worker = Worker {
            child,
            namespace,
            id,
            endpoint,
        };
        worker.wait_listening(port);
        worker
    }

    fn wait_listening(&self, port: u16) {
        let started = Instant::now();
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                started.elapsed() < START_TIMEOUT,
                "worker {} never listened on {port}",
                self.id
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// A client of this worker's namespace as `learner`, connected to it, once the worker's
    /// token and info are visible.
    pub fn client(&self, learner: &str) -> Client {
        self.client_in(&self.namespace.clone(), learner)
    }

    /// A client connected to this worker but joining `namespace`.
    pub fn client_in(&self, namespace: &str, learner: &str) -> Client {
        let client =
            Client::connect(zenoh_config(&self.endpoint), namespace, learner).expect("connect a client");
        if namespace == self.namespace {
            client
                .wait_for_workers(1, START_TIMEOUT)
                .expect("the worker shows up");
        }
        client
    }

    /// Sends `signal` (e.g. `"-TERM"`) to the worker.
    pub fn signal(&self, signal: &str) {
        let status = Command::new("kill")
            .args([signal, &self.child.id().to_string()])
            .status()
            .expect("run kill");
        assert!(status.success(), "kill {signal} failed");
    }
}

/// Any child process, killed on drop.
pub struct Guard(pub Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Waits up to `within` for `child` to exit; its status, or `None` if it is still running.
pub fn wait_exit(child: &mut Child, within: Duration) -> Option<std::process::ExitStatus> {
    let mut status = None;
    eventually(within, || {
        status = child.try_wait().expect("query the child's status");
        status.is_some()
    });
    status
}

/// A Zenoh configuration that connects to `endpoint` only (multicast off).
pub fn zenoh_config(endpoint: &str) -> zenoh::Config {
    let args = ZenohArgs {
        connect: vec![endpoint.to_owned()],
        no_multicast_scouting: true,
        ..ZenohArgs::default()
    };
    zenoh::Config::try_from(&args).expect("a valid Zenoh configuration")
}

/// Polls `probe` every 50 ms until it returns true or `within` passes; returns the outcome.
pub fn eventually(within: Duration, mut probe: impl FnMut() -> bool) -> bool {
    let started = Instant::now();
    loop {
        if probe() {
            return true;
        }
        if started.elapsed() > within {
            return false;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The bits of some floats, to compare them exactly (NaN included).
pub fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

/// Deterministic actions in [-1, 1] for step `t` of `len` values.
pub fn actions(t: usize, len: usize) -> Vec<f32> {
    (0..len)
        .map(|i| (((t * 31 + i * 17) % 41) as f32 / 20.0) - 1.0)
        .collect()
}
