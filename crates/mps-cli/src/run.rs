//! `mps run`: a scene from start (or from a checkpoint) to its end time, writing
//! snapshots, probe series, checkpoints and a run summary as it goes.
//!
//! Output folder:
//! - `scene.toml`: the scene as run;
//! - `particles_NNNNNN.vtu` (and `walls_NNNNNN.vtu` with moving-particle walls) and
//!   `particles.pvd`, the collection ParaView opens;
//! - `probes.csv`: time and the probes' columns, a row per reading, appended and flushed at
//!   every snapshot (a killed run keeps its rows up to its last snapshot);
//! - `steps.jsonl`: one JSON object per step (time, dt, CG iterations and residual,
//!   free-surface particles, collisions, largest speed, wall time), flushed likewise;
//! - `checkpoint.ckpt`: the latest checkpoint (with `--checkpoint-every`), and
//!   `final.ckpt` at the end, `interrupted.ckpt` after Ctrl-C or `last_good.ckpt` after a
//!   failure;
//! - `summary.json`, written last: its `status` is `completed`, `interrupted` or `failed`.
//!
//! Every other file is written to a temporary name and renamed, so none is ever seen half
//! written.

use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mps_core::solver::State;
use mps_core::ParticleKind;
use mps_scene::format::EncodingSpec;
use mps_scene::runner::{due, pool, run_controlled, RunError};
use mps_scene::Simulation;
use serde_json::json;

use crate::checkpoint::{fnv1a, Bookkeeping, Checkpoint};
use crate::vtk::{self, Frame};
use crate::{write_atomic, CliError};

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// A progress bar (on a terminal).
    Bar,
    /// A plain line every few seconds (logs, CI).
    Log,
    /// Nothing.
    Quiet,
}

impl Progress {
    /// A bar on a terminal, log lines otherwise.
    pub fn auto() -> Progress {
        if std::io::stderr().is_terminal() {
            Progress::Bar
        } else {
            Progress::Log
        }
    }
}

/// Where a run starts.
#[derive(Clone, Debug)]
pub enum Start {
    /// A scene file's text (and its path, for messages).
    Scene {
        /// The TOML text.
        text: String,
        /// Where it came from.
        path: PathBuf,
    },
    /// A checkpoint file.
    Restart(PathBuf),
}

/// Options of a run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output folder; default: the scene's `output.dir`, else `out/<name>`; for a restart, the checkpoint's folder.
    pub out: Option<PathBuf>,
    /// Worker threads (0: every core).
    pub threads: usize,
    /// Simulated seconds between checkpoints.
    pub checkpoint_every: Option<f64>,
    /// Stop at this simulated time instead of the scene's end time.
    pub end: Option<f64>,
    /// Replace the outputs of an earlier run in the output folder (a fresh run refuses
    /// a folder that holds one, so that frames of two runs never mix).
    pub overwrite: bool,
    /// Progress display.
    pub progress: Progress,
    /// Set to stop at the next state from which a restart is exact (Ctrl-C): after the
    /// current step, or up to `amg_hierarchy_steps - 1` steps later.
    pub stop: Arc<AtomicBool>,
    /// A fresh run's `particles.perturb` seed, over the scene's (a restart continues the
    /// checkpoint's positions).
    pub perturb: Option<u64>,
}

impl Default for RunOptions {
    fn default() -> RunOptions {
        RunOptions {
            out: None,
            threads: 0,
            checkpoint_every: None,
            end: None,
            overwrite: false,
            progress: Progress::Quiet,
            stop: Arc::new(AtomicBool::new(false)),
            perturb: None,
        }
    }
}

/// How a run ended (failures are [`CliError::Failed`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Reached the end time.
    Completed,
    /// Stopped by Ctrl-C after a step; `interrupted.ckpt` continues it.
    Interrupted,
}

/// What a finished (or interrupted) run reports.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Completed or interrupted.
    pub status: Status,
    /// The output folder.
    pub out: PathBuf,
    /// The final state.
    pub state: State,
    /// The summary written to `summary.json`.
    pub summary: serde_json::Value,
}

