//! Experiment-level functions: the circuit test, the pendulum study, reach planning and
//! the consecutive-reaching trials. Conversion only; long calls release the GIL.

use std::sync::Arc;

use nalgebra::SVector;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use regen_core::RegenError;
use regen_core::circuit::{RigParams, run_circuit_test};
use regen_core::ilqr::{IlqrOptions, Solution, Status, Workspace};
use regen_core::models::maccepa::flow;
use regen_core::pendulum_study::{CaseOutcome, PendulumCase, PendulumStudy, run_many};
use regen_core::reach::{Condition, Execution, Movement, ReachSetup, RunControl, run_trials};

use crate::convert::{
    PyMaccepaParams, PyMotorCircuit, PyPendulumParams, array, damper, item, item_f64, matrix, rows,
    switch_over,
};
use crate::errors::{IntoPyResult, to_pyerr};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRunControl>()?;
    m.add_function(wrap_pyfunction!(circuit_test, m)?)?;
    m.add_function(wrap_pyfunction!(pendulum_run, m)?)?;
    m.add_function(wrap_pyfunction!(reach_plan, m)?)?;
    m.add_function(wrap_pyfunction!(reach_run, m)?)?;
    Ok(())
}

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Converged => "converged",
        Status::IterationLimit => "iteration_limit",
        Status::LineSearchFailed => "line_search_failed",
        Status::NonFinite => "non_finite",
        Status::RegularizationLimit => "regularization_limit",
        Status::Stopped => "stopped",
    }
}

/// Solver options: the defaults, overridden by whatever keys the dict holds.
fn solver_options(d: Option<Bound<'_, PyAny>>) -> PyResult<IlqrOptions> {
    let mut o = IlqrOptions::default();
    let Some(d) = d else { return Ok(o) };
    let d = d.cast_into::<PyDict>()?;
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        match key.as_str() {
            "max_iterations" => o.max_iterations = v.extract()?,
            "tol_cost_rel" => o.tol_cost_rel = v.extract()?,
            "tol_grad" => o.tol_grad = v.extract()?,
            "mu_init" => o.mu_init = v.extract()?,
            "mu_min" => o.mu_min = v.extract()?,
            "mu_max" => o.mu_max = v.extract()?,
            "mu_factor" => o.mu_factor = v.extract()?,
            "min_reduction_ratio" => o.min_reduction_ratio = v.extract()?,
            "line_search_steps" => o.line_search_steps = v.extract()?,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown solver option `{other}`"
                )));
            }
        }
    }
    o.validate().py()?;
    Ok(o)
}

// ---------------------------------------------------------------- circuit test

fn rig_params(d: &Bound<'_, PyDict>) -> PyResult<RigParams> {
    let motor: PyMotorCircuit = item(d, "motor")?;
    Ok(RigParams {
        motor: motor.into(),
        v_bb: item_f64(d, "v_bb")?,
        inductance: item_f64(d, "inductance")?,
        rotor_inertia: item_f64(d, "rotor_inertia")?,
        gear_inertia: item_f64(d, "gear_inertia")?,
        friction: item_f64(d, "friction")?,
        pwm_hz: item_f64(d, "pwm_hz")?,
        switch_over: switch_over(d)?,
        diode_drop: item_f64(d, "diode_drop")?,
        blocking_voltage: item_f64(d, "blocking_voltage")?,
        settle_time: item_f64(d, "settle_time")?,
        average_time: item_f64(d, "average_time")?,
        noise_rel: item_f64(d, "noise_rel")?,
        noise_abs: item_f64(d, "noise_abs")?,
    })
}

