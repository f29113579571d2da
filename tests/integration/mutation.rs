//! The mutation harness (docs/reliability.md): any single-field mutation of a scenario or ship
//! file — 0, −1, ±1e308, NaN, ±inf, 1e-300, a value of the wrong type, the field missing, one
//! array element too many or too few, an unknown key beside it — makes `detune simulate` exit
//! 0 with finite outputs, or exit 2 with the field named. Never 1, never a panic (101), never
//! a NaN or an infinity in a file.
//!
//! `cargo test` runs `DEFAULT_CASES` cases (well under a minute); `scripts/mutation.sh N` runs
//! N and writes the statistics that docs/reliability.md reports (`DETUNE_MUTATION_SURVEY=1`
//! counts violations instead of stopping at the first, to survey another binary).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Mutex;

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use toml::Value;

use crate::common::{detune, temp_dir};

/// Cases in `cargo test`; `DETUNE_MUTATION_CASES` overrides.
const DEFAULT_CASES: u32 = 1000;

/// A key that no table has.
const UNKNOWN_KEY: &str = "bogus_field";

#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Mutation {
    Zero,
    MinusOne,
    Huge,
    MinusHuge,
    Nan,
    Inf,
    MinusInf,
    Tiny,
    WrongType,
    Missing,
    ExtraElement,
    FewerElements,
    UnknownKey,
}

const VALUE_MUTATIONS: [Mutation; 11] = [
    Mutation::Zero,
    Mutation::MinusOne,
    Mutation::Huge,
    Mutation::MinusHuge,
    Mutation::Nan,
    Mutation::Inf,
    Mutation::MinusInf,
    Mutation::Tiny,
    Mutation::WrongType,
    Mutation::Missing,
    Mutation::UnknownKey,
];

/// One base document: its TOML and how `simulate` is pointed at it.
struct Document {
    name: &'static str,
    value: Value,
    /// `--scenario` or `--ship`.
    flag: &'static str,
}

fn parse(text: &str) -> Value {
    Value::Table(toml::from_str::<toml::Table>(text).expect("a base document parses"))
}

fn documents() -> Vec<Document> {
    let show = |args: &[&str]| String::from_utf8(detune(args).stdout).unwrap();
    let short = |mut v: Value, duration: f64| {
        v["simulation"]["duration_s"] = Value::Float(duration);
        v
    };
    let full = show(&["tune", "--print-config", "--ensemble", "4"]);
    let mut changing = parse(&show(&["show", "scenario", "paper-circle-changing"]));
    if let Some(Value::Array(changes)) = changing.get_mut("changes") {
        for (i, c) in changes.iter_mut().enumerate() {
            c["at_s"] = Value::Float(10.0 + 5.0 * i as f64);
        }
    }
    let waypoints =
        std::fs::read_to_string(crate::common::repo_root().join("examples/waypoints.toml"))
            .expect("examples/waypoints.toml");
    vec![
        Document {
            name: "paper-circle with [ensemble] and [de]",
            value: short(parse(&full), 20.0),
            flag: "--scenario",
        },
        Document {
            name: "paper-circle-changing",
            value: short(changing, 30.0),
            flag: "--scenario",
        },
        Document {
            name: "waypoints",
            value: short(parse(&waypoints), 20.0),
            flag: "--scenario",
        },
        Document {
            name: "kvlcc2 ship",
            value: parse(&show(&["show", "ship", "kvlcc2"])),
            flag: "--ship",
        },
    ]
}

