//! The `rollator` command line: parse, call the library, report.

pub mod args;
pub mod calibrate;
pub mod config_cmd;
pub mod dataset;
pub mod demo;
pub mod deploy;
pub mod eval_cmd;
pub mod experiment;
pub mod export;
pub mod generate;
pub mod import_cmd;
pub mod map_cmd;
pub mod reproduce;
pub mod run;
pub mod simulate;
pub mod soak;
pub mod tags;
pub mod timing;
pub mod traj;
pub mod world;

/// A progress bar drawn with `template` (indicatif's template syntax).
pub fn bar_with(template: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar
}

/// The library's progress reports on an indicatif bar.
pub struct Bar(pub indicatif::ProgressBar);

impl rollator::progress::Progress for Bar {
    fn set_length(&self, total: u64) {
        self.0.set_length(total);
    }
    fn set_position(&self, done: u64) {
        self.0.set_position(done);
    }
    fn inc(&self, n: u64) {
        self.0.inc(n);
    }
}
