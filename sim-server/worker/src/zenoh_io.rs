//! The worker's only contact with Zenoh: its declarations, the callbacks and tasks that feed
//! the [`Service`], and [`run`], which ties them to the shutdown signal.
//!
//! Declared by a running worker (keys from `lookout_proto::keyexpr`):
//! - liveliness token `worker_token(ns, id)`;
//! - queryables `worker_info(ns, id)` (answered on a tokio task) and `worker_control(ns, id)`
//!   (each request on a blocking thread: opens build envs, renders paint frames);
//! - a callback subscriber on `step_actions_all(ns, id)`: the step runs in the callback and
//!   the reply is published from it (see the module docs of `worker` for why);
//! - a liveliness subscriber with history on `learner_tokens(ns)`;
//! - one publisher per session on `step_results(..)`; refusals go to `step_errors(..)`.

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use lookout_env_api::{EnvServer, StepThreads};
use lookout_proto::{encode, keyexpr, Goodbye};
use tokio::sync::{broadcast, mpsc};
use tracing::{info, warn};
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::{Query, Queryable};
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use crate::error::WorkerError;
use crate::service::{Service, Transport};
use crate::settings::Settings;
use crate::shutdown::Shutdown;

/// How many control requests a worker answers at once per stepping thread (plus
/// [`CONTROL_IN_FLIGHT_BASE`]); the rest are answered `Busy` at once.
const CONTROL_IN_FLIGHT_PER_THREAD: usize = 2;
/// See [`CONTROL_IN_FLIGHT_PER_THREAD`].
const CONTROL_IN_FLIGHT_BASE: usize = 2;
/// Nice value of the evaluation threads: evaluations yield the cores to stepping.
const EVALUATION_NICE: i32 = 10;

/// How often throughput is sampled and token-less learners are reaped.
const HOUSEKEEPING_PERIOD: Duration = Duration::from_secs(1);

/// Publishes a worker's step replies and errors on its Zenoh session.
pub(crate) struct ZenohTransport {
    session: Session,
    namespace: String,
    worker_id: String,
}

impl Transport for ZenohTransport {
    type Outbox = Publisher<'static>;

    fn outbox(&self, learner_id: &str, session_id: u64) -> Result<Publisher<'static>, String> {
        let key = keyexpr::step_results(&self.namespace, &self.worker_id, learner_id, session_id);
        self.session
            .declare_publisher(key)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|err| err.to_string())
    }

    fn publish_reply(&self, outbox: &Publisher<'static>, bytes: &[u8]) {
        if let Err(err) = outbox.put(bytes).wait() {
            warn!(key = %outbox.key_expr(), cause = %err, "step reply not published");
        }
    }

    fn publish_error(&self, learner_id: &str, session_id: u64, bytes: &[u8]) {
        let key = keyexpr::step_errors(&self.namespace, &self.worker_id, learner_id, session_id);
        if let Err(err) = self.session.put(&key, bytes).wait() {
            warn!(%key, cause = %err, "step error not published");
        }
    }
}

type Worker = Service<ZenohTransport>;

fn declare_error<'a>(what: &'static str, key: &'a str) -> impl FnOnce(zenoh::Error) -> WorkerError + 'a {
    move |err| WorkerError::Declare {
        what,
        key: key.to_owned(),
        cause: err.to_string(),
    }
}

/// Serves env slots of `server`'s environment on `session` until `shutdown` resolves (with the reason, e.g.
/// `"SIGTERM"`), then publishes a `Goodbye`, withdraws the liveliness token, frees every
/// session and closes the Zenoh session.
///
/// Start-up order: the step subscriber, the queryables and the learner watch first, the
/// liveliness token last, so a learner that sees the token finds a worker ready to serve.
pub async fn run(
    session: Session,
    settings: Settings,
    server: Arc<dyn EnvServer>,
    shutdown: impl Future<Output = &'static str>,
) -> Result<(), WorkerError> {
    let worker = Arc::new(service(&session, settings, server)?);
    // Every task holds a `Shutdown` listening on `notify` and a clone of `done`: dropping
    // `notify` stops them, and `all_done` yields `None` once the last `done` clone is gone.
    let (notify, _) = broadcast::channel::<()>(1);
    let (done, mut all_done) = mpsc::channel::<()>(1);
    let steps = declare_steps(&session, &worker).await?;
    spawn_tasks(&session, &worker, &notify, &done).await?;
    let (ns, id) = (&worker.settings.namespace, &worker.settings.worker_id);
    let token_key = keyexpr::worker_token(ns, id);
    let token = session
        .liveliness()
        .declare_token(&token_key)
        .await
        .map_err(declare_error("liveliness token", &token_key))?;
    info!(
        worker = %id,
        namespace = %ns,
        capacity = worker.table.capacity(),
        threads = worker.settings.threads,
        env = %worker.env_name(),
        "worker ready"
    );
    let reason = shutdown.await;
    info!(reason, "shutting down");
    say_goodbye(&session, &worker, reason).await;
    drop((notify, done));
    let _ = all_done.recv().await;
    finish(session, token, steps, &worker).await;
    Ok(())
}

