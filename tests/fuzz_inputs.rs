//! Structured fuzzing of every input file: the shipped parameter, scenario
//! (with its sensor section), controller-settings (with its estimator section)
//! and campaign files, mutated by proptest. A number turned NaN, infinite,
//! zero, negative, huge or tiny, or scaled (random valid files among them); a
//! key dropped, duplicated or misspelt; a value of the wrong type; the text cut
//! short. Property: loading never panics; a rejected file gets a message
//! naming the file and the field (or the line); an accepted file runs (a
//! sample of them: a short lowside, one MPC step, a right-hand side) or fails
//! with a typed error, and never panics.
//!
//! 10 000 files per loader (`FUZZ_CASES` sets another number): per shipped
//! parameter, scenario and controller file, and for the small campaign; the
//! two large shipped campaigns 200 times each (their loading checks every case).

use motodyn::campaign::Campaign;
use motodyn_control::settings::MpcSettings;
use motodyn_model::models::Model;
use motodyn_model::scenario::Scenario;
use motodyn_model::{Params, S};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The same cases every run (`FUZZ_SEED`, a number, picks other ones).
fn rng() -> TestRng {
    let seed: u64 = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2026);
    let mut bytes = [0u8; 32];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    TestRng::from_seed(RngAlgorithm::ChaCha, &bytes)
}

fn cases() -> u32 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000)
}

/// One change to a file.
#[derive(Debug, Clone)]
enum Mutation {
    /// The `i`-th number (in document order) replaced.
    Number(usize, f64),
    /// The `i`-th number times a factor (near 1: mostly valid files).
    Scale(usize, f64),
    /// The `i`-th key dropped.
    Drop(usize),
    /// The `i`-th key misspelt.
    Misspell(usize),
    /// The `i`-th value a string / a bool / an array.
    WrongType(usize, u8),
    /// The `i`-th line written twice (a duplicated key).
    DuplicateLine(usize),
    /// The text cut at this fraction of its length.
    Truncate(f64),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let special = prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-1.0),
        Just(1e308),
        Just(-1e308),
        Just(1e-308),
        -1e6..1e6f64,
    ];
    prop_oneof![
        4 => (any::<usize>(), special).prop_map(|(i, v)| Mutation::Number(i, v)),
        3 => (any::<usize>(), 0.8..1.25f64).prop_map(|(i, k)| Mutation::Scale(i, k)),
        1 => any::<usize>().prop_map(Mutation::Drop),
        1 => any::<usize>().prop_map(Mutation::Misspell),
        1 => (any::<usize>(), 0..3u8).prop_map(|(i, k)| Mutation::WrongType(i, k)),
        1 => any::<usize>().prop_map(Mutation::DuplicateLine),
        1 => (0.0..1.0f64).prop_map(Mutation::Truncate),
    ]
}

/// Every key path of a table, in document order (`a.b`, `a.c[0].d`), and the
/// dotted strings among the values (a campaign's axis paths) as `=path`.
fn keys(v: &toml::Value, prefix: &str, out: &mut Vec<String>) {
    match v {
        toml::Value::String(s) if s.contains('.') => out.push(format!("={s}")),
        toml::Value::Table(t) => {
            for (k, x) in t {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                out.push(p.clone());
                keys(x, &p, out);
            }
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                keys(x, &format!("{prefix}[{i}]"), out);
            }
        }
        _ => {}
    }
}

/// The value at a key path, mutably (the parent table and the last key).
fn at<'a>(v: &'a mut toml::Value, path: &str) -> Option<(&'a mut toml::Table, String)> {
    let mut parts: Vec<String> = Vec::new();
    for seg in path.split('.') {
        parts.push(seg.to_string());
    }
    let last = parts.pop()?;
    let mut cur = v;
    for seg in parts {
        let (name, idx) = match seg.split_once('[') {
            Some((n, rest)) => (
                n.to_string(),
                rest.trim_end_matches(']').parse::<usize>().ok(),
            ),
            None => (seg, None),
        };
        cur = cur.as_table_mut()?.get_mut(&name)?;
        if let Some(i) = idx {
            cur = cur.as_array_mut()?.get_mut(i)?;
        }
    }
    let (name, idx) = match last.split_once('[') {
        Some((n, rest)) => (
            n.to_string(),
            rest.trim_end_matches(']').parse::<usize>().ok(),
        ),
        None => (last, None),
    };
    if idx.is_some() {
        return None;
    }
    Some((cur.as_table_mut()?, name))
}

