//! Model-level functions: damping tables, open-loop simulation, target draws.

use nalgebra::SVector;
use numpy::{PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use regen_core::integrator::Rk4;
use regen_core::models::EnergyFlows;
use regen_core::models::maccepa::Maccepa;
use regen_core::models::pendulum::Pendulum;
use regen_core::simulate::{Trajectory, control_at, simulate};
use regen_core::targets::{TargetSpec, draw_targets as core_draw_targets};

use crate::convert::{PyMaccepaParams, PyPendulumParams, array, damper, matrix, rows, vector};
use crate::errors::IntoPyResult;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(damping_coefficients, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_maccepa, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_pendulum, m)?)?;
    m.add_function(wrap_pyfunction!(draw_targets, m)?)?;
    crate::experiments::register(m)
}

/// Damping `d(u)`, regeneration coefficient `P0(u)`, their slopes and the duty cycles.
#[pyfunction]
fn damping_coefficients<'py>(
    py: Python<'py>,
    damper_spec: &Bound<'py, PyDict>,
    u: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let module = damper(damper_spec)?;
    let u = u.as_slice()?;
    let c: Vec<_> = u.iter().map(|&u| module.coefficients(u)).collect();
    let duty: Vec<_> = u.iter().map(|&u| module.duty_cycles(u)).collect();
    let out = PyDict::new(py);
    out.set_item("d", array(py, c.iter().map(|c| c.d).collect()))?;
    out.set_item("d_u", array(py, c.iter().map(|c| c.d_u).collect()))?;
    out.set_item("p0", array(py, c.iter().map(|c| c.p0).collect()))?;
    out.set_item("p0_u", array(py, c.iter().map(|c| c.p0_u).collect()))?;
    out.set_item("d_r", array(py, duty.iter().map(|d| d.d_r).collect()))?;
    out.set_item("d_d", array(py, duty.iter().map(|d| d.d_d).collect()))?;
    out.set_item("u_r", module.u_r)?;
    out.set_item("d2_bar", module.d2_bar)?;
    out.set_item("d3_bar", module.d3_bar)?;
    out.set_item("alpha", module.alpha)?;
    Ok(out)
}

/// The shared part of the simulate functions: integrate, and return the states and
/// cumulative energies with the trajectory for the model-specific observations.
fn simulated<'py, M, const NX: usize, const NQ: usize>(
    py: Python<'py>,
    model: &M,
    x0: &PyReadonlyArray1<'py, f64>,
    controls: &PyReadonlyArray2<'py, f64>,
    dt: f64,
    substeps: usize,
) -> PyResult<(Bound<'py, PyDict>, Trajectory<NX, 3, NQ>)>
where
    M: EnergyFlows<NX, 3, NQ>,
{
    let rk4 = Rk4::new(dt, substeps).py()?;
    let x0: SVector<f64, NX> = vector(x0, "x0")?;
    let u = rows::<3>(controls, "controls")?;
    let traj = py.detach(|| simulate(model, &rk4, &x0, &u)).py()?;
    let out = PyDict::new(py);
    out.set_item("states", matrix(py, &traj.states)?)?;
    out.set_item("energies", matrix(py, &traj.energies)?)?;
    out.set_item("energy_names", M::NAMES.to_vec())?;
    Ok((out, traj))
}

/// A named field of an observation struct.
type Field<O> = (&'static str, fn(&O) -> f64);

/// Per-sample observations `f(model, x_k, u_k)` as named arrays.
fn observations<'py, O, const NX: usize, const NQ: usize>(
    py: Python<'py>,
    out: &Bound<'py, PyDict>,
    traj: &Trajectory<NX, 3, NQ>,
    observe: impl Fn(&SVector<f64, NX>, &SVector<f64, 3>) -> O,
    fields: &[Field<O>],
) -> PyResult<()> {
    let obs: Vec<O> = traj
        .states
        .iter()
        .enumerate()
        .map(|(k, x)| observe(x, &control_at(&traj.controls, k)))
        .collect();
    for (name, f) in fields {
        out.set_item(*name, array(py, obs.iter().map(f).collect()))?;
    }
    Ok(())
}

/// Simulate MACCEPA-VD open loop: states, cumulative energies and observations per sample.
#[pyfunction]
#[pyo3(signature = (params, damper_spec, x0, controls, dt, substeps))]
fn simulate_maccepa<'py>(
    py: Python<'py>,
    params: PyMaccepaParams,
    damper_spec: &Bound<'py, PyDict>,
    x0: PyReadonlyArray1<'py, f64>,
    controls: PyReadonlyArray2<'py, f64>,
    dt: f64,
    substeps: usize,
) -> PyResult<Bound<'py, PyDict>> {
    use regen_core::models::maccepa::Observation as O;
    let model = Maccepa::new(params.into(), damper(damper_spec)?).py()?;
    let (out, traj) = simulated(py, &model, &x0, &controls, dt, substeps)?;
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
    observations(py, &out, &traj, |x, u| model.observe(x, u), &fields)?;
    Ok(out)
}

/// Simulate the ideal-VIA pendulum open loop.
#[pyfunction]
#[pyo3(signature = (params, damper_spec, x0, controls, dt, substeps))]
fn simulate_pendulum<'py>(
    py: Python<'py>,
    params: PyPendulumParams,
    damper_spec: &Bound<'py, PyDict>,
    x0: PyReadonlyArray1<'py, f64>,
    controls: PyReadonlyArray2<'py, f64>,
    dt: f64,
    substeps: usize,
) -> PyResult<Bound<'py, PyDict>> {
    use regen_core::models::pendulum::Observation as O;
    let model = Pendulum::new(params.into(), damper(damper_spec)?).py()?;
    let (out, traj) = simulated(py, &model, &x0, &controls, dt, substeps)?;
    let fields: [Field<O>; 4] = [
        ("qddot", |o| o.qddot),
        ("stiffness", |o| o.stiffness),
        ("damping", |o| o.damping),
        ("p_rege", |o| o.p_rege),
    ];
    observations(py, &out, &traj, |x, u| model.observe(x, u), &fields)?;
    Ok(out)
}

/// Reaching targets, `(trials, n)`: each trial from its own seeded stream.
#[pyfunction]
#[pyo3(signature = (seed, trials, n, lo, hi, min_step, start = 0.0))]
fn draw_targets<'py>(
    py: Python<'py>,
    seed: u64,
    trials: usize,
    n: usize,
    lo: f64,
    hi: f64,
    min_step: f64,
    start: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let spec = TargetSpec {
        lo,
        hi,
        min_step,
        start,
    };
    let t = core_draw_targets(&spec, seed, trials, n).py()?;
    let flat: Vec<f64> = t.into_iter().flatten().collect();
    numpy::PyArray1::from_vec(py, flat).reshape([trials, n])
}
