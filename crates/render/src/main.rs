//! The `render` command-line tool. Usage: `render --help`; the README's
//! "Command line" section; the glue is in `cli/`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
