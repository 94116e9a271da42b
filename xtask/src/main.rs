//! `cargo xtask`: the project's chores.
//!
//! - `cargo xtask validate [CASE ...] [--tier smoke|standard|paper] [--jobs N] [--resume]
//!   [--accept-snapshots]` runs validation cases (each in its own process, `--jobs` at a
//!   time), writes their metrics, tables and figures under `target/validation/<case>/`,
//!   snapshot-asserts their rounded metrics, writes `target/validation/summary.md`, and
//!   exits non-zero when a tolerance is missed, a snapshot changed or a case failed.
//! - `cargo xtask validate --list-runs` prints every run of the tier as JSON lines;
//!   `--shard K/N` runs only the K-th of N balanced shares of them, and `cargo xtask merge
//!   DIR...` gathers the shares' stores and judges every case from them (docs/cluster.md).
//! - `cargo xtask bench [--save NAME | --compare NAME]` runs the stage benchmarks and
//!   reports each stage's time per step and its change against a saved baseline.
//! - `cargo xtask list` lists the cases.
//! - `cargo xtask render RUN_DIR --time T --out FILE.svg` draws one frame of an `mps run`
//!   output folder.
//!
//! `run-case` is the internal command each case process runs. `cargo xtask help` (clap)
//! describes each command.

mod bench;
mod output;
mod readme;
mod record;
mod shard;
mod validate;

use mps_plot::render;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use validation::Tier;

