//! `kestrel scene`.

/// Flags of `kestrel scene`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `kestrel scene`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel scene` is not implemented yet")
}
