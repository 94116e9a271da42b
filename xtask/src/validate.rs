//! `cargo xtask validate`: runs cases in child processes, resumes, reports.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use validation::report::{Check, SummaryRow};
use validation::{cases, Tier};

use crate::output::{self, SnapshotOutcome};

/// Options of `validate`.
#[derive(Clone, Debug)]
pub struct ValidateOptions {
    pub(crate) cases: Vec<&'static cases::Case>,
    pub(crate) tier: Tier,
    pub(crate) jobs: usize,
    pub(crate) resume: bool,
    pub(crate) accept: bool,
    pub(crate) out: PathBuf,
    pub(crate) checkpoint_every_s: Option<f64>,
    /// Record the finished cases under `records` (`--record`).
    pub(crate) record: bool,
    /// Compare the cases with their records (`--compare-record`).
    pub(crate) compare_record: bool,
    /// The records' folder (default: validation/records).
    pub(crate) records: PathBuf,
    /// Only these runs, by label (`--runs`); empty: every run.
    pub(crate) runs: Vec<String>,
    /// Keep the finished runs in the repository (`--keep-runs`).
    pub(crate) keep_runs: bool,
}

/// Options of the internal `run-case`.
#[derive(Clone, Debug)]
pub struct RunCaseOptions {
    case: &'static cases::Case,
    tier: Tier,
    accept: bool,
    out: PathBuf,
    checkpoint_every_s: Option<f64>,
    /// Only these runs, by label; empty: every run.
    runs: Vec<String>,
}

/// What a case process leaves in `status.json`, written last: its presence with
/// `complete: true` means every other output of the case is whole.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Status {
    case: String,
    tier: Tier,
    complete: bool,
    pub(crate) error: Option<String>,
    checks: Vec<CheckRecord>,
    snapshot: Option<SnapshotOutcome>,
    summary: Vec<SummaryRecord>,
    pub(crate) wall_time_s: f64,
    /// The case's figures, file names in its folder, in the order it declared them.
    #[serde(default)]
    figures: Vec<String>,
    /// The runs it reported on when given a selection (`--runs`); empty: the whole tier.
    #[serde(default)]
    selection: Vec<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct CheckRecord {
    metric: String,
    value: f64,
    limit: String,
    source: String,
    passed: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct SummaryRecord {
    variant: String,
    errors: Vec<(String, f64)>,
    wall_time_s: f64,
    particle_steps_per_s: f64,
    mean_ppe_iterations: f64,
}

impl From<&Check> for CheckRecord {
    fn from(c: &Check) -> Self {
        CheckRecord {
            metric: c.metric.clone(),
            value: c.value,
            limit: c.limit.to_string(),
            source: c.source.clone(),
            passed: c.passed,
        }
    }
}

impl From<&SummaryRow> for SummaryRecord {
    fn from(r: &SummaryRow) -> Self {
        SummaryRecord {
            variant: r.variant.clone(),
            errors: r.errors.clone(),
            wall_time_s: r.wall_time_s,
            particle_steps_per_s: r.particle_steps_per_s,
            mean_ppe_iterations: r.mean_ppe_iterations,
        }
    }
}

impl Status {
    pub(crate) fn passed(&self) -> bool {
        self.complete
            && self.error.is_none()
            && self.checks.iter().all(|c| c.passed)
            && match self.snapshot {
                Some(SnapshotOutcome::Matched | SnapshotOutcome::Accepted) => true,
                Some(SnapshotOutcome::NotAsserted) => !self.selection.is_empty(),
                _ => false,
            }
    }
}

pub(crate) fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

pub(crate) fn lookup(name: &str) -> Result<&'static cases::Case> {
    cases::find(name).with_context(|| {
        let names: Vec<&str> = cases::CASES.iter().map(|c| c.name).collect();
        format!("unknown case `{name}`; the cases are: {}", names.join(", "))
    })
}

