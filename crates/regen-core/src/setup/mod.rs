//! Experiment set-ups: typed, validated, and defined once.
//!
//! Each experiment has one set-up type ([`ReachSetup`], [`PendulumSetup`],
//! [`CircuitSetup`]) whose shape is the packaged TOML file's
//! (`crates/regen-core/experiments/*.toml`, see [`packaged`]) and whose defaults *are* that
//! file, compiled in with `include_str!`. A user's file is laid over the defaults key by key, so it names only
//! what it changes; unknown keys, wrong types and out-of-range values are
//! [`RegenError::Config`] errors naming the field by its dotted path
//! (`plant.inertia`). The Python front end, the CLI, the Rust tests, benches and examples
//! all go through here, so there is no second copy of any default.

mod circuit;
pub mod fields;
pub mod packaged;
mod pendulum;
mod reach;

use std::fmt::Debug;
use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;
use sha2::{Digest, Sha256};
use toml::{Table, Value};

use crate::error::{RegenError, Result, escape_controls, number};

pub use circuit::{CircuitSetup, CircuitSweep};
pub use pendulum::{
    PendulumBounds, PendulumCritical, PendulumDamper, PendulumInitial, PendulumSetup,
    PendulumSweep, PendulumTask, PendulumWeights, horizon_steps as pendulum_horizon_steps,
};
pub use reach::{
    CircuitOverrides, DamperScheme, DamperSetup, DisturbanceSetup, Drivetrain, ExecutionMode,
    ExecutionSetup, FixedCommands, MAX_MOVEMENTS, MAX_RANDOM_PULSES, MpcSetup, MpcWarmStart,
    PlantOverrides, Pulse, ReachBounds, ReachMetrics, ReachSetup, ReachTask, ReachWeights,
    TargetSetup,
};

/// Settling bands relative to a movement's peak |q̇| and |q̈| (docs/MODEL.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettlingBands {
    pub settle_velocity: f64,
    pub settle_acceleration: f64,
}

impl SettlingBands {
    pub(crate) fn validate(&self) -> Result<()> {
        check(
            "metrics.settle_velocity",
            self.settle_velocity,
            |v| v > 0.0 && v < 1.0,
            "in (0, 1)",
        )?;
        check(
            "metrics.settle_acceleration",
            self.settle_acceleration,
            |v| v > 0.0 && v < 1.0,
            "in (0, 1)",
        )
    }
}

/// The planner's settings: iLQR options and the smoothing homotopy across the damper's kink.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSetup {
    /// Smoothing widths, solved in turn, each warm-starting the next; must end at 0 (exact).
    pub smoothing: Vec<f64>,
    /// iLQR options; unset ones keep the solver's defaults ([`crate::ilqr::IlqrOptions`]).
    #[serde(default)]
    pub ilqr: crate::ilqr::IlqrOptions,
}

impl SolverSetup {
    pub(crate) fn validate(&self) -> Result<()> {
        if self.smoothing.is_empty() || self.smoothing.len() > 64 {
            return Err(config(
                "solver.smoothing",
                "must hold 1 to 64 widths, ending at 0",
            ));
        }
        for &eps in &self.smoothing {
            check("solver.smoothing", eps, |e| e >= 0.0, ">= 0")?;
        }
        if *self.smoothing.last().expect("non-empty") != 0.0 {
            return Err(config(
                "solver.smoothing",
                "must end at 0 (the exact, unsmoothed problem)",
            ));
        }
        // The solver also takes 0 iterations (a rollout and its gains) and a ratio ≥ 1
        // (which fails every step near the optimum, where actual / expected → 1): its
        // tests drive those paths; a set-up plans.
        check(
            "solver.ilqr.min_reduction_ratio",
            self.ilqr.min_reduction_ratio,
            |r| (0.0..1.0).contains(&r),
            "in [0, 1)",
        )?;
        check_count(
            "solver.ilqr.max_iterations",
            self.ilqr.max_iterations,
            1,
            crate::ilqr::MAX_ITERATIONS,
        )?;
        self.ilqr.validate().map_err(|e| within("solver.ilqr", e))
    }
}

/// What every set-up type provides: its name, its packaged defaults and its checks.
pub trait Setup: Serialize + DeserializeOwned + Clone + PartialEq + Debug {
    /// The experiment's name, which is also its packaged file's stem (`reach`).
    const NAME: &'static str;
    /// The packaged TOML file, the one source of the defaults.
    const DEFAULTS: &'static str;

    /// Every field's range and the fields' consistency; errors name the dotted path.
    fn validate(&self) -> Result<()>;

    /// The packaged set-up.
    fn packaged() -> Self {
        from_toml_str(Self::DEFAULTS, "the packaged defaults")
            .expect("the packaged set-up parses and validates (tested)")
    }
}

macro_rules! packaged_default {
    ($($t:ty),*) => {$(
        impl Default for $t {
            /// The packaged set-up (the experiment's TOML file).
            fn default() -> Self {
                <$t as Setup>::packaged()
            }
        }
    )*};
}
packaged_default!(ReachSetup, PendulumSetup, CircuitSetup);

/// A user's TOML text laid over the packaged defaults, then checked.
pub fn from_toml_str<S: Setup>(text: &str, origin: &str) -> Result<S> {
    let user: Table = text.parse().map_err(|e: toml::de::Error| {
        let at = e
            .span()
            .map(|s| {
                let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                format!(" (line {line})")
            })
            .unwrap_or_default();
        RegenError::Config(format!(
            "{origin} is not valid TOML{at}: {}",
            one_line(e.message())
        ))
    })?;
    from_table(user)
}

/// A set-up read from a TOML file (missing keys keep the packaged defaults).
pub fn from_toml_file<S: Setup>(path: &Path) -> Result<S> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        RegenError::Config(format!("cannot read set-up file {}: {e}", path.display()))
    })?;
    from_toml_str(&text, &format!("set-up file {}", path.display()))
}

