//! `cargo xtask`: the project's chores.
//!
//! - `cargo xtask validate [CASE ...] [--tier smoke|standard|paper] [--jobs N] [--resume]
//!   [--accept-snapshots]` runs validation cases (each in its own process, `--jobs` at a
//!   time), writes their metrics, tables and figures under `target/validation/<case>/`,
//!   snapshot-asserts their rounded metrics, writes `target/validation/summary.md`, and
//!   exits non-zero when a tolerance is missed, a snapshot changed or a case failed.
//! - `cargo xtask list` lists the cases.
//! - `cargo xtask render RUN_DIR --time T --out FILE.svg` draws one frame of an `mps run`
//!   output folder.
//!
//! `run-case` is the internal command each case process runs.

mod output;
mod validate;

use mps_plot::render;

use std::process::ExitCode;

use validation::Tier;

const HELP: &str = "\
cargo xtask <command>

Commands:
  validate [CASE ...] [options]   run validation cases (the suite when none are named)
      --tier smoke|standard|paper run tier (default: standard)
      --jobs N                    cases run in parallel processes (default: 1); each gets
                                  cores / N solver threads (MPS_THREADS overrides)
      --resume                    skip cases whose complete output for this tier exists
      --accept-snapshots          record changed or new metric snapshots instead of failing
      --ablation                  run the ablation instead of the suite: each refinement off
                                  alone from refined_2019, on the suite's scenes
      --out DIR                   output folder (default: target/validation)
  render RUN_DIR --time T --out FILE.svg [--field NAME] [--x-range A:B]
                                  draw one frame of an `mps run` output folder (fluid
                                  particles coloured by a field, default pressure)
  list                            list the cases
  help                            this text

Outputs per case in <out>/<case>/: metrics.json, *.csv, *.svg, status.json; and
<out>/summary.md for the whole run.
";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("validate") => validate::parse(&args[1..]).and_then(|o| validate::validate(&o)),
        Some("run-case") => {
            validate::parse_run_case(&args[1..]).and_then(|o| validate::run_case(&o))
        }
        Some("render") => render::parse(&args[1..])
            .and_then(|o| render::render(&o))
            .map(|()| true),
        Some("list") => {
            for c in validation::cases::CASES {
                let marker = if c.in_default_suite {
                    ""
                } else {
                    " [not in the suite; --ablation]"
                };
                println!("{:<24} {}{marker}", c.name, c.summary);
            }
            Ok(true)
        }
        Some("help") | Some("--help") | Some("-h") | None => {
            print!("{HELP}");
            Ok(true)
        }
        Some(other) => Err(anyhow::anyhow!(
            "unknown command `{other}`; see `cargo xtask help`"
        )),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Parses a tier name with a clear error.
fn parse_tier(s: &str) -> anyhow::Result<Tier> {
    Tier::parse(s)
        .ok_or_else(|| anyhow::anyhow!("unknown tier `{s}`: use smoke, standard or paper"))
}
