//! The command line's own documentation: shell completions (`qcar completions SHELL`),
//! man pages (`qcar man DIR`) and the Markdown reference of `docs/reference/`, all made
//! from the clap definitions, so that none of them can document a flag wrongly.

use std::path::PathBuf;

use clap::{Args, CommandFactory};

use super::{Cli, Console};
use crate::error::{QcarError, Result};

/// Arguments of `qcar completions`.
#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell, whose completion script is printed to standard output.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Arguments of `qcar man`.
#[derive(Debug, Args)]
pub struct ManArgs {
    /// Folder to write the pages into (created if missing): qcar.1 and qcar-COMMAND.1 for
    /// each command.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
}

/// Prints the completion script of `args.shell`. Install, for bash:
/// `qcar completions bash > ~/.local/share/bash-completion/completions/qcar`.
pub fn completions(args: &CompletionsArgs) -> Result<()> {
    let mut script = Vec::new();
    clap_complete::generate(args.shell, &mut Cli::command(), "qcar", &mut script);
    write_stdout(&script)
}

/// Writes the man pages into `args.dir`: all of them, or none.
pub fn man(args: &ManArgs, out: &Console) -> Result<()> {
    let pages = man_pages()?;
    // Like `install -D`, the folders missing on the way are made (a fresh home has no
    // ~/.cargo/share/man).
    crate::output::target::check_folder_path("DIR", &args.dir)?;
    let paths: Vec<PathBuf> = pages.iter().map(|(name, _)| args.dir.join(name)).collect();
    // In a folder that exists, each page must be one qcar may replace.
    if args.dir.is_dir() {
        super::check_outputs(paths.iter().map(|p| ("DIR", p.clone())))?;
    }
    crate::output::target::create_folder(&args.dir)?;
    for (path, (_, page)) in paths.iter().zip(&pages) {
        crate::output::write_atomic(path, page)?;
    }
    out.say(format!(
        "wrote {} man pages to {} (read one with: man -l {})",
        pages.len(),
        args.dir.display(),
        paths[0].display()
    ));
    Ok(())
}

/// Every man page: `qcar.1`, then `qcar-COMMAND.1` for each command, as roff.
pub fn man_pages() -> Result<Vec<(String, Vec<u8>)>> {
    let root = Cli::command();
    let mut pages = vec![("qcar.1".to_string(), render(root.clone())?)];
    for sub in root.get_subcommands() {
        let name = format!("qcar-{}", sub.get_name());
        let page = sub
            .clone()
            .name(name.clone())
            .bin_name(format!("qcar {}", sub.get_name()))
            .version(env!("CARGO_PKG_VERSION"));
        pages.push((format!("{name}.1"), render(page)?));
    }
    Ok(pages)
}

fn render(command: clap::Command) -> Result<Vec<u8>> {
    let mut page = Vec::new();
    clap_mangen::Man::new(command)
        .render(&mut page)
        .map_err(|e| QcarError::Internal(format!("rendering a man page: {e}")))?;
    Ok(page)
}

/// Writes to standard output; a closed pipe (`| head`) is not an error.
fn write_stdout(bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    match stdout.write_all(bytes).and_then(|()| stdout.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(QcarError::Io {
            path: PathBuf::from("-"),
            source: e,
        }),
        _ => Ok(()),
    }
}

/// The folder of the reference pages, in the repository.
pub const REFERENCE_DIR: &str = "docs/reference";

/// The pages of `docs/reference/`: `README.md`, an index of the commands, and one page
/// per command, `COMMAND.md`, with its description and its `--help` text as clap prints
/// it. A test holds the files to these (and rewrites them with `QCAR_BLESS=1`).
pub fn reference_pages() -> Vec<(String, String)> {
    let mut root = Cli::command();
    root.build();
    let generated = "<!-- Generated from the command line's definition (src/cli) by \
                     `QCAR_BLESS=1 cargo test --test docs`: edit the source, not this page. -->";
    let mut index = format!(
        "# Command reference\n\n{generated}\n\nOne page per command, each its `--help` \
         as `qcar` prints it. The options every command takes are on [qcar](qcar.md).\n\n\
         | Command | What it does |\n|---|---|\n| [`qcar`](qcar.md) | {} |\n",
        first_line(&root)
    );
    let mut pages = vec![(
        "qcar.md".to_string(),
        page("qcar", &first_line(&root), &help_text(&mut root), generated),
    )];
    let names: Vec<String> = root
        .get_subcommands()
        .map(|c| c.get_name().to_string())
        .filter(|n| n != "help")
        .collect();
    for name in names {
        let Some(sub) = root.find_subcommand_mut(&name) else {
            continue;
        };
        let about = first_line(sub);
        let help = help_text(sub);
        index.push_str(&format!("| [`qcar {name}`]({name}.md) | {about} |\n"));
        pages.push((
            format!("{name}.md"),
            page(&format!("qcar {name}"), &about, &help, generated),
        ));
    }
    pages.insert(0, ("README.md".to_string(), index));
    pages
}

/// What `--help` prints for `command`: clap prints the long form only where some text
/// differs between the two (a long description, an argument's long help, possible values
/// with help), the short form otherwise. This is clap's own rule, restated here with its
/// public getters; the documentation test runs `qcar COMMAND --help` to check it.
fn help_text(command: &mut clap::Command) -> String {
    let long_arg = |a: &clap::Arg| {
        !a.is_hide_set()
            && (a.get_long_help().is_some()
                || a.is_hide_long_help_set()
                || a.is_hide_short_help_set()
                || (!a.is_hide_possible_values_set()
                    && a.get_possible_values()
                        .iter()
                        .any(|v| !v.is_hide_set() && v.get_help().is_some())))
    };
    let long = command.get_long_about().is_some()
        || command.get_before_long_help().is_some()
        || command.get_after_long_help().is_some()
        || command.get_arguments().any(long_arg);
    if long {
        command.render_long_help().to_string()
    } else {
        command.render_help().to_string()
    }
}

/// A command's one-line description.
fn first_line(command: &clap::Command) -> String {
    command
        .get_about()
        .map(|a| a.to_string())
        .unwrap_or_default()
        .lines()
        .next()
        .unwrap_or_default()
        .trim_end_matches('.')
        .to_string()
}

fn page(title: &str, about: &str, help: &str, generated: &str) -> String {
    // Trailing spaces would be Markdown line breaks, and editors strip them.
    let help: Vec<&str> = help.lines().map(str::trim_end).collect();
    format!(
        "# {title}\n\n{generated}\n\n{about}.\n\n```console\n$ {title} --help\n{}\n```\n",
        help.join("\n").trim_end()
    )
}
