//! Movement metrics of the reaching experiment (docs/MODEL.md §5), computed from an executed
//! trajectory sampled on the control grid.

/// Settling time: the first sample time from which on both `|q̇| < ε1` and `|q̈| < ε2`
/// hold until the end, with `ε1 = rel_velocity·max|q̇|` and `ε2 = rel_acceleration·max|q̈|`.
///
/// Returns the index of that sample (`None` if the last sample is still moving).
/// A signal that never moves settles at index 0.
pub fn settling_index(
    qdot: &[f64],
    qddot: &[f64],
    rel_velocity: f64,
    rel_acceleration: f64,
) -> Option<usize> {
    assert_eq!(
        qdot.len(),
        qddot.len(),
        "qdot and qddot must be sampled alike"
    );
    let vmax = qdot.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let amax = qddot.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if vmax == 0.0 && amax == 0.0 {
        return Some(0);
    }
    let (e1, e2) = (rel_velocity * vmax, rel_acceleration * amax);
    // A channel that never moves (max 0) imposes nothing.
    let quiet =
        |k: usize| (vmax == 0.0 || qdot[k].abs() < e1) && (amax == 0.0 || qddot[k].abs() < e2);
    // Walk back from the end while the signal stays quiet.
    let mut first = qdot.len();
    while first > 0 && quiet(first - 1) {
        first -= 1;
    }
    (first < qdot.len()).then_some(first)
}

/// Overshoot: `Σ (q − q*)² dt` from the first sample at which `q` reaches `q*`
/// (crosses it, coming from `q_0`) until the settling index (0 if it never reaches it).
pub fn overshoot(q: &[f64], target: f64, settling: usize, dt: f64) -> f64 {
    let Some(&q0) = q.first() else { return 0.0 };
    let side = q0 - target;
    let Some(reached) = q.iter().position(|&v| (v - target) * side <= 0.0) else {
        return 0.0;
    };
    let end = settling.min(q.len());
    if reached >= end {
        return 0.0;
    }
    q[reached..end]
        .iter()
        .map(|v| (v - target).powi(2) * dt)
        .sum()
}

/// The arrival band around the target of a movement from `q0`:
/// `max(band_rel·|target − q0|, band_abs)`, rad.
pub fn arrival_band(q0: f64, target: f64, band_rel: f64, band_abs: f64) -> f64 {
    (band_rel * (target - q0).abs()).max(band_abs)
}

/// Arrival: the index of the first sample from which on `|q − target| ≤ band` holds to the
/// end (`None` if the last sample is outside the band). A movement that starts inside its
/// band and stays there arrives at index 0.
pub fn arrival_index(q: &[f64], target: f64, band: f64) -> Option<usize> {
    // A NaN sample is outside.
    let inside = |v: f64| (v - target).abs() <= band;
    let first = q.iter().rposition(|&v| !inside(v)).map_or(0, |k| k + 1);
    (first < q.len()).then_some(first)
}

/// Where a movement reached and stayed: the band, and the arrival index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrival {
    /// The band around the target, rad.
    pub band: f64,
    /// The first sample from which on the movement stays inside the band (`None`: the
    /// last sample is outside).
    pub index: Option<usize>,
    /// Whether it entered the band to stay before its last sample (as `settled`: entering
    /// only at the last sample is no evidence that it stays).
    pub arrived: bool,
}

impl Arrival {
    /// The arrival of the samples `q` (`q[0]` the start) towards `target`.
    pub fn of(q: &[f64], target: f64, band_rel: f64, band_abs: f64) -> Self {
        let q0 = q.first().copied().unwrap_or(target);
        let band = arrival_band(q0, target, band_rel, band_abs);
        let index = arrival_index(q, target, band);
        Self {
            band,
            index,
            arrived: entered_to_stay(index, q.len()),
        }
    }

    /// The arrival time, s: the index times `dt`, or `duration` (censored) if it never
    /// arrived.
    pub fn time(&self, dt: f64, duration: f64) -> f64 {
        match self.index {
            Some(k) if self.arrived => k as f64 * dt,
            _ => duration,
        }
    }

