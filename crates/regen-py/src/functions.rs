//! Model-level functions: damping coefficients, open-loop simulation, target drawing.
//! Conversion only.

use nalgebra::SVector;
use numpy::{PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use regen_core::damping::DampingModule;
use regen_core::integrator::Rk4;
use regen_core::models::EnergyFlows;
use regen_core::models::maccepa::Maccepa;
use regen_core::models::pendulum::Pendulum;
use regen_core::pendulum_study::PendulumCase;
use regen_core::pipeline::Observe;
use regen_core::simulate::{Trajectory, control_at, simulate as core_simulate};
use regen_core::targets::draw_targets as core_draw_targets;

use crate::convert::{array, matrices, matrix, rows, vector};
use crate::errors::{IntoPyResult, detached, input_error};
use crate::setups::{PyPendulumSetup, PyReachSetup};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(damping_coefficients, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(draw_targets, m)?)?;
    m.add_function(wrap_pyfunction!(segment_sensitivities, m)?)?;
    Ok(())
}

/// The most samples one call may simulate or evaluate (about 1 GB of output).
const MAX_SAMPLES: usize = 10_000_000;

/// Either experiment's set-up, as the functions below accept.
// Extracted once per call and never stored, so the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(FromPyObject)]
pub enum AnySetup {
    Reach(PyReachSetup),
    Pendulum(PyPendulumSetup),
}

impl AnySetup {
    /// The damping module: the reaching damper, or the pendulum case's.
    fn damper(&self, case: Option<&str>) -> PyResult<DampingModule> {
        match (self, case) {
            (Self::Reach(s), None) => s.inner.damper.module().py(),
            (Self::Reach(_), Some(_)) => Err(input_error(
                "`case` names a pendulum damping case; a ReachSetup has one damper".into(),
            )),
            (Self::Pendulum(s), c) => {
                let case = PendulumCase::from_name(c.unwrap_or("hybrid")).py()?;
                s.inner.damper_for(case).py()
            }
        }
    }
}

/// `d(u)`, `P0(u)`, their slopes and the duty cycles for commands `u`, with the module's
/// `u_r`, `d2_bar`, `d3_bar` (= `d1_bar`) and `alpha`.
#[pyfunction]
#[pyo3(signature = (setup, u, case = None))]
fn damping_coefficients<'py>(
    py: Python<'py>,
    setup: AnySetup,
    u: PyReadonlyArray1<'py, f64>,
    case: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let module = setup.damper(case)?;
    let u = u.as_slice()?;
    if u.len() > MAX_SAMPLES {
        return Err(input_error(format!(
            "at most {MAX_SAMPLES} commands per call"
        )));
    }
    if let Some(bad) = u.iter().find(|v| !v.is_finite()) {
        return Err(input_error(format!(
            "commands must be finite numbers, got {bad}"
        )));
    }
    // (A copy: another Python thread may write to the array while the GIL is released.)
    let u = u.to_vec();
    let names = ["d", "d_u", "p0", "p0_u", "d_r", "d_d"];
    let columns: Vec<Vec<f64>> = detached(py, || {
        let mut columns = vec![Vec::with_capacity(u.len()); names.len()];
        for &u in &u {
            let (c, duty) = (module.coefficients(u), module.duty_cycles(u));
            for (column, v) in columns
                .iter_mut()
                .zip([c.d, c.d_u, c.p0, c.p0_u, duty.d_r, duty.d_d])
            {
                column.push(v);
            }
        }
        Ok(columns)
    })?;
    let out = PyDict::new(py);
    for (name, column) in names.into_iter().zip(columns) {
        out.set_item(name, array(py, column))?;
    }
    out.set_item("u_r", module.u_r)?;
    out.set_item("d2_bar", module.d2_bar)?;
    out.set_item("d3_bar", module.d3_bar)?;
    out.set_item("alpha", module.alpha)?;
    Ok(out)
}

type Field<O> = (&'static str, fn(&O) -> f64);

/// States, cumulative energies and every sample's observations of an open-loop run.
fn simulated<'py, M, const NX: usize, const NQ: usize>(
    py: Python<'py>,
    model: &M,
    rk4: &Rk4,
    x0: SVector<f64, NX>,
    u: Vec<SVector<f64, 3>>,
    fields: &[Field<M::Observation>],
) -> PyResult<Bound<'py, PyDict>>
where
    M: EnergyFlows<NX, 3, NQ> + Observe<NX, 3> + Sync,
    M::Observation: Send,
{
    if u.is_empty() {
        return Err(input_error("controls must hold at least one row".into()));
    }
    if u.len().saturating_mul(rk4.substeps) > MAX_SAMPLES {
        return Err(input_error(format!(
            "{} controls × {} sub-steps is over {MAX_SAMPLES} integration steps",
            u.len(),
            rk4.substeps
        )));
    }
    // The run and every sample's observation without the GIL (a million samples take a while).
    let (traj, obs): (Trajectory<NX, 3, NQ>, Vec<M::Observation>) = detached(py, || {
        let traj = core_simulate(model, rk4, &x0, &u)?;
        let obs = traj
            .states
            .iter()
            .enumerate()
            .map(|(k, x)| model.observation(x, &control_at(&traj.controls, k)))
            .collect();
        Ok((traj, obs))
    })?;
    let out = PyDict::new(py);
    out.set_item("states", matrix(py, &traj.states)?)?;
    out.set_item("controls", matrix(py, &traj.controls)?)?;
    out.set_item("energies", matrix(py, &traj.energies)?)?;
    out.set_item("energy_names", M::NAMES.to_vec())?;
    out.set_item("dt", traj.dt)?;
    for (name, f) in fields {
        out.set_item(*name, array(py, obs.iter().map(f).collect()))?;
    }
    Ok(out)
}

