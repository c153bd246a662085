//! Long work survives faults: a campaign killed with SIGKILL at random moments
//! and resumed, again and again, ends with the `results.csv` of a run left
//! alone (no row lost, none twice); Ctrl-C (SIGINT) stops it cleanly with the
//! rows so far flushed, how to resume, and exit code 130; a disk that fills up
//! mid-run gives an error naming the file, keeps the rows written, and
//! `--resume` completes once there is room.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// 9 cases x 3 controllers on S3: 27 runs of about 0.1 s each on one thread.
const CAMPAIGN: &str = r#"
name = "faults"
scenario = "lowside"
plants = ["s3"]

[[controllers]]
kind = "rider"

[[controllers]]
kind = "fixed_cap"
caps = [70.0, 150.0]

[[axes]]
path = "turn.speed"
values = [30.0, 35.0, 40.0]

[[axes]]
path = "turn.roll"
values = [-0.5, -0.6, -0.7]

[design]
kind = "grid"
"#;

const RUNS: usize = 27;

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("motodyn-faults-{tag}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn campaign(dir: &Path) -> PathBuf {
    let f = dir.join("faults.toml");
    std::fs::write(&f, CAMPAIGN).unwrap();
    f
}

fn command(file: &Path, out: &Path, resume: bool) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_motodyn"));
    c.args([
        "campaign",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "1",
    ]);
    if resume {
        c.arg("--resume");
    }
    c.stdout(Stdio::null()).stderr(Stdio::piped());
    c
}

/// results.csv without its timing columns (compute and step times), which
/// differ from run to run.
fn physics(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..head.len())
        .filter(|&i| {
            !matches!(
                head[i],
                "compute_s" | "step_median_ms" | "step_p99_ms" | "step_max_ms"
            )
        })
        .collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| cells[i]).collect::<Vec<_>>().join(",")
        })
        .collect()
}

/// The lines of the log that parse, and whether each run is there once.
fn log_runs(out: &Path) -> (usize, bool) {
    let text = std::fs::read_to_string(out.join("results.jsonl")).unwrap_or_default();
    let mut keys = std::collections::HashSet::new();
    let mut once = true;
    let mut n = 0;
    for l in text.lines() {
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(l) {
            n += 1;
            once &= keys.insert((
                v["case"].to_string(),
                v["plant"].to_string(),
                v["controller"].to_string(),
            ));
        }
    }
    (n, once)
}

fn reference() -> Vec<String> {
    let dir = tmp("reference");
    let file = campaign(&dir);
    let out = dir.join("out");
    let st = command(&file, &out, false).status().unwrap();
    assert!(st.success());
    physics(&out)
}

