//! `kestrel detect`.

/// Flags of `kestrel detect`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `kestrel detect`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel detect` is not implemented yet")
}

/// Flags of `kestrel bench detect`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs `kestrel bench detect`.
pub fn run_bench(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel bench detect` is not implemented yet")
}

/// Flags of `kestrel embed`.
#[derive(Debug, clap::Args)]
pub struct EmbedArgs {}

/// Runs `kestrel embed`.
pub fn run_embed(_args: EmbedArgs) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel embed` is not implemented yet")
}