/// Loads the start of a run: the simulation, and the bookkeeping of a restarted run.
fn load(start: &Start, perturb: Option<u64>) -> Result<(Simulation, String, Checkpoint), CliError> {
    match start {
        Start::Scene { text, path } => {
            let sim = mps_scene::load_with(text, |scene| {
                if perturb.is_some() {
                    scene.particles.perturb = perturb;
                }
            })
            .map_err(|e| CliError::Scene {
                path: path.clone(),
                error: e,
            })?;
            let checkpoint = Checkpoint {
                scene: text.clone(),
                state: sim.state.clone(),
                bookkeeping: Bookkeeping::default(),
                probe_rows: Vec::new(),
            };
            Ok((sim, text.clone(), checkpoint))
        }
        Start::Restart(path) => {
            let bytes = std::fs::read(path).map_err(|e| CliError::Io {
                path: path.clone(),
                error: e.to_string(),
            })?;
            let checkpoint = Checkpoint::decode(&bytes).map_err(|e| CliError::Checkpoint {
                path: path.clone(),
                message: e,
            })?;
            // The checkpoint holds the state: the scene is built for its walls, drivers
            // and probes, without settling its water again.
            let sim = mps_scene::load_with(&checkpoint.scene, |scene| {
                scene.particles.settle = None;
            })
            .map_err(|e| CliError::Scene {
                path: path.clone(),
                error: e,
            })?;
            let (a, b) = (&sim.state.particles, &checkpoint.state.particles);
            if a.len() != b.len()
                || a.kind != b.kind
                || sim.state.walls.len() != checkpoint.state.walls.len()
            {
                return Err(CliError::Checkpoint {
                    path: path.clone(),
                    message: "its particles or walls do not match its own scene".into(),
                });
            }
            let text = checkpoint.scene.clone();
            Ok((sim, text, checkpoint))
        }
    }
}

/// `{name: {"max_m", "time_s"}}` of every run-up probe over the probe rows (`null`
/// values where a probe never read water).
fn runup_maxima(sim: &Simulation, rows: &[Vec<f64>]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    let mut column = 0;
    for (name, probe) in &sim.probes {
        let k = column;
        column += probe.columns(name).len();
        if !matches!(probe, mps_scene::build::Probe::Runup { .. }) {
            continue;
        }
        // The first reading of the maximum.
        let best = rows.iter().filter(|row| row[k + 1].is_finite()).fold(
            None::<&Vec<f64>>,
            |best, row| match best {
                Some(b) if b[k + 1] >= row[k + 1] => Some(b),
                _ => Some(row),
            },
        );
        out.insert(
            name.clone(),
            match best {
                Some(row) => json!({"max_m": row[k + 1], "time_s": row[0]}),
                None => json!({"max_m": null, "time_s": null}),
            },
        );
    }
    serde_json::Value::Object(out)
}

/// Writes what `state` looks like now: one frame of particles (and walls) and the
/// collection.
struct Writer<'a> {
    out: &'a Path,
    sim: &'a Simulation,
    book: Bookkeeping,
    rows: Vec<Vec<f64>>,
    /// probes.csv, open for appending, and how many of `rows` it holds.
    probe_file: Option<(csv::Writer<std::fs::File>, usize)>,
    /// steps.jsonl, open for appending, and the lines not yet written to it.
    step_log: Option<(std::fs::File, String)>,
    scene_text: String,
    /// Seconds spent writing particle frames.
    write_time: f64,
}

