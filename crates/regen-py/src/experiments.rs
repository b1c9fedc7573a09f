//! Experiment-level functions: the circuit test, the pendulum study, reach planning and
//! the consecutive-reaching trials. Conversion only; long calls release the GIL.

use std::sync::Arc;

use nalgebra::SVector;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use regen_core::RegenError;
use regen_core::circuit::run_circuit_test_controlled;
use regen_core::condition::Condition;
use regen_core::ilqr::{IterationInfo, Solution, Workspace};
use regen_core::models::maccepa::flow;
use regen_core::pendulum_study::{CaseOutcome, PendulumCase, run_many_controlled};
use regen_core::reach::{Movement, PlanRequest, RunControl, WarmStart, run_trials};
use regen_core::setup::MAX_MOVEMENTS;

use crate::convert::{array, gain_array, gains, matrix, rows, vector};
use crate::errors::{IntoPyResult, detached, input_error, to_pyerr};
use crate::setups::{PyCircuitSetup, PyPendulumSetup, PyReachSetup};

/// A thread count: an integer in [0, MAX_THREADS] (0 = all cores); anything else is an
/// `InvalidInput`, not an `OverflowError`.
pub struct Threads(usize);

impl<'py> FromPyObject<'_, 'py> for Threads {
    type Error = PyErr;
    fn extract(ob: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let max = regen_core::pipeline::MAX_THREADS;
        match ob.extract::<i64>() {
            Ok(n) if (0..=max as i64).contains(&n) => Ok(Threads(n as usize)),
            _ => Err(input_error(format!(
                "threads must be an integer in [0, {max}] (0 = all cores), got {}",
                ob.repr().map(|r| r.to_string()).unwrap_or_default()
            ))),
        }
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRunControl>()?;
    m.add_function(wrap_pyfunction!(circuit_test, m)?)?;
    m.add_function(wrap_pyfunction!(pendulum_run, m)?)?;
    m.add_function(wrap_pyfunction!(reach_plan, m)?)?;
    m.add_function(wrap_pyfunction!(reach_plan_many, m)?)?;
    m.add_function(wrap_pyfunction!(reach_run, m)?)?;
    Ok(())
}

// ---------------------------------------------------------------- circuit test

/// The simulated circuit test: per command, theory and per-repetition readings `(n, reps)`.
#[pyfunction]
#[pyo3(signature = (setup, control = None))]
fn circuit_test<'py>(
    py: Python<'py>,
    setup: PyCircuitSetup,
    control: Option<&Bound<'py, PyRunControl>>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = setup.inner;
    let (rig, commands, reps, seed) = (s.rig, s.sweep.u, s.sweep.reps, s.sweep.seed);
    let control = control.map(|c| c.get().inner.clone());
    let readings = detached(py, || {
        run_circuit_test_controlled(&rig, &commands, reps, seed, control.as_deref())
    })?;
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

fn case_dict<'py>(py: Python<'py>, o: &CaseOutcome) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("case", o.case.name())?;
    out.set_item("status", o.status.name())?;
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
    out.set_item("peak_overshoot", o.peak_overshoot)?;
    out.set_item("settled", o.settled)?;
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

/// Run (set-up, case) pairs in parallel; one result dict per pair, in order.
#[pyfunction]
#[pyo3(signature = (setups, cases, threads = Threads(0), control = None))]
fn pendulum_run<'py>(
    py: Python<'py>,
    setups: Vec<PyPendulumSetup>,
    cases: Vec<String>,
    threads: Threads,
    control: Option<&Bound<'py, PyRunControl>>,
) -> PyResult<Bound<'py, PyList>> {
    if setups.len() != cases.len() {
        return Err(input_error(
            "`setups` and `cases` must have the same length".into(),
        ));
    }
    let items = setups
        .into_iter()
        .zip(&cases)
        .map(|(s, c)| Ok((s.inner, PendulumCase::from_name(c).py()?)))
        .collect::<PyResult<Vec<_>>>()?;
    let control = control.map(|c| c.get().inner.clone());
    let results = detached(py, || {
        run_many_controlled(&items, threads.0, control.as_deref())
    })?;
    let out = PyList::empty(py);
    for r in results {
        out.append(case_dict(py, &r.py()?)?)?;
    }
    Ok(out)
}

// ---------------------------------------------------------------- reaching

fn plan_dict<'py>(
    py: Python<'py>,
    s: &Solution<6, 3>,
    iterations: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("status", s.status.name())?;
    out.set_item("message", s.status.message())?;
    out.set_item("iterations", iterations)?;
    out.set_item("J", s.cost)?;
    out.set_item("cost_history", s.cost_history.clone())?;
    out.set_item("projected_gradient", s.projected_gradient_norm)?;
    out.set_item("states", matrix(py, &s.x)?)?;
    out.set_item("controls", matrix(py, &s.u)?)?;
    out.set_item("gains", gain_array(py, &s.gains)?)?;
    Ok(out)
}

