//! `kestrel lookback`.

/// Flags of `kestrel lookback`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `kestrel lookback`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel lookback` is not implemented yet")
}
