//! A tier's runs spread over processes or cluster nodes (docs/cluster.md): `validate
//! --list-runs` prints them, `validate --shard K/N` runs the K-th of N shares into its own
//! output folder, and `merge` gathers the shares' run stores into one and judges every
//! case from it. The runs are independent and deterministic and the cases judge stored
//! runs exactly as fresh ones, so the merged report is the one-process report.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _, Result};
use serde::{Deserialize, Serialize};
use validation::cases::{self, balance, Plan, PlannedRun, Shard, Share};
use validation::Tier;

use crate::output;
use crate::validate::{self, FileStore, ValidateOptions};

/// Parses `K/N` (1 <= K <= N) as `--shard` takes it.
pub fn parse_shard(s: &str) -> std::result::Result<(usize, usize), String> {
    let (k, n) = s.split_once('/').ok_or("use K/N, e.g. 2/8")?;
    let int = |v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{v}` is not a whole number"))
    };
    let (k, n) = (int(k)?, int(n)?);
    if n == 0 || k == 0 || k > n {
        return Err(format!("need 1 <= K <= N, got {k}/{n}"));
    }
    Ok((k, n))
}

/// Every run of `o`'s cases at its tier, in case order and each case's schedule order.
/// The cases are run under a [`Share::Plan`]: each schedule records its runs and runs
/// none, so listing costs building each run's scene once.
pub fn plan(o: &ValidateOptions) -> Vec<PlannedRun> {
    let mut runs = Vec::new();
    for case in &o.cases {
        let plan = Plan::default();
        let ctx = cases::Context {
            tier: o.tier,
            store: None,
            share: Share::Plan(&plan),
        };
        // The case ends in an error (its runs were not run); only the plan is wanted.
        let _ = (case.run)(&ctx);
        runs.extend(plan.into_runs().into_iter().map(|r| PlannedRun {
            case: case.name.to_string(),
            ..r
        }));
    }
    runs
}

/// `validate --list-runs`: the tier's runs as JSON lines, each with where it stands in
/// `--out` (`"state"`: `"stored"`, `"checkpoint"` with its simulated time and step, or
/// `"not started"`), so that a tier run over several sittings shows what is left.
pub fn list_runs(o: &ValidateOptions) -> Result<bool> {
    for run in plan(o) {
        let mut line = serde_json::to_value(&run)?;
        let runs = o.out.join(&run.case).join("runs");
        let state = if runs.join(format!("{}.json", run.key)).is_file() {
            serde_json::json!({"state": "stored"})
        } else if let Ok(bytes) = fs::read(runs.join(format!("{}.ckpt", run.key))) {
            match mps_scene::checkpoint::Checkpoint::<serde_json::Value>::decode(&bytes) {
                Ok(c) => {
                    serde_json::json!({"state": "checkpoint", "time_s": c.state.time, "step": c.state.steps})
                }
                Err(e) => serde_json::json!({"state": "unreadable checkpoint", "error": e}),
            }
        } else {
            serde_json::json!({"state": "not started"})
        };
        if let (Some(line), serde_json::Value::Object(state)) = (line.as_object_mut(), state) {
            line.extend(state);
        }
        println!("{line}");
    }
    Ok(true)
}

/// What a shard's output folder records of it (`shard.json`), for `merge`.
#[derive(Debug, Serialize, Deserialize)]
struct Manifest {
    tier: Tier,
    /// This shard, from 1.
    shard: usize,
    /// Of how many.
    shards: usize,
    /// The cases of the tier, in order.
    cases: Vec<String>,
    /// The shard's runs.
    runs: Vec<PlannedRun>,
}

/// `validate --shard K/N`: runs the K-th share of the tier's runs into `o.out`, each case's
/// runs stored in `<out>/<case>/runs/` (kept from an earlier attempt: a requeued shard
/// resumes). Judges nothing. `Ok(false)` when one of its runs failed.
pub fn run_shard(o: &ValidateOptions, (k, n): (usize, usize)) -> Result<bool> {
    let all = plan(o);
    let share = balance(&all, n);
    let mine: Vec<PlannedRun> = all
        .iter()
        .zip(&share)
        .filter(|(_, &s)| s + 1 == k)
        .map(|(r, _)| r.clone())
        .collect();
    fs::create_dir_all(&o.out).with_context(|| format!("creating {}", o.out.display()))?;
    let manifest = Manifest {
        tier: o.tier,
        shard: k,
        shards: n,
        cases: o.cases.iter().map(|c| c.name.to_string()).collect(),
        runs: mine.clone(),
    };
    output::write_atomic(
        &o.out.join("shard.json"),
        serde_json::to_string_pretty(&manifest)?.as_bytes(),
    )?;
    let total: f64 = mine.iter().map(|r| r.particle_steps).sum();
    println!(
        "shard {k}/{n} of the {} tier: {} of {} runs, {:.3e} estimated particle-steps",
        o.tier,
        mine.len(),
        all.len(),
        total
    );
    let mut failures = Vec::new();
    for case in &o.cases {
        let keys: Vec<String> = mine
            .iter()
            .filter(|r| r.case == case.name)
            .map(|r| r.key.clone())
            .collect();
        if keys.is_empty() {
            continue;
        }
        let shard = Shard::new(keys);
        let store = FileStore {
            dir: o.out.join(case.name).join("runs"),
            checkpoint_every_s: o.checkpoint_every_s,
        };
        fs::create_dir_all(&store.dir)
            .with_context(|| format!("creating {}", store.dir.display()))?;
        let ctx = cases::Context {
            tier: o.tier,
            store: Some(&store),
            share: Share::Shard(&shard),
        };
        println!("[{}] running its runs of shard {k}/{n}", case.name);
        // The case cannot be judged from one shard's runs: its report is dropped.
        let _ = (case.run)(&ctx);
        failures.extend(shard.failures());
    }
    for f in &failures {
        eprintln!("FAILED {f}");
    }
    println!(
        "shard {k}/{n}: {} runs stored under {}, {} failed",
        mine.len() - failures.len(),
        o.out.display(),
        failures.len()
    );
    Ok(failures.is_empty())
}

/// `cargo xtask merge`'s command line.
#[derive(Clone, Debug, clap::Args)]
pub struct MergeArgs {
    /// The output folders of `validate --shard` (each with its shard.json).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder of the merged store and report (default: target/validation).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Cases judged in parallel processes, as `validate --jobs`.
    #[arg(long, default_value_t = 1, value_parser = crate::parse_jobs)]
    pub jobs: usize,
    /// Record changed or new metric snapshots instead of failing.
    #[arg(long)]
    pub accept_snapshots: bool,
    /// Record the judged cases under validation/records/<tier>/ (as `validate --record`).
    #[arg(long)]
    pub record: bool,
    /// Compare the judged cases with their records (as `validate --compare-record`).
    #[arg(long)]
    pub compare_record: bool,
}

/// Reads a shard's manifest, naming the folder in errors.
fn manifest(dir: &Path) -> Result<Manifest> {
    let path = dir.join("shard.json");
    let text = fs::read_to_string(&path).with_context(|| {
        format!(
            "reading {} (is {} a `validate --shard` output folder?)",
            path.display(),
            dir.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a shard manifest", path.display()))
}

/// Copies the stored runs of `from` into `to` (a file already there is kept: a run is
/// one shard's); returns (copied, already there).
fn copy_runs(from: &Path, to: &Path) -> Result<(usize, usize)> {
    let Ok(entries) = fs::read_dir(from) else {
        return Ok((0, 0));
    };
    fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    let (mut copied, mut kept) = (0, 0);
    for entry in entries {
        let path = entry?.path();
        if path.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        let target = to.join(path.file_name().expect("a file has a name"));
        if target.exists() {
            kept += 1;
            continue;
        }
        let bytes = fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        output::write_atomic(&target, &bytes)?;
        copied += 1;
    }
    Ok((copied, kept))
}

/// `cargo xtask merge DIR...`: the shards' stores gathered into one, then `validate` of
/// their cases from it. `Ok(false)` when a case failed, as `validate`.
pub fn merge(a: &MergeArgs) -> Result<bool> {
    let manifests: Vec<Manifest> = a.dirs.iter().map(|d| manifest(d)).collect::<Result<_>>()?;
    let first = &manifests[0];
    let mut seen = BTreeMap::new();
    for (m, dir) in manifests.iter().zip(&a.dirs) {
        if (m.tier, m.shards, &m.cases) != (first.tier, first.shards, &first.cases) {
            bail!(
                "{}: shard {}/{} of the {} tier, cases {:?}; {} is {}/{} of the {} tier, cases {:?}",
                dir.display(),
                m.shard,
                m.shards,
                m.tier,
                m.cases,
                a.dirs[0].display(),
                first.shard,
                first.shards,
                first.tier,
                first.cases
            );
        }
        if let Some(other) = seen.insert(m.shard, dir) {
            bail!(
                "{} and {} are both shard {}/{}",
                other.display(),
                dir.display(),
                m.shard,
                m.shards
            );
        }
    }
    let missing: Vec<usize> = (1..=first.shards)
        .filter(|k| !seen.contains_key(k))
        .collect();
    if !missing.is_empty() {
        eprintln!(
            "warning: shards {missing:?} of {} are not given; their runs are run here",
            first.shards
        );
    }
    let o = ValidateOptions {
        cases: first
            .cases
            .iter()
            .map(|n| validate::lookup(n))
            .collect::<Result<_>>()?,
        tier: first.tier,
        jobs: a.jobs,
        resume: true,
        accept: a.accept_snapshots,
        out: a
            .out
            .clone()
            .unwrap_or_else(|| validate::workspace_root().join("target/validation")),
        checkpoint_every_s: validate::checkpoint_interval(validate::DEFAULT_CHECKPOINT_EVERY_S),
        record: a.record,
        compare_record: a.compare_record,
        records: validate::workspace_root().join("validation/records"),
        runs: Vec::new(),
        keep_runs: false,
    };
    let (mut copied, mut kept) = (0, 0);
    for dir in &a.dirs {
        for case in &first.cases {
            let (c, k) = copy_runs(&dir.join(case).join("runs"), &o.out.join(case).join("runs"))?;
            copied += c;
            kept += k;
        }
    }
    println!(
        "merged {} shards of the {} tier into {}: {copied} stored runs ({kept} already there)",
        a.dirs.len(),
        first.tier,
        o.out.display()
    );
    // Judge every case anew from the merged store.
    for case in &o.cases {
        let _ = fs::remove_file(o.out.join(case.name).join("status.json"));
    }
    validate::validate(&o)
}

/// Keys of `metrics.json` and words of table columns that hold timings, which two runs
/// of the same build never share.
const TIMING_KEYS: [&str; 3] = ["wall_time_s", "particle_steps_per_s", "stage_share"];
const TIMING_COLUMNS: [&str; 2] = ["wall time", "particle-steps/s"];

/// `metrics.json` without its timings.
fn without_timings(v: serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => m
            .into_iter()
            .filter(|(k, _)| !TIMING_KEYS.contains(&k.as_str()))
            .map(|(k, v)| (k, without_timings(v)))
            .collect(),
        serde_json::Value::Array(a) => a.into_iter().map(without_timings).collect(),
        v => v,
    }
}

/// A CSV table's cells (header first) without its timing columns.
fn table_without_timings(path: &Path) -> Result<Vec<Vec<String>>> {
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let header: Vec<String> = r.headers()?.iter().map(String::from).collect();
    let keep: Vec<bool> = header
        .iter()
        .map(|h| !TIMING_COLUMNS.iter().any(|t| h.contains(t)))
        .collect();
    let pick = |cells: Vec<String>| -> Vec<String> {
        cells
            .into_iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(c, _)| c)
            .collect()
    };
    let mut rows = vec![pick(header.clone())];
    for rec in r.records() {
        let rec = rec.with_context(|| format!("reading {}", path.display()))?;
        rows.push(pick(rec.iter().map(String::from).collect()));
    }
    Ok(rows)
}

/// The differences between two `validate` (or `merge`) output folders, case by case:
/// each case's `metrics.json` and CSV tables, timings left out. Empty when they agree.
pub fn differences(a: &Path, b: &Path) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let cases = |dir: &Path| -> Result<Vec<String>> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .with_context(|| format!("reading {}", dir.display()))?
            .filter_map(|e| e.ok())
            .filter(|e| e.path().join("metrics.json").is_file())
            .filter_map(|e| e.file_name().to_str().map(String::from))
            .collect();
        v.sort();
        Ok(v)
    };
    let (ca, cb) = (cases(a)?, cases(b)?);
    if ca != cb {
        out.push(format!(
            "cases: {ca:?} in {}, {cb:?} in {}",
            a.display(),
            b.display()
        ));
    }
    if ca.is_empty() {
        out.push(format!("no case output (metrics.json) in {}", a.display()));
    }
    for case in ca.iter().filter(|c| cb.contains(c)) {
        out.extend(
            case_differences(case, &a.join(case), &b.join(case))?
                .into_iter()
                .map(|d| format!("{case}: {d}")),
        );
    }
    Ok(out)
}

/// The differences between two folders of one case's output: each metric that moved
/// (`key: A -> B`, or present in one only) and each table that differs, timings left
/// out. Empty when they agree.
pub fn case_differences(case: &str, a: &Path, b: &Path) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let metrics = |dir: &Path| -> Result<BTreeMap<String, serde_json::Value>> {
        let path = dir.join("metrics.json");
        let text =
            fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        let v: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
        let mut flat = BTreeMap::new();
        flatten(&without_timings(v), String::new(), &mut flat);
        Ok(flat)
    };
    let (ma, mb) = (metrics(a)?, metrics(b)?);
    for (key, va) in &ma {
        match mb.get(key) {
            Some(vb) if vb == va => {}
            Some(vb) => out.push(format!("{key}: {va} -> {vb}")),
            None => out.push(format!("{key}: {va} -> (absent)")),
        }
    }
    for (key, vb) in mb.iter().filter(|(k, _)| !ma.contains_key(*k)) {
        out.push(format!("{key}: (absent) -> {vb}"));
    }
    let tables = |dir: &Path| -> Result<Vec<String>> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .with_context(|| format!("{case}: reading {}", dir.display()))?
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().to_str().map(String::from))
            .filter(|n| n.ends_with(".csv"))
            .collect();
        v.sort();
        Ok(v)
    };
    let (ta, tb) = (tables(a)?, tables(b)?);
    if ta != tb {
        out.push(format!("tables {ta:?} against {tb:?}"));
    }
    for t in ta.iter().filter(|t| tb.contains(t)) {
        if table_without_timings(&a.join(t))? != table_without_timings(&b.join(t))? {
            out.push(format!("{t} differs"));
        }
    }
    Ok(out)
}

/// A JSON value's leaves by dotted path (`runs.0.max_speed`).
fn flatten(v: &serde_json::Value, path: String, out: &mut BTreeMap<String, serde_json::Value>) {
    let join = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                flatten(x, join(k), out);
            }
        }
        serde_json::Value::Array(a) => {
            for (k, x) in a.iter().enumerate() {
                flatten(x, join(&k.to_string()), out);
            }
        }
        leaf => {
            out.insert(path, leaf.clone());
        }
    }
}

/// `cargo xtask compare A B`: whether two output folders hold the same results.
pub fn compare(a: &Path, b: &Path) -> Result<bool> {
    let d = differences(a, b)?;
    for line in &d {
        println!("{line}");
    }
    if d.is_empty() {
        println!(
            "{} and {} hold the same metrics and tables (timings aside)",
            a.display(),
            b.display()
        );
    }
    Ok(d.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timings_are_left_out_of_a_comparison_and_nothing_else() {
        let v = serde_json::json!({"a": 1.5, "wall_time_s": 3.0,
            "runs": [{"stage_share": {"solve": 0.4}, "r": 0.1, "particle_steps_per_s": 9.0}]});
        assert_eq!(
            without_timings(v),
            serde_json::json!({"a": 1.5, "runs": [{"r": 0.1}]})
        );
    }

    #[test]
    fn shards_are_k_of_n() {
        assert_eq!(parse_shard("2/8"), Ok((2, 8)));
        assert_eq!(parse_shard(" 1 / 1 "), Ok((1, 1)));
        for bad in ["0/2", "3/2", "1/0", "2", "x/2", "1/y", ""] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }
}
