//! `kestrel eval`.

/// Flags of `kestrel eval`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `kestrel eval`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel eval` is not implemented yet")
}

/// Flags of `kestrel bench eval`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs `kestrel bench eval`.
pub fn run_bench(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel bench eval` is not implemented yet")
}