/// The per-iteration record a plan's callback receives.
fn info_dict<'py>(py: Python<'py>, info: &IterationInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("iteration", info.iteration)?;
    d.set_item("cost", info.cost)?;
    d.set_item("regularization", info.regularization)?;
    d.set_item("step", info.step)?;
    d.set_item("expected_reduction", info.expected_reduction)?;
    d.set_item("actual_reduction", info.actual_reduction)?;
    d.set_item("projected_gradient", info.projected_gradient)?;
    Ok(d)
}

/// Plan one movement from `x0` to `target`. `warm_start` (N, 3) replaces the
/// fixed-impedance initial controls; with `warm_policy = (states (N+1, 6), gains (N, 3, 6))`
/// too, the start is that feedback law played from `x0`. `callback(info: dict)` is called
/// after every iteration, and returning `False` stops the plan (status "stopped"); without
/// a callback, `control.cancel()` does.
#[pyfunction]
#[pyo3(signature = (setup, condition, x0, target, warm_start = None, warm_policy = None, callback = None, control = None))]
#[allow(clippy::too_many_arguments)] // (the Python signature's keywords)
fn reach_plan<'py>(
    py: Python<'py>,
    setup: PyReachSetup,
    condition: &str,
    x0: PyReadonlyArray1<'py, f64>,
    target: f64,
    warm_start: Option<PyReadonlyArray2<'py, f64>>,
    warm_policy: Option<(PyReadonlyArray2<'py, f64>, PyReadonlyArray3<'py, f64>)>,
    callback: Option<Bound<'py, PyAny>>,
    control: Option<&Bound<'py, PyRunControl>>,
) -> PyResult<Bound<'py, PyDict>> {
    let setup = setup.inner;
    let condition = Condition::from_name(condition).py()?;
    let control = control.map(|c| Arc::clone(&c.get().inner));
    let warm_start = match (warm_start, warm_policy) {
        (None, None) => None,
        (Some(u), None) => Some(WarmStart::Controls(rows::<3>(&u, "warm_start")?)),
        (Some(u), Some((x, k))) => Some(WarmStart::Policy {
            u: rows::<3>(&u, "warm_start")?,
            x: rows::<6>(&x, "warm_start.states")?,
            gains: gains(&k, "warm_start.gains")?,
        }),
        (None, Some(_)) => {
            return Err(input_error(
                "warm_policy needs warm_start's controls".into(),
            ));
        }
    };
    let request = PlanRequest {
        x0: vector::<6>(&x0, "x0")?,
        target,
        warm_start,
    };
    let mut ws = Workspace::new(setup.task.steps);
    let plan = match callback {
        // Without a callback the solve runs without the GIL; `control.cancel()` stops it
        // after the iteration under way (status "stopped").
        None => detached(py, || {
            let go_on = |_: &IterationInfo| RunControl::check(control.as_deref()).is_ok();
            setup.plan_observed(condition, &request, &mut ws, &mut { go_on })
        })?,
        Some(cb) => {
            // The callback needs the GIL, so this solve keeps it. An exception in the
            // callback stops the solve and is raised here.
            let mut raised: Option<PyErr> = None;
            let mut observer = |info: &IterationInfo| -> bool {
                let go_on = info_dict(py, info)
                    .and_then(|d| cb.call1((d,)))
                    .and_then(|r| Ok(r.is_none() || r.is_truthy()?));
                go_on.unwrap_or_else(|e| {
                    raised = Some(e);
                    false
                })
            };
            let plan = setup.plan_observed(condition, &request, &mut ws, &mut observer);
            if let Some(e) = raised {
                return Err(e);
            }
            plan.py()?
        }
    };
    plan_dict(py, &plan.solution, plan.iterations)
}

