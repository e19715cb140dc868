//! Progress output for long work: an indicatif bar on a terminal, plain lines otherwise (a log
//! file or a CI console gets one line per finished item instead of escape sequences), nothing
//! when quiet.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{ProgressBar, ProgressStyle};

/// Where progress goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// A bar on a terminal, lines otherwise (decided from stderr).
    Auto,
    /// One plain line per item on stderr.
    Lines,
    /// Nothing.
    Quiet,
}

impl Progress {
    /// Announces a phase of the job (`"inversion"`, `"figures"`, ...).
    pub fn phase(&self, text: &str) {
        if *self != Progress::Quiet {
            eprintln!("{text}");
        }
    }

    /// A counter for `total` items of `what`.
    pub fn bar(&self, what: &str, total: usize) -> Bar {
        let terminal = *self == Progress::Auto && std::io::stderr().is_terminal();
        let bar = terminal.then(|| {
            let bar = ProgressBar::new(total as u64);
            let style = ProgressStyle::with_template(
                "{prefix} [{bar:40}] {pos}/{len} {elapsed_precise} (eta {eta}) {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
            bar.set_style(style);
            bar.set_prefix(what.to_string());
            bar
        });
        Bar {
            bar,
            lines: *self != Progress::Quiet && !terminal,
            what: what.to_string(),
            total,
            done: AtomicUsize::new(0),
        }
    }
}

/// A live counter, shared between worker threads.
pub struct Bar {
    bar: Option<ProgressBar>,
    lines: bool,
    what: String,
    total: usize,
    done: AtomicUsize,
}

impl Bar {
    /// One more item finished; `message` says how it went.
    pub fn tick(&self, message: &str) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(bar) = &self.bar {
            bar.set_message(message.to_string());
            bar.inc(1);
        } else if self.lines {
            eprintln!("{} {done}/{}: {message}", self.what, self.total);
        }
    }

    /// Clears the bar (lines need no closing).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
            eprintln!("{}: {} done", self.what, self.total);
        }
    }
}
