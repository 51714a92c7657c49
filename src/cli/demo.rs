//! `kestrel demo`.

/// Flags of `kestrel demo`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `kestrel demo`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel demo` is not implemented yet")
}