/// Every number of a value, mutably, in document order.
fn numbers<'a>(v: &'a mut toml::Value, out: &mut Vec<&'a mut toml::Value>) {
    match v {
        toml::Value::Table(t) => {
            for (_, x) in t.iter_mut() {
                numbers(x, out);
            }
        }
        toml::Value::Array(a) => {
            for x in a.iter_mut() {
                numbers(x, out);
            }
        }
        toml::Value::Float(_) | toml::Value::Integer(_) => out.push(v),
        _ => {}
    }
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut doc: toml::Value = toml::from_str(text).expect("a shipped file parses");
    let mut ks = Vec::new();
    keys(&doc, "", &mut ks);
    ks.retain(|k| !k.starts_with('='));
    let render = |d: &toml::Value| toml::to_string(d).expect("serializes");
    match m {
        Mutation::Number(i, x) | Mutation::Scale(i, x) => {
            let mut ns = Vec::new();
            numbers(&mut doc, &mut ns);
            if ns.is_empty() {
                return text.to_string();
            }
            let n = ns.swap_remove(i % ns.len());
            let old = n
                .as_float()
                .or_else(|| n.as_integer().map(|v| v as f64))
                .unwrap_or(0.0);
            let new = if matches!(m, Mutation::Scale(..)) {
                old * x
            } else {
                *x
            };
            *n = match n {
                toml::Value::Integer(_) if new.is_finite() && new.abs() < 9e15 => {
                    toml::Value::Integer(new.round() as i64)
                }
                _ => toml::Value::Float(new),
            };
            render(&doc)
        }
        Mutation::Drop(_) | Mutation::Misspell(_) | Mutation::WrongType(..) if ks.is_empty() => {
            text.to_string()
        }
        Mutation::Drop(i) | Mutation::Misspell(i) | Mutation::WrongType(i, _) => {
            let key = &ks[i % ks.len()];
            if let Some((table, name)) = at(&mut doc, key) {
                match m {
                    Mutation::Drop(_) => {
                        table.remove(&name);
                    }
                    Mutation::Misspell(_) => {
                        if let Some(v) = table.remove(&name) {
                            let mut bad: Vec<char> = name.chars().collect();
                            if bad.len() > 1 {
                                bad.swap(0, 1);
                            }
                            let mut bad: String = bad.into_iter().collect();
                            if bad == name {
                                bad.push('x');
                            }
                            table.insert(bad, v);
                        }
                    }
                    Mutation::WrongType(_, k) => {
                        let v = match k {
                            0 => toml::Value::String("12".into()),
                            1 => toml::Value::Boolean(true),
                            _ => toml::Value::Array(vec![toml::Value::Float(1.0)]),
                        };
                        table.insert(name, v);
                    }
                    _ => unreachable!(),
                }
            }
            render(&doc)
        }
        Mutation::DuplicateLine(i) => {
            let lines: Vec<&str> = text.lines().collect();
            let assigns: Vec<usize> = (0..lines.len())
                .filter(|&k| {
                    let l = lines[k].trim_start();
                    !l.starts_with('#') && l.contains(" = ")
                })
                .collect();
            if assigns.is_empty() {
                return text.to_string();
            }
            let k = assigns[i % assigns.len()];
            let mut out = String::new();
            for (j, l) in lines.iter().enumerate() {
                out.push_str(l);
                out.push('\n');
                if j == k {
                    out.push_str(l);
                    out.push('\n');
                }
            }
            out
        }
        Mutation::Truncate(f) => {
            let mut cut = (text.len() as f64 * f) as usize;
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text[..cut].to_string()
        }
    }
}

/// A loader under test: the file's text and origin to a run of the accepted
/// file, or the rejection's message.
type Loader<'a> =
    dyn Fn(&str, &str) -> Result<Box<dyn FnOnce() -> Result<(), String>>, String> + 'a;

#[derive(Debug, Default)]
struct Tally {
    files: usize,
    accepted: usize,
    rejected: usize,
    ran: usize,
    run_errors: BTreeMap<String, usize>,
}