impl Writer<'_> {
    fn snapshot(&mut self, state: &State) -> Result<(), CliError> {
        let k = self.book.next_snapshot;
        let file = format!("particles_{k:06}.vtu");
        let fields = &self.sim.scene.snapshot_fields();
        let encoding = match self.sim.scene.output.encoding {
            EncodingSpec::Ascii => vtk::Encoding::Ascii,
            EncodingSpec::Binary => vtk::Encoding::Binary,
            EncodingSpec::Auto if state.particles.len() > vtk::BINARY_ABOVE => {
                vtk::Encoding::Binary
            }
            EncodingSpec::Auto => vtk::Encoding::Ascii,
        };
        let t = std::time::Instant::now();
        write_atomic(
            &self.out.join(&file),
            vtk::particles_vtu(&state.particles, fields, state.time, encoding).as_bytes(),
        )?;
        self.write_time += t.elapsed().as_secs_f64();
        self.book.frames.push(Frame {
            time: state.time,
            part: 0,
            file,
        });
        if !state.walls.is_empty() {
            let file = format!("walls_{k:06}.vtu");
            write_atomic(
                &self.out.join(&file),
                vtk::walls_vtu(&state.walls).as_bytes(),
            )?;
            self.book.frames.push(Frame {
                time: state.time,
                part: 1,
                file,
            });
        }
        self.book.next_snapshot += 1;
        write_atomic(
            &self.out.join("particles.pvd"),
            vtk::pvd(&self.book.frames).as_bytes(),
        )?;
        self.probes()
    }

    /// Creates probes.csv with its header and the rows held so far.
    fn open_probes(&mut self) -> Result<(), CliError> {
        if self.sim.probes.is_empty() {
            return Ok(());
        }
        let path = self.out.join("probes.csv");
        let io = |e: std::io::Error| CliError::Io {
            path: path.clone(),
            error: e.to_string(),
        };
        std::fs::create_dir_all(self.out).map_err(io)?;
        let mut file = csv::Writer::from_writer(std::fs::File::create(&path).map_err(io)?);
        let mut header = vec!["t [s]".to_string()];
        header.extend(self.sim.columns());
        file.write_record(&header)
            .map_err(|e| csv_error(&path, e))?;
        self.probe_file = Some((file, 0));
        self.probes()
    }

    /// Creates steps.jsonl; a restart keeps the lines of the steps up to its
    /// checkpoint's, `kept_to`, from the file in its folder.
    fn open_step_log(&mut self, kept_to: Option<u64>) -> Result<(), CliError> {
        let path = self.out.join("steps.jsonl");
        let io = |e: std::io::Error| CliError::Io {
            path: path.clone(),
            error: e.to_string(),
        };
        let mut kept = String::new();
        if let (Some(last), Ok(earlier)) = (kept_to, std::fs::read_to_string(&path)) {
            for line in earlier.lines() {
                let step = serde_json::from_str::<serde_json::Value>(line)
                    .ok()
                    .and_then(|v| v["step"].as_u64());
                match step {
                    Some(k) if k <= last => {
                        kept.push_str(line);
                        kept.push('\n');
                    }
                    _ => break,
                }
            }
        }
        let mut file = std::fs::File::create(&path).map_err(io)?;
        std::io::Write::write_all(&mut file, kept.as_bytes()).map_err(io)?;
        self.step_log = Some((file, String::new()));
        Ok(())
    }

    /// Queues one step's line of steps.jsonl (written at the next snapshot).
    fn log_step(&mut self, state: &State, report: &mps_core::StepReport, wall_s: f64) {
        if let Some((_, pending)) = &mut self.step_log {
            let line = json!({
                "step": state.steps,
                "t": state.time,
                "dt": report.dt,
                "cg_iterations": report.pressure.iterations,
                "relative_residual": report.pressure.relative_residual,
                "preconditioner_reused": report.pressure.reused,
                "unknowns": report.pressure.unknowns,
                "free_surface": report.free_surface,
                "collisions": report.collisions,
                "max_speed": report.max_speed,
                "wall_s": wall_s,
            });
            pending.push_str(&line.to_string());
            pending.push('\n');
        }
    }

    /// Appends the probe rows not yet in probes.csv and the queued lines of steps.jsonl,
    /// and flushes both files, so that a killed run keeps everything up to its last
    /// snapshot.
    fn probes(&mut self) -> Result<(), CliError> {
        if let Some((file, pending)) = &mut self.step_log {
            let path = self.out.join("steps.jsonl");
            std::io::Write::write_all(file, pending.as_bytes())
                .and_then(|()| std::io::Write::flush(file))
                .map_err(|e| CliError::Io {
                    path,
                    error: e.to_string(),
                })?;
            pending.clear();
        }
        let Some((file, written)) = &mut self.probe_file else {
            return Ok(());
        };
        let path = self.out.join("probes.csv");
        for row in &self.rows[*written..] {
            file.write_record(row.iter().map(|v| format!("{v:?}")))
                .map_err(|e| csv_error(&path, e))?;
        }
        file.flush().map_err(|e| CliError::Io {
            path: path.clone(),
            error: e.to_string(),
        })?;
        *written = self.rows.len();
        Ok(())
    }

    fn checkpoint(&self, state: &State, name: &str) -> Result<PathBuf, CliError> {
        let path = self.out.join(name);
        let c = Checkpoint {
            scene: self.scene_text.clone(),
            state: state.clone(),
            bookkeeping: self.book.clone(),
            probe_rows: self.rows.clone(),
        };
        write_atomic(&path, &c.encode())?;
        Ok(path)
    }
}

fn csv_error(path: &Path, e: csv::Error) -> CliError {
    CliError::Io {
        path: path.to_path_buf(),
        error: e.to_string(),
    }
}