/// Every key and array element of `v`, depth first.
fn paths(v: &Value, prefix: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    match v {
        Value::Table(t) => {
            for (k, child) in t {
                prefix.push(Seg::Key(k.clone()));
                out.push(prefix.clone());
                paths(child, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, child) in a.iter().enumerate() {
                prefix.push(Seg::Index(i));
                out.push(prefix.clone());
                paths(child, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn at_mut<'a>(v: &'a mut Value, path: &[Seg]) -> &'a mut Value {
    path.iter().fold(v, |v, seg| match seg {
        Seg::Key(k) => v.get_mut(k.as_str()).expect("key"),
        Seg::Index(i) => v.get_mut(*i).expect("index"),
    })
}

/// The mutations that make sense at a value of this kind.
fn applicable(target: &Value) -> Vec<Mutation> {
    let mut list = VALUE_MUTATIONS.to_vec();
    if let Value::Array(a) = target {
        list.push(Mutation::ExtraElement);
        if !a.is_empty() {
            list.push(Mutation::FewerElements);
        }
    }
    list
}

/// Applies `m` at `path`; returns the name stderr must show when the run is refused (one of
/// `|`-separated alternatives).
fn mutate(doc: &mut Value, path: &[Seg], m: Mutation) -> String {
    let (parent_path, last) = path.split_at(path.len() - 1);
    let keys: Vec<&str> = path
        .iter()
        .filter_map(|s| match s {
            Seg::Key(k) => Some(k.as_str()),
            Seg::Index(_) => None,
        })
        .collect();
    // A wave frequency is one field written as a table { value, unit }: a range error names
    // it whole, a parse error shows the line of its part.
    let name = match keys.as_slice() {
        [.., "frequency", last] => format!("frequency|{last}"),
        [.., last] => (*last).to_string(),
        [] => unreachable!("every path starts with a key"),
    };
    let target = at_mut(doc, path);
    let integer = matches!(target, Value::Integer(_));
    let number = |x: i32| {
        if integer {
            Value::Integer(i64::from(x))
        } else {
            Value::Float(f64::from(x))
        }
    };
    match m {
        Mutation::Zero => *target = number(0),
        Mutation::MinusOne => *target = number(-1),
        Mutation::Huge => *target = Value::Float(1e308),
        Mutation::MinusHuge => *target = Value::Float(-1e308),
        Mutation::Nan => *target = Value::Float(f64::NAN),
        Mutation::Inf => *target = Value::Float(f64::INFINITY),
        Mutation::MinusInf => *target = Value::Float(f64::NEG_INFINITY),
        Mutation::Tiny => *target = Value::Float(1e-300),
        Mutation::WrongType => {
            *target = match target {
                Value::String(_) => Value::Integer(1),
                _ => Value::String("x".into()),
            }
        }
        Mutation::ExtraElement => {
            if let Value::Array(a) = target {
                let extra = a.last().cloned().unwrap_or(Value::Float(0.0));
                a.push(extra);
            }
        }
        Mutation::FewerElements => {
            if let Value::Array(a) = target {
                a.pop();
            }
        }
        Mutation::Missing | Mutation::UnknownKey => {
            let parent = at_mut(doc, parent_path);
            match (m, parent, &last[0]) {
                (Mutation::Missing, Value::Table(t), Seg::Key(k)) => {
                    t.remove(k);
                }
                (Mutation::Missing, Value::Array(a), Seg::Index(i)) => {
                    a.remove(*i);
                }
                (Mutation::UnknownKey, Value::Table(t), _) => {
                    t.insert(UNKNOWN_KEY.into(), Value::Integer(1));
                    return UNKNOWN_KEY.into();
                }
                (Mutation::UnknownKey, Value::Array(_), _) => {
                    if let Value::Table(t) = at_mut(doc, path) {
                        t.insert(UNKNOWN_KEY.into(), Value::Integer(1));
                        return UNKNOWN_KEY.into();
                    }
                    *at_mut(doc, path) = Value::String(UNKNOWN_KEY.into());
                }
                _ => {}
            }
        }
    }
    name
}

fn names(alternatives: &str, stderr: &str) -> bool {
    alternatives.split('|').any(|n| stderr.contains(n))
}

fn dotted(path: &[Seg]) -> String {
    path.iter()
        .map(|s| match s {
            Seg::Key(k) => format!(".{k}"),
            Seg::Index(i) => format!("[{i}]"),
        })
        .collect::<String>()
        .trim_start_matches('.')
        .to_string()
}

/// What the runs did, for docs/reliability.md.
#[derive(Default)]
struct Stats {
    runs: u64,
    exit_codes: BTreeMap<i32, u64>,
    mutations: BTreeMap<String, u64>,
    refused_naming_the_field: u64,
    fields_refused: BTreeMap<String, u64>,
    violations: BTreeMap<String, u64>,
}

fn finite_outputs(dir: &Path) -> Result<(), String> {
    for file in ["summary.json", "trajectory.csv"] {
        let text = std::fs::read_to_string(dir.join(file)).map_err(|e| format!("{file}: {e}"))?;
        let lower = text.to_lowercase();
        if lower.contains("nan") || lower.contains("inf") {
            return Err(format!("{file} holds a NaN or an infinity"));
        }
    }
    Ok(())
}

#[test]
fn single_field_mutations_exit_0_or_name_the_field() {
    let cases = std::env::var("DETUNE_MUTATION_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_CASES);
    // A survey (`DETUNE_MUTATION_SURVEY=1`, e.g. of an older binary through `DETUNE_BIN`)
    // counts violations instead of failing on the first.
    let survey = std::env::var("DETUNE_MUTATION_SURVEY").is_ok_and(|v| v == "1");
    let docs = documents();
    let all_paths: Vec<Vec<Vec<Seg>>> = docs
        .iter()
        .map(|d| {
            let mut out = Vec::new();
            paths(&d.value, &mut Vec::new(), &mut out);
            out
        })
        .collect();
    let dir = temp_dir("mutation");
    let stats = Mutex::new(Stats::default());
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 64,
        ..Config::default()
    };
    let mut runner = TestRunner::new(config);
    let strategy = (0..docs.len(), any::<Index>(), any::<Index>());
    let result = runner.run(&strategy, |(d, path_pick, kind_pick)| {
        let doc = &docs[d];
        let path = path_pick.get(&all_paths[d]).clone();
        let mut value = doc.value.clone();
        let kinds = applicable(at_mut(&mut value, &path));
        let kind = *kind_pick.get(&kinds);
        let name = mutate(&mut value, &path, kind);
        let text = toml::to_string(&value).expect("a mutated document serialises");
        let file = dir.join("mutated.toml");
        std::fs::write(&file, &text).unwrap();
        let out_dir = dir.join("out");
        let _ = std::fs::remove_dir_all(&out_dir);
        let mut args = vec!["simulate", doc.flag, file.to_str().unwrap()];
        if doc.flag == "--ship" {
            args.extend(["--duration", "20"]);
        }
        args.extend(["--no-plots", "--json", "--out", out_dir.to_str().unwrap()]);
        let out = detune(&args);
        let code = out.status.code().unwrap_or(-1);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let what = format!("{}: {} {kind:?}", doc.name, dotted(&path));
        {
            let mut s = stats.lock().unwrap();
            s.runs += 1;
            *s.exit_codes.entry(code).or_default() += 1;
            *s.mutations.entry(format!("{kind:?}")).or_default() += 1;
            if code == 2 && names(&name, &stderr) {
                s.refused_naming_the_field += 1;
                *s.fields_refused.entry(name.clone()).or_default() += 1;
            }
        }
        let verdict = match code {
            0 => finite_outputs(&out_dir).map_err(|e| ("NaN or inf in a file", e)),
            2 if names(&name, &stderr) => Ok(()),
            2 => Err((
                "exit 2 not naming the field",
                format!("{name:?} not in: {stderr}"),
            )),
            1 => Err(("exit 1", stderr.to_string())),
            101 => Err(("panic (101)", stderr.to_string())),
            _ => Err(("other exit", format!("exit {code}: {stderr}"))),
        };
        match verdict {
            Ok(()) => Ok(()),
            Err((kind, detail)) => {
                *stats
                    .lock()
                    .unwrap()
                    .violations
                    .entry(kind.to_string())
                    .or_default() += 1;
                if survey {
                    Ok(())
                } else {
                    Err(TestCaseError::fail(format!("{what}: {kind}: {detail}")))
                }
            }
        }
    });
    let s = stats.into_inner().unwrap();
    if let Ok(path) = std::env::var("DETUNE_MUTATION_STATS") {
        let report = serde_json::json!({
            "runs": s.runs,
            "exit_codes": s.exit_codes.iter().map(|(k, v)| (k.to_string(), v)).collect::<BTreeMap<_, _>>(),
            "mutations": s.mutations,
            "refused_naming_the_field": s.refused_naming_the_field,
            "fields_refused": s.fields_refused,
            "violations": s.violations,
        });
        std::fs::write(&path, serde_json::to_string_pretty(&report).unwrap()).unwrap();
    }
    let _ = std::fs::remove_dir_all(&dir);
    if let Err(e) = result {
        panic!("{e}");
    }
}
