//! `pendubot completions SHELL` and `pendubot man`: the shell's completions and the
//! man page, both generated from the same clap definitions as the parser itself, so
//! they always name the options this binary takes.

use std::io::Write;

use anyhow::Result;
use clap::{Args, CommandFactory};

use super::{Cli, Stdout, StdoutError};

#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell to complete for; e.g. `pendubot completions bash > ~/.local/share/bash-completion/completions/pendubot`.
    #[arg(value_enum, value_name = "SHELL")]
    pub shell: clap_complete::Shell,
}

/// Prints the completions script for the shell asked for.
pub(crate) fn completions(args: CompletionsArgs) -> Result<i32> {
    let mut command = Cli::command();
    // Into memory first: the generator panics on a failed write (a closed pipe), and
    // every error of standard output is reported in words.
    let mut script = Vec::new();
    clap_complete::generate(args.shell, &mut command, "pendubot", &mut script);
    let mut out = Stdout::new();
    out.write_all(&script).map_err(StdoutError)?;
    out.finish()?;
    Ok(0)
}

/// Prints the man page (roff), e.g. `pendubot man > pendubot.1; man ./pendubot.1`.
pub(crate) fn man() -> Result<i32> {
    let mut out = Stdout::new();
    clap_mangen::Man::new(Cli::command())
        .render(&mut out)
        .map_err(StdoutError)?;
    out.finish()?;
    Ok(0)
}