/// Whether `name` is a file `mps run` writes.
fn is_run_output(name: &str) -> bool {
    let numbered = |prefix: &str| {
        name.strip_prefix(prefix)
            .and_then(|r| r.strip_suffix(".vtu"))
            .is_some_and(|d| d.len() == 6 && d.bytes().all(|b| b.is_ascii_digit()))
    };
    numbered("particles_")
        || numbered("walls_")
        || matches!(
            name,
            "particles.pvd"
                | "probes.csv"
                | "steps.jsonl"
                | "summary.json"
                | "scene.toml"
                | "checkpoint.ckpt"
                | "final.ckpt"
                | "interrupted.ckpt"
                | "last_good.ckpt"
        )
}

/// A fresh run into a folder that holds an earlier run's outputs: an error, or with
/// `overwrite` those outputs (and only those) are removed first.
fn clear_earlier_run(out: &Path, overwrite: bool) -> Result<(), CliError> {
    let io = |e: std::io::Error| CliError::Io {
        path: out.to_path_buf(),
        error: e.to_string(),
    };
    let earlier: Vec<PathBuf> = std::fs::read_dir(out)
        .map_err(io)?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_str().is_some_and(is_run_output))
        .map(|e| e.path())
        .collect();
    if earlier.is_empty() {
        return Ok(());
    }
    if !overwrite {
        return Err(CliError::Usage(format!(
            "{} already holds the output of a run ({} files, e.g. {}): choose another --out, continue it with --restart, or pass --overwrite",
            out.display(),
            earlier.len(),
            earlier[0].display()
        )));
    }
    for path in earlier {
        std::fs::remove_file(&path).map_err(|e| CliError::Io {
            path: path.clone(),
            error: e.to_string(),
        })?;
    }
    Ok(())
}

