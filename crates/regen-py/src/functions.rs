//! Model-level functions: damping tables, open-loop simulation, target draws.

use nalgebra::SVector;
use numpy::{PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use regen_core::integrator::Rk4;
use regen_core::models::maccepa::Maccepa;
use regen_core::models::pendulum::Pendulum;
use regen_core::simulate::{control_at, simulate};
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
    let model = Maccepa::new(params.into(), damper(damper_spec)?).py()?;
    let rk4 = Rk4::new(dt, substeps).py()?;
    let x0: SVector<f64, 6> = vector(&x0, "x0")?;
    let u = rows::<3>(&controls, "controls")?;
    let traj = py.detach(|| simulate(&model, &rk4, &x0, &u)).py()?;
    let obs: Vec<_> = traj.states.iter().enumerate().map(|(k, x)| model.observe(x, &control_at(&u, k))).collect();
    let out = PyDict::new(py);
    out.set_item("states", matrix(py, &traj.states)?)?;
    out.set_item("energies", matrix(py, &traj.energies)?)?;
    out.set_item("energy_names", <Maccepa as regen_core::models::EnergyFlows<6, 3, 7>>::NAMES.to_vec())?;
    for (name, f) in [
        ("qddot", (|o: &regen_core::models::maccepa::Observation| o.qddot) as fn(&_) -> f64),
        ("spring_force", |o| o.spring_force),
        ("spring_torque", |o| o.spring_torque),
        ("stiffness", |o| o.stiffness),
        ("spring_energy", |o| o.spring_energy),
        ("damping", |o| o.damping),
        ("p_rege", |o| o.p_rege),
        ("p_in1", |o| o.p_in1),
        ("p_in2", |o| o.p_in2),
        ("p_out", |o| o.p_out),
    ] {
        out.set_item(name, array(py, obs.iter().map(f).collect()))?;
    }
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
    let model = Pendulum::new(params.into(), damper(damper_spec)?).py()?;
    let rk4 = Rk4::new(dt, substeps).py()?;
    let x0: SVector<f64, 2> = vector(&x0, "x0")?;
    let u = rows::<3>(&controls, "controls")?;
    let traj = py.detach(|| simulate(&model, &rk4, &x0, &u)).py()?;
    let obs: Vec<_> = traj.states.iter().enumerate().map(|(k, x)| model.observe(x, &control_at(&u, k))).collect();
    let out = PyDict::new(py);
    out.set_item("states", matrix(py, &traj.states)?)?;
    out.set_item("energies", matrix(py, &traj.energies)?)?;
    out.set_item("energy_names", <Pendulum as regen_core::models::EnergyFlows<2, 3, 4>>::NAMES.to_vec())?;
    out.set_item("qddot", array(py, obs.iter().map(|o| o.qddot).collect()))?;
    out.set_item("stiffness", array(py, obs.iter().map(|o| o.stiffness).collect()))?;
    out.set_item("damping", array(py, obs.iter().map(|o| o.damping).collect()))?;
    out.set_item("p_rege", array(py, obs.iter().map(|o| o.p_rege).collect()))?;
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
    let spec = TargetSpec { lo, hi, min_step, start };
    let t = core_draw_targets(&spec, seed, trials, n).py()?;
    let flat: Vec<f64> = t.into_iter().flatten().collect();
    numpy::PyArray1::from_vec(py, flat).reshape([trials, n])
}
