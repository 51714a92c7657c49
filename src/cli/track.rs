//! `kestrel track`.

/// Flags of `kestrel track`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `kestrel track`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel track` is not implemented yet")
}
