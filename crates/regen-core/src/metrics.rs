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
}