/// The service with its stepping pool and its Zenoh transport.
fn service(session: &Session, settings: Settings, server: Arc<dyn EnvServer>) -> Result<Worker, WorkerError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads.max(1))
        .thread_name(|i| format!("lookout-step-{i}"))
        .build()
        .map_err(|err| WorkerError::Pool(err.to_string()))?;
    let transport = ZenohTransport {
        session: session.clone(),
        namespace: settings.namespace.clone(),
        worker_id: settings.worker_id.clone(),
    };
    let eval_pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads.max(1))
        .thread_name(|i| format!("lookout-eval-{i}"))
        .start_handler(|_| lower_this_threads_priority())
        .build()
        .map_err(|err| WorkerError::Pool(err.to_string()))?;
    let threads = StepThreads {
        pool: Arc::new(pool),
        parallel_min_envs: settings.parallel_min_envs,
    };
    Ok(Service::new(settings, transport, server, threads, Arc::new(eval_pool)))
}

/// Gives the calling thread a lower scheduling priority ([`EVALUATION_NICE`]; on Linux a
/// thread has its own nice value). A failure only costs priority, so it is logged.
fn lower_this_threads_priority() {
    // SAFETY: setpriority reads no memory of ours; who = 0 names the calling thread.
    let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, EVALUATION_NICE) };
    if rc != 0 {
        warn!(cause = %std::io::Error::last_os_error(), "evaluation thread keeps its priority");
    }
}

/// Declares the control and info queryables and the learner liveliness subscriber, and spawns
/// the task serving each, plus the housekeeping task.
async fn spawn_tasks(
    session: &Session,
    worker: &Arc<Worker>,
    notify: &broadcast::Sender<()>,
    done: &mpsc::Sender<()>,
) -> Result<(), WorkerError> {
    let (ns, id) = (&worker.settings.namespace, &worker.settings.worker_id);
    let control_key = keyexpr::worker_control(ns, id);
    let control = session
        .declare_queryable(&control_key)
        .await
        .map_err(declare_error("control queryable", &control_key))?;
    let info_key = keyexpr::worker_info(ns, id);
    let info = session
        .declare_queryable(&info_key)
        .await
        .map_err(declare_error("info queryable", &info_key))?;
    let learners_key = keyexpr::learner_tokens(ns);
    let learners = session
        .liveliness()
        .declare_subscriber(&learners_key)
        .history(true)
        .await
        .map_err(declare_error("learner liveliness subscriber", &learners_key))?;
    let task = || {
        (
            Arc::clone(worker),
            Shutdown::new(notify.subscribe()),
            done.clone(),
        )
    };
    let (w, listener, d) = task();
    tokio::spawn(serve_control(control, w, listener, d));
    let (w, listener, d) = task();
    tokio::spawn(serve_info(info, w, listener, d));
    let (w, listener, d) = task();
    tokio::spawn(watch_learners(learners, w, listener, d));
    let (w, listener, d) = task();
    tokio::spawn(housekeeping(w, listener, d));
    Ok(())
}

async fn declare_steps(session: &Session, worker: &Arc<Worker>) -> Result<Subscriber<()>, WorkerError> {
    let key = keyexpr::step_actions_all(&worker.settings.namespace, &worker.settings.worker_id);
    let service = Arc::clone(worker);
    session
        .declare_subscriber(&key)
        .callback(move |sample: Sample| {
            service.step(sample.key_expr().as_str(), &sample.payload().to_bytes());
        })
        .await
        .map_err(declare_error("step subscriber", &key))
}