/// Plan movements (one per row of `x0s` / entry of `targets`) in parallel in the core.
#[pyfunction]
#[pyo3(signature = (setup, condition, x0s, targets, threads = Threads(0)))]
fn reach_plan_many<'py>(
    py: Python<'py>,
    setup: PyReachSetup,
    condition: &str,
    x0s: PyReadonlyArray2<'py, f64>,
    targets: PyReadonlyArray1<'py, f64>,
    threads: Threads,
) -> PyResult<Bound<'py, PyList>> {
    let setup = setup.inner;
    let condition = Condition::from_name(condition).py()?;
    let x0s: Vec<SVector<f64, 6>> = rows::<6>(&x0s, "x0s")?;
    let targets = targets.as_slice()?;
    if x0s.len() != targets.len() || x0s.len() > MAX_MOVEMENTS {
        return Err(input_error(format!(
            "`x0s` and `targets` must have the same length, at most {MAX_MOVEMENTS}"
        )));
    }
    let requests: Vec<PlanRequest> = x0s
        .into_iter()
        .zip(targets)
        .map(|(x0, &target)| PlanRequest {
            x0,
            target,
            warm_start: None,
        })
        .collect();
    let results = detached(py, || setup.plan_many(condition, &requests, threads.0))?;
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
    out.set_item(
        "settled",
        moves.iter().map(|m| m.settled).collect::<Vec<_>>(),
    )?;
    out.set_item("overshoot", scalar(|m| m.overshoot))?;
    // Position-aware outcome (MODEL.md §5.4): the band, arrival and overshoot if arrived.
    out.set_item("arrival_band", scalar(|m| m.arrival_band))?;
    out.set_item("arrival_time", scalar(|m| m.arrival_time))?;
    out.set_item(
        "arrived",
        moves.iter().map(|m| m.arrived).collect::<Vec<_>>(),
    )?;
    out.set_item("overshoot_arrived", scalar(|m| m.overshoot_arrived))?;
    out.set_item("E_in", scalar(|m| m.e_in))?;
    out.set_item("E_in_pos", scalar(|m| m.e_in_pos))?;
    out.set_item("E_rege", scalar(|m| m.e_rege))?;
    // The loss terms' books (MODEL.md §9): zero for a term that is off.
    out.set_item("E_el", scalar(|m| m.losses.e_el))?;
    out.set_item("E_servo_copper", scalar(|m| m.losses.e_servo_copper))?;
    out.set_item("E_servo_gear", scalar(|m| m.losses.e_servo_gear))?;
    out.set_item("E_servo_driver", scalar(|m| m.losses.e_servo_driver))?;
    out.set_item("E_damper_gear", scalar(|m| m.losses.e_damper_gear))?;
    out.set_item("E_coulomb", scalar(|m| m.losses.e_coulomb))?;
    out.set_item("E_rectifier", scalar(|m| m.losses.e_rectifier))?;
    out.set_item("E_charging", scalar(|m| m.losses.e_charging))?;
    out.set_item("F_s_sq", scalar(|m| m.spring_force_sq))?;
    out.set_item("tau_s_sq", scalar(|m| m.spring_torque_sq))?;
    out.set_item("final_error", scalar(|m| m.final_error))?;
    // What the movement hands the next one (MODEL.md §6.2): its end speeds, rad/s, and
    // the last command jump |u1_{N−1} − u1_{N−2}|, rad.
    out.set_item("qdot_end", scalar(|m| m.qdot_end))?;
    out.set_item("theta1dot_end", scalar(|m| m.theta1dot_end))?;
    out.set_item("theta2dot_end", scalar(|m| m.theta2dot_end))?;
    out.set_item("du1_end", scalar(|m| m.du1_end))?;
    out.set_item("J", scalar(|m| m.cost))?;
    out.set_item("solve_time", scalar(|m| m.solve_ms))?;
    out.set_item(
        "mode",
        moves.iter().map(|m| m.mode.name()).collect::<Vec<_>>(),
    )?;
    out.set_item(
        "replans",
        moves.iter().map(|m| m.replans).collect::<Vec<_>>(),
    )?;
    out.set_item("replan_time_mean", scalar(|m| m.replan_ms_mean))?;
    out.set_item("replan_time_max", scalar(|m| m.replan_ms_max))?;
    out.set_item(
        "replan_iterations_mean",
        scalar(|m| m.replan_iterations_mean),
    )?;
    out.set_item(
        "replan_failures",
        moves.iter().map(|m| m.replan_failures).collect::<Vec<_>>(),
    )?;
    out.set_item(
        "iterations",
        moves.iter().map(|m| m.iterations).collect::<Vec<_>>(),
    )?;
    out.set_item(
        "status",
        moves.iter().map(|m| m.status.name()).collect::<Vec<_>>(),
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
#[pyo3(signature = (setup, condition, targets, threads = Threads(0), control = None))]
fn reach_run<'py>(
    py: Python<'py>,
    setup: PyReachSetup,
    condition: &str,
    targets: PyReadonlyArray2<'py, f64>,
    threads: Threads,
    control: Option<&Bound<'py, PyRunControl>>,
) -> PyResult<Bound<'py, PyList>> {
    let setup = setup.inner;
    let condition = Condition::from_name(condition).py()?;
    let view = targets.as_array();
    if view.len() > MAX_MOVEMENTS {
        return Err(input_error(format!(
            "{} movements: at most {MAX_MOVEMENTS} per run",
            view.len()
        )));
    }
    let targets: Vec<Vec<f64>> = view.rows().into_iter().map(|r| r.to_vec()).collect();
    let control = control.map(|c| c.get().inner.clone());
    let results = detached(py, || {
        run_trials(&setup, condition, &targets, threads.0, control.as_deref())
    })?;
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
