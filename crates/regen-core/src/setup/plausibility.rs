//! Plausibility of hand-typed values: a value inside its field's valid range but outside
//! the range real parts of this class have (the field dictionary's [`Plausible`], defined
//! next to each field's doc) is accepted, with a warning that names the field, the value,
//! the plausible range and the unit slip that would explain it (docs/plausibility.md).

use toml::Value;

use super::fields::{self, FieldDoc, Plausible};
use super::{Setup, join_path, to_table};
use crate::error::number;

/// A value outside its field's plausible range.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    /// The field's dotted path (`damper.circuit.k_t`).
    pub path: String,
    pub value: f64,
    /// The field's unit (SI).
    pub unit: &'static str,
    pub lo: f64,
    pub hi: f64,
    /// Whether exactly 0 is also plausible (the part left out).
    pub zero: bool,
    /// Where the range comes from.
    pub source: &'static str,
    /// The likely slip: the unit the value seems to be in, and the value in the field's
    /// unit that it would then be (`("mN·m/A", 0.03)` for `k_t = 30`).
    pub likely: Option<(&'static str, f64)>,
}

impl Warning {
    /// One line: the field, its value, the plausible range and the likely slip.
    pub fn message(&self) -> String {
        let unit = |x: f64| with_unit(x, self.unit);
        let zero = if self.zero { " (or 0)" } else { "" };
        // (The range's source is in the record and in docs/plausibility.md: one line.)
        let head = format!(
            "{} = {} is outside the plausible {}–{}{zero}",
            self.path,
            unit(self.value),
            short(self.lo),
            unit(self.hi),
        );
        match self.likely {
            Some((alt, si)) => format!("{head}; {alt}? {} {alt} = {}", short(self.value), unit(si)),
            None => format!("{head}; check the value and its unit"),
        }
    }
}

/// Other units a value of an SI unit is often typed in, with the factor to the SI unit:
/// datasheets give torque constants in mN·m/A, rotor inertias in g·cm², servo torques in
/// kgf·cm, resistances in kΩ.
const SLIPS: &[(&str, &[(&str, f64)])] = &[
    ("N·m/A", &[("mN·m/A", 1e-3)]),
    ("Ω", &[("kΩ", 1e3), ("mΩ", 1e-3)]),
    ("kg·m²", &[("g·cm²", 1e-7), ("kg·cm²", 1e-4)]),
    ("m", &[("mm", 1e-3), ("cm", 1e-2)]),
    ("N/m", &[("N/mm", 1e3)]),
    ("N·m·s/rad", &[("mN·m·s/rad", 1e-3)]),
    (
        "N·m",
        &[("mN·m", 1e-3), ("N·cm", 1e-2), ("kgf·cm", 0.0980665)],
    ),
    ("N·m/rad", &[("mN·m/rad", 1e-3)]),
    ("kg", &[("g", 1e-3)]),
    ("H", &[("mH", 1e-3), ("µH", 1e-6)]),
    ("Hz", &[("kHz", 1e3)]),
    ("V", &[("mV", 1e-3)]),
];

/// Every value of `setup` outside its field's plausible range, in the set-up's order.
pub fn warnings<S: Setup>(setup: &S) -> Vec<Warning> {
    let mut out = Vec::new();
    walk(S::NAME, "", &Value::Table(to_table(setup)), &mut out);
    out
}

fn walk(name: &str, path: &str, value: &Value, out: &mut Vec<Warning>) {
    match value {
        Value::Table(t) => t
            .iter()
            .for_each(|(k, v)| walk(name, &join_path(path, k), v, out)),
        Value::Float(x) => out.extend(check(name, path, *x)),
        Value::Integer(i) => out.extend(check(name, path, *i as f64)),
        // Lists (bounds, start states, sweeps) and labels are settings.
        _ => {}
    }
}

/// The warning for `value` at `path` of the set-up `name`, if it is implausible.
pub fn check(name: &str, path: &str, value: f64) -> Option<Warning> {
    let doc = fields::doc(name, path)?;
    let (lo, hi, zero, source) = range(name, path, &doc)?;
    if !value.is_finite() || (lo..=hi).contains(&value) || (zero && value == 0.0) {
        return None;
    }
    Some(Warning {
        path: path.to_string(),
        value,
        unit: unit_of(name, path, &doc),
        lo,
        hi,
        zero,
        source,
        likely: likely(value, unit_of(name, path, &doc), lo, hi),
    })
}

/// The plausible range of the field at `path` (a pattern's through the field it mirrors).
fn range(name: &str, path: &str, doc: &FieldDoc) -> Option<(f64, f64, bool, &'static str)> {
    match doc.plausible {
        Plausible::None => None,
        Plausible::Range {
            lo,
            hi,
            zero,
            source,
        } => Some((lo, hi, zero, source)),
        Plausible::Like(section) => {
            let leaf = path.rsplit('.').next()?;
            let mirrored = join_path(section, leaf);
            let doc = fields::doc(name, &mirrored)?;
            match doc.plausible {
                Plausible::Like(_) => None,
                _ => range(name, &mirrored, &doc),
            }
        }
    }
}

