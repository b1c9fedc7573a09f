//! Simulation on the control grid: the states and the energies accumulated by the
//! integrator's quadrature, for a control sequence (open loop) or a policy (closed loop).

use nalgebra::SVector;

use crate::error::{RegenError, Result};
use crate::integrator::Rk4;
use crate::models::EnergyFlows;

/// A simulated trajectory on the control grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory<const NX: usize, const NU: usize, const NQ: usize> {
    /// `x_0 … x_N`.
    pub states: Vec<SVector<f64, NX>>,
    /// `u_0 … u_{N−1}`.
    pub controls: Vec<SVector<f64, NU>>,
    /// Cumulative energies `∫_0^{t_k} P dt`, `k = 0 … N` (the first is zero).
    pub energies: Vec<SVector<f64, NQ>>,
    pub dt: f64,
}

impl<const NX: usize, const NU: usize, const NQ: usize> Trajectory<NX, NU, NQ> {
    pub fn len(&self) -> usize {
        self.controls.len()
    }

    pub fn is_empty(&self) -> bool {
        self.controls.is_empty()
    }

    /// Energies accumulated over the whole trajectory.
    pub fn total_energy(&self) -> SVector<f64, NQ> {
        *self
            .energies
            .last()
            .expect("a trajectory has at least its initial point")
    }

    pub fn final_state(&self) -> SVector<f64, NX> {
        *self
            .states
            .last()
            .expect("a trajectory has at least its initial point")
    }
}

/// Simulate `controls` from `x0` with the given integrator.
/// Fails with `NonFinite` if the state leaves the finite numbers.
pub fn simulate<M, const NX: usize, const NU: usize, const NQ: usize>(
    model: &M,
    rk4: &Rk4,
    x0: &SVector<f64, NX>,
    controls: &[SVector<f64, NU>],
) -> Result<Trajectory<NX, NU, NQ>>
where
    M: EnergyFlows<NX, NU, NQ>,
{
    simulate_policy(
        x0,
        controls.len(),
        rk4.dt,
        |k, _, _| {
            let u = controls[k];
            if u.iter().all(|v| v.is_finite()) {
                Ok(u)
            } else {
                Err(RegenError::NonFinite(format!("control at step {k}")))
            }
        },
        |_, x, u| rk4.step_with_energy(model, x, u),
    )
}

/// The one simulation loop: `steps` intervals from `x0`, the control of interval `k`
/// chosen by `policy(k, x_k, u_{k−1})` (which may fail, e.g. a re-plan) and applied by
/// `plant(k, x_k, u_k) = (x_{k+1}, ∫ P dt)` (which may vary with `k`, e.g. a push). The
/// controls actually applied are recorded. Fails with `NonFinite` if a control, state or
/// energy leaves the finite numbers.
pub fn simulate_policy<const NX: usize, const NU: usize, const NQ: usize>(
    x0: &SVector<f64, NX>,
    steps: usize,
    dt: f64,
    mut policy: impl FnMut(
        usize,
        &SVector<f64, NX>,
        Option<&SVector<f64, NU>>,
    ) -> Result<SVector<f64, NU>>,
    mut plant: impl FnMut(
        usize,
        &SVector<f64, NX>,
        &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SVector<f64, NQ>),
) -> Result<Trajectory<NX, NU, NQ>> {
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(RegenError::NonFinite("initial state".into()));
    }
    let mut states = Vec::with_capacity(steps + 1);
    let mut controls: Vec<SVector<f64, NU>> = Vec::with_capacity(steps);
    let mut energies = Vec::with_capacity(steps + 1);
    states.push(*x0);
    energies.push(SVector::<f64, NQ>::zeros());
    let mut x = *x0;
    let mut e = SVector::<f64, NQ>::zeros();
    for k in 0..steps {
        let u = policy(k, &x, controls.last())?;
        let (xn, de) = plant(k, &x, &u);
        if u.iter()
            .chain(xn.iter())
            .chain(de.iter())
            .any(|v| !v.is_finite())
        {
            return Err(RegenError::NonFinite(format!("state after step {k}")));
        }
        x = xn;
        e += de;
        states.push(x);
        controls.push(u);
        energies.push(e);
    }
    Ok(Trajectory {
        states,
        controls,
        energies,
        dt,
    })
}

/// The control applied at grid point `k` (the last point reuses the last control, as a
/// zero-order hold that is still engaged at the end of the horizon).
pub fn control_at<const NU: usize>(controls: &[SVector<f64, NU>], k: usize) -> SVector<f64, NU> {
    controls[k.min(controls.len().saturating_sub(1))]
}