/// The simulated circuit test: per command, theory and per-repetition readings `(n, reps)`.
#[pyfunction]
fn circuit_test<'py>(
    py: Python<'py>,
    rig: &Bound<'py, PyDict>,
    commands: PyReadonlyArray1<'py, f64>,
    reps: usize,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let params = rig_params(rig)?;
    let commands = commands.as_slice()?.to_vec();
    let readings = py
        .detach(|| run_circuit_test(&params, &commands, reps, seed))
        .py()?;
    let out = PyDict::new(py);
    let col = |f: fn(&regen_core::circuit::CircuitReading) -> f64| {
        readings.iter().map(f).collect::<Vec<_>>()
    };
    out.set_item("u", array(py, col(|r| r.u)))?;
    out.set_item("d_r", array(py, col(|r| r.d_r)))?;
    out.set_item("d_d", array(py, col(|r| r.d_d)))?;
    out.set_item("d_theory", array(py, col(|r| r.d_theory)))?;
    out.set_item("p0_theory", array(py, col(|r| r.p0_theory)))?;
    let n = readings.len();
    let table = |f: fn(&regen_core::circuit::CircuitReading) -> &Vec<f64>| -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let flat: Vec<f64> = readings.iter().flat_map(|r| f(r).iter().copied()).collect();
        PyArray1::from_vec(py, flat).reshape([n, reps])
    };
    out.set_item("d_hat", table(|r| &r.d_hat)?)?;
    out.set_item("p0_hat", table(|r| &r.p0_hat)?)?;
    out.set_item("p0_true", table(|r| &r.p0_true)?)?;
    out.set_item("omega", table(|r| &r.omega)?)?;
    out.set_item("omega_hat", table(|r| &r.omega_hat)?)?;
    for (i, name) in ["i1", "i2", "i_r"].iter().enumerate() {
        let flat: Vec<f64> = readings
            .iter()
            .flat_map(|r| r.currents.iter().map(move |c| c[i]))
            .collect();
        out.set_item(*name, PyArray1::from_vec(py, flat).reshape([n, reps])?)?;
    }
    Ok(out)
}

// ---------------------------------------------------------------- pendulum study

fn pendulum_study(d: &Bound<'_, PyDict>) -> PyResult<PendulumStudy> {
    let plant: PyPendulumParams = item(d, "plant")?;
    Ok(PendulumStudy {
        plant: plant.into(),
        d2_bar: item_f64(d, "d2_bar")?,
        d3_bar: item_f64(d, "d3_bar")?,
        alpha: item_f64(d, "alpha")?,
        switch_over: switch_over(d)?,
        q0: item_f64(d, "q0")?,
        target: item_f64(d, "target")?,
        u1: item_f64(d, "u1")?,
        tf: item_f64(d, "tf")?,
        dt: item_f64(d, "dt")?,
        substeps: item(d, "substeps")?,
        weights: item(d, "weights")?,
        terminal_weight: item_f64(d, "terminal_weight")?,
        u2_bounds: item(d, "u2_bounds")?,
        u3_bounds: item(d, "u3_bounds")?,
        u2_init: item_f64(d, "u2_init")?,
        u3_starts: item(d, "u3_starts")?,
        critical_stiffness: item_f64(d, "critical_stiffness")?,
        critical_damping: item_f64(d, "critical_damping")?,
        settle_velocity: item_f64(d, "settle_velocity")?,
        settle_acceleration: item_f64(d, "settle_acceleration")?,
        solver: solver_options(d.get_item("solver")?)?,
        smoothing: item(d, "smoothing")?,
    })
}

fn case_dict<'py>(py: Python<'py>, o: &CaseOutcome) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("case", o.case.name())?;
    out.set_item("status", status_name(o.status))?;
    out.set_item("message", o.status.message())?;
    out.set_item("iterations", o.iterations)?;
    out.set_item("J", o.cost)?;
    out.set_item("cost_history", o.cost_history.clone())?;
    out.set_item("projected_gradient", o.projected_gradient)?;
    out.set_item("E", o.energy)?;
    out.set_item("E_rege", o.energy_rege)?;
    out.set_item("E_net", o.energy_net)?;
    out.set_item("eta", o.eta)?;
    out.set_item("final_error", o.final_error)?;
    out.set_item("overshoot", o.overshoot)?;
    out.set_item("settling_time", o.settling_time)?;
    out.set_item("states", matrix(py, &o.trajectory.states)?)?;
    out.set_item("controls", matrix(py, &o.trajectory.controls)?)?;
    out.set_item("energies", matrix(py, &o.trajectory.energies)?)?;
    out.set_item("stiffness", array(py, o.stiffness.clone()))?;
    out.set_item("damping", array(py, o.damping.clone()))?;
    out.set_item("p_rege", array(py, o.p_rege.clone()))?;
    out.set_item("qddot", array(py, o.qddot.clone()))?;
    Ok(out)
}

/// Run (study, case) pairs in parallel; one result dict per pair, in order.
#[pyfunction]
#[pyo3(signature = (studies, cases, threads = 0))]
fn pendulum_run<'py>(
    py: Python<'py>,
    studies: Vec<Bound<'py, PyDict>>,
    cases: Vec<String>,
    threads: usize,
) -> PyResult<Bound<'py, PyList>> {
    if studies.len() != cases.len() {
        return Err(PyValueError::new_err(
            "`studies` and `cases` must have the same length",
        ));
    }
    let items = studies
        .iter()
        .zip(&cases)
        .map(|(s, c)| Ok((pendulum_study(s)?, PendulumCase::from_name(c).py()?)))
        .collect::<PyResult<Vec<_>>>()?;
    let results = py.detach(|| run_many(&items, threads)).py()?;
    let out = PyList::empty(py);
    for r in results {
        out.append(case_dict(py, &r.py()?)?)?;
    }
    Ok(out)
}