async fn say_goodbye(session: &Session, worker: &Worker, reason: &str) {
    let key = keyexpr::worker_goodbye(&worker.settings.namespace, &worker.settings.worker_id);
    let goodbye = Goodbye {
        worker_id: worker.settings.worker_id.clone(),
        reason: reason.to_owned(),
    };
    let put = session
        .put(&key, encode(&goodbye))
        .congestion_control(CongestionControl::Block);
    if let Err(err) = put.await {
        warn!(%key, cause = %err, "goodbye not published");
    }
}

/// Stops the data plane, withdraws the token, frees the sessions and closes Zenoh, in that
/// order (learners see the goodbye first, then the token disappear).
async fn finish(session: Session, token: LivelinessToken, steps: Subscriber<()>, worker: &Worker) {
    if let Err(err) = steps.undeclare().await {
        warn!(cause = %err, "step subscriber not undeclared");
    }
    if let Err(err) = token.undeclare().await {
        warn!(cause = %err, "liveliness token not undeclared");
    }
    let freed = worker.table.clear();
    info!(sessions = freed, "sessions freed");
    if let Err(err) = session.close().await {
        warn!(cause = %err, "zenoh session did not close cleanly");
    }
}

/// The next item `recv` yields, or `None` once the channel closed or shutdown was signalled.
async fn next_or_shutdown<T, E>(
    recv: impl Future<Output = Result<T, E>>,
    shutdown: &mut Shutdown,
) -> Option<T> {
    tokio::select! {
        item = recv => item.ok(),
        () = shutdown.recv() => None,
    }
}

async fn serve_control(
    queryable: Queryable<FifoChannelHandler<Query>>,
    worker: Arc<Worker>,
    mut shutdown: Shutdown,
    done: mpsc::Sender<()>,
) {
    let limit = CONTROL_IN_FLIGHT_BASE + CONTROL_IN_FLIGHT_PER_THREAD * worker.settings.threads;
    let in_flight = Arc::new(tokio::sync::Semaphore::new(limit));
    loop {
        let Some(query) = next_or_shutdown(queryable.recv_async(), &mut shutdown).await else {
            break;
        };
        let Ok(permit) = Arc::clone(&in_flight).try_acquire_owned() else {
            let payload = query.payload().map(|p| p.to_bytes()).unwrap_or_default();
            let reply = worker.busy(limit, &payload);
            if let Err(err) = query.reply(query.key_expr().clone(), reply).await {
                warn!(cause = %err, "control reply not sent");
            }
            continue;
        };
        let (worker, done) = (Arc::clone(&worker), done.clone());
        tokio::task::spawn_blocking(move || {
            let payload = query.payload().map(|p| p.to_bytes()).unwrap_or_default();
            let reply = worker.control(&payload);
            if let Err(err) = query.reply(query.key_expr().clone(), reply).wait() {
                warn!(cause = %err, "control reply not sent");
            }
            drop((permit, done));
        });
    }
}

async fn serve_info(
    queryable: Queryable<FifoChannelHandler<Query>>,
    worker: Arc<Worker>,
    mut shutdown: Shutdown,
    _done: mpsc::Sender<()>,
) {
    loop {
        let Some(query) = next_or_shutdown(queryable.recv_async(), &mut shutdown).await else {
            break;
        };
        let reply = encode(&worker.info());
        if let Err(err) = query.reply(query.key_expr().clone(), reply).await {
            warn!(cause = %err, "info reply not sent");
        }
    }
}

async fn watch_learners(
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    worker: Arc<Worker>,
    mut shutdown: Shutdown,
    _done: mpsc::Sender<()>,
) {
    loop {
        let Some(sample) = next_or_shutdown(subscriber.recv_async(), &mut shutdown).await else {
            break;
        };
        let key = sample.key_expr().as_str();
        let Some(learner) = keyexpr::parse_learner_token(&worker.settings.namespace, key) else {
            warn!(%key, "liveliness token that names no learner, ignored");
            continue;
        };
        match sample.kind() {
            SampleKind::Put => worker.learner_alive(learner),
            SampleKind::Delete => worker.learner_gone(learner),
        }
    }
}

async fn housekeeping(worker: Arc<Worker>, mut shutdown: Shutdown, _done: mpsc::Sender<()>) {
    let mut ticks = tokio::time::interval(HOUSEKEEPING_PERIOD);
    loop {
        tokio::select! {
            _ = ticks.tick() => {
                worker.stats.tick();
                worker.reap_learners();
            }
            () = shutdown.recv() => break,
        }
    }
}