/// `validate`'s command line.
#[derive(Clone, Debug, clap::Args)]
pub struct ValidateArgs {
    /// Cases to run (default: the suite; see `cargo xtask list`).
    pub cases: Vec<String>,
    /// Tier: smoke, standard or paper.
    #[arg(long, default_value = "standard", value_parser = crate::parse_tier)]
    pub tier: Tier,
    /// Cases run in parallel processes; each gets cores / N solver threads
    /// (MPS_THREADS overrides).
    #[arg(long, default_value_t = 1, value_parser = crate::parse_jobs)]
    pub jobs: usize,
    /// Skip cases whose complete output for this tier exists, and reuse the finished
    /// runs of the rest.
    #[arg(long)]
    pub resume: bool,
    /// Record changed or new metric snapshots instead of failing.
    #[arg(long)]
    pub accept_snapshots: bool,
    /// Run the ablation instead of the suite: each refinement off alone, on the
    /// suite's scenes.
    #[arg(long)]
    pub ablation: bool,
    /// Output folder (default: target/validation).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print every run of the tier (case, store key, label, estimated particle-steps) as
    /// JSON lines, and run nothing.
    #[arg(long, conflicts_with = "shard")]
    pub list_runs: bool,
    /// Run only the K-th of N shares of the tier's runs (balanced by estimated
    /// particle-steps, the longest first) into --out, resuming its finished runs; judge
    /// nothing (`cargo xtask merge` does).
    #[arg(long, value_name = "K/N", value_parser = crate::shard::parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// Wall-clock seconds between the checkpoints of a long run (the composite beach),
    /// from which `--resume` continues it; 0: none.
    #[arg(long, value_name = "SECONDS", default_value_t = DEFAULT_CHECKPOINT_EVERY_S,
          value_parser = crate::parse_checkpoint_every)]
    pub checkpoint_every: f64,
    /// Record each finished case's metrics, checks, tables and figures, with the commit,
    /// the runs' scene hashes, the machine and the wall time, under
    /// validation/records/<tier>/<case>/ (to commit: the paper tier runs once).
    #[arg(long, conflicts_with_all = ["shard", "list_runs"])]
    pub record: bool,
    /// Compare each case with its record and report what moved (with --resume, a
    /// complete output folder is compared without running again).
    #[arg(long)]
    pub compare_record: bool,
    /// Folder of the records (default: validation/records).
    #[arg(long, hide = true)]
    pub records: Option<PathBuf>,
    /// Run only the runs with these labels (comma-separated, as `--list-runs` prints
    /// them), resuming their stored runs and checkpoints in --out, and report on them
    /// alone: the report is written but not snapshot-asserted nor recorded, and it is not
    /// the tier's complete output for a later `--resume`. The composite beach reports on
    /// a selection; a case that cannot fails, saying its other runs were not run.
    #[arg(long, value_name = "LABEL", value_delimiter = ',',
          conflicts_with_all = ["shard", "list_runs", "record", "compare_record", "ablation"])]
    pub runs: Vec<String>,
    /// Keep each finished run of the cases (of the --runs selection, if any) under
    /// validation/records/runs/<tier>/<case>/, to commit: a later `--resume` takes a kept
    /// run where its output folder has none, so that a tier's hours-long runs gather over
    /// several sittings.
    #[arg(long, conflicts_with_all = ["shard", "list_runs"])]
    pub keep_runs: bool,
}

/// Seconds of wall time between a run's checkpoints, by default: a cut-off paper-tier run
/// loses at most this much, at the cost of one write of its state (a few MB) each time.
pub const DEFAULT_CHECKPOINT_EVERY_S: f64 = 300.0;

/// `Some(seconds)`, or none for 0.
pub(crate) fn checkpoint_interval(seconds: f64) -> Option<f64> {
    (seconds > 0.0).then_some(seconds)
}

