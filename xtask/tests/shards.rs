//! The smoke tier of two cases in one process, and in three shards merged: the same
//! metrics and tables, bit for bit, but for the timings (wall time, particle-steps per
//! second, stage shares), which are the machine's (`cargo xtask compare`).

use std::process::Command;

/// The cases: eight runs between them (seven hydrostatic variants and a run-up), so that
/// each of three shards gets runs.
const CASES: [&str; 2] = ["hydrostatic", "runup_vertical_wall"];

fn xtask(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .env("MPS_THREADS", "2")
        .output()
        .expect("xtask runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

#[test]
fn three_shards_merged_judge_as_one_process() {
    let root = std::env::temp_dir().join(format!("xtask-shards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let dir = |name: &str| root.join(name).to_str().unwrap().to_string();
    let mut args = vec!["validate", "--tier", "smoke"];
    args.extend(CASES);

    // The plan: every run once, with an estimate.
    let (ok, listing) = xtask(&[&args[..], &["--list-runs"]].concat());
    assert!(ok, "{listing}");
    let runs: Vec<serde_json::Value> = listing
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(runs.len(), 8, "{listing}");
    assert!(runs
        .iter()
        .all(|r| r["particle_steps"].as_f64().unwrap() > 1e5));
    assert!(
        runs.iter().all(|r| r["state"] == "not started"),
        "{listing}"
    );

    // One process, its cases recorded.
    let single = dir("single");
    let records = dir("records");
    let (ok, log) = xtask(
        &[
            &args[..],
            &["--out", &single, "--record", "--records", &records],
        ]
        .concat(),
    );
    assert!(ok, "{log}");
    let info: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("records/smoke/hydrostatic/record.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(info["tier"], "smoke", "{info}");
    assert_eq!(info["commit"].as_str().unwrap().len(), 40, "{info}");
    assert_eq!(info["runs"].as_array().unwrap().len(), 7, "{info}");
    assert!(info["machine"]["cores"].as_u64().unwrap() >= 1, "{info}");
    assert!(root
        .join("records/smoke/runup_vertical_wall/metrics.json")
        .is_file());
    assert!(!root.join("records/smoke/hydrostatic/runs").exists());
    // Where each run stands in an output folder: every one stored.
    let (ok, listing) = xtask(&[&args[..], &["--list-runs", "--out", &single]].concat());
    assert!(ok, "{listing}");
    assert_eq!(
        listing.matches("\"state\":\"stored\"").count(),
        8,
        "{listing}"
    );
    // Kept runs: the vertical wall's run kept in the records' folder serves a later
    // `--resume` into a new output folder, which then runs nothing.
    let wall = ["validate", "--tier", "smoke", "runup_vertical_wall"];
    let keep = [
        &wall[..],
        &[
            "--out",
            &single,
            "--resume",
            "--keep-runs",
            "--records",
            &records,
        ],
    ]
    .concat();
    let (ok, log) = xtask(&keep);
    assert!(ok, "{log}");
    let kept = root.join("records/runs/smoke/runup_vertical_wall");
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(kept.join("index.json")).unwrap()).unwrap();
    assert_eq!(index.as_object().unwrap().len(), 1, "{index}");
    let from_kept = dir("from_kept");
    let (ok, log) = xtask(
        &[
            &wall[..],
            &["--out", &from_kept, "--resume", "--records", &records],
        ]
        .concat(),
    );
    assert!(ok && log.contains("1 kept runs taken"), "{log}");
    assert_eq!(
        log.matches("resumed from the stored run").count(),
        1,
        "{log}"
    );
    assert_eq!(
        std::fs::read_to_string(root.join("from_kept/runup_vertical_wall/runup_vs_height.csv"))
            .ok(),
        std::fs::read_to_string(root.join("single/runup_vertical_wall/runup_vs_height.csv")).ok(),
    );
    let mut shard_dirs = Vec::new();
    let mut sharded = 0;
    for k in 1..=3 {
        let out = dir(&format!("shard{k}"));
        let share = format!("{k}/3");
        let (ok, log) = xtask(&[&args[..], &["--shard", &share, "--out", &out]].concat());
        assert!(ok, "{log}");
        assert!(!log.contains("passed"), "a shard judges nothing: {log}");
        sharded += std::fs::read_to_string(root.join(format!("shard{k}/shard.json")))
            .unwrap()
            .matches("\"key\"")
            .count();
        shard_dirs.push(out);
    }
    assert_eq!(sharded, 8, "every run in one shard");
    let merged = dir("merged");
    let mut merge: Vec<&str> = vec!["merge", "--out", &merged];
    merge.extend(shard_dirs.iter().map(String::as_str));
    let (ok, log) = xtask(&merge);
    assert!(ok, "{log}");
    assert!(log.contains("8 stored runs"), "{log}");
    // Every run came from a shard: the merge ran none.
    assert_eq!(
        log.matches("resumed from the stored run").count(),
        8,
        "{log}"
    );
    let (same, diff) = xtask(&["compare", &single, &merged]);
    assert!(same, "{diff}");
    // A comparison that finds a difference says where.
    let metrics = root.join("merged/hydrostatic/metrics.json");
    let text = std::fs::read_to_string(&metrics).unwrap();
    std::fs::write(
        &metrics,
        text.replacen("\"case\"", "\"changed\": 1, \"case\"", 1),
    )
    .unwrap();
    let (same, diff) = xtask(&["compare", &single, &merged]);
    assert!(
        !same && diff.contains("hydrostatic: changed: (absent) -> 1"),
        "{diff}"
    );
    // Against the record: a complete folder is compared without running again, and a
    // metric that moved is named with both values.
    let compare_record = [
        &args[..],
        &[
            "--out",
            &single,
            "--resume",
            "--compare-record",
            "--records",
            &records,
        ],
    ]
    .concat();
    let (ok, log) = xtask(&compare_record);
    assert!(ok && log.contains("hydrostatic: as recorded"), "{log}");
    assert!(!log.contains("running at"), "{log}");
    let recorded = root.join("records/smoke/runup_vertical_wall/metrics.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&recorded).unwrap()).unwrap();
    m["concurrent_runs"] = serde_json::json!(99);
    std::fs::write(&recorded, m.to_string()).unwrap();
    let (_, log) = xtask(&compare_record);
    assert!(
        log.contains("runup_vertical_wall: 1 differences from the record")
            && log.contains("concurrent_runs: 99 -> "),
        "{log}"
    );
    let summary = std::fs::read_to_string(root.join("single/summary.md")).unwrap();
    assert!(
        summary.contains("## Against the recorded results"),
        "{summary}"
    );
    // A merge of folders that are not shards, or of one shard twice, is refused.
    let (ok, log) = xtask(&["merge", "--out", &dir("bad"), &single]);
    assert!(!ok && log.contains("shard.json"), "{log}");
    let (ok, log) = xtask(&[
        "merge",
        "--out",
        &dir("bad"),
        &shard_dirs[0],
        &shard_dirs[0],
    ]);
    assert!(!ok && log.contains("both shard 1/3"), "{log}");
    let _ = std::fs::remove_dir_all(&root);
}
