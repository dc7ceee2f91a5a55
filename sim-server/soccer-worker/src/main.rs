//! `lookout-worker`: serves lookout soccer-simulation env slots over Zenoh until SIGINT/SIGTERM
//! (no subcommand), or runs a tool (`bench`, `baselines`, `loadgen`). The worker machinery is
//! `lookout_worker`'s, the simulation `lookout_sim`'s; this binary joins them. `--help` lists
//! the flags.

mod cli;
mod tools;

use std::sync::Arc;

use anyhow::Result;
use clap::Parser;

use crate::cli::{Args, Command};

fn main() -> Result<()> {
    let args = Args::parse();
    args.log.init()?;
    match args.command {
        None => {
            let server = Arc::new(args.serve.server()?);
            Ok(lookout_worker::serve(server, &args.serve.worker)?)
        }
        Some(Command::Bench(bench)) => Ok(bench.run()?),
        Some(Command::Baselines(baselines)) => Ok(baselines.run()?),
        Some(Command::Loadgen(loadgen)) => Ok(loadgen.run()?),
    }
}
