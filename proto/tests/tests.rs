//! Integration tests of the wire contract, one binary. Groups:
//!
//! - `samples`: one representative, deterministic instance of every message (and of every
//!   `ControlRequest`/`ControlReply` variant); shared by the other groups. The values are
//!   listed in `proto/golden/README.md`.
//! - `golden`: the samples' bytes equal `proto/golden/<name>.bin`
//!   (`LOOKOUT_BLESS=1 cargo test -p lookout-proto --test proto golden` rewrites them).
//! - `robustness`: hostile input: round trips, every truncation, random mutations, huge length
//!   prefixes (with an allocation probe), version mismatch, wrong kind.
//! - `alloc`: the counting global allocator the allocation probe uses.

mod alloc;
mod golden;
mod robustness;
mod samples;