// ---------------------------------------------------------------- reaching

fn reach_setup(d: &Bound<'_, PyDict>) -> PyResult<ReachSetup> {
    let plant: PyMaccepaParams = item(d, "plant")?;
    let damper_spec: Bound<'_, PyDict> = item(d, "damper")?;
    let x0: [f64; 6] = item(d, "x0")?;
    let setup = ReachSetup {
        plant: plant.into(),
        damper: damper(&damper_spec)?,
        dt: item_f64(d, "dt")?,
        substeps: item(d, "substeps")?,
        steps: item(d, "steps")?,
        x0: x0.into(),
        lo: item(d, "lo")?,
        hi: item(d, "hi")?,
        fixed_u2: item_f64(d, "fixed_u2")?,
        fixed_u3: item_f64(d, "fixed_u3")?,
        weights: item(d, "weights")?,
        u3_ref: item_f64(d, "u3_ref")?,
        terminal_weight: item_f64(d, "terminal_weight")?,
        settle_velocity: item_f64(d, "settle_velocity")?,
        settle_acceleration: item_f64(d, "settle_acceleration")?,
        solver: solver_options(d.get_item("solver")?)?,
        smoothing: item(d, "smoothing")?,
        execution: Execution {
            plant: match d.get_item("execution_plant")? {
                Some(p) if !p.is_none() => Some(p.extract::<PyMaccepaParams>()?.into()),
                _ => None,
            },
            feedback: match d.get_item("feedback")? {
                Some(v) => v.extract()?,
                None => false,
            },
        },
    };
    setup.validate().py()?;
    Ok(setup)
}

fn plan_dict<'py>(
    py: Python<'py>,
    s: &Solution<6, 3>,
    iterations: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("status", status_name(s.status))?;
    out.set_item("message", s.status.message())?;
    out.set_item("iterations", iterations)?;
    out.set_item("J", s.cost)?;
    out.set_item("cost_history", s.cost_history.clone())?;
    out.set_item("projected_gradient", s.projected_gradient_norm)?;
    out.set_item("states", matrix(py, &s.x)?)?;
    out.set_item("controls", matrix(py, &s.u)?)?;
    // Gains K_k (3×6) row-major, shape (N, 3, 6).
    let flat: Vec<f64> = s
        .gains
        .iter()
        .flat_map(|k| (0..3).flat_map(move |i| (0..6).map(move |j| k[(i, j)])))
        .collect();
    out.set_item(
        "gains",
        PyArray1::from_vec(py, flat).reshape([s.gains.len(), 3, 6])?,
    )?;
    Ok(out)
}

/// Plan movements (one per row of `x0s` / entry of `targets`) in parallel.
#[pyfunction]
#[pyo3(signature = (setup, condition, x0s, targets, threads = 0))]
fn reach_plan<'py>(
    py: Python<'py>,
    setup: &Bound<'py, PyDict>,
    condition: &str,
    x0s: PyReadonlyArray2<'py, f64>,
    targets: PyReadonlyArray1<'py, f64>,
    threads: usize,
) -> PyResult<Bound<'py, PyList>> {
    use rayon::prelude::*;
    let setup = reach_setup(setup)?;
    let condition = Condition::from_name(condition).py()?;
    let x0s: Vec<SVector<f64, 6>> = rows::<6>(&x0s, "x0s")?;
    let targets = targets.as_slice()?.to_vec();
    if x0s.len() != targets.len() {
        return Err(PyValueError::new_err(
            "`x0s` and `targets` must have the same length",
        ));
    }
    let results = py
        .detach(|| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| {
                    RegenError::InvalidInput(format!("cannot start {threads} threads: {e}"))
                })?;
            Ok::<_, RegenError>(pool.install(|| {
                x0s.par_iter()
                    .zip(&targets)
                    .map_init(
                        || Workspace::new(setup.steps),
                        |ws, (x, &t)| setup.plan(condition, x, t, ws),
                    )
                    .collect::<Vec<_>>()
            }))
        })
        .py()?;
    let out = PyList::empty(py);
    for r in results {
        let h = r.py()?;
        out.append(plan_dict(py, &h.solution, h.iterations)?)?;
    }
    Ok(out)
}

/// Progress and cancellation shared with a running `reach_run`.
#[pyclass(name = "RunControl", frozen)]
struct PyRunControl {
    inner: Arc<RunControl>,
}