fn unit_of(name: &str, path: &str, doc: &FieldDoc) -> &'static str {
    match doc.plausible {
        Plausible::Like(section) => path
            .rsplit('.')
            .next()
            .and_then(|leaf| fields::doc(name, &join_path(section, leaf)))
            .map_or(doc.unit, |d| d.unit),
        _ => doc.unit,
    }
}

/// The unit slip that brings `value` into `[lo, hi]`, nearest the range's (logarithmic)
/// middle when several do.
fn likely(value: f64, unit: &str, lo: f64, hi: f64) -> Option<(&'static str, f64)> {
    let (_, alternatives) = SLIPS.iter().find(|(u, _)| *u == unit)?;
    let middle = if lo > 0.0 { (lo * hi).sqrt().ln() } else { 0.0 };
    alternatives
        .iter()
        .map(|&(alt, factor)| (alt, round(value * factor)))
        .filter(|(_, si)| (lo..=hi).contains(si) && *si != 0.0)
        .min_by(|a, b| {
            let off = |x: f64| (x.abs().ln() - middle).abs();
            off(a.1).total_cmp(&off(b.1))
        })
}

/// `x` to 12 significant digits (`30 × 1e-3` is 0.030000000000000002).
fn round(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

fn short(x: f64) -> String {
    let x = round(x);
    if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e5) {
        format!("{x:e}")
    } else {
        number(x)
    }
}

fn with_unit(x: f64, unit: &str) -> String {
    if unit == "1" {
        short(x)
    } else {
        format!("{} {unit}", short(x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::{CircuitSetup, PendulumSetup, ReachSetup, replace};

    fn reach_with(path: &str, v: f64) -> ReachSetup {
        replace(
            &ReachSetup::packaged(),
            vec![(path.to_string(), Value::Float(v))],
        )
        .unwrap()
    }

    #[test]
    fn the_packaged_set_ups_are_plausible() {
        assert_eq!(warnings(&ReachSetup::packaged()), vec![]);
        assert_eq!(warnings(&PendulumSetup::packaged()), vec![]);
        assert_eq!(warnings(&CircuitSetup::packaged()), vec![]);
    }

    #[test]
    fn a_torque_constant_in_mn_m_per_a_is_named_with_its_slip() {
        let w = warnings(&reach_with("damper.circuit.k_t", 30.0));
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].path, "damper.circuit.k_t");
        assert_eq!(w[0].likely, Some(("mN·m/A", 0.03)));
        assert_eq!(
            w[0].message(),
            "damper.circuit.k_t = 30 N·m/A is outside the plausible 0.001–0.1 N·m/A; \
             mN·m/A? 30 mN·m/A = 0.03 N·m/A"
        );
    }

    #[test]
    fn a_rotor_in_g_cm2_and_a_load_in_kilo_ohm_are_named_with_their_slips() {
        let w = check("reach", "damper.drivetrain.rotor_inertia", 6.0).unwrap();
        assert_eq!(w.likely, Some(("g·cm²", 6e-7)));
        assert!(
            w.message().contains("g·cm²? 6 g·cm² = 6e-7 kg·m²"),
            "{}",
            w.message()
        );
        let w = warnings(&reach_with("damper.circuit.r_l", 0.025));
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].likely, Some(("kΩ", 25.0)));
        assert!(w[0].message().contains("kΩ? 0.025 kΩ = 25 Ω"));
        // Zero is a plausible rotor (left out); a value no common slip explains says so.
        assert!(check("reach", "damper.drivetrain.rotor_inertia", 0.0).is_none());
        let w = check("reach", "plant.beta", 1000.0).unwrap();
        assert_eq!(w.likely, None);
        assert!(w.message().ends_with("check the value and its unit"));
    }

    #[test]
    fn an_executed_plant_takes_the_range_of_the_field_it_replaces() {
        let w = check("reach", "execution.plant.inertia", 36.0).unwrap();
        assert_eq!((w.lo, w.hi, w.unit), (1e-5, 0.5, "kg·m²"));
        assert_eq!(w.likely, Some(("kg·cm²", 0.0036)));
        assert!(check("reach", "execution.damper.k_t", 0.02).is_none());
        assert!(check("reach", "execution.damper.k_t", 20.0).is_some());
        assert!(check("reach", "execution.plant_scale.inertia", 1.25).is_none());
        assert!(check("reach", "execution.plant_scale.inertia", 125.0).is_some());
        // Settings have no plausible range.
        assert!(check("reach", "weights.w3", 1e9).is_none());
    }

    #[test]
    fn the_new_users_rig_is_plausible() {
        let s = replace(
            &ReachSetup::packaged(),
            vec![
                ("damper.circuit.k_t".into(), Value::Float(0.030)),
                ("damper.circuit.r_m".into(), Value::Float(12.0)),
                ("damper.circuit.n_d".into(), Value::Float(60.0)),
                ("damper.drivetrain.rotor_inertia".into(), Value::Float(6e-7)),
                ("plant.inertia".into(), Value::Float(0.0036 * 1.3)),
            ],
        )
        .unwrap();
        assert_eq!(warnings(&s), vec![]);
    }
}