/// A set-up from a (possibly partial) table laid over the packaged defaults.
pub fn from_table<S: Setup>(user: Table) -> Result<S> {
    let mut merged: Table = S::DEFAULTS
        .parse()
        .expect("the packaged set-up is valid TOML (tested)");
    overlay(&mut merged, user, "", false)?;
    decode(merged)
}

/// The set-up as a TOML table (every field, in the file's layout).
pub fn to_table<S: Setup>(setup: &S) -> Table {
    match Value::try_from(setup).expect("set-ups serialise") {
        Value::Table(t) => t,
        _ => unreachable!("a set-up serialises to a table"),
    }
}

/// A copy with the fields at dotted `paths` set to new values, checked as a whole.
pub fn replace<S: Setup>(setup: &S, changes: Vec<(String, Value)>) -> Result<S> {
    let mut table = to_table(setup);
    for (path, value) in changes {
        set_path(&mut table, &path, value)?;
    }
    decode(table)
}

/// The value at a dotted path (`plant.inertia`), as TOML.
pub fn get_path<S: Setup>(setup: &S, path: &str) -> Result<Value> {
    let table = to_table(setup);
    let mut node: &Value = &Value::Table(table.clone());
    for part in path.split('.') {
        node = node
            .as_table()
            .and_then(|t| t.get(part))
            .ok_or_else(|| missing_path(setup, path))?;
    }
    Ok(node.clone())
}

/// A path the set-up does not hold: an optional field (or section) that is unset, if the
/// field dictionary knows it and setting it would not be refused as an unknown field,
/// else no field at all.
fn missing_path<S: Setup>(setup: &S, path: &str) -> RegenError {
    let known = fields::is_section(S::NAME, path)
        || fields::docs(S::NAME).iter().any(|d| {
            let pattern = d.path.strip_suffix(".*").and_then(|p| path.strip_prefix(p));
            d.path == path
                || pattern
                    .and_then(|rest| rest.strip_prefix('.'))
                    .is_some_and(|name| !name.is_empty() && !name.contains('.'))
        });
    // A `.*` pattern matches any name below its section; the decoder knows the real ones.
    let named = || match replace(setup, vec![(path.to_string(), Value::Float(1.0))]) {
        Err(e) => !e.to_string().contains("unknown field"),
        Ok(_) => true,
    };
    if known && named() {
        RegenError::Config(format!(
            "{} set-up: `{}` is not set (it is optional)",
            S::NAME,
            escape_controls(path)
        ))
    } else {
        unknown_path::<S>(path)
    }
}

/// Dotted paths and values of every leaf that differs between `setup` and `base`, with
/// `"(unset)"` on the side where an optional field (or the section holding it) is unset.
/// Leaves of `setup` come first, in its order, then those only `base` has.
pub fn differences<S: Setup>(setup: &S, base: &S) -> Vec<(String, Value, Value)> {
    fn walk(
        prefix: &str,
        a: Option<&Value>,
        b: Option<&Value>,
        out: &mut Vec<(String, Value, Value)>,
    ) {
        let path = |k: &str| join_path(prefix, k);
        let as_table = |v: Option<&Value>| v.and_then(Value::as_table).cloned();
        match (as_table(a), as_table(b)) {
            // A section on either side is walked leaf by leaf, the other side's keys too.
            (ta, tb) if ta.is_some() || tb.is_some() => {
                let (ta, tb) = (ta.unwrap_or_default(), tb.unwrap_or_default());
                for (k, va) in &ta {
                    walk(&path(k), Some(va), tb.get(k), out);
                }
                for (k, vb) in tb.iter().filter(|(k, _)| !ta.contains_key(*k)) {
                    walk(&path(k), None, Some(vb), out);
                }
            }
            _ if a == b => {}
            _ => {
                let unset = || Value::String("(unset)".into());
                out.push((
                    prefix.to_string(),
                    a.cloned().unwrap_or_else(unset),
                    b.cloned().unwrap_or_else(unset),
                ));
            }
        }
    }
    let mut out = Vec::new();
    walk(
        "",
        Some(&Value::Table(to_table(setup))),
        Some(&Value::Table(to_table(base))),
        &mut out,
    );
    out
}

/// The set-up as canonical JSON: fields in declaration order, floats in shortest
/// round-trip form, so equal set-ups give equal text on every machine.
pub fn canonical_json<S: Setup>(setup: &S) -> String {
    serde_json::to_string(setup).expect("set-ups serialise to JSON")
}