/// Runs a scene (or continues a checkpoint) to its end time.
pub fn run(start: Start, options: &RunOptions) -> Result<Outcome, CliError> {
    let (sim, scene_text, checkpoint) = load(&start, options.perturb)?;
    let restarted = matches!(start, Start::Restart(_));
    // A restart continues where its run lives: the checkpoint's folder, unless `--out`
    // says otherwise.
    let out = match (&options.out, &start, &sim.scene.output.dir) {
        (Some(dir), _, _) => dir.clone(),
        (None, Start::Restart(checkpoint), _) => checkpoint
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
        (None, _, Some(dir)) => PathBuf::from(dir),
        (None, _, None) => PathBuf::from("out").join(&sim.scene.name),
    };
    std::fs::create_dir_all(&out).map_err(|e| CliError::Io {
        path: out.clone(),
        error: e.to_string(),
    })?;
    if !restarted {
        clear_earlier_run(&out, options.overwrite)?;
    }
    let end = options.end.unwrap_or(sim.end_time);
    if !(end.is_finite() && end > 0.0) {
        return Err(CliError::Usage(format!(
            "--end must be a positive time, got {end}"
        )));
    }
    if let Some(every) = options.checkpoint_every {
        if !(every.is_finite() && every > 0.0) {
            return Err(CliError::Usage(format!(
                "--checkpoint-every must be a positive time, got {every}"
            )));
        }
    }
    let mut solver = sim.solver().map_err(|e| CliError::Scene {
        path: out.join("scene.toml"),
        error: e,
    })?;
    let mut state = checkpoint.state.clone();
    let mut book = checkpoint.bookkeeping.clone();
    // The collection lists only frames that exist beside it: a restart into another
    // folder starts its series there (the earlier frames stay in the earlier folder).
    book.frames.retain(|f| out.join(&f.file).is_file());
    let mut writer = Writer {
        out: &out,
        sim: &sim,
        book,
        rows: checkpoint.probe_rows.clone(),
        probe_file: None,
        step_log: None,
        scene_text: scene_text.clone(),
        write_time: 0.0,
    };
    // probes.csv starts again from the rows the checkpoint holds (a restart drops the
    // rows an interrupted run wrote after its checkpoint, and the run writes them anew).
    writer.open_probes()?;
    writer.open_step_log(restarted.then_some(state.steps))?;
    if !restarted {
        write_atomic(&out.join("scene.toml"), scene_text.as_bytes())?;
        // A new run replaces an old one's summary only when it ends.
        if !sim.probes.is_empty() {
            let mut row = vec![state.time];
            row.extend(sim.measure(&state.particles));
            writer.rows.push(row);
        }
        writer.snapshot(&state)?;
    }

    let output = sim.scene.output.clone();
    let start_time = state.time;
    let started = Instant::now();
    let mut last_log = Instant::now();
    let bar = match options.progress {
        Progress::Bar => {
            let bar = indicatif::ProgressBar::new((end * 1000.0).round() as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{wide_bar}] t = {msg} (ETA {eta})",
                )
                .expect("the template is valid"),
            );
            bar.set_position((state.time * 1000.0) as u64);
            Some(bar)
        }
        _ => None,
    };
    let mut write_error: Option<CliError> = None;
    let mut interrupted = false;
    let (mut iterations, mut max_iterations) =
        (writer.book.ppe_iterations, writer.book.max_ppe_iterations);
    let steps_before = state.steps;
    let fluid = state.particles.count(ParticleKind::Fluid);
    let mut last_dt = 0.0;
    // A checkpoint falls due at its time and is written at the first state from which the
    // next step sets up its preconditioner (every state, unless `amg_hierarchy_steps` > 1),
    // so that a restart reproduces the run bit for bit.
    let solve_params = solver.params().pressure_solver;
    let mut checkpoint_due = false;
    let mut setups: u64 = 0;

    let result = pool(options.threads).install(|| {
        run_controlled(
            &mut solver,
            &mut state,
            end,
            |s, t| sim.prepare(s, t),
            |s, report| {
                let (t, dt) = (s.time, report.dt);
                last_dt = dt;
                iterations += report.pressure.iterations as u64;
                setups += u64::from(!report.pressure.reused);
                max_iterations = max_iterations.max(report.pressure.iterations as u64);
                writer.log_step(
                    s,
                    report,
                    checkpoint.bookkeeping.wall_time_s + started.elapsed().as_secs_f64(),
                );
                if !sim.probes.is_empty() && due(output.probe_every, t, dt) {
                    let mut row = vec![t];
                    row.extend(sim.measure(&s.particles));
                    writer.rows.push(row);
                }
                let at_end = t >= end - 0.5 * dt;
                let mut result = Ok(());
                if output.snapshot_every > 0.0 && due(output.snapshot_every, t, dt) && !at_end {
                    result = writer.snapshot(s);
                }
                if let (Ok(()), Some(every)) = (&result, options.checkpoint_every) {
                    checkpoint_due |= due(every, t, dt);
                    if checkpoint_due && solve_params.sets_up_at(s.steps) && !at_end {
                        checkpoint_due = false;
                        writer.book.ppe_iterations = iterations;
                        writer.book.max_ppe_iterations = max_iterations;
                        writer.book.wall_time_s =
                            checkpoint.bookkeeping.wall_time_s + started.elapsed().as_secs_f64();
                        result = writer.checkpoint(s, "checkpoint.ckpt").map(|_| ());
                    }
                }
                let rate = (s.steps - steps_before) as f64 / started.elapsed().as_secs_f64().max(1e-9);
                match (&bar, options.progress) {
                    (Some(bar), _) => {
                        bar.set_position((t * 1000.0) as u64);
                        bar.set_message(format!(
                            "{t:.4} s of {end} s, {rate:.1} steps/s, CG {} its",
                            report.pressure.iterations
                        ));
                    }
                    (None, Progress::Log) if last_log.elapsed() >= Duration::from_secs(10) => {
                        last_log = Instant::now();
                        let eta = (end - t) / ((t - start_time) / started.elapsed().as_secs_f64()).max(1e-12);
                        eprintln!(
                            "t = {t:.4} s of {end} s, step {}, {rate:.1} steps/s, CG {} its, ETA {eta:.0} s",
                            s.steps, report.pressure.iterations
                        );
                    }
                    _ => {}
                }
                if let Err(e) = result {
                    write_error = Some(e);
                    return ControlFlow::Break(());
                }
                // Stopped at a state from which the next step sets up its preconditioner
                // afresh, so that a restart from `interrupted.ckpt` is exact: at most
                // `amg_hierarchy_steps - 1` steps after the request.
                if options.stop.load(Ordering::SeqCst) && solve_params.sets_up_at(s.steps) {
                    interrupted = true;
                    return ControlFlow::Break(());
                }
                ControlFlow::Continue(())
            },
        )
    });
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    if let Some(e) = write_error {
        return Err(e);
    }
    let wall = checkpoint.bookkeeping.wall_time_s + started.elapsed().as_secs_f64();
    writer.book.ppe_iterations = iterations;
    writer.book.max_ppe_iterations = max_iterations;
    writer.book.wall_time_s = wall;
    let steps = state.steps;
    let p = &state.particles;
    let reuse = solver.neighbour_lists().reuse_counts();
    let mut summary = json!({
        "scene": sim.scene.name,
        "scene_fnv1a": format!("{:016x}", fnv1a(scene_text.as_bytes())),
        "mps_version": env!("CARGO_PKG_VERSION"),
        "perturb_seed": options.perturb,
        "restarted_from": match &start { Start::Restart(p) => json!(p.display().to_string()), _ => json!(null) },
        "particles": {
            "fluid": p.count(ParticleKind::Fluid),
            "wall": p.count(ParticleKind::Wall),
            "dummy": p.count(ParticleKind::Dummy),
        },
        "dt_s": last_dt,
        "steps": steps,
        "simulated_time_s": state.time,
        "end_time_s": end,
        "wall_time_s": wall,
        "threads": if options.threads == 0 { rayon::current_num_threads() } else { options.threads },
        // Of this process (a restarted run counts only its own steps and time).
        "particle_steps_per_s": fluid as f64 * (steps - steps_before) as f64 / started.elapsed().as_secs_f64().max(1e-12),
        "ppe_iterations": {
            "mean": if steps > 0 { iterations as f64 / steps as f64 } else { 0.0 },
            "max": max_iterations,
        },
        // Of this process: steps whose solve set up its preconditioner (the others adapted
        // an earlier step's: `model.amg_hierarchy_steps`).
        "preconditioner_setups": setups,
        // Of this process: neighbour searches (two a step), and those that built their
        // candidate lists anew (every one with `model.neighbour_skin_over_l0 = 0`).
        "neighbour_searches": {
            "total": reuse.updates,
            "candidate_builds": reuse.candidate_builds,
        },
        "probes": sim.probes.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
        // The columns of probes.csv after its time: one per probe, two for a velocity
        // probe (NAME_u, NAME_v), three for a wall force (NAME_fx, NAME_fy, NAME_m).
        "probe_columns": sim.columns(),
        // Each run-up probe's highest reading so far and when it was read.
        "runup_maxima": runup_maxima(&sim, &writer.rows),
    });
    let write_summary = |summary: &serde_json::Value| {
        write_atomic(
            &out.join("summary.json"),
            serde_json::to_string_pretty(summary)
                .expect("the summary serialises")
                .as_bytes(),
        )
    };
    match result {
        Err(RunError { time, step, error }) => {
            // The solver restored the last good state.
            writer.snapshot(&state)?;
            summary["snapshots"] = json!(writer.book.next_snapshot);
            let ckpt = writer.checkpoint(&state, "last_good.ckpt")?;
            summary["status"] = json!("failed");
            summary["error"] = json!({"step": step, "time_s": time, "message": error.to_string()});
            write_summary(&summary)?;
            Err(CliError::Failed {
                step,
                time,
                message: error.to_string(),
                last_good: ckpt,
            })
        }
        Ok(stats) => {
            writer.snapshot(&state)?;
            summary["snapshots"] = json!(writer.book.next_snapshot);
            summary["frame_write_s"] = json!(writer.write_time);
            let [n, p, o, a, s, c] = stats.stage_share;
            summary["stage_share"] = json!({"neighbours": n, "predictor": p, "operators": o,
                "assembly": a, "solve": s, "correction": c});
            let status = if interrupted {
                writer.checkpoint(&state, "interrupted.ckpt")?;
                summary["status"] = json!("interrupted");
                Status::Interrupted
            } else {
                writer.checkpoint(&state, "final.ckpt")?;
                summary["status"] = json!("completed");
                Status::Completed
            };
            write_summary(&summary)?;
            Ok(Outcome {
                status,
                out,
                state,
                summary,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn run_outputs_are_recognised() {
        use super::is_run_output;
        for name in [
            "particles_000012.vtu",
            "walls_000000.vtu",
            "final.ckpt",
            "summary.json",
        ] {
            assert!(is_run_output(name), "{name}");
        }
        for name in [
            "particles_12.vtu",
            "notes.txt",
            "particles_00001x.vtu",
            "my.ckpt",
        ] {
            assert!(!is_run_output(name), "{name}");
        }
    }
}