fn wait_for_rows(out: &Path, n: usize, limit: Duration) {
    let start = Instant::now();
    while log_runs(out).0 < n {
        assert!(start.elapsed() < limit, "no {n} rows after {limit:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_campaign_killed_and_resumed_again_and_again_ends_as_one_left_alone() {
    let want = reference();
    assert_eq!(want.len(), RUNS);
    let dir = tmp("kill");
    let file = campaign(&dir);
    let out = dir.join("out");
    // Kills at seeded random moments, each after at least one more row.
    let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut kills = 0;
    let mut resume = false;
    while kills < 6 {
        let before = log_runs(&out).0;
        if before >= RUNS {
            break;
        }
        let mut child = command(&file, &out, resume).spawn().unwrap();
        wait_for_rows(&out, (before + 1).min(RUNS), Duration::from_secs(60));
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        std::thread::sleep(Duration::from_millis(seed % 250));
        child.kill().unwrap(); // SIGKILL
        let st = child.wait().unwrap();
        if st.success() {
            break; // it finished before the kill
        }
        kills += 1;
        resume = true;
        let (n, once) = log_runs(&out);
        println!("kill {kills}: {n} runs in the log");
        assert!(once, "a run logged twice");
    }
    assert!(kills >= 5, "only {kills} kills landed");
    let st = command(&file, &out, true).status().unwrap();
    assert!(st.success());
    assert_eq!(log_runs(&out), (RUNS, true));
    assert_eq!(physics(&out), want);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ctrl_c_stops_a_campaign_cleanly_and_says_how_to_resume() {
    let dir = tmp("sigint");
    let file = campaign(&dir);
    let out = dir.join("out");
    let child = command(&file, &out, false).spawn().unwrap();
    wait_for_rows(&out, 3, Duration::from_secs(60));
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted") && err.contains("--resume"),
        "{err}"
    );
    // Every row so far is whole (flushed), none twice, and not all ran.
    let text = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    assert!(text.ends_with('\n'));
    let (n, once) = log_runs(&out);
    assert!(once && (3..RUNS).contains(&n), "{n}");
    assert_eq!(n, text.lines().count());
    assert!(!out.join("results.csv").exists());
    let st = command(&file, &out, true).status().unwrap();
    assert!(st.success());
    assert_eq!(log_runs(&out), (RUNS, true));
    assert_eq!(physics(&out), reference());
    std::fs::remove_dir_all(&dir).ok();
}

/// In a mount namespace of its own (`unshare -rm`, no privileges needed where
/// user namespaces are allowed) the output directory is an 8 kB tmpfs: the
/// log fills it after a dozen rows. Then it is given room and `--resume`
/// completes.
#[test]
fn a_full_disk_mid_run_is_an_error_naming_the_file_and_resume_completes() {
    if Command::new("unshare")
        .args(["-rm", "true"])
        .status()
        .map_or(true, |s| !s.success())
    {
        println!("skipped: no user and mount namespaces here (unshare -rm)");
        return;
    }
    let dir = tmp("full");
    let file = campaign(&dir);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let bin = env!("CARGO_BIN_EXE_motodyn");
    let script = format!(
        "set -u\n\
         mount -t tmpfs -o size=8k tmpfs '{out}'\n\
         '{bin}' campaign '{file}' --out '{out}' --threads 1 > /dev/null 2> '{dir}/first.err'\n\
         echo $? > '{dir}/first.code'\n\
         wc -l < '{out}/results.jsonl' > '{dir}/first.rows'\n\
         mount -o remount,size=16m '{out}'\n\
         '{bin}' campaign '{file}' --out '{out}' --threads 1 --resume > /dev/null 2> '{dir}/second.err'\n\
         echo $? > '{dir}/second.code'\n\
         cp '{out}/results.csv' '{out}/results.jsonl' '{dir}/'\n",
        out = out.display(),
        bin = bin,
        file = file.display(),
        dir = dir.display()
    );
    let st = Command::new("unshare")
        .args(["-rm", "sh", "-c", &script])
        .status()
        .unwrap();
    assert!(st.success());
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    let first_err = read("first.err");
    assert_eq!(read("first.code").trim(), "1", "{first_err}");
    assert!(
        first_err.contains("results.jsonl")
            && first_err.contains("No space left on device")
            && first_err.contains("--resume"),
        "{first_err}"
    );
    let rows: usize = read("first.rows").trim().parse().unwrap();
    assert!(
        rows > 0 && rows < RUNS,
        "{rows} rows before the disk filled"
    );
    assert_eq!(read("second.code").trim(), "0", "{}", read("second.err"));
    // The log was copied out beside the campaign file: check it there.
    let copied = dir.join("copied");
    std::fs::create_dir_all(&copied).unwrap();
    for f in ["results.csv", "results.jsonl"] {
        std::fs::rename(dir.join(f), copied.join(f)).unwrap();
    }
    assert_eq!(log_runs(&copied), (RUNS, true));
    assert_eq!(physics(&copied), reference());
    println!("the disk filled after {rows} rows: {}", first_err.trim());
    std::fs::remove_dir_all(&dir).ok();
}