/// A stable digest of everything in the set-up (16 hex digits of SHA-256 of its
/// canonical JSON together with `extra`, e.g. the condition and the targets).
pub fn settings_key<S: Setup>(setup: &S, extra: &str) -> String {
    let mut h = Sha256::new();
    h.update(S::NAME.as_bytes());
    h.update([0]);
    h.update(canonical_json(setup).as_bytes());
    h.update([0]);
    h.update(extra.as_bytes());
    h.finalize()[..8]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn decode<S: Setup>(table: Table) -> Result<S> {
    // serde's derive also reads a struct from an array, by position: a section written as
    // `circuit = [0.02, 21.2, 25.3, 40]` would decode in the struct's field order, which no
    // file names. A section is a table: an array in its place is refused first (else serde
    // would name an item, or fill an all-optional section from `[]`), and after decoding
    // once more wherever the set-up holds a table (the entries of an array of tables).
    let packaged: Table = S::DEFAULTS
        .parse()
        .expect("the packaged set-up is valid TOML (tested)");
    arrays_are_not_sections::<S>("", &table, Some(&packaged))?;
    let mut input = Value::Table(table);
    no_dates("", &input)?;
    // `-0.0 == 0.0`, but their text differs: one set-up would get two settings keys.
    positive_zeros(&mut input);
    let setup: S = serde_path_to_error::deserialize(input.clone()).map_err(|e| {
        // The path and the message carry the user's keys and values: escaped, not cut at
        // a line break (that would cut off what follows, e.g. the names a choice takes).
        let path = escape_controls(&e.path().to_string());
        let inner = escape_controls(&in_toml_words(without_path_tail(
            e.into_inner().to_string().trim(),
        )));
        let inner = inner.as_str();
        if path == "." {
            RegenError::Config(format!("{} set-up: {inner}", S::NAME))
        } else {
            RegenError::Config(format!("{path}: {inner}"))
        }
    })?;
    sections_are_tables("", &input, &Value::Table(to_table(&setup)))?;
    setup.validate()?;
    Ok(setup)
}

/// Every `-0.0` in `value` made `0.0`.
fn positive_zeros(value: &mut Value) {
    match value {
        Value::Float(x) if *x == 0.0 => *x = 0.0,
        Value::Table(t) => t.iter_mut().for_each(|(_, v)| positive_zeros(v)),
        Value::Array(a) => a.iter_mut().for_each(positive_zeros),
        _ => {}
    }
}

/// Refuse a TOML date or time anywhere: no set-up field takes one, and serde would read it
/// as a string (`invalid type: string "1979-05-27", expected a number`).
fn no_dates(path: &str, value: &Value) -> Result<()> {
    match value {
        Value::Datetime(d) => Err(RegenError::Config(format!(
            "{}: invalid type: date-time ({d}); no set-up field takes a date or a time",
            escape_controls(path)
        ))),
        Value::Table(t) => t
            .iter()
            .try_for_each(|(k, v)| no_dates(&join_path(path, k), v)),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(n, v)| no_dates(&format!("{path}[{n}]"), v)),
        _ => Ok(()),
    }
}

