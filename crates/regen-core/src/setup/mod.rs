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
mod feasible;
pub mod fields;
pub mod packaged;
mod pendulum;
pub mod plausibility;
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

/// The largest set-up file read (ours are some kilobytes): a huge file, or an endless
/// device such as /dev/zero, is refused after this many bytes instead of filling memory.
pub const MAX_SETUP_FILE_BYTES: u64 = 16 << 20;

/// A set-up read from a TOML file (missing keys keep the packaged defaults).
pub fn from_toml_file<S: Setup>(path: &Path) -> Result<S> {
    use std::io::Read;
    let cannot = |e: &dyn std::fmt::Display| {
        RegenError::Config(format!("cannot read set-up file {}: {e}", path.display()))
    };
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_SETUP_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| cannot(&e))?;
    if bytes.len() as u64 > MAX_SETUP_FILE_BYTES {
        return Err(cannot(&format!(
            "more than {MAX_SETUP_FILE_BYTES} bytes (a set-up file is some kilobytes)"
        )));
    }
    let text =
        String::from_utf8(bytes).map_err(|_| cannot(&"stream did not contain valid UTF-8"))?;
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
mod tests;
