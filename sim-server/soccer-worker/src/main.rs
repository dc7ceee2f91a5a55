//! `lookout-worker`: serves lookout soccer-simulation env slots over Zenoh until SIGINT/SIGTERM
//! (no subcommand), or runs a tool (`bench`, `baselines`, `loadgen`). The worker machinery is
//! `lookout_worker`'s, the simulation `lookout_sim`'s, the soccer adapter and the tools
//! `lookout_soccer_worker`'s; this binary joins them. `--help` lists the flags.

use std::sync::Arc;

use anyhow::Result;
use clap::Parser;
use lookout_soccer_worker::cli::{Args, Command};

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