fn join_path(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn array_for_section(path: &str) -> RegenError {
    RegenError::Config(format!(
        "{}: invalid type: array, expected a table (a section names its fields)",
        escape_controls(path)
    ))
}

/// Refuse an array in `input` where the set-up has a section: a table of the packaged
/// file (`packaged`, the same place in it), or an optional section of the field
/// dictionary (`execution.plant.*`).
fn arrays_are_not_sections<S: Setup>(
    path: &str,
    input: &Table,
    packaged: Option<&Table>,
) -> Result<()> {
    for (key, value) in input {
        let p = join_path(path, key);
        let below = packaged.and_then(|t| t.get(key)).and_then(Value::as_table);
        match value {
            Value::Array(_) if below.is_some() || fields::is_section(S::NAME, &p) => {
                return Err(array_for_section(&p));
            }
            Value::Table(t) => arrays_are_not_sections::<S>(&p, t, below)?,
            _ => {}
        }
    }
    Ok(())
}

/// Refuse an array in `input` wherever the decoded set-up (`decoded`, serialised) holds a
/// table: the array was read by position.
fn sections_are_tables(path: &str, input: &Value, decoded: &Value) -> Result<()> {
    match (input, decoded) {
        (Value::Array(_), Value::Table(_)) => Err(array_for_section(path)),
        (Value::Table(i), Value::Table(d)) => {
            for (k, di) in d {
                if let Some(ii) = i.get(k) {
                    sections_are_tables(&join_path(path, k), ii, di)?;
                }
            }
            Ok(())
        }
        (Value::Array(i), Value::Array(d)) => {
            for (n, (ii, di)) in i.iter().zip(d).enumerate() {
                sections_are_tables(&format!("{path}[{n}]"), ii, di)?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// serde's message in a set-up file's words: a struct is a table (`expected struct
/// MpcSetup`, or `… with 4 elements` for an array read by position), a map a table, a
/// sequence an array, `f64` a number, `usize` a non-negative integer.
fn in_toml_words(message: &str) -> String {
    let message = match message.find("expected struct ") {
        Some(_) if message.starts_with("invalid length") => {
            return "invalid type: array, expected a table (a section names its fields)".into();
        }
        Some(i) => format!("{}expected a table", &message[..i]),
        None => message.to_string(),
    };
    [
        ("invalid type: map", "invalid type: table"),
        ("invalid type: sequence", "invalid type: array"),
        ("invalid type: floating point", "invalid type: float"),
        ("expected a sequence", "expected an array"),
        ("expected f64", "expected a number"),
        ("expected usize", "expected a non-negative integer"),
        ("expected u64", "expected a non-negative integer"),
    ]
    .iter()
    .fold(message, |m, (serde, toml)| m.replace(serde, toml))
}

/// Lay `user` over `base`: tables merge key by key, anything else replaces. With
/// `empty_replaces`, an empty table replaces its section (a change's `{}` unsets an
/// optional one; a file's empty `[section]` header changes nothing). Keys that the base
/// does not have are left to the decoder, which names them.
fn overlay(base: &mut Table, user: Table, prefix: &str, empty_replaces: bool) -> Result<()> {
    for (k, v) in user {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (base.get_mut(&k), v) {
            (Some(Value::Table(b)), Value::Table(u)) if !(empty_replaces && u.is_empty()) => {
                overlay(b, u, &path, empty_replaces)?
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
    Ok(())
}

fn set_path(table: &mut Table, path: &str, value: Value) -> Result<()> {
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(RegenError::Config(format!(
            "`{path}` is not a dotted field path"
        )));
    }
    let (last, parents) = parts.split_last().expect("split gives at least one part");
    let mut node = table;
    for (i, part) in parents.iter().enumerate() {
        // An optional section that is unset (e.g. `execution.plant`) starts empty.
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        node = match entry {
            Value::Table(t) => t,
            _ => {
                return Err(RegenError::Config(format!(
                    "`{}` is a value, not a section, so `{path}` does not exist",
                    parts[..=i].join(".")
                )));
            }
        };
    }
    if let Some(old) = node.get(*last)
        && old.is_table()
        && !value.is_table()
    {
        return Err(RegenError::Config(format!(
            "`{path}` is a section; set one of its fields instead"
        )));
    }
    // A table over a section merges key by key, as a set-up file does, and an empty one
    // replaces it (it unsets an optional section); unknown leaves are inserted and then
    // named by the decoder (deny_unknown_fields).
    match (node.get_mut(*last), value) {
        (Some(Value::Table(old)), Value::Table(new)) if !new.is_empty() => {
            overlay(old, new, path, true)
        }
        (_, value) => {
            node.insert(last.to_string(), value);
            Ok(())
        }
    }
}

fn unknown_path<S: Setup>(path: &str) -> RegenError {
    RegenError::Config(format!(
        "{} set-up has no field `{}`",
        S::NAME,
        escape_controls(path)
    ))
}

/// A parser's message on one line: the first line of toml's text, without the
/// ` in `path`` tail it repeats (the path leads the message already).
fn one_line(message: &str) -> String {
    let first = message
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .unwrap_or("");
    without_path_tail(first).to_string()
}

/// `message` without the `` in `path` `` that toml appends after a space or on a line
/// of its own (the path leads the message already).
fn without_path_tail(message: &str) -> &str {
    match message.rfind("in `") {
        Some(i) if message.ends_with('`') && message[..i].ends_with(char::is_whitespace) => {
            message[..i].trim_end()
        }
        _ => message,
    }
}

/// A config error naming `field`.
pub(crate) fn config(field: &str, reason: &str) -> RegenError {
    RegenError::Config(format!("{field}: {reason}"))
}

/// Check a number: finite and `ok`; else a config error naming `field`.
pub(crate) fn check(field: &str, value: f64, ok: impl Fn(f64) -> bool, what: &str) -> Result<()> {
    if value.is_finite() && ok(value) {
        Ok(())
    } else {
        Err(RegenError::Config(format!(
            "{field} = {}: must be a finite number {what}",
            number(value)
        )))
    }
}

/// Cost weights `w1 … w4` and the terminal weight: finite and `>= 0`.
pub(crate) fn check_weights(running: [f64; 4], terminal: f64) -> Result<()> {
    let names = ["weights.w1", "weights.w2", "weights.w3", "weights.w4"];
    for (name, v) in names.iter().zip(running) {
        check(name, v, |v| v >= 0.0, ">= 0")?;
    }
    check("weights.terminal", terminal, |v| v >= 0.0, ">= 0")
}

/// Check a count: within `lo..=hi`.
pub(crate) fn check_count(field: &str, value: usize, lo: usize, hi: usize) -> Result<()> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(RegenError::Config(format!(
            "{field} = {value}: must be an integer in [{lo}, {hi}]"
        )))
    }
}

/// Re-home a parameter error from a part's own checks under its section's path
/// (`inertia` → `plant.inertia`), as a config error.
pub(crate) fn within(section: &str, err: RegenError) -> RegenError {
    match err {
        RegenError::InvalidParameter {
            name,
            value,
            reason,
        } => RegenError::Config(format!("{section}.{name} = {}: {reason}", number(value))),
        RegenError::Config(m) => RegenError::Config(format!("{section}.{m}")),
        RegenError::InvalidInput(m) | RegenError::NonFinite(m) => {
            RegenError::Config(format!("{section}: {m}"))
        }
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packaged_setups_parse_and_round_trip() {
        fn round_trip<S: Setup>() {
            let s = S::packaged();
            let back: S = from_table(to_table(&s)).unwrap();
            assert_eq!(back, s);
            assert_eq!(settings_key(&back, ""), settings_key(&s, ""));
            assert!(differences(&s, &back).is_empty());
        }
        round_trip::<ReachSetup>();
        round_trip::<PendulumSetup>();
        round_trip::<CircuitSetup>();
    }

    #[test]
    fn replace_names_the_field_and_changes_only_it() {
        let s = ReachSetup::packaged();
        let t = replace(&s, vec![("plant.inertia".into(), Value::Float(0.0045))]).unwrap();
        assert_eq!(t.plant.inertia, 0.0045);
        let d = differences(&t, &s);
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].0, "plant.inertia");
        assert_ne!(settings_key(&t, ""), settings_key(&s, ""));
        // An integer is a fine value for a float field.
        let t = replace(&s, vec![("damper.circuit.n_d".into(), Value::Integer(30))]).unwrap();
        assert_eq!(t.damper.circuit.n_d, 30.0);
        for (path, value, needle) in [
            ("plant.inertai", Value::Float(1.0), "inertai"),
            ("plant.inertia", Value::Float(-1.0), "plant.inertia"),
            ("plant.inertia", Value::String("x".into()), "plant.inertia"),
            ("task.steps", Value::Integer(-1), "task.steps"),
            ("task.steps", Value::Integer(1 << 62), "task.steps"),
            ("plant", Value::Float(1.0), "plant"),
            ("plant.inertia.x", Value::Float(1.0), "plant.inertia"),
            ("damper.u_r", Value::Float(2.0), "damper.u_r"),
            (
                "solver.smoothing",
                Value::Array(vec![Value::Float(0.1)]),
                "solver.smoothing",
            ),
        ] {
            let e = replace(&s, vec![(path.into(), value)]).unwrap_err();
            assert!(
                matches!(&e, RegenError::Config(m) if m.contains(needle)),
                "{path}: {e}"
            );
        }
    }

    #[test]
    fn a_user_file_overrides_only_what_it_names() {
        let s: ReachSetup = from_toml_str("[plant]\nkappa = 300.0\n", "test").unwrap();
        assert_eq!(s.plant.kappa, 300.0);
        assert_eq!(s.plant.inertia, ReachSetup::packaged().plant.inertia);
        let e = from_toml_str::<ReachSetup>("[plant]\nkapa = 300.0\n", "test").unwrap_err();
        assert!(e.to_string().contains("kapa"), "{e}");
        let e = from_toml_str::<PendulumSetup>("[task]\ntf = nan\n", "test").unwrap_err();
        assert!(e.to_string().contains("task.tf"), "{e}");
        let e = from_toml_str::<ReachSetup>("[plant]\nkappa = 1.0\n[task\n", "f").unwrap_err();
        assert!(
            e.to_string().contains("f is not valid TOML (line 3)"),
            "{e}"
        );
        assert!(!e.to_string().contains('\n'), "one line: {e}");
        let e = from_toml_str::<CircuitSetup>("[sweep]\nreps = 0\n", "test").unwrap_err();
        assert!(e.to_string().contains("sweep.reps"), "{e}");
    }

    /// The message of a reach set-up file `text` that is refused.
    fn reach_file_error(text: &str) -> String {
        from_toml_str::<ReachSetup>(text, "test")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn user_text_in_an_error_is_escaped_not_cut() {
        let error = reach_file_error;
        // A value with a line break: the whole message, and the names the field takes.
        let e = error("[execution.mpc]\nwarm_start = \"a\\nb\"\n");
        assert_eq!(
            e,
            r#"execution.mpc.warm_start: must be "controls" or "policy" (got "a\nb")"#
        );
        // A key with a line break and one with an escape sequence.
        let e = error("[execution.mpc]\n\"warm\\nstart\" = \"policy\"\n");
        assert!(
            e.starts_with(
                r"execution.mpc.warm\nstart: unknown field `warm\nstart`, expected one of"
            ),
            "{e}"
        );
        let e = error("[execution.mpc]\n\"warm\\u001b[2J\" = 1\n");
        assert!(e.contains("warm\\u{1b}[2J") && !e.contains('\u{1b}'), "{e}");
        // The switch-over takes a number or "linear", and says so for any other type.
        for bad in ["true", "[\"linear\"]", "{linear = {}}"] {
            let e = error(&format!("[damper]\nu_r = {bad}\n"));
            assert_eq!(e, r#"damper.u_r: a number in (0, 1) or "linear""#, "{bad}");
        }
        // A choice takes a string only.
        let e = error("[execution]\nmode = {mpc = {}}\n");
        assert_eq!(
            e,
            r#"execution.mode: invalid type: table, expected "open", "gains" or "mpc""#
        );
    }

    #[test]
    fn a_date_or_time_is_refused_as_one_not_as_a_string() {
        let err = reach_file_error;
        let none = "no set-up field takes a date or a time";
        for (file, path, shown) in [
            (
                "[plant]\ninertia = 1979-05-27",
                "plant.inertia",
                "1979-05-27",
            ),
            (
                "damper = 1979-05-27T07:32:00Z",
                "damper",
                "1979-05-27T07:32:00Z",
            ),
            (
                "[execution.mpc]\nwarm_start = 07:32:00",
                "execution.mpc.warm_start",
                "07:32:00",
            ),
            ("[task]\nx0 = [0.0, 1979-05-27]", "task.x0[1]", "1979-05-27"),
        ] {
            assert_eq!(
                err(file),
                format!("{path}: invalid type: date-time ({shown}); {none}"),
                "{file}"
            );
        }
    }

    #[test]
    fn a_section_is_a_table_never_an_array_or_a_number() {
        let err = reach_file_error;
        let array = "invalid type: array, expected a table (a section names its fields)";
        // An array of the right length used to decode by position (n_d = 30 here).
        assert_eq!(
            err("[damper]\ncircuit = [0.0212, 21.2, 25.3, 30.0]"),
            format!("damper.circuit: {array}")
        );
        assert_eq!(
            err("[damper]\ncircuit = [1.0]"),
            format!("damper.circuit: {array}")
        );
        assert_eq!(
            err("[execution.disturbance]\npulses = [[0.7, 0.05, 0.05]]"),
            format!("execution.disturbance.pulses[0]: {array}")
        );
        assert_eq!(
            err("[execution]\nplant = [0.036, 0.135, 0.015, 394.0, 0.0036, 0.0077, 25.0, 0.0]"),
            format!("execution.plant: {array}")
        );
        // No Rust type names in the messages.
        assert_eq!(
            err("[execution]\nmpc = 3"),
            "execution.mpc: invalid type: integer `3`, expected a table"
        );
        assert_eq!(
            err("plant = 5"),
            "plant: invalid type: integer `5`, expected a table"
        );
        assert_eq!(
            err("[execution]\nplant = \"x\""),
            "execution.plant: invalid type: string \"x\", expected a table"
        );
        // Arrays where the set-up has arrays are fine, tables in them too.
        let ok: ReachSetup = from_toml_str(
            "[execution.disturbance]\npulses = [{ start = 0.7, duration = 0.05, torque = 0.05 }]",
            "f.toml",
        )
        .unwrap();
        assert_eq!(ok.execution.disturbance.pulses.len(), 1);
        assert_eq!(in_toml_words("plain"), "plain");
        // serde's other words, as a file says them.
        assert_eq!(
            err("[execution.mpc]\nhorizon_steps = 1.5"),
            "execution.mpc.horizon_steps: invalid type: float `1.5`, expected a non-negative integer"
        );
        assert_eq!(
            err("[plant]\nkappa = [1.0]"),
            "plant.kappa: invalid type: array, expected a number"
        );
        assert_eq!(
            err("[solver]\nsmoothing = {a = 1}"),
            "solver.smoothing: invalid type: table, expected an array"
        );
        // An array in a section's place is named so whatever its items, and an
        // all-optional section is not filled from `[]`.
        for text in [
            "[[execution.mpc]]\nhorizon_steps = 3",
            "[damper]\ncircuit = [\"a\"]",
            "[damper]\ncircuit = [1.0, 2.0, 3.0, 4.0, 5.0]",
            "[execution]\nplant = []",
            "[execution]\ndamper_scale = []",
            "execution = [false, \"open\"]",
        ] {
            assert!(err(text).ends_with(array), "{text}: {}", err(text));
        }
        assert_eq!(
            err("[execution.disturbance]\npulses = [[0.7]]"),
            format!("execution.disturbance.pulses[0]: {array}")
        );
    }

    #[test]
    fn a_negative_zero_is_the_same_setting_as_zero() {
        let s = ReachSetup::packaged();
        let z = replace(&s, vec![("weights.w_pos".into(), Value::Float(-0.0))]).unwrap();
        assert!(z.weights.w_pos.is_sign_positive());
        assert_eq!(settings_key(&z, ""), settings_key(&s, ""));
        // In an array too.
        let pair = |lo: f64| Value::Array(vec![Value::Float(lo), Value::Float(1.0)]);
        let b = replace(&s, vec![("bounds.u2".into(), pair(-0.0))]).unwrap();
        assert!(b.bounds.u2[0].is_sign_positive());
        let c = replace(&s, vec![("bounds.u2".into(), pair(0.0))]).unwrap();
        assert_eq!(settings_key(&b, ""), settings_key(&c, ""));
    }

    #[test]
    fn settings_key_is_stable_text() {
        // The key is a pure function of the canonical JSON: 16 hex digits.
        let k = settings_key(&ReachSetup::packaged(), "VSVD");
        assert_eq!(k.len(), 16);
        assert!(k.chars().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(k, settings_key(&ReachSetup::packaged(), "VSFD"));
    }

    /// Every check of every set-up, each broken alone: a config error naming the field,
    /// and the value just inside each edge still accepted.
    #[test]
    fn each_bad_value_is_refused_naming_its_field() {
        fn refused<S: Setup>(path: &str, value: Value, needle: &str) {
            let e = replace(&S::packaged(), vec![(path.into(), value.clone())])
                .expect_err(&format!("{path} = {value} was accepted"));
            assert!(
                matches!(&e, RegenError::Config(m) if m.contains(needle)),
                "{path} = {value}: {e}"
            );
        }
        fn accepted<S: Setup>(path: &str, value: Value) {
            replace(&S::packaged(), vec![(path.into(), value.clone())])
                .unwrap_or_else(|e| panic!("{path} = {value} refused: {e}"));
        }
        let f = Value::Float;
        let i = Value::Integer;
        let arr = |v: &[f64]| Value::Array(v.iter().map(|&x| Value::Float(x)).collect());
        for (path, v, needle) in [
            ("metrics.settle_velocity", f(0.0), "metrics.settle_velocity"),
            ("metrics.settle_velocity", f(1.0), "metrics.settle_velocity"),
            (
                "metrics.settle_acceleration",
                f(0.0),
                "metrics.settle_acceleration",
            ),
            (
                "metrics.settle_acceleration",
                f(1.0),
                "metrics.settle_acceleration",
            ),
            ("solver.smoothing", Value::Array(vec![]), "solver.smoothing"),
            ("solver.smoothing", arr(&[-0.1, 0.0]), "solver.smoothing"),
            ("solver.smoothing", arr(&[0.0; 65]), "solver.smoothing"),
            ("solver.ilqr.mu_factor", f(1.0), "solver.ilqr.mu_factor"),
            (
                "plant.b_lever",
                f(0.135),
                "plant.b_lever = 0.135: must differ from c_lever",
            ),
            ("weights.w1", f(-1e-9), "weights.w1"),
            ("weights.w4", f(-1.0), "weights.w4"),
            ("weights.terminal", f(-1.0), "weights.terminal"),
            ("weights.terminal_rest", f(-1e-9), "weights.terminal_rest"),
            (
                "weights.terminal_rest",
                f(f64::NAN),
                "weights.terminal_rest",
            ),
            ("metrics.band_rel", f(1.0), "metrics.band_rel"),
            ("metrics.band_rel", f(-1e-9), "metrics.band_rel"),
            ("metrics.band_abs", f(0.0), "metrics.band_abs"),
            ("metrics.band_abs", f(f64::INFINITY), "metrics.band_abs"),
            ("task.dt", f(0.0), "task.dt"),
            ("task.dt", f(10.5), "task.dt"),
            ("task.substeps", i(0), "task.substeps"),
            ("task.substeps", i(1001), "task.substeps"),
            ("task.steps", i(0), "task.steps"),
            ("task.steps", i(100_001), "task.steps"),
            ("bounds.u3", arr(&[0.6, 0.4]), "bounds.u3"),
            ("bounds.u3", arr(&[-0.1, 1.0]), "bounds.u3"),
            ("bounds.u1", arr(&[0.5, -0.5]), "bounds.u1"),
            ("fixed.u2", f(2.0), "fixed.u2"),
            ("fixed.u3", f(1.5), "fixed.u3"),
            ("targets.trials", i(0), "targets.trials"),
            ("targets.per_trial", i(100_001), "targets.per_trial"),
            ("targets.trials", i(50_000), "targets"),
            ("targets.lo", f(-2.0), "targets.lo"),
            ("targets.hi", f(2.0), "targets.hi"),
            ("targets.s_min", f(1.1), "targets.s_min"),
        ] {
            refused::<ReachSetup>(path, v, needle);
        }
        // Steps × substeps: each within its own bound, the product is not.
        let e = replace(
            &ReachSetup::packaged(),
            vec![
                ("task.steps".into(), i(100_000)),
                ("task.substeps".into(), i(20)),
            ],
        )
        .unwrap_err();
        assert!(e.to_string().contains("task.steps × task.substeps"), "{e}");
        let mut widths = vec![0.1; 63];
        widths.push(0.0);
        for (path, v) in [
            ("solver.smoothing", arr(&widths)),
            ("metrics.settle_velocity", f(0.999)),
            ("solver.smoothing", arr(&[0.1, 0.0])),
            ("weights.w1", f(0.0)),
            ("weights.terminal_rest", f(0.0)),
            ("weights.terminal_rest", f(5.0)),
            ("metrics.band_rel", f(0.0)),
            ("metrics.band_rel", f(0.999)),
            ("metrics.band_abs", f(1e-9)),
            ("task.dt", f(10.0)),
            ("task.substeps", i(1000)),
            ("task.steps", i(1000)),
            ("bounds.u3", arr(&[0.5, 0.5])),
            ("targets.trials", i(1)),
        ] {
            accepted::<ReachSetup>(path, v);
        }
        for (path, v, needle) in [
            (
                "task.tf",
                f(0.0),
                "task.tf = 0: must be a finite number in (0, 1000] s",
            ),
            ("task.tf", f(1e9), "task.tf"),
            ("task.substeps", i(0), "task.substeps"),
            ("weights.w2", f(-1.0), "weights.w2"),
            ("bounds.u2", arr(&[0.0, 1.5]), "bounds.u2"),
            ("bounds.u3", arr(&[-0.5, 1.0]), "bounds.u3"),
            ("initial.u3", Value::Array(vec![]), "initial.u3"),
            ("critical.stiffness", f(0.0), "critical.stiffness"),
            ("critical.damping", f(1e6), "critical.damping"),
            ("critical.damping", f(0.0), "critical.damping"),
            (
                "task.u1",
                f(1.58),
                "task.u1 = 1.58: must be a finite number within ±π/2",
            ),
            (
                "initial.u2",
                f(1.01),
                "initial.u2 = 1.01: must be a finite number within bounds.u2",
            ),
            (
                "initial.u3",
                arr(&[0.5, -0.01]),
                "initial.u3 = -0.01: must be a finite number within bounds.u3",
            ),
            (
                "task.tf",
                f(2000.0),
                "task.tf = 2000: must be a finite number in (0, 1000] s",
            ),
            (
                "sweep.tf",
                arr(&[1.0, 0.61]),
                "sweep.tf: 0.61 s must be a whole number",
            ),
            (
                "solver.ilqr.mu_init",
                f(2e10),
                "solver.ilqr.mu_init = 20000000000: must not exceed mu_max",
            ),
            ("sweep.w4", Value::Array(vec![]), "sweep"),
            ("sweep.w4", arr(&[-1.0]), "sweep.w4"),
        ] {
            refused::<PendulumSetup>(path, v, needle);
        }
        for (path, v, needle) in [
            ("sweep.u", Value::Array(vec![]), "sweep.u"),
            ("sweep.u", arr(&[1.5]), "sweep.u"),
            ("sweep.reps", i(0), "sweep.reps"),
            ("sweep.reps", i(10_001), "sweep.reps"),
            ("rig.motor.r_m", f(0.0), "rig.motor.r_m"),
            ("rig.pwm_hz", f(0.5), "rig.pwm_hz"),
        ] {
            refused::<CircuitSetup>(path, v, needle);
        }
        accepted::<CircuitSetup>("sweep.reps", i(10_000));
    }

    #[test]
    fn differences_and_get_path_see_every_leaf() {
        let s = ReachSetup::packaged();
        let t = replace(
            &s,
            vec![
                ("execution.plant.inertia".into(), Value::Float(0.005)),
                ("weights.w3".into(), Value::Float(10.0)),
            ],
        )
        .unwrap();
        let d = differences(&t, &s);
        let paths: Vec<&str> = d.iter().map(|(p, _, _)| p.as_str()).collect();
        // A section the other set-up lacks is walked leaf by leaf (tables iterate sorted),
        // and the differences are the same seen from either side.
        assert_eq!(paths, ["execution.plant.inertia", "weights.w3"]);
        assert_eq!(d[0].1, Value::Float(0.005));
        assert_eq!(d[0].2, Value::String("(unset)".into()));
        let back = differences(&s, &t);
        assert_eq!(back.len(), 2);
        for ((pa, a, b), (pb, b2, a2)) in d.iter().zip(&back) {
            assert_eq!((pa, a, b), (pb, a2, b2));
        }
        assert_eq!(get_path(&t, "weights.w3").unwrap(), Value::Float(10.0));
        assert!(get_path(&t, "weights.w9").is_err());
        assert!(get_path(&t, "weights.w3.x").is_err());
        // An optional field that is unset is named so, unlike a field that does not exist.
        let not_set = |s: &ReachSetup, p: &str| get_path(s, p).unwrap_err().to_string();
        assert_eq!(
            get_path(&t, "execution.plant.inertia").unwrap(),
            Value::Float(0.005)
        );
        for p in [
            "execution.plant.kappa",
            "execution.damper",
            "execution.damper.k_t",
        ] {
            assert_eq!(
                not_set(&t, p),
                format!("reach set-up: `{p}` is not set (it is optional)")
            );
        }
        assert_eq!(
            not_set(&s, "execution.plant"),
            "reach set-up: `execution.plant` is not set (it is optional)"
        );
        assert!(not_set(&s, "execution.plantx").contains("has no field"));
        // A user's path is escaped in either message.
        assert!(not_set(&s, "plant.x\n\u{1b}").ends_with("has no field `plant.x\\n\\u{1b}`"));
        assert!(not_set(&s, "execution.plant\n").ends_with("`execution.plant\\n`"));
        assert!(not_set(&t, "execution.plant.kapa").contains("has no field"));
        assert!(not_set(&s, "execution.damper_scale.x").contains("has no field"));
        assert!(not_set(&s, "execution.plant.kappa.x").contains("has no field"));
        assert!(not_set(&s, "weights.w9").contains("has no field"));
        assert_eq!(canonical_json(&t), canonical_json(&t.clone()));
        assert_ne!(canonical_json(&t), canonical_json(&s));
        // one_line keeps the first line and drops a repeated path.
        assert_eq!(one_line("bad value\nin `a.b`"), "bad value");
        assert_eq!(one_line("  \nfirst\nsecond"), "first");
        assert_eq!(one_line("plain"), "plain");
        assert_eq!(
            one_line("invalid type: string, expected f64 in `plant.kappa`"),
            "invalid type: string, expected f64"
        );
        assert_eq!(
            one_line("a value in `x` and more"),
            "a value in `x` and more"
        );
        // A section may be set from a table, which merges with it, not from a number.
        let whole = to_table(&s)["weights"].clone();
        assert_eq!(replace(&s, vec![("weights".into(), whole)]).unwrap(), s);
        let mut part = Table::new();
        part.insert("w3".into(), Value::Float(10.0));
        let r = replace(&s, vec![("weights".into(), Value::Table(part))]).unwrap();
        assert_eq!(differences(&r, &s)[0].0, "weights.w3");
        assert_eq!(differences(&r, &s).len(), 1);
        assert!(replace(&s, vec![("weights".into(), Value::Float(1.0))]).is_err());
        // An empty table unsets an optional section, and fails on a required one.
        let heavy = replace(
            &s,
            vec![("execution.plant.inertia".into(), Value::Float(0.005))],
        )
        .unwrap();
        assert_ne!(heavy, s);
        let empty = || Value::Table(Table::new());
        assert_eq!(
            replace(&heavy, vec![("execution.plant".into(), empty())]).unwrap(),
            s
        );
        assert!(replace(&s, vec![("weights".into(), empty())]).is_err());
        let mut nested = Table::new();
        nested.insert("plant".into(), empty());
        let nested = vec![("execution".into(), Value::Table(nested))];
        assert_eq!(replace(&heavy, nested).unwrap(), s);
        // A file's empty header changes nothing.
        let file: ReachSetup = from_toml_str("[plant]\n[execution.plant]\n", "f").unwrap();
        assert_eq!(file, s);
    }
}

#[cfg(test)]
mod documented_ranges {
    //! Every range the field dictionary writes as numbers (`[1, 100000]`, `(0, 1)`,
    //! `≥ 0`, `> 0`) is enforced by `validate`: a value just outside each end, and one well
    //! outside, is refused, naming the field. (Inside, other fields' constraints apply too:
    //! `plant.inertia` must exceed the rotor's share, `task.dt` divide the horizon.)
    use super::*;

    /// `(lo, lo_open, hi, hi_open)` of a range written with numbers only.
    fn numeric_range(range: &str) -> Option<(f64, bool, f64, bool)> {
        let r = range.trim();
        if let Some(a) = r.strip_prefix("≥ ") {
            return Some((a.parse().ok()?, false, f64::INFINITY, true));
        }
        if let Some(a) = r.strip_prefix("> ") {
            return Some((a.parse().ok()?, true, f64::INFINITY, true));
        }
        let lo_open = match r.chars().next()? {
            '[' => false,
            '(' => true,
            _ => return None,
        };
        let hi_open = match r.chars().last()? {
            ']' => false,
            ')' => true,
            _ => return None,
        };
        let (a, b) = r[1..r.len() - 1].split_once(", ")?;
        Some((a.parse().ok()?, lo_open, b.parse().ok()?, hi_open))
    }

    /// Values just outside `[lo, hi]` (or at an open end) of the field's type.
    fn outside(v: &Value, (lo, lo_open, hi, hi_open): (f64, bool, f64, bool)) -> Vec<Value> {
        let mut out = Vec::new();
        match v {
            Value::Integer(_) => {
                let (lo, hi) = (lo as i64, hi);
                out.push(Value::Integer(if lo_open { lo } else { lo - 1 }));
                if hi.is_finite() {
                    out.push(Value::Integer(if hi_open {
                        hi as i64
                    } else {
                        hi as i64 + 1
                    }));
                }
            }
            Value::Float(_) => {
                // Just outside, and well outside (a value just outside may be refused for
                // another reason, as a horizon that is no whole number of intervals).
                let eps = |x: f64| x.abs().max(1e-12) * 1e-6;
                out.push(Value::Float(if lo_open { lo } else { lo - eps(lo) }));
                out.push(Value::Float(lo - lo.abs().max(1.0)));
                if hi.is_finite() {
                    out.push(Value::Float(if hi_open { hi } else { hi + eps(hi) }));
                    out.push(Value::Float(hi + hi.abs().max(1.0)));
                }
            }
            _ => {}
        }
        out
    }

    fn check<S: Setup>(failures: &mut Vec<String>) -> usize {
        let mut checked = 0;
        for d in fields::docs(S::NAME) {
            let Some(range) = numeric_range(d.range) else {
                continue;
            };
            let Ok(v) = get_path(&S::packaged(), d.path) else {
                continue; // an optional field, unset in the packaged file
            };
            for bad in outside(&v, range) {
                let e = replace(&S::packaged(), vec![(d.path.into(), bad.clone())]);
                match e {
                    Ok(_) => failures.push(format!(
                        "{}: {} = {bad} accepted ({})",
                        S::NAME,
                        d.path,
                        d.range
                    )),
                    Err(e) if !e.to_string().contains(d.path) => {
                        failures.push(format!(
                            "{}: {} = {bad}: the message does not name the field: {e}",
                            S::NAME,
                            d.path
                        ));
                    }
                    Err(_) => {}
                }
                checked += 1;
            }
        }
        checked
    }

    #[test]
    fn a_value_just_outside_a_documented_range_is_refused_naming_its_field() {
        let mut failures = Vec::new();
        let n = check::<ReachSetup>(&mut failures)
            + check::<PendulumSetup>(&mut failures)
            + check::<CircuitSetup>(&mut failures);
        assert!(failures.is_empty(), "{}", failures.join("\n"));
        assert!(n > 60, "{n} values checked");
    }
}