/// Simulate `controls` (N, 3) open loop from `x0` (default: the set-up's start) with the
/// set-up's plant, damper (the pendulum: `case`'s) and integrator.
#[pyfunction]
#[pyo3(signature = (setup, controls, x0 = None, case = None))]
fn simulate<'py>(
    py: Python<'py>,
    setup: AnySetup,
    controls: PyReadonlyArray2<'py, f64>,
    x0: Option<PyReadonlyArray1<'py, f64>>,
    case: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let damper = setup.damper(case)?;
    let u = rows::<3>(&controls, "controls")?;
    match &setup {
        AnySetup::Reach(s) => {
            use regen_core::models::maccepa::Observation as O;
            let s = &s.inner;
            // The plant with the damper's drivetrain at its gear ratio (MODEL.md §4.7).
            // With the loss terms' exact laws, as the movements run (MODEL.md §9).
            let model = Maccepa::new(s.planning_plant(), damper)
                .py()?
                .with_losses(s.exact_losses(&s.damper.circuit));
            let rk4 = Rk4::new(s.task.dt, s.task.substeps).py()?;
            let x0 = match &x0 {
                Some(x) => vector::<6>(x, "x0")?,
                None => s.x0(),
            };
            let fields: [Field<O>; 10] = [
                ("qddot", |o| o.qddot),
                ("spring_force", |o| o.spring_force),
                ("spring_torque", |o| o.spring_torque),
                ("stiffness", |o| o.stiffness),
                ("spring_energy", |o| o.spring_energy),
                ("damping", |o| o.damping),
                ("p_rege", |o| o.p_rege),
                ("p_in1", |o| o.p_in1),
                ("p_in2", |o| o.p_in2),
                ("p_out", |o| o.p_out),
            ];
            simulated(py, &model, &rk4, x0, u, &fields)
        }
        AnySetup::Pendulum(s) => {
            use regen_core::models::pendulum::Observation as O;
            let s = &s.inner;
            let model = Pendulum::new(s.plant, damper).py()?;
            let rk4 = Rk4::new(s.task.dt, s.task.substeps).py()?;
            let x0 = match &x0 {
                Some(x) => vector::<2>(x, "x0")?,
                None => SVector::<f64, 2>::new(s.task.q0, 0.0),
            };
            let fields: [Field<O>; 5] = [
                ("qddot", |o| o.qddot),
                ("stiffness", |o| o.stiffness),
                ("damping", |o| o.damping),
                ("p_rege", |o| o.p_rege),
                ("p_actuator", |o| o.p_actuator),
            ];
            simulated(py, &model, &rk4, x0, u, &fields)
        }
    }
}

/// The set-up's targets, `(trials, per_trial)`: each trial from its own seeded stream,
/// starting from the set-up's start position.
#[pyfunction]
fn draw_targets<'py>(py: Python<'py>, setup: PyReachSetup) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let s = &setup.inner;
    let g = &s.targets;
    let spec = g.spec(s.task.x0[0]);
    let t = detached(py, || {
        core_draw_targets(&spec, g.seed, g.trials, g.per_trial)
    })?;
    let flat: Vec<f64> = t.into_iter().flatten().collect();
    numpy::PyArray1::from_vec(py, flat).reshape([g.trials, g.per_trial])
}

/// A logged segment for the plant fit (regen_core::identify): the states `x_0 … x_L` from
/// `x0` under `controls` (L, 3) with the set-up's planning plant, damper and integrator,
/// and their exact Jacobians `d_state` (L+1, 6, 6) = ∂x_k/∂x0 and `d_params`
/// (L+1, 6, P) = ∂x_k/∂p for the parameters named in `params` (fields of `[plant]`, as
/// the planner's model uses them: the drivetrain already reflected).
#[pyfunction]
fn segment_sensitivities<'py>(
    py: Python<'py>,
    setup: PyReachSetup,
    x0: PyReadonlyArray1<'py, f64>,
    controls: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    use regen_core::identify::segment_sensitivities as core_segment;
    use regen_core::models::maccepa::PlantParam;
    let s = &setup.inner;
    let x0 = vector::<6>(&x0, "x0")?;
    let u = rows::<3>(&controls, "controls")?;
    if u.len().saturating_mul(s.task.substeps) > MAX_SAMPLES {
        return Err(input_error(format!(
            "at most {MAX_SAMPLES} integration steps per segment"
        )));
    }
    let model = Maccepa::new(s.planning_plant(), s.damper.module().py()?).py()?;
    let rk4 = Rk4::new(s.task.dt, s.task.substeps).py()?;
    let seg = detached(py, || core_segment(&model, &rk4, &x0, &u))?;
    let out = PyDict::new(py);
    out.set_item("states", matrix(py, &seg.states)?)?;
    out.set_item("d_state", matrices(py, &seg.d_state)?)?;
    out.set_item("d_params", matrices(py, &seg.d_params)?)?;
    out.set_item("params", PlantParam::ALL.map(|p| p.name()).to_vec())?;
    Ok(out)
}
