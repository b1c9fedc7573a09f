//! The packaged experiment and study files (`crates/regen-core/experiments/`), compiled in.
//! They are the one source of every default; the Python package reads them from here.

/// The experiments' set-ups (the defaults of [`super::Setup`]).
pub const CIRCUIT_TEST: &str = include_str!("../../experiments/circuit_test.toml");
pub const PENDULUM: &str = include_str!("../../experiments/pendulum.toml");
pub const REACH: &str = include_str!("../../experiments/reach.toml");

/// `(name, text)` of every packaged file; the name is the path below `experiments/`
/// without `.toml` (`reach`, `sweeps/damper_design`).
pub const FILES: &[(&str, &str)] = &[
    ("circuit_test", CIRCUIT_TEST),
    ("pendulum", PENDULUM),
    ("reach", REACH),
    ("energy", include_str!("../../experiments/energy.toml")),
    (
        "robustness",
        include_str!("../../experiments/robustness.toml"),
    ),
    (
        "losses/rig",
        include_str!("../../experiments/losses/rig.toml"),
    ),
    (
        "sweeps/damper_design",
        include_str!("../../experiments/sweeps/damper_design.toml"),
    ),
    (
        "sweeps/damper_design_check",
        include_str!("../../experiments/sweeps/damper_design_check.toml"),
    ),
    (
        "sweeps/damper_design_energy",
        include_str!("../../experiments/sweeps/damper_design_energy.toml"),
    ),
    (
        "sweeps/damper_rotor",
        include_str!("../../experiments/sweeps/damper_rotor.toml"),
    ),
    (
        "sweeps/switch_over",
        include_str!("../../experiments/sweeps/switch_over.toml"),
    ),
    (
        "sweeps/terminal_rest",
        include_str!("../../experiments/sweeps/terminal_rest.toml"),
    ),
    (
        "sweeps/weights",
        include_str!("../../experiments/sweeps/weights.toml"),
    ),
    (
        "variants/both",
        include_str!("../../experiments/variants/both.toml"),
    ),
    (
        "variants/electrical",
        include_str!("../../experiments/variants/electrical.toml"),
    ),
    (
        "variants/paper",
        include_str!("../../experiments/variants/paper.toml"),
    ),
    (
        "variants/positive_work",
        include_str!("../../experiments/variants/positive_work.toml"),
    ),
    (
        "variants/regeneration",
        include_str!("../../experiments/variants/regeneration.toml"),
    ),
];

/// The packaged file `name` (see [`FILES`]), if there is one.
pub fn file(name: &str) -> Option<&'static str> {
    FILES.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every file in `experiments/` is packaged, and nothing else.
    #[test]
    fn every_experiment_file_is_packaged() {
        fn walk(dir: &std::path::Path, prefix: &str, out: &mut Vec<String>) {
            for entry in std::fs::read_dir(dir).unwrap() {
                let p = entry.unwrap().path();
                let name = p.file_name().unwrap().to_string_lossy().to_string();
                if p.is_dir() {
                    walk(&p, &format!("{prefix}{name}/"), out);
                } else if let Some(stem) = name.strip_suffix(".toml") {
                    out.push(format!("{prefix}{stem}"));
                }
            }
        }
        let mut on_disk = Vec::new();
        walk(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments"),
            "",
            &mut on_disk,
        );
        on_disk.sort();
        let mut listed: Vec<String> = FILES.iter().map(|(n, _)| n.to_string()).collect();
        listed.sort();
        assert_eq!(on_disk, listed);
        assert!(file("reach").unwrap().contains("[plant]"));
        assert!(file("nope").is_none());
    }
}