    /// The paper's overshoot `value` for a movement that arrived; NaN for one that never
    /// did (it has no overshoot to speak of, which is not an overshoot of 0).
    pub fn overshoot(&self, value: f64) -> f64 {
        if self.arrived { value } else { f64::NAN }
    }
}

/// Whether a signal inside its band from sample `index` on (`None`: outside at the end) of
/// `len` samples entered it before its last sample: entering only at the last sample is no
/// evidence that it stays (the rule of `settled` and `arrived`).
pub fn entered_to_stay(index: Option<usize>, len: usize) -> bool {
    index.is_some_and(|k| k + 1 < len)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settling_of_a_decaying_oscillation() {
        // q = e^{-t} cos(2πt): known velocity envelope; check against a brute-force scan.
        let dt = 0.001;
        let n = 6000;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let w = 2.0 * std::f64::consts::PI;
        let v: Vec<f64> = t
            .iter()
            .map(|&t| (-t).exp() * (-(w * t).cos() - w * (w * t).sin()))
            .collect();
        let a: Vec<f64> = t
            .iter()
            .map(|&t| (-t).exp() * ((1.0 - w * w) * (w * t).cos() + 2.0 * w * (w * t).sin()))
            .collect();
        let k = settling_index(&v, &a, 0.01, 0.015).unwrap();
        let vmax = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let amax = a.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let brute = (0..n)
            .find(|&s| (s..n).all(|j| v[j].abs() < 0.01 * vmax && a[j].abs() < 0.015 * amax))
            .unwrap();
        assert_eq!(k, brute);
        // The velocity envelope e^{-t}·√(1+w²) falls below 1 % of max|q̇| ≈ w near
        // t = ln(100) ≈ 4.6 (the acceleration's 1.5 % bound is met earlier, near 4.2).
        assert!(t[k] > 4.3 && t[k] < 4.8, "settled at {}", t[k]);
    }

    #[test]
    fn settling_of_a_ramp_that_stops() {
        // Moves at constant speed until t = 0.5, then holds: settles exactly at the stop.
        let v: Vec<f64> = (0..100).map(|k| if k < 50 { 1.0 } else { 0.0 }).collect();
        let a = vec![0.0; 100];
        assert_eq!(settling_index(&v, &a, 0.01, 0.015), Some(50));
        let still = vec![0.0; 10];
        assert_eq!(settling_index(&still, &still, 0.01, 0.015), Some(0));
        let moving = vec![1.0; 10];
        assert_eq!(settling_index(&moving, &still, 0.01, 0.015), None);
    }

    #[test]
    fn overshoot_of_known_signals() {
        let dt = 0.1;
        // From 0 to target 1: crosses at index 2, then 1.5, 1.2, 1.0 until settling at 5.
        let q = [0.0, 0.5, 1.1, 1.5, 1.2, 1.0, 1.0];
        let expected = (0.01 + 0.25 + 0.04) * dt;
        assert!((overshoot(&q, 1.0, 5, dt) - expected).abs() < 1e-15);
        // Never reaches the target: no overshoot.
        assert_eq!(overshoot(&[0.0, 0.3, 0.6, 0.8], 1.0, 4, dt), 0.0);
        // Downward movement is mirrored.
        let m: Vec<f64> = q.iter().map(|v| -v).collect();
        assert!((overshoot(&m, -1.0, 5, dt) - expected).abs() < 1e-15);
        // Settling before the target is reached counts nothing.
        assert_eq!(overshoot(&q, 1.0, 2, dt), 0.0);
    }

    // ------------------------------------------------ tests written against mutants

    #[test]
    fn settling_thresholds_are_strict_and_per_channel() {
        let still = [0.0; 4];
        // |q̇| must fall strictly below ε1 = 0.01·max|q̇| = 0.01: the sample at 0.01 moves.
        let v = [1.0, 0.5, 0.01, 0.0];
        assert_eq!(settling_index(&v, &still, 0.01, 0.015), Some(3));
        assert_eq!(settling_index(&v, &still, 0.0101, 0.015), Some(2));
        // Likewise |q̈| < ε2 = 0.015·max|q̈|.
        let a0 = [1.0, 0.5, 0.015, 0.0];
        assert_eq!(settling_index(&still, &a0, 0.01, 0.015), Some(3));
        // A velocity that never moves imposes nothing; the acceleration decides.
        let a = [2.0, 1.0, 0.0, 0.0];
        assert_eq!(settling_index(&still, &a, 0.01, 0.015), Some(2));
        // Both must be quiet: quiet velocity with a moving acceleration has not settled.
        let v2 = [1.0, 0.5, 0.0, 0.0];
        let a2 = [0.0, 0.0, 2.0, 0.0];
        assert_eq!(settling_index(&v2, &a2, 0.01, 0.015), Some(3));
        let a3 = [0.0, 0.0, 0.0, 2.0];
        assert_eq!(settling_index(&v2, &a3, 0.01, 0.015), None);
        // And the other way round.
        assert_eq!(settling_index(&a3, &v2, 0.01, 0.015), None);
        // The thresholds scale with each channel's own maximum.
        let v4 = [100.0, 0.5, 0.5, 0.5];
        let a4 = [0.001, 0.001, 0.0, 0.0];
        assert_eq!(settling_index(&v4, &a4, 0.01, 0.015), Some(2));
        // Thresholds above the maxima: quiet from the first sample.
        assert_eq!(settling_index(&v, &a, 2.0, 2.0), Some(0));
    }

    #[test]
    fn overshoot_counts_from_the_first_touch_of_the_target() {
        let dt = 0.5;
        // Touches 1.0 at index 1, falls back, crosses at 3: the dip counts as overshoot.
        let q = [0.0, 1.0, 0.8, 1.3, 1.0];
        let expected = (0.0 + 0.04 + 0.09 + 0.0) * dt;
        assert!((overshoot(&q, 1.0, 5, dt) - expected).abs() < 1e-15);
        // A settling index past the end is the end.
        assert!((overshoot(&q, 1.0, 99, dt) - expected).abs() < 1e-15);
        // Up to (not including) the settling index.
        assert!((overshoot(&q, 1.0, 3, dt) - 0.04 * dt).abs() < 1e-15);
        // Starting on the target: from index 0.
        let on = [2.0, 2.5, 1.5];
        assert!((overshoot(&on, 2.0, 3, 1.0) - 0.5).abs() < 1e-15);
        assert_eq!(overshoot(&[], 1.0, 3, dt), 0.0);
        // Overshoot is in (rad)²·s: it scales with dt.
        assert!((overshoot(&q, 1.0, 5, 2.0 * dt) - 2.0 * expected).abs() < 1e-15);
        // From above, with a target of −0.5.
        let down = [1.0, 0.0, -0.7, -0.5];
        assert!((overshoot(&down, -0.5, 4, 1.0) - 0.04).abs() < 1e-15);
    }

    // ------------------------------------------------ arrival (position-aware)

    #[test]
    fn a_band_entered_at_the_last_sample_is_not_entered_to_stay() {
        assert!(entered_to_stay(Some(2), 4));
        assert!(!entered_to_stay(Some(3), 4));
        assert!(!entered_to_stay(None, 4));
        assert!(entered_to_stay(Some(0), 2));
        assert!(!entered_to_stay(Some(0), 1));
        // From the first sample of a long signal.
        assert!(entered_to_stay(Some(0), 76));
        assert!(entered_to_stay(Some(74), 76));
        assert!(!entered_to_stay(Some(75), 76));
    }

    #[test]
    fn arrival_band_is_two_percent_of_the_step_with_a_floor() {
        assert_eq!(arrival_band(0.0, 1.0, 0.02, 0.01), 0.02);
        assert_eq!(arrival_band(1.0, -0.5, 0.02, 0.01), 0.03);
        // A short step: the floor.
        assert_eq!(arrival_band(0.3, 0.5, 0.02, 0.01), 0.01);
        assert_eq!(arrival_band(0.5, 0.5, 0.02, 0.01), 0.01);
    }

    #[test]
    fn arrival_of_a_decaying_oscillation_matches_a_brute_force_scan() {
        // q = 1 − e^{−t} cos(2πt): the last peak of |q − 1| above 0.02 is at t = 3.5
        // (e^{−3.5} = 0.030; the next, at t = 4, is 0.018), so it enters the 2 % band for
        // good as that peak decays, at e^{−t}|cos 2πt| = 0.02, t ≈ 3.63.
        let dt = 0.001;
        let n = 6000;
        let w = 2.0 * std::f64::consts::PI;
        let q: Vec<f64> = (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                1.0 - (-t).exp() * (w * t).cos()
            })
            .collect();
        let k = arrival_index(&q, 1.0, 0.02).unwrap();
        let brute = (0..n)
            .find(|&s| (s..n).all(|j| (q[j] - 1.0).abs() <= 0.02))
            .unwrap();
        assert_eq!(k, brute);
        let t = k as f64 * dt;
        assert!(t > 3.6 && t < 3.66, "arrived at {t}");
        assert!((q[k - 1] - 1.0).abs() > 0.02);
        let a = Arrival::of(&q, 1.0, 0.02, 0.01);
        assert_eq!(a.band, 0.02);
        assert_eq!(a.index, Some(k));
        assert!(a.arrived);
        assert_eq!(a.time(dt, 6.0), t);
    }

    #[test]
    fn a_movement_that_stops_short_never_arrives() {
        let dt = 0.1;
        // Stops 0.1 rad short of 1.0 and stays there: settled in velocity, not arrived.
        let q = [0.0, 0.5, 0.8, 0.9, 0.9, 0.9];
        let a = Arrival::of(&q, 1.0, 0.02, 0.01);
        assert_eq!(a.index, None);
        assert!(!a.arrived);
        assert_eq!(a.time(dt, 0.6), 0.6);
        assert!(a.overshoot(0.0).is_nan());
        // The band's edge counts as inside (≤), the first sample past it as outside
        // (a band of 0.25 rad: every number here is exact in binary).
        let edge = [0.0, 0.5, 0.75, 1.0, 1.25, 1.0];
        let a = Arrival::of(&edge, 1.0, 0.25, 0.01);
        assert_eq!(a.band, 0.25);
        assert_eq!(a.index, Some(2));
        assert!(a.arrived);
        assert!((a.time(dt, 0.6) - 0.2).abs() < 1e-15);
        assert_eq!(a.overshoot(0.25), 0.25);
        let out = [0.0, 0.5, 0.75, 1.0, 1.25 + 1e-12, 1.0];
        assert_eq!(Arrival::of(&out, 1.0, 0.25, 0.01).index, Some(5));
        // Entering the band only at the last sample is not arriving (as for settling).
        let late = [0.0, 0.5, 0.8, 1.0];
        let a = Arrival::of(&late, 1.0, 0.02, 0.01);
        assert_eq!(a.index, Some(3));
        assert!(!a.arrived);
        assert_eq!(a.time(dt, 0.4), 0.4);
        assert!(a.overshoot(0.1).is_nan());
        // One sample before the end is enough.
        let a = Arrival::of(&[0.0, 0.5, 1.0, 1.0], 1.0, 0.02, 0.01);
        assert!(a.arrived);
        assert!((a.time(dt, 0.4) - 0.2).abs() < 1e-15);
        // Starting inside and staying: arrived at 0.
        let a = Arrival::of(&[1.005, 1.0, 0.999], 1.0, 0.02, 0.01);
        assert_eq!((a.index, a.arrived, a.band), (Some(0), true, 0.01));
        assert_eq!(a.time(dt, 0.3), 0.0);
        // Leaving the band at the end undoes an earlier arrival; a NaN sample is outside.
        assert_eq!(arrival_index(&[0.0, 1.0, 1.0, 0.5], 1.0, 0.02), None);
        assert_eq!(
            arrival_index(&[1.0, f64::NAN, 1.0, 1.0], 1.0, 0.02),
            Some(2)
        );
        assert_eq!(arrival_index(&[1.0, 1.0], 1.0, 0.02), Some(0));
        assert_eq!(arrival_index(&[0.0, 1.0], 1.0, 0.02), Some(1));
        // Downward movements are mirrored; the band scales with the step from q[0].
        let down: Vec<f64> = edge.iter().map(|v| -2.0 * v).collect();
        let a = Arrival::of(&down, -2.0, 0.25, 0.01);
        assert_eq!(a.band, 0.5);
        assert_eq!(a.index, Some(2));
        assert!(Arrival::of(&[], 1.0, 0.02, 0.01).index.is_none());
    }
}