#[pymethods]
impl PyRunControl {
    #[new]
    fn new() -> Self {
        Self {
            inner: Arc::new(RunControl::default()),
        }
    }

    /// Movements finished so far.
    fn movements_done(&self) -> usize {
        self.inner
            .movements_done
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Ask the workers to stop after their current movement.
    fn cancel(&self) {
        self.inner
            .cancel
            .store(true, std::sync::atomic::Ordering::Relaxed);
    }

    fn cancelled(&self) -> bool {
        self.inner.cancel.load(std::sync::atomic::Ordering::Relaxed)
    }
}

fn trial_dict<'py>(py: Python<'py>, moves: &[Movement]) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let scalar = |f: fn(&Movement) -> f64| array(py, moves.iter().map(f).collect());
    out.set_item("target", scalar(|m| m.target))?;
    out.set_item("q_start", scalar(|m| m.q_start))?;
    out.set_item("settling_time", scalar(|m| m.settling_time))?;
    out.set_item("overshoot", scalar(|m| m.overshoot))?;
    out.set_item("E_in", scalar(|m| m.e_in))?;
    out.set_item("E_in_pos", scalar(|m| m.e_in_pos))?;
    out.set_item("E_rege", scalar(|m| m.e_rege))?;
    out.set_item("final_error", scalar(|m| m.final_error))?;
    out.set_item("J", scalar(|m| m.cost))?;
    out.set_item("solve_ms", scalar(|m| m.solve_ms))?;
    out.set_item(
        "iterations",
        moves.iter().map(|m| m.iterations).collect::<Vec<_>>(),
    )?;
    out.set_item(
        "status",
        moves
            .iter()
            .map(|m| status_name(m.status))
            .collect::<Vec<_>>(),
    )?;
    // Executed samples k = 0 … N−1 of every movement, concatenated.
    let steps = |m: &Movement| 0..m.trajectory.len();
    let series = |f: &dyn Fn(&Movement, usize) -> f64| {
        array(
            py,
            moves
                .iter()
                .flat_map(|m| steps(m).map(move |k| f(m, k)))
                .collect(),
        )
    };
    let dt = moves.first().map_or(0.0, |m| m.trajectory.dt);
    out.set_item("t", series(&|_, k| k as f64 * dt))?;
    for (name, i) in [("q", 0), ("qdot", 1), ("theta1", 2), ("theta2", 3)] {
        out.set_item(name, series(&|m, k| m.trajectory.states[k][i]))?;
    }
    for (name, i) in [("u1", 0), ("u2", 1), ("u3", 2)] {
        out.set_item(name, series(&|m, k| m.trajectory.controls[k][i]))?;
    }
    out.set_item("qddot", series(&|m, k| m.qddot[k]))?;
    out.set_item("d", series(&|m, k| m.damping[k]))?;
    out.set_item("P_rege", series(&|m, k| m.p_rege[k]))?;
    out.set_item("P_in1", series(&|m, k| m.p_in1[k]))?;
    out.set_item("P_in2", series(&|m, k| m.p_in2[k]))?;
    out.set_item(
        "E_rege_acc",
        series(&|m, k| m.trajectory.energies[k][flow::P_REGE]),
    )?;
    out.set_item("steps", moves.first().map_or(0, |m| m.trajectory.len()))?;
    Ok(out)
}

/// Run trials (rows of `targets`) in parallel. Returns one entry per trial: a dict, or
/// `None` if the run was cancelled before the trial finished.
#[pyfunction]
#[pyo3(signature = (setup, condition, targets, threads = 0, control = None))]
fn reach_run<'py>(
    py: Python<'py>,
    setup: &Bound<'py, PyDict>,
    condition: &str,
    targets: PyReadonlyArray2<'py, f64>,
    threads: usize,
    control: Option<&Bound<'py, PyRunControl>>,
) -> PyResult<Bound<'py, PyList>> {
    let setup = reach_setup(setup)?;
    let condition = Condition::from_name(condition).py()?;
    let view = targets.as_array();
    let targets: Vec<Vec<f64>> = view.rows().into_iter().map(|r| r.to_vec()).collect();
    let control = control.map(|c| c.get().inner.clone());
    let results = py
        .detach(|| run_trials(&setup, condition, &targets, threads, control.as_deref()))
        .py()?;
    let out = PyList::empty(py);
    for r in results {
        match r {
            Ok(moves) => out.append(trial_dict(py, &moves)?)?,
            Err(RegenError::Cancelled) => out.append(py.None())?,
            Err(e) => return Err(to_pyerr(e)),
        }
    }
    Ok(out)
}