/// `validate`'s options from its command line: the named cases (the suite when none are
/// named, the ablation alone with `ablation`).
pub fn options(a: &ValidateArgs) -> Result<ValidateOptions> {
    let mut o = ValidateOptions {
        cases: a.cases.iter().map(|n| lookup(n)).collect::<Result<_>>()?,
        tier: a.tier,
        jobs: a.jobs,
        resume: a.resume,
        accept: a.accept_snapshots,
        out: a
            .out
            .clone()
            .unwrap_or_else(|| workspace_root().join("target/validation")),
        checkpoint_every_s: checkpoint_interval(a.checkpoint_every),
        record: a.record,
        compare_record: a.compare_record,
        records: a
            .records
            .clone()
            .unwrap_or_else(|| workspace_root().join("validation/records")),
        runs: a.runs.clone(),
        keep_runs: a.keep_runs,
    };
    if a.ablation {
        // The ablation alone: it runs the suite's scenes itself.
        if !o.cases.is_empty() {
            bail!("--ablation runs the ablation case alone; name no other case with it");
        }
        o.cases.push(lookup(cases::ablation::NAME)?);
    }
    if o.cases.is_empty() {
        o.cases = cases::CASES.iter().filter(|c| c.in_default_suite).collect();
    }
    if !o.runs.is_empty() {
        let planned = crate::shard::plan(&o);
        let unknown: Vec<&String> = o
            .runs
            .iter()
            .filter(|l| !planned.iter().any(|r| &r.label == *l))
            .collect();
        if !unknown.is_empty() {
            bail!(
                "--runs: no run of the {} tier of {} is labelled {}; its runs are: {}",
                o.tier,
                o.cases
                    .iter()
                    .map(|c| c.name)
                    .collect::<Vec<_>>()
                    .join(", "),
                unknown
                    .iter()
                    .map(|l| format!("`{l}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
                planned
                    .iter()
                    .map(|r| r.label.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    Ok(o)
}

/// `run-case`'s options.
pub fn run_case_options(
    name: &str,
    tier: Tier,
    accept: bool,
    out: Option<PathBuf>,
    checkpoint_every: f64,
    runs: Vec<String>,
) -> Result<RunCaseOptions> {
    Ok(RunCaseOptions {
        case: lookup(name)?,
        tier,
        accept,
        out: out.unwrap_or_else(|| workspace_root().join("target/validation")),
        checkpoint_every_s: checkpoint_interval(checkpoint_every),
        runs,
    })
}

/// Finished runs of a case as JSON files in `<out>/<case>/runs/`, and the checkpoints of
/// unfinished ones beside them (`<key>.ckpt`), written atomically, so that `--resume`
/// continues a long case from its last finished run and each unfinished run from its last
/// checkpoint.
pub(crate) struct FileStore {
    pub(crate) dir: PathBuf,
    /// Seconds between checkpoints; none: no checkpoints.
    pub(crate) checkpoint_every_s: Option<f64>,
}

impl FileStore {
    fn checkpoint_path(&self, key: &str) -> PathBuf {
        self.dir.join(format!("{key}.ckpt"))
    }
}

impl cases::RunStore for FileStore {
    fn load(&self, key: &str) -> Option<serde_json::Value> {
        serde_json::from_str(&fs::read_to_string(self.dir.join(format!("{key}.json"))).ok()?).ok()
    }

    fn save(&self, key: &str, value: &serde_json::Value) {
        let path = self.dir.join(format!("{key}.json"));
        if let Err(e) = output::write_atomic(&path, value.to_string().as_bytes()) {
            eprintln!("warning: could not store {}: {e:#}", path.display());
        }
    }

    fn checkpoint_every_s(&self) -> Option<f64> {
        self.checkpoint_every_s
    }

    fn load_checkpoint(&self, key: &str) -> Option<Vec<u8>> {
        fs::read(self.checkpoint_path(key)).ok()
    }

    fn save_checkpoint(&self, key: &str, bytes: &[u8]) {
        let path = self.checkpoint_path(key);
        if let Err(e) = output::write_atomic(&path, bytes) {
            eprintln!(
                "warning: could not write the checkpoint {}: {e:#}",
                path.display()
            );
        }
    }

    fn remove_checkpoint(&self, key: &str) {
        let _ = fs::remove_file(self.checkpoint_path(key));
    }
}

pub(crate) fn read_status(dir: &Path) -> Option<Status> {
    serde_json::from_str(&fs::read_to_string(dir.join("status.json")).ok()?).ok()
}

/// Runs the cases and reports; `Ok(false)` when anything failed.
pub fn validate(o: &ValidateOptions) -> Result<bool> {
    fs::create_dir_all(&o.out).with_context(|| format!("creating {}", o.out.display()))?;
    let exe = std::env::current_exe().context("locating the xtask executable")?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = std::env::var("MPS_THREADS")
        .ok()
        .unwrap_or_else(|| (cores / o.jobs).max(1).to_string());
    let start = Instant::now();
    let mut pending: Vec<&'static cases::Case> = Vec::new();
    for case in &o.cases {
        let dir = o.out.join(case.name);
        match read_status(&dir) {
            Some(s)
                if o.resume
                    && s.complete
                    && s.tier == o.tier
                    && s.selection.is_empty()
                    && o.runs.is_empty() =>
            {
                println!(
                    "[{}] resumed: complete output for the {} tier exists",
                    case.name, o.tier
                );
            }
            _ => pending.push(case),
        }
    }
    let mut running: Vec<(&'static cases::Case, std::process::Child)> = Vec::new();
    let mut queue = pending.into_iter();
    let mut launch_failed = Vec::new();
    loop {
        while running.len() < o.jobs {
            let Some(case) = queue.next() else { break };
            let dir = o.out.join(case.name);
            // A stale status must not pass for this run's result; stored runs are reused
            // only when resuming (they may come from older code otherwise).
            let _ = fs::remove_file(dir.join("status.json"));
            if !o.resume {
                let _ = fs::remove_dir_all(dir.join("runs"));
            }
            fs::create_dir_all(&dir)?;
            if o.resume {
                let kept = crate::record::seed_store(
                    &o.records,
                    o.tier.name(),
                    case.name,
                    &dir.join("runs"),
                )?;
                if kept > 0 {
                    println!(
                        "[{}] {kept} kept runs taken from {}",
                        case.name,
                        crate::record::kept_dir(&o.records, o.tier.name(), case.name).display()
                    );
                }
            }
            let mut cmd = Command::new(&exe);
            cmd.arg("run-case")
                .arg(case.name)
                .arg("--tier")
                .arg(o.tier.name())
                .arg("--out")
                .arg(&o.out);
            if o.accept {
                cmd.arg("--accept-snapshots");
            }
            cmd.arg("--checkpoint-every")
                .arg(o.checkpoint_every_s.unwrap_or(0.0).to_string());
            if !o.runs.is_empty() {
                cmd.arg("--runs").arg(o.runs.join(","));
            }
            cmd.env("MPS_THREADS", &threads);
            if o.jobs > 1 {
                let log = fs::File::create(dir.join("log.txt"))?;
                cmd.stdout(Stdio::from(log.try_clone()?))
                    .stderr(Stdio::from(log));
            }
            println!(
                "[{}] running at the {} tier ({} solver threads)",
                case.name, o.tier, threads
            );
            match cmd.spawn() {
                Ok(child) => running.push((case, child)),
                Err(e) => launch_failed.push(format!("{}: could not start: {e}", case.name)),
            }
        }
        if running.is_empty() {
            break;
        }
        // Wait for whichever case finishes first.
        let mut finished = None;
        while finished.is_none() {
            for (k, (_, child)) in running.iter_mut().enumerate() {
                if let Some(exit) = child.try_wait()? {
                    finished = Some((k, exit));
                    break;
                }
            }
            if finished.is_none() {
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
        }
        let (k, exit) = finished.expect("a case finished");
        let (case, _) = running.swap_remove(k);
        let status = read_status(&o.out.join(case.name));
        let ok = status.as_ref().is_some_and(Status::passed);
        // A process that left no status says how it ended (a signal: killed, or a crash).
        let how = if status.is_none() {
            ended(&exit)
        } else {
            String::new()
        };
        println!(
            "[{}] {}{how}",
            case.name,
            if ok { "passed" } else { "FAILED" }
        );
    }
    // Compared before recording, so that the comparison is with the previous record.
    let mut extra = String::new();
    if o.compare_record {
        let lines = crate::record::compare(o, &o.records)?;
        println!("\nagainst the records in {}:", o.records.display());
        for l in &lines {
            println!("{l}");
        }
        extra.push_str("\n## Against the recorded results\n\n```\n");
        extra.push_str(&lines.join("\n"));
        extra.push_str("\n```\n");
    }
    if o.keep_runs {
        let lines = crate::record::keep_runs(o, &o.records)?;
        println!("\nkept runs:");
        for l in &lines {
            println!("  {l}");
        }
        extra.push_str("\n## Kept runs\n\n");
        if lines.is_empty() {
            extra.push_str("None: no finished run.\n");
        }
        for l in &lines {
            extra.push_str(&format!("- {l}\n"));
        }
    }
    if o.record {
        let (recorded, left_out) = crate::record::record(o, &o.records)?;
        let dir = crate::record::tier_dir(&o.records, o.tier.name());
        println!(
            "\nrecorded under {}: {}",
            dir.display(),
            recorded.join(", ")
        );
        for l in &left_out {
            println!("not recorded: {l}");
        }
        extra.push_str(&format!(
            "\n## Recorded\n\nUnder `{}`: {}.{}\n",
            dir.display(),
            if recorded.is_empty() {
                "none".to_string()
            } else {
                recorded.join(", ")
            },
            left_out
                .iter()
                .map(|l| format!(" Not recorded: {l}."))
                .collect::<String>()
        ));
    }
    report(o, &launch_failed, start.elapsed().as_secs_f64(), &extra)
}

/// How a case process ended, for the line of a case that left no status: its signal or
/// its exit code.
fn ended(exit: &std::process::ExitStatus) -> String {
    #[cfg(unix)]
    if let Some(signal) = std::os::unix::process::ExitStatusExt::signal(exit) {
        return format!(" (its process was killed by signal {signal})");
    }
    exit.code().map_or_else(String::new, |c| {
        format!(" (its process exited with code {c})")
    })
}

fn report(o: &ValidateOptions, launch_failed: &[String], wall: f64, extra: &str) -> Result<bool> {
    let mut md = String::new();
    md.push_str(&format!("# Validation summary ({} tier)\n\n", o.tier));
    md.push_str("| case | variant | key errors | wall time [s] | particle-steps/s | mean PPE iterations |\n");
    md.push_str("|---|---|---|---:|---:|---:|\n");
    let mut failures: Vec<String> = launch_failed.to_vec();
    for case in &o.cases {
        match read_status(&o.out.join(case.name)) {
            None => failures.push(format!(
                "{}: no complete output (the case process crashed; see its log)",
                case.name
            )),
            Some(s) => {
                for r in &s.summary {
                    let errs: Vec<String> = r
                        .errors
                        .iter()
                        .map(|(k, v)| format!("{k} = {v:.4}"))
                        .collect();
                    md.push_str(&format!(
                        "| {} | {} | {} | {:.1} | {:.0} | {:.1} |\n",
                        s.case,
                        r.variant,
                        errs.join(", "),
                        r.wall_time_s,
                        r.particle_steps_per_s,
                        r.mean_ppe_iterations
                    ));
                }
                if let Some(e) = &s.error {
                    failures.push(format!("{}: {e}", s.case));
                }
                if s.tier != o.tier {
                    failures.push(format!(
                        "{}: output is for the {} tier, not {}",
                        s.case, s.tier, o.tier
                    ));
                }
                for c in s.checks.iter().filter(|c| !c.passed) {
                    failures.push(format!(
                        "{}: {} = {:.5} misses its tolerance {} ({})",
                        s.case, c.metric, c.value, c.limit, c.source
                    ));
                }
                match s.snapshot {
                    Some(SnapshotOutcome::Changed) => failures.push(format!(
                        "{}: metrics snapshot changed (validation/snapshots/{}__{}.snap.new); review it, then rerun \
                         with --accept-snapshots if the change is intended",
                        s.case, s.case, s.tier
                    )),
                    None if s.error.is_none() => failures.push(format!("{}: no snapshot assertion ran", s.case)),
                    Some(SnapshotOutcome::NotAsserted) if s.selection.is_empty() => failures.push(
                        format!("{}: its snapshot was not asserted", s.case),
                    ),
                    _ => {}
                }
            }
        }
    }
    md.push_str("\n## Tolerance checks\n\n| case | metric | value | tolerance | source | result |\n|---|---|---:|---|---|---|\n");
    for case in &o.cases {
        if let Some(s) = read_status(&o.out.join(case.name)) {
            for c in &s.checks {
                md.push_str(&format!(
                    "| {} | {} | {:.5} | {} | {} | {} |\n",
                    s.case,
                    c.metric,
                    c.value,
                    c.limit,
                    c.source,
                    if c.passed { "pass" } else { "**FAIL**" }
                ));
            }
        }
    }
    if !o.runs.is_empty() {
        md.push_str(&format!(
            "\nA selection of the {} tier's runs ({}): the cases report on them alone, and \
             their metrics are not snapshot-asserted.\n",
            o.tier,
            o.runs.join(", ")
        ));
    }
    if failures.is_empty() {
        md.push_str(&format!(
            "\nAll {} case(s) passed in {wall:.0} s.\n",
            o.cases.len()
        ));
    } else {
        md.push_str("\n## Failures\n\n");
        for f in &failures {
            md.push_str(&format!("- {f}\n"));
        }
    }
    let statuses: Vec<Status> = o
        .cases
        .iter()
        .filter_map(|c| read_status(&o.out.join(c.name)))
        .collect();
    md.push_str(&time_table(&statuses, wall));
    // Speed against error across the suite: a point per case, size and variant, the
    // first (headline) error of each summary line.
    let mut series = Vec::new();
    md.push_str("\n## Speed against error\n\nEach case's headline error (the first of its key errors) against the run's wall time; one point per case, size and variant.\n\n| case | variant | headline error | abs | wall time [s] | particle-steps/s |\n|---|---|---|---:|---:|---:|\n");
    for s in &statuses {
        let mut points = Vec::new();
        for r in &s.summary {
            if let Some((name, v)) = r.errors.first() {
                md.push_str(&format!(
                    "| {} | {} | {name} | {:.4} | {:.1} | {:.0} |\n",
                    s.case,
                    r.variant,
                    v.abs(),
                    r.wall_time_s,
                    r.particle_steps_per_s
                ));
                points.push((r.wall_time_s, v.abs()));
            }
        }
        if !points.is_empty() {
            series.push(mps_plot::chart::Series {
                label: s.case.clone(),
                points,
                style: mps_plot::chart::SeriesStyle::Points,
            });
        }
    }
    let figure = "speed_vs_error.svg";
    let drawn = !series.is_empty()
        && mps_plot::chart::line_chart(
            &o.out.join(figure),
            &format!("Wall time against headline error, {} tier", o.tier),
            &mps_plot::chart::Axis {
                label: "wall time of the run [s]".into(),
                log: true,
                range: None,
            },
            &mps_plot::chart::Axis {
                label: "|headline error|".into(),
                log: true,
                range: None,
            },
            &series,
        )
        .map_err(|e| eprintln!("warning: the speed-against-error figure was not drawn: {e:#}"))
        .is_ok();
    if drawn {
        md.push_str(&format!("\n![speed against error]({figure})\n"));
    }
    md.push_str("\n## Figures\n");
    for s in &statuses {
        if s.figures.is_empty() {
            continue;
        }
        md.push_str(&format!("\n### {}\n\n", s.case));
        for f in &s.figures {
            md.push_str(&format!(
                "![{}]({}/{f})\n\n",
                f.trim_end_matches(".svg"),
                s.case
            ));
        }
    }
    md.push_str(extra);
    let path = o.out.join("summary.md");
    output::write_atomic(&path, md.as_bytes())?;
    let html = report_html(o.tier, &statuses, &failures, drawn.then_some(figure), wall);
    output::write_atomic(&o.out.join("report.html"), html.as_bytes())?;
    println!("\nsummary: {}", path.display());
    println!("report: {}", o.out.join("report.html").display());
    for f in &failures {
        eprintln!("FAILED {f}");
    }
    Ok(failures.is_empty())
}

/// The time each case took (its process, plots included), the solver runs' wall times
/// summed (which exceeds the case's time where runs went side by side), and the elapsed
/// time of the whole invocation: what the tier costs (VALIDATION.md: the standard tier
/// well under an hour on two cores).
fn time_table(statuses: &[Status], wall: f64) -> String {
    let mut md = String::from(
        "\n## Time\n\n| case | wall time [s] | runs | the runs' wall times summed [s] |\n|---|---:|---:|---:|\n",
    );
    for s in statuses {
        let summed = s.summary.iter().fold(0.0, |a, r| a + r.wall_time_s);
        md.push_str(&format!(
            "| {} | {:.0} | {} | {:.0} |\n",
            s.case,
            s.wall_time_s,
            s.summary.len(),
            summed
        ));
    }
    md.push_str(&format!(
        "| **this invocation, elapsed** | **{wall:.0}** ({:.1} min) | | |\n",
        wall / 60.0
    ));
    md
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// One page a browser opens as it is: per case its verdict, its summary lines, its
/// checks and its figures inline (relative links to the SVG files beside it).
fn report_html(
    tier: Tier,
    statuses: &[Status],
    failures: &[String],
    suite_figure: Option<&str>,
    wall: f64,
) -> String {
    let mut h = String::new();
    h.push_str(&format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>Validation report ({tier} tier)</title>\n\
         <style>body{{font-family:sans-serif;max-width:1500px;margin:2em auto;padding:0 1em;color:#222}}\
         table{{border-collapse:collapse;margin:0.5em 0 1.5em}}td,th{{border:1px solid #bbb;padding:3px 8px;font-size:14px}}\
         th{{background:#eee}}td.num{{text-align:right}}.pass{{color:#1a7f37}}.fail{{color:#c00;font-weight:bold}}\
         img{{max-width:100%;border:1px solid #ddd;margin:0.5em 0}}nav a{{margin-right:1em}}</style></head><body>\n"
    ));
    h.push_str(&format!(
        "<h1>Validation report, {tier} tier</h1>\n<p>{} case(s), {:.0} s. {}</p>\n",
        statuses.len(),
        wall,
        if failures.is_empty() {
            "<span class=\"pass\">Every check passed.</span>".to_string()
        } else {
            format!(
                "<span class=\"fail\">{} failure(s), listed at the end.</span>",
                failures.len()
            )
        }
    ));
    h.push_str("<nav>");
    for s in statuses {
        h.push_str(&format!("<a href=\"#{0}\">{0}</a>", escape(&s.case)));
    }
    h.push_str("</nav>\n");
    if let Some(f) = suite_figure {
        h.push_str(&format!(
            "<h2>Speed against error</h2>\n<img src=\"{f}\" alt=\"wall time against headline error\">\n"
        ));
    }
    for s in statuses {
        let verdict = if s.passed() {
            "<span class=\"pass\">passed</span>"
        } else {
            "<span class=\"fail\">FAILED</span>"
        };
        h.push_str(&format!(
            "<h2 id=\"{0}\">{0}: {verdict} ({1:.0} s)</h2>\n",
            escape(&s.case),
            s.wall_time_s
        ));
        if let Some(e) = &s.error {
            h.push_str(&format!("<p class=\"fail\">{}</p>\n", escape(e)));
        }
        if !s.summary.is_empty() {
            h.push_str("<table><tr><th>variant</th><th>key errors</th><th>wall time [s]</th><th>particle-steps/s</th><th>mean PPE iterations</th></tr>\n");
            for r in &s.summary {
                let errs: Vec<String> = r
                    .errors
                    .iter()
                    .map(|(k, v)| format!("{k} = {v:.4}"))
                    .collect();
                h.push_str(&format!(
                    "<tr><td>{}</td><td>{}</td><td class=\"num\">{:.1}</td><td class=\"num\">{:.0}</td><td class=\"num\">{:.1}</td></tr>\n",
                    escape(&r.variant),
                    escape(&errs.join(", ")),
                    r.wall_time_s,
                    r.particle_steps_per_s,
                    r.mean_ppe_iterations
                ));
            }
            h.push_str("</table>\n");
        }
        if !s.checks.is_empty() {
            h.push_str("<table><tr><th>metric</th><th>value</th><th>tolerance</th><th>source</th><th>result</th></tr>\n");
            for c in &s.checks {
                h.push_str(&format!(
                    "<tr><td>{}</td><td class=\"num\">{:.5}</td><td>{}</td><td>{}</td><td class=\"{}\">{}</td></tr>\n",
                    escape(&c.metric),
                    c.value,
                    escape(&c.limit),
                    escape(&c.source),
                    if c.passed { "pass" } else { "fail" },
                    if c.passed { "pass" } else { "FAIL" }
                ));
            }
            h.push_str("</table>\n");
        }
        for f in &s.figures {
            h.push_str(&format!(
                "<img src=\"{0}/{1}\" alt=\"{1}\" loading=\"lazy\">\n",
                escape(&s.case),
                escape(f)
            ));
        }
    }
    if !failures.is_empty() {
        h.push_str("<h2>Failures</h2>\n<ul>\n");
        for f in failures {
            h.push_str(&format!("<li>{}</li>\n", escape(f)));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("</body></html>\n");
    h
}

/// Runs one case in this process and writes its outputs; `Ok(false)` when it failed.
pub fn run_case(o: &RunCaseOptions) -> Result<bool> {
    let dir = o.out.join(o.case.name);
    fs::create_dir_all(&dir)?;
    let start = Instant::now();
    let store = FileStore {
        dir: dir.join("runs"),
        checkpoint_every_s: o.checkpoint_every_s,
    };
    let ctx = cases::Context {
        tier: o.tier,
        store: Some(&store),
        share: if o.runs.is_empty() {
            cases::Share::All
        } else {
            cases::Share::Only(&o.runs)
        },
    };
    let status = match (o.case.run)(&ctx) {
        Err(e) => {
            eprintln!("[{}] error: {e}", o.case.name);
            Status {
                case: o.case.name.into(),
                tier: o.tier,
                complete: true,
                error: Some(e.message),
                checks: Vec::new(),
                snapshot: None,
                summary: Vec::new(),
                wall_time_s: start.elapsed().as_secs_f64(),
                figures: Vec::new(),
                selection: o.runs.clone(),
            }
        }
        Ok(report) => {
            for t in &report.tables {
                output::write_table(&dir, t)?;
            }
            let mut metrics = report.metrics.clone();
            metrics["checks"] = serde_json::to_value(&report.checks)?;
            output::write_atomic(
                &dir.join("metrics.json"),
                serde_json::to_string_pretty(&metrics)?.as_bytes(),
            )?;
            let mut figures = Vec::new();
            for f in &report.figures {
                let path = output::draw(&dir, &report, f)?;
                println!("[{}] figure {}", o.case.name, path.display());
                if let Some(name) = path.file_name().and_then(|n| n.to_str()) {
                    figures.push(name.to_string());
                }
            }
            let snapshot = if o.runs.is_empty() {
                output::assert_snapshot(
                    &workspace_root().join("validation/snapshots"),
                    &report,
                    o.tier,
                    o.accept,
                )
            } else {
                println!(
                    "[{}] a selection of the {} tier's runs ({}): its metrics are not \
                     snapshot-asserted",
                    o.case.name,
                    o.tier,
                    o.runs.join(", ")
                );
                SnapshotOutcome::NotAsserted
            };
            for c in &report.checks {
                println!(
                    "[{}] {} {} = {:.5} ({})",
                    o.case.name,
                    if c.passed { "pass" } else { "FAIL" },
                    c.metric,
                    c.value,
                    c.limit
                );
            }
            Status {
                case: o.case.name.into(),
                tier: o.tier,
                complete: true,
                error: None,
                checks: report.checks.iter().map(CheckRecord::from).collect(),
                snapshot: Some(snapshot),
                summary: report.summary.iter().map(SummaryRecord::from).collect(),
                wall_time_s: start.elapsed().as_secs_f64(),
                figures,
                selection: o.runs.clone(),
            }
        }
    };
    let passed = status.passed();
    output::write_atomic(
        &dir.join("status.json"),
        serde_json::to_string_pretty(&status)?.as_bytes(),
    )?;
    Ok(passed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(unix)]
    #[test]
    fn a_case_process_that_left_no_status_says_how_it_ended() {
        use std::os::unix::process::ExitStatusExt;
        // Raw wait statuses: a signal in the low bits, an exit code shifted by eight.
        let killed = std::process::ExitStatus::from_raw(9);
        assert_eq!(ended(&killed), " (its process was killed by signal 9)");
        let exited = std::process::ExitStatus::from_raw(101 << 8);
        assert_eq!(ended(&exited), " (its process exited with code 101)");
    }

    #[test]
    fn the_file_store_keeps_one_checkpoint_per_run_until_the_run_is_stored() {
        use cases::RunStore;
        let dir = std::env::temp_dir().join(format!("xtask-store-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let store = FileStore {
            dir: dir.clone(),
            checkpoint_every_s: checkpoint_interval(DEFAULT_CHECKPOINT_EVERY_S),
        };
        assert_eq!(store.checkpoint_every_s(), Some(300.0));
        assert_eq!(store.load_checkpoint("a"), None);
        store.save_checkpoint("a", b"first");
        store.save_checkpoint("a", b"second");
        assert_eq!(store.load_checkpoint("a").as_deref(), Some(&b"second"[..]));
        assert_eq!(store.load_checkpoint("b"), None);
        store.remove_checkpoint("a");
        assert_eq!(store.load_checkpoint("a"), None);
        let off = FileStore {
            dir: dir.clone(),
            checkpoint_every_s: checkpoint_interval(0.0),
        };
        assert_eq!(off.checkpoint_every_s(), None);
        let _ = fs::remove_dir_all(&dir);
    }

    fn status(case: &str, case_wall: f64, runs: &[f64]) -> Status {
        Status {
            case: case.into(),
            tier: Tier::Standard,
            complete: true,
            error: None,
            checks: Vec::new(),
            snapshot: None,
            summary: runs
                .iter()
                .map(|&w| SummaryRecord {
                    variant: "v".into(),
                    errors: Vec::new(),
                    wall_time_s: w,
                    particle_steps_per_s: 1.0,
                    mean_ppe_iterations: 1.0,
                })
                .collect(),
            wall_time_s: case_wall,
            figures: Vec::new(),
            selection: Vec::new(),
        }
    }

    #[test]
    fn a_report_on_a_selection_passes_unasserted_and_the_whole_tier_does_not() {
        let mut s = status("a", 1.0, &[]);
        s.snapshot = Some(SnapshotOutcome::NotAsserted);
        assert!(!s.passed(), "the whole tier must be snapshot-asserted");
        s.selection = vec!["B_tanh_l0_0.005_courant".into()];
        assert!(s.passed());
        s.snapshot = Some(SnapshotOutcome::Changed);
        assert!(!s.passed());
    }

    #[test]
    fn the_time_table_gives_each_case_its_runs_and_the_elapsed_total() {
        let md = time_table(
            &[status("a", 100.0, &[60.0, 70.0]), status("b", 20.0, &[])],
            150.0,
        );
        assert!(md.contains("| a | 100 | 2 | 130 |"), "{md}");
        assert!(md.contains("| b | 20 | 0 | 0 |"), "{md}");
        assert!(md.contains("**150** (2.5 min)"), "{md}");
    }
}
