//! The set-ups' tests: parsing, decoding, validation and the documented ranges.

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
        e.starts_with(r"execution.mpc.warm\nstart: unknown field `warm\nstart`, expected one of"),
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

#[test]
fn an_arrival_band_as_wide_as_the_smallest_step_is_refused() {
    // A band of 1e300 rad let every movement "arrive", a link that never moves included.
    let s = ReachSetup::packaged();
    let set = |changes: Vec<(&str, Value)>| {
        replace(
            &s,
            changes
                .into_iter()
                .map(|(p, v)| (p.to_string(), v))
                .collect(),
        )
    };
    for band in [1e300, s.targets.s_min, 1.0] {
        let e = set(vec![("metrics.band_abs", Value::Float(band))]).unwrap_err();
        assert!(
            e.to_string().contains("metrics.band_abs") && e.to_string().contains("targets.s_min"),
            "{band}: {e}"
        );
    }
    assert!(
        set(vec![(
            "metrics.band_abs",
            Value::Float(0.99 * s.targets.s_min)
        )])
        .is_ok()
    );
    // Without a smallest step, half the target range bounds it.
    let e = set(vec![
        ("targets.s_min", Value::Float(0.0)),
        ("metrics.band_abs", Value::Float(2.0)),
    ])
    .unwrap_err();
    assert!(e.to_string().contains("half the target range"), "{e}");
    assert!(
        set(vec![
            ("targets.s_min", Value::Float(0.0)),
            ("metrics.band_abs", Value::Float(0.5)),
        ])
        .is_ok()
    );
}

#[test]
fn an_extra_start_listed_twice_is_refused() {
    let s = ReachSetup::packaged();
    let start = || Value::Array(vec![Value::Float(0.6), Value::Float(0.2)]);
    let other = Value::Array(vec![Value::Float(0.7), Value::Float(0.2)]);
    let e = replace(
        &s,
        vec![(
            "starts.extra".into(),
            Value::Array(vec![start(), other.clone(), start()]),
        )],
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("starts.extra[2]: [0.6, 0.2] is starts.extra[0] again"),
        "{e}"
    );
    assert!(
        replace(
            &s,
            vec![("starts.extra".into(), Value::Array(vec![start(), other]))]
        )
        .is_ok()
    );
}

#[test]
fn an_mpc_whose_movements_would_take_minutes_is_refused() {
    let s = ReachSetup::packaged();
    let mpc = |horizon: i64, iterations: i64, mode: &str| {
        replace(
            &s,
            vec![
                ("execution.mode".into(), Value::String(mode.into())),
                (
                    "execution.mpc.horizon_steps".into(),
                    Value::Integer(horizon),
                ),
                (
                    "execution.mpc.max_iterations".into(),
                    Value::Integer(iterations),
                ),
            ],
        )
    };
    // 75 re-plans × a window of 100000 steps × 3 iterations × 5 substeps.
    let e = mpc(100_000, 3, "mpc").unwrap_err();
    assert!(
        e.to_string().contains("execution.mpc:") && e.to_string().contains("at most 100000000"),
        "{e}"
    );
    assert!(mpc(0, 100_000, "mpc").is_err());
    assert!(mpc(0, 3, "mpc").is_ok());
    assert!(mpc(150, 30, "mpc").is_ok()); // 75 × 150 × 30 × 5 = 1.7e6
    // Settings of a mode not used bound nothing.
    assert!(mpc(100_000, 3, "open").is_ok());
}

#[test]
fn a_huge_set_up_file_is_refused_after_a_bounded_read() {
    let path = std::env::temp_dir().join(format!("regendamp-huge-{}.toml", std::process::id()));
    let f = std::fs::File::create(&path).unwrap();
    f.set_len(MAX_SETUP_FILE_BYTES + 1).unwrap(); // sparse: nothing on disk
    let e = from_toml_file::<ReachSetup>(&path).unwrap_err();
    std::fs::remove_file(&path).unwrap();
    assert!(e.to_string().contains("more than 16777216 bytes"), "{e}");
    // An endless device is read only as far as the bound.
    let e = from_toml_file::<ReachSetup>(Path::new("/dev/zero")).unwrap_err();
    assert!(e.to_string().contains("more than 16777216 bytes"), "{e}");
}
