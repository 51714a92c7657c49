//! `kestrel flow`.

/// Flags of `kestrel flow`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `kestrel flow`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel flow` is not implemented yet")
}

/// Flags of `kestrel bench flow`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs `kestrel bench flow`.
pub fn run_bench(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel bench flow` is not implemented yet")
}