/// Fuzz one loader on one shipped file. `load` returns Ok(()) or the error's
/// message; `exercise` runs an accepted file (Ok or a typed error's message).
fn fuzz(name: &str, file: &str, n: u32, every: usize, load: &Loader) -> Tally {
    let text = std::fs::read_to_string(root().join(file)).unwrap();
    let origin = format!("fuzzed-{}", file.replace('/', "-"));
    let mut all_keys = Vec::new();
    keys(&toml::from_str(&text).unwrap(), "", &mut all_keys);
    let leaf_names: Vec<String> = all_keys
        .iter()
        .map(|k| {
            k.rsplit('.')
                .next()
                .unwrap()
                .split('[')
                .next()
                .unwrap()
                .to_string()
        })
        .collect();
    let config = Config {
        cases: n,
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner = TestRunner::new_with_rng(config, rng());
    let tally = std::cell::RefCell::new(Tally::default());
    runner
        .run(&proptest::collection::vec(mutation(), 1..3), |ms| {
            let mut t = tally.borrow_mut();
            t.files += 1;
            let mut mutated = text.clone();
            for m in &ms {
                // A mutation of text that no longer parses is a truncation of it.
                mutated = if toml::from_str::<toml::Value>(&mutated).is_ok() {
                    apply(&mutated, m)
                } else {
                    mutated
                };
            }
            let loaded = catch_unwind(AssertUnwindSafe(|| load(&mutated, &origin)))
                .map_err(|_| TestCaseError::fail(format!("{name}: loading panicked on {ms:?}")))?;
            match loaded {
                Err(msg) => {
                    t.rejected += 1;
                    prop_assert!(
                        msg.contains(&origin),
                        "{name}: {ms:?}: the message does not name the file: {msg}"
                    );
                    // The field named in the message's body, not in its "scenario
                    // file X:" head.
                    let mut body = msg.replace(&origin, "");
                    for head in [
                        "scenario file",
                        "controller file",
                        "parameter file",
                        "campaign file",
                        "campaign ",
                    ] {
                        body = body.replace(head, "");
                    }
                    let names_field = leaf_names.iter().any(|k| body.contains(k.as_str()))
                        || body.contains("line ")
                        || body.contains("missing field");
                    prop_assert!(
                        names_field,
                        "{name}: {ms:?}: the message names no field: {msg}"
                    );
                }
                Ok(run) => {
                    t.accepted += 1;
                    if t.accepted % every == 0 {
                        t.ran += 1;
                        let r = catch_unwind(AssertUnwindSafe(run)).map_err(|_| {
                            TestCaseError::fail(format!("{name}: running panicked on {ms:?}"))
                        })?;
                        if let Err(e) = r {
                            let kind = e.split(':').next().unwrap_or("").to_string();
                            *t.run_errors.entry(kind).or_default() += 1;
                        }
                    }
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    let t = tally.into_inner();
    println!("{name} ({file}): {t:?}");
    assert_eq!(t.files as u32, n);
    // The mutations are not all rejected (the valid ones run) nor all accepted.
    assert!(
        t.accepted > t.files / 10 && t.rejected > t.files / 10,
        "{t:?}"
    );
    t
}

#[test]
fn parameter_files_fuzzed() {
    for file in ["params/bonci2017.toml", "params/bonci2017-paper-load.toml"] {
        fuzz("params", file, cases(), 5, &|text, origin| {
            let p = Params::from_toml_str(text, origin).map_err(|e| e.to_string())?;
            Ok(Box::new(move || {
                use motodyn_model::state::*;
                let mut x = [0.0; NX];
                x[PHI] = 0.02;
                x[X1] = 30.0;
                x[THRD] = 30.0 / p.geometry.rr;
                x[THFD] = 30.0 / p.geometry.rf;
                let s = S::new(p).map_err(|e| e.to_string())?;
                s.rhs_checked(&x, &[0.0, -50.0])
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }))
        });
    }
}

#[test]
fn scenario_files_fuzzed() {
    for file in ["scenarios/lowside.toml", "scenarios/lowside-sensors.toml"] {
        fuzz("scenario", file, cases(), 40, &|text, origin| {
            let mut s = Scenario::from_toml_str(text, origin, Some(&root().join("scenarios")))
                .map_err(|e| e.to_string())?;
            Ok(Box::new(move || {
                // A short lowside of its first model: trim, rider, brake.
                s.models.truncate(1);
                s.run.t_end = s.run.t_end.min(0.3);
                s.run.max_steps = s.run.max_steps.min(20_000);
                motodyn::lowside::run(&s, |_| {})
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }))
        });
    }
}

#[test]
fn controller_files_fuzzed() {
    for file in ["scenarios/mpc.toml", "scenarios/mpc-ekf.toml"] {
        fuzz("controller", file, cases(), 100, &|text, origin| {
            let settings = MpcSettings::from_toml_str(text, origin).map_err(|e| e.to_string())?;
            Ok(Box::new(move || {
                // A few control steps in the reference lowside's turn.
                let mut s = Scenario::reference();
                s.run.t_end = 0.05;
                let mut c = motodyn_mpc::builtin::ControllerKind::Mpc(settings).build();
                motodyn_control::closed_loop::run(&s, motodyn_model::ModelKind::S3, &mut c)
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }))
        });
    }
}

#[test]
fn campaign_files_fuzzed() {
    // The small campaign 10 000 times; the shipped ones, whose loading checks
    // every one of their 270 and 216 cases (about 50 ms), 200 times each.
    for (file, n) in [
        ("python/tests/small_campaign.toml", cases()),
        ("campaigns/lowside-envelope.toml", cases() / 50),
        ("campaigns/lowside-honest.toml", cases() / 50),
    ] {
        let base = root().join(file).parent().unwrap().to_path_buf();
        fuzz("campaign", file, n, 1, &|text, origin| {
            let c =
                Campaign::from_toml_str(text, origin, Some(&base)).map_err(|e| e.to_string())?;
            // Accepted: its cases are built (running them is the campaign tests').
            Ok(Box::new(move || {
                if c.cases.is_empty() {
                    Err("no cases".into())
                } else {
                    Ok(())
                }
            }))
        });
    }
}