/// The project's chores: run, judge and report the validation cases; draw a run's frame.
///
/// Outputs per case in <out>/<case>/: metrics.json, *.csv, *.svg, status.json; and
/// <out>/summary.md and report.html for the whole run.
#[derive(Parser)]
#[command(name = "cargo xtask", bin_name = "cargo xtask", about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run validation cases (the suite when none are named), write their metrics,
    /// tables and figures, snapshot-assert their rounded metrics, and write summary.md;
    /// exits non-zero when a tolerance is missed, a snapshot changed or a case failed.
    Validate(validate::ValidateArgs),
    /// Gather the run stores of `validate --shard` outputs into one, then judge, plot and
    /// report every case from it (as `validate` does; runs missing from the shards are
    /// run here).
    Merge(shard::MergeArgs),
    /// Compare two output folders of `validate` or `merge`: each case's metrics.json and
    /// tables, timings left out; exits non-zero when they differ.
    Compare {
        /// One output folder.
        a: PathBuf,
        /// The other.
        b: PathBuf,
    },
    /// One case in this process (what `validate` runs in each child process).
    #[command(hide = true)]
    RunCase {
        /// The case.
        case: String,
        /// Tier: smoke, standard or paper.
        #[arg(long, default_value = "standard", value_parser = parse_tier)]
        tier: Tier,
        /// Record changed or new metric snapshots.
        #[arg(long)]
        accept_snapshots: bool,
        /// Output folder (default: target/validation).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Wall-clock seconds between a long run's checkpoints; 0: none.
        #[arg(long, value_name = "SECONDS", default_value_t = validate::DEFAULT_CHECKPOINT_EVERY_S,
              value_parser = parse_checkpoint_every)]
        checkpoint_every: f64,
        /// Only the runs with these labels (comma-separated), as `validate --runs`.
        #[arg(long, value_name = "LABEL", value_delimiter = ',')]
        runs: Vec<String>,
    },
    /// Draw one frame of an `mps run` output folder (as `mps render`).
    Render(render::RenderOptions),
    /// Run the stage benchmarks (criterion, `benches/benches/stages.rs`) and report each
    /// stage's time per step; `--save NAME` keeps them as a baseline, `--compare NAME`
    /// reports each stage's change against it.
    Bench(bench::BenchArgs),
    /// List the cases.
    List,
    /// Write the README's headline table from the recorded standard tier
    /// (validation/snapshots/*__standard.snap); a test fails while it is stale.
    Readme,
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Validate(args) => validate::options(&args).and_then(|o| {
            if args.list_runs {
                shard::list_runs(&o)
            } else if let Some(share) = args.shard {
                shard::run_shard(&o, share)
            } else {
                validate::validate(&o)
            }
        }),
        Command::Merge(args) => shard::merge(&args),
        Command::Compare { a, b } => shard::compare(&a, &b),
        Command::RunCase {
            case,
            tier,
            accept_snapshots,
            out,
            checkpoint_every,
            runs,
        } => validate::run_case_options(&case, tier, accept_snapshots, out, checkpoint_every, runs)
            .and_then(|o| validate::run_case(&o)),
        Command::Render(options) => render::render(&options).map(|()| true),
        Command::Bench(args) => bench::bench(&args),
        Command::Readme => {
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .parent()
                .expect("xtask lives in the workspace");
            readme::write(root).map(|()| true)
        }
        Command::List => {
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
pub(crate) fn parse_tier(s: &str) -> Result<Tier, String> {
    Tier::parse(s).ok_or_else(|| format!("unknown tier `{s}`: use smoke, standard or paper"))
}

pub(crate) fn parse_jobs(s: &str) -> Result<usize, String> {
    s.parse()
        .ok()
        .filter(|&n: &usize| n > 0)
        .ok_or_else(|| format!("must be a positive integer, got `{s}`"))
}

pub(crate) fn parse_checkpoint_every(s: &str) -> Result<f64, String> {
    s.parse()
        .ok()
        .filter(|&x: &f64| x.is_finite() && x >= 0.0)
        .ok_or_else(|| format!("must be a number of seconds, 0 or more, got `{s}`"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent_and_checks_its_values() {
        Cli::command().debug_assert();
        let parse = |args: &str| Cli::try_parse_from(args.split_whitespace());
        match parse("xtask validate hydrostatic --tier smoke --jobs 2 --resume")
            .unwrap()
            .command
        {
            Command::Validate(a) => {
                assert_eq!(
                    (a.cases, a.tier, a.jobs, a.resume, a.shard),
                    (vec!["hydrostatic".to_string()], Tier::Smoke, 2, true, None)
                );
            }
            _ => panic!("not validate"),
        }
        match parse("xtask validate --tier paper --shard 2/3")
            .unwrap()
            .command
        {
            Command::Validate(a) => assert_eq!(a.shard, Some((2, 3))),
            _ => panic!("not validate"),
        }
        for bad in ["0/3", "4/3", "1/0", "2", "a/b"] {
            assert!(
                parse(&format!("xtask validate --shard {bad}")).is_err(),
                "{bad}"
            );
        }
        assert!(parse("xtask validate --shard 1/2 --list-runs").is_err());
        match parse("xtask validate composite_beach --tier paper --runs a_l0_0.005,b")
            .unwrap()
            .command
        {
            Command::Validate(a) => assert_eq!(a.runs, ["a_l0_0.005", "b"]),
            _ => panic!("not validate"),
        }
        for other in ["--shard 1/2", "--record", "--list-runs"] {
            assert!(
                parse(&format!("xtask validate --runs a {other}")).is_err(),
                "--runs with {other}"
            );
        }
        assert!(parse("xtask merge").is_err(), "merge needs folders");
        assert!(parse("xtask validate --tier huge").is_err());
        assert!(parse("xtask validate --jobs 0").is_err());
        assert!(parse("xtask render out/x --time 1 --x-range 1 --out a.svg").is_err());
        assert!(
            parse("xtask render out/x --out a.svg").is_err(),
            "--time is required"
        );
        assert!(parse("xtask render out/x --time 2.5 --x-range 1.0:1.5 --out a.svg").is_ok());
        // An unknown case is named with the list of cases.
        let args = |line: &str| match parse(line).unwrap().command {
            Command::Validate(a) => a,
            _ => panic!("not validate"),
        };
        let e = validate::options(&args("xtask validate nope --tier smoke")).unwrap_err();
        assert!(e.to_string().contains("hydrostatic"), "{e}");
        assert!(validate::options(&args("xtask validate hydrostatic --ablation")).is_err());
    }
}
