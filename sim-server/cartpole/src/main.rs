//! `lookout-cartpole-worker`: serves CartPole env slots over Zenoh with the generic lookout
//! worker, until SIGINT/SIGTERM. The whole binary is this file: parse the worker's flags, call
//! `lookout_worker::serve` with the environment.

use std::sync::Arc;

use clap::Parser;

/// `lookout-cartpole-worker`: a lookout worker serving the `cartpole` preset.
#[derive(Parser, Debug)]
#[command(name = "lookout-cartpole-worker", version)]
struct Args {
    /// The worker's flags.
    #[command(flatten)]
    serve: lookout_worker::cli::ServeArgs,
    /// Logging.
    #[command(flatten)]
    log: lookout_node::LogArgs,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    args.log.init()?;
    lookout_worker::serve(Arc::new(lookout_cartpole::CartPoleServer), &args.serve)?;
    Ok(())
}
