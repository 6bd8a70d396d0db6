//! Exit statuses and the two kinds of failure the binary reports.
//!
//! The rule (documented in `--help` and the README): exit 2 when the command
//! line itself is wrong — clap's errors, a value the renderer rejects (zero
//! spp, bad crop, unknown camera), or an input file named on the command line
//! that does not exist or cannot be opened; exit 1 when the inputs exist but the
//! work fails — an invalid or corrupt glTF/EXR, a missing buffer, a failed write.

use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

/// What the process returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    Success,
    Runtime,
    Usage,
    /// SIGINT arrived; the partial render was written.
    Interrupted,
    /// SIGTERM arrived; the partial render was written.
    Terminated,
}

impl Exit {
    pub fn code(self) -> u8 {
        match self {
            Exit::Success => 0,
            Exit::Runtime => 1,
            Exit::Usage => 2,
            // 128 + signal number, as shells report a process killed by it.
            Exit::Interrupted => 130,
            Exit::Terminated => 143,
        }
    }
}

impl From<Exit> for ExitCode {
    fn from(e: Exit) -> ExitCode {
        ExitCode::from(e.code())
    }
}

/// A failure, with the exit status it maps to.
#[derive(Debug)]
pub enum Failure {
    /// Exit 2.
    Usage(anyhow::Error),
    /// Exit 1.
    Runtime(anyhow::Error),
}

impl Failure {
    pub fn usage(e: impl Into<anyhow::Error>) -> Failure {
        Failure::Usage(e.into())
    }

    pub fn exit(&self) -> Exit {
        match self {
            Failure::Usage(_) => Exit::Usage,
            Failure::Runtime(_) => Exit::Runtime,
        }
    }

    /// One line: the error's message followed by those of its sources that it
    /// does not already contain (typed errors often embed their source).
    pub fn message(&self) -> String {
        let (Failure::Usage(e) | Failure::Runtime(e)) = self;
        let mut line = e.to_string();
        for cause in e.chain().skip(1) {
            let c = cause.to_string();
            if !line.contains(&c) {
                let _ = write!(line, ": {c}");
            }
        }
        line
    }
}

/// Any error converts to a runtime failure; usage failures are made explicitly.
impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Failure {
        Failure::Runtime(e.into())
    }
}

/// The input file `path` given for `what` must be openable, else it is a usage error.
pub fn require_readable(path: &Path, what: &str) -> Result<(), Failure> {
    let opened = std::fs::File::open(path).and_then(|f| {
        if f.metadata()?.is_dir() {
            Err(std::io::Error::other("is a directory"))
        } else {
            Ok(())
        }
    });
    opened.map_err(|e| {
        Failure::usage(anyhow::anyhow!(
            "{}: cannot read {what}: {e}",
            path.display()
        ))
    })
}
