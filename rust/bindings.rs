//! pyo3 wrappers only: numpy in and out, shapes and finiteness checked, the GIL released around every
//! kernel, and Rust errors (or, defensively, panics) turned into Python exceptions.

use crate::aero::{AeroError, AeroSystem, Flow, WakeSolver};
use crate::fmm;
use crate::kernel;
use crate::lattice::{Plate, Pose};
use crate::wake::Wake;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Run `f` without the GIL; a panic becomes RuntimeError instead of crossing into Python. `f` runs
/// on a worker of rayon's pool (`rayon::scope`), so its parallel loops start there instead of each
/// being injected from outside and waking the workers anew: one FMM call has dozens of such loops
/// (tree levels, passes), and this took 13 % off the two-harvester whole-wake run.
fn detached<T: Send, F: FnOnce() -> T + Send>(py: Python<'_>, f: F) -> PyResult<T> {
    py.detach(|| rayon::scope(|_| catch_unwind(AssertUnwindSafe(f))))
        .map_err(|_| {
            PyRuntimeError::new_err("internal error in the aeroharvest core (please report)")
        })
}

/// Run `f` holding the GIL (short calls); a panic becomes RuntimeError instead of crossing into Python.
fn guarded<T, F: FnOnce() -> PyResult<T>>(f: F) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(PyRuntimeError::new_err(
            "internal error in the aeroharvest core (please report)",
        ))
    })
}

/// Largest |coordinate|, length or speed the aerodynamic core takes: squares and products of a few
/// such numbers stay far inside the double range.
const MAX_MAGNITUDE: f64 = 1e100;

/// Most panels per plate (as `aeroharvest.layout.MAX_PANELS`), and most circulations K(N + 1) in all:
/// the influence matrix is (K(N + 1))² doubles, 3.2 GB at the limit (6.4 GB at the peak of an
/// evaluation, which copies it into the LU solver's column-major matrix).
const MAX_PANELS: usize = 1000;
const MAX_BOUND: usize = 20_000;

fn within(name: &str, xs: &[f64], lo: f64) -> PyResult<()> {
    if let Some(i) = xs
        .iter()
        .position(|x| !(x.abs() <= MAX_MAGNITUDE && x.abs() >= lo))
    {
        return Err(PyValueError::new_err(format!(
            "{name}: entry {i} = {:e} is outside the range the core takes (|x| in [{lo:e}, {MAX_MAGNITUDE:e}])",
            xs[i]
        )));
    }
    Ok(())
}

fn all_finite(name: &str, xs: &[f64]) -> PyResult<()> {
    if let Some(i) = xs.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: entry {i} is not finite ({})",
            xs[i]
        )));
    }
    Ok(())
}

fn finite_scalar(name: &str, x: f64) -> PyResult<()> {
    if !x.is_finite() {
        return Err(PyValueError::new_err(format!(
            "{name} must be finite, got {x}"
        )));
    }
    Ok(())
}

fn nonneg(name: &str, x: f64) -> PyResult<()> {
    finite_scalar(name, x)?;
    if x < 0.0 {
        return Err(PyValueError::new_err(format!(
            "{name} must be >= 0, got {x}"
        )));
    }
    Ok(())
}

/// An (n, cols) array as `cols` contiguous columns, checked for shape and finiteness.
fn columns(name: &str, a: &PyReadonlyArray2<'_, f64>, cols: usize) -> PyResult<Vec<Vec<f64>>> {
    let v = a.as_array();
    if v.ncols() != cols {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (n, {cols}), got ({}, {})",
            v.nrows(),
            v.ncols()
        )));
    }
    let out: Vec<Vec<f64>> = (0..cols).map(|c| v.column(c).to_vec()).collect();
    for (c, col) in out.iter().enumerate() {
        all_finite(&format!("{name}[:, {c}]"), col)?;
    }
    Ok(out)
}

fn vector(name: &str, a: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    let v = a.as_array().to_vec();
    all_finite(name, &v)?;
    Ok(v)
}

fn interleave<'py>(
    py: Python<'py>,
    u: Vec<f64>,
    v: Vec<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = u.len();
    let mut out = Vec::with_capacity(2 * n);
    for i in 0..n {
        out.push(u[i]);
        out.push(v[i]);
    }
    out.into_pyarray(py).reshape([n, 2])
}

/// Which summation a kernel call uses.
#[derive(Clone, Copy, PartialEq)]
enum Method {
    Auto,
    Direct,
    Fmm,
}

fn method_from(method: &str, tol: f64) -> PyResult<Method> {
    let m = match method {
        "auto" => Method::Auto,
        "direct" => Method::Direct,
        "fmm" => Method::Fmm,
        _ => {
            return Err(PyValueError::new_err(format!(
                "method must be 'auto', 'direct' or 'fmm', got {method:?}"
            )))
        }
    };
    // NaN fails both comparisons and is rejected too.
    if !(TOL_LO..=TOL_HI).contains(&tol) {
        return Err(PyValueError::new_err(format!(
            "tol must be a relative tolerance in [{TOL_LO:e}, {TOL_HI:e}], got {tol}"
        )));
    }
    Ok(m)
}

/// The range of `tol` accepted from Python (the FMM's order covers it, see fmm::order_for_tol).
const TOL_LO: f64 = 1e-13;
const TOL_HI: f64 = 1e-6;

/// Coordinates and δ of a kernel call within ±MAX_MAGNITUDE: beyond it squared distances overflow
/// (±1e308 gave NaN). The public functions (aeroharvest.kernels) pass clouds within 2⁶⁴ m, in a
/// power-of-two unit when needed.
fn lengths_in_range(arrays: &[(&str, &[Vec<f64>])], delta: f64) -> PyResult<()> {
    for (name, cols) in arrays {
        for (c, col) in cols.iter().enumerate() {
            within(&format!("{name}[:, {c}]"), col, 0.0)?;
        }
    }
    within("delta", &[delta], 0.0)
}

/// δ as the kernels take it: a δ whose square is subnormal (δ < 2⁻⁵¹¹ ≈ 1.5e-154 in the call's unit)
/// is 0. Its square had made Γ/δ² overflow for a coincident pair (a vortex and itself, a target on a
/// source), whose term is 0 (Δx = Δy = 0): 0·∞ = NaN; it changes any other term by δ²/r², below
/// round-off unless the pair is nearer than ~1.4e-146, where δ² has lost its precision anyway.
fn kernel_delta(delta: f64) -> f64 {
    if delta * delta < f64::MIN_POSITIVE {
        0.0
    } else {
        delta
    }
}

/// Velocity (M, 2) induced at `targets` (M, 2) by point vortices at `sources` (N, 2) of circulation
/// `gamma` (N,), clockwise positive, with Krasny core `delta` (m). `method` is "direct", "fmm" (fast
/// multipole, max error ≤ tol·S with S the largest sum of the terms' sizes at a target; tol·max|u|
/// where the field does not cancel: aeroharvest.kernels says more) or "auto" (direct where it is
/// the cheaper by the measured crossover).
#[pyfunction]
#[pyo3(signature = (targets, sources, gamma, delta=0.0, method="auto", tol=1e-10))]
fn induced_velocity<'py>(
    py: Python<'py>,
    targets: PyReadonlyArray2<'py, f64>,
    sources: PyReadonlyArray2<'py, f64>,
    gamma: PyReadonlyArray1<'py, f64>,
    delta: f64,
    method: &str,
    tol: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    nonneg("delta", delta)?;
    let method = method_from(method, tol)?;
    let t = columns("targets", &targets, 2)?;
    let s = columns("sources", &sources, 2)?;
    let g = vector("gamma", &gamma)?;
    lengths_in_range(&[("targets", &t), ("sources", &s)], delta)?;
    let delta = kernel_delta(delta);
    if g.len() != s[0].len() {
        return Err(PyValueError::new_err(format!(
            "gamma has length {} but sources has {} rows",
            g.len(),
            s[0].len()
        )));
    }
    let m = t[0].len();
    let (u, v) = detached(py, || {
        let (mut u, mut v) = (vec![0.0; m], vec![0.0; m]);
        let use_fmm = match method {
            Method::Direct => false,
            Method::Fmm => true,
            Method::Auto => fmm::auto_uses_fmm(
                m,
                g.len(),
                delta,
                tol,
                fmm::extent(&[&t[0], &s[0]], &[&t[1], &s[1]]),
            ),
        };
        if use_fmm {
            fmm::induced_velocity_fmm(&t[0], &t[1], &s[0], &s[1], &g, delta, tol, &mut u, &mut v);
        } else {
            kernel::induced_velocity(&t[0], &t[1], &s[0], &s[1], &g, delta, &mut u, &mut v);
        }
        (u, v)
    })?;
    interleave(py, u, v)
}

/// Self-induced velocity (N, 2) of point vortices at `points` (N, 2), without the self-term.
/// `method` and `tol` as for `induced_velocity`.
#[pyfunction]
#[pyo3(signature = (points, gamma, delta=0.0, method="auto", tol=1e-10))]
fn self_induced_velocity<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    gamma: PyReadonlyArray1<'py, f64>,
    delta: f64,
    method: &str,
    tol: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    nonneg("delta", delta)?;
    let method = method_from(method, tol)?;
    let p = columns("points", &points, 2)?;
    let g = vector("gamma", &gamma)?;
    lengths_in_range(&[("points", &p)], delta)?;
    let delta = kernel_delta(delta);
    if g.len() != p[0].len() {
        return Err(PyValueError::new_err(format!(
            "gamma has length {} but points has {} rows",
            g.len(),
            p[0].len()
        )));
    }
    let n = g.len();
    let (u, v) = detached(py, || {
        let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
        let use_fmm = match method {
            Method::Direct => false,
            Method::Fmm => true,
            Method::Auto => fmm::auto_uses_fmm(n, n, delta, tol, fmm::extent(&[&p[0]], &[&p[1]])),
        };
        if use_fmm {
            fmm::self_induced_velocity_fmm(&p[0], &p[1], &g, delta, tol, &mut u, &mut v);
        } else {
            kernel::self_induced_velocity(&p[0], &p[1], &g, delta, &mut u, &mut v);
        }
        (u, v)
    })?;
    interleave(py, u, v)
}

fn aero_err(e: AeroError) -> PyErr {
    match e {
        AeroError::Singular => {
            PyRuntimeError::new_err("the influence matrix is singular (plates coincide?)")
        }
        AeroError::Shape(s) => PyValueError::new_err(s),
    }
}

fn poses_from(name: &str, a: &PyReadonlyArray2<'_, f64>, k: usize) -> PyResult<Vec<Pose>> {
    // Finite only: a diverging coupling iteration passes huge trial poses, whose NaN loads the
    // simulator diagnoses (touching plates, no convergence).
    let c = columns(name, a, 4)?;
    if c[0].len() != k {
        return Err(PyValueError::new_err(format!(
            "{name} must have {k} rows (one per plate), got {}",
            c[0].len()
        )));
    }
    Ok((0..k)
        .map(|i| Pose {
            h: c[0][i],
            theta: c[1][i],
            hdot: c[2][i],
            thetadot: c[3][i],
        })
        .collect())
}

/// (lift, moment) per plate, as returned to Python.
type Loads<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The aerodynamic state of K plates and their wakes, kept in Rust between steps.
///
/// Poses are arrays (K, 4) of [h (m, down), θ (rad, nose-up), ḣ (m/s), θ̇ (rad/s)].
#[pyclass(module = "aeroharvest._core")]
struct AeroCore {
    sys: AeroSystem,
}

#[pymethods]
impl AeroCore {
    /// `b`, `a`, `x_ref`, `y_ref` are per plate (semichord in m, reference-point parameter a, rest
    /// position of the reference point in m); `panels` elements per plate.
    #[new]
    #[pyo3(signature = (b, a, x_ref, y_ref, panels, u_inf, rho, delta_plate, delta_wake, poses,
                        wake_solver="auto", wake_tol=1e-10, wake_cutoff=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        b: PyReadonlyArray1<'_, f64>,
        a: PyReadonlyArray1<'_, f64>,
        x_ref: PyReadonlyArray1<'_, f64>,
        y_ref: PyReadonlyArray1<'_, f64>,
        panels: usize,
        u_inf: f64,
        rho: f64,
        delta_plate: f64,
        delta_wake: f64,
        poses: PyReadonlyArray2<'_, f64>,
        wake_solver: &str,
        wake_tol: f64,
        wake_cutoff: Option<f64>,
    ) -> PyResult<Self> {
        let (b, a, xr, yr) = (
            vector("b", &b)?,
            vector("a", &a)?,
            vector("x_ref", &x_ref)?,
            vector("y_ref", &y_ref)?,
        );
        let k = b.len();
        if k == 0 || a.len() != k || xr.len() != k || yr.len() != k {
            return Err(PyValueError::new_err(
                "b, a, x_ref and y_ref must have one entry per plate (at least one)",
            ));
        }
        if !(1..=MAX_PANELS).contains(&panels) {
            return Err(PyValueError::new_err(format!(
                "panels must be in [1, {MAX_PANELS}], got {panels}"
            )));
        }
        if k * (panels + 1) > MAX_BOUND {
            return Err(PyValueError::new_err(format!(
                "{k} plates of {panels} panels make {} circulations (bound and shed); at most {MAX_BOUND}",
                k * (panels + 1)
            )));
        }
        if let Some(i) = b.iter().position(|&x| x <= 0.0) {
            return Err(PyValueError::new_err(format!(
                "b[{i}] must be > 0, got {}",
                b[i]
            )));
        }
        within("b", &b, 1.0 / MAX_MAGNITUDE)?;
        // a: the reference point in semichords from mid-chord, on the plate (MODEL.md).
        if let Some(i) = a.iter().position(|x| !(-1.0..=1.0).contains(x)) {
            return Err(PyValueError::new_err(format!(
                "a[{i}] must be in [-1, 1] (semichords from mid-chord), got {}",
                a[i]
            )));
        }
        within("x_ref", &xr, 0.0)?;
        within("y_ref", &yr, 0.0)?;
        finite_scalar("u_inf", u_inf)?;
        if u_inf <= 0.0 {
            return Err(PyValueError::new_err(format!(
                "u_inf must be > 0, got {u_inf}"
            )));
        }
        finite_scalar("rho", rho)?;
        if rho <= 0.0 {
            return Err(PyValueError::new_err(format!("rho must be > 0, got {rho}")));
        }
        nonneg("delta_plate", delta_plate)?;
        nonneg("delta_wake", delta_wake)?;
        // after the checks that name what is wrong with a NaN or a sign
        for (name, x) in [
            ("u_inf", u_inf),
            ("rho", rho),
            ("delta_plate", delta_plate),
            ("delta_wake", delta_wake),
        ] {
            within(name, &[x], 0.0)?;
        }
        let poses = poses_from("poses", &poses, k)?;
        let plates = (0..k)
            .map(|i| Plate::new(b[i], a[i], panels, xr[i], yr[i]))
            .collect();
        let solver = match wake_solver {
            "auto" => WakeSolver::Auto,
            "direct" => WakeSolver::Direct,
            "fmm" => WakeSolver::Fmm,
            other => {
                return Err(PyValueError::new_err(format!(
                    "wake_solver must be 'auto', 'direct' or 'fmm', got {other:?}"
                )))
            }
        };
        // NaN fails both comparisons and is rejected too.
        if !(TOL_LO..=TOL_HI).contains(&wake_tol) {
            return Err(PyValueError::new_err(format!(
                "wake_tol must be in [{TOL_LO:e}, {TOL_HI:e}], got {wake_tol}"
            )));
        }
        if let Some(c) = wake_cutoff {
            if !(c.is_finite() && c > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "wake_cutoff must be a distance > 0 (m), got {c}"
                )));
            }
        }
        let flow = Flow {
            u_inf,
            rho,
            delta_plate,
            delta_wake,
            solver,
            tol: wake_tol,
            cutoff: wake_cutoff,
        };
        let sys = guarded(|| AeroSystem::new(plates, flow, poses).map_err(aero_err))?;
        Ok(AeroCore { sys })
    }

    /// Solve circulations and loads at t_n + `tau` for trial `poses`; returns (lift, moment), each (K,),
    /// in N/m and N m/m. The committed state is not changed.
    fn evaluate<'py>(
        &mut self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        tau: f64,
    ) -> PyResult<Loads<'py>> {
        finite_scalar("tau", tau)?;
        if tau <= 0.0 {
            return Err(PyValueError::new_err(format!("tau must be > 0, got {tau}")));
        }
        let poses = poses_from("poses", &poses, self.sys.plates.len())?;
        let sys = &mut self.sys;
        let (l, m) = detached(py, || {
            sys.evaluate(&poses, tau)
                .map(|e| (e.lift.clone(), e.moment.clone()))
        })?
        .map_err(aero_err)?;
        Ok((l.into_pyarray(py), m.into_pyarray(py)))
    }

    /// Make the last evaluation the new time level and shed its vortices.
    fn commit(&mut self) -> PyResult<()> {
        guarded(|| self.sys.commit().map_err(aero_err))
    }

    /// Convect the wake over `dt` (s) with the velocities at t_n (explicit Euler).
    fn convect(&mut self, py: Python<'_>, dt: f64) -> PyResult<()> {
        finite_scalar("dt", dt)?;
        if dt <= 0.0 {
            return Err(PyValueError::new_err(format!("dt must be > 0, got {dt}")));
        }
        let sys = &mut self.sys;
        detached(py, || sys.convect(dt))
    }

    /// Number of committed time levels.
    #[getter]
    fn step(&self) -> u32 {
        self.sys.step
    }

    #[getter]
    fn wake_size(&self) -> usize {
        self.sys.wake.len()
    }

    /// Bound circulations at t_n, plate after plate (m²/s).
    fn bound_gamma<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.sys.gamma_prev.clone().into_pyarray(py)
    }

    /// Total bound circulation of each plate at t_n (m²/s).
    fn bound_circulation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.sys.bound_circulation().into_pyarray(py)
    }

    /// Total circulation of each plate's wake, its far vortex included (m²/s).
    fn wake_circulation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        (0..self.sys.plates.len())
            .map(|p| self.sys.wake.circulation_of(p as u32) + self.sys.far[p].2)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Circulation merged into each plate's far vortex (m²/s; zeros without a cutoff).
    fn far_circulation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.sys
            .far
            .iter()
            .map(|f| f.2)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Set the far vortices' circulations (restart from a checkpoint).
    fn set_far_circulation(&mut self, gamma: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let g = vector("gamma", &gamma)?;
        if g.len() != self.sys.far.len() {
            return Err(PyValueError::new_err(format!(
                "gamma must have {} entries",
                self.sys.far.len()
            )));
        }
        within("gamma", &g, 0.0)?; // as restore's circulations
        if self.sys.flow.cutoff.is_none() && g.iter().any(|&x| x != 0.0) {
            return Err(PyValueError::new_err(
                "gamma must be zeros: this core has no far-wake cutoff, so no far vortices",
            ));
        }
        for (f, gi) in self.sys.far.iter_mut().zip(g) {
            f.2 = gi;
        }
        self.sys.far_changed();
        Ok(())
    }

    /// The wake as (x, y, gamma, plate, step) arrays (a copy).
    #[allow(clippy::type_complexity)]
    fn wake<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray1<u32>>,
    ) {
        let w = &self.sys.wake;
        (
            w.x.clone().into_pyarray(py),
            w.y.clone().into_pyarray(py),
            w.gamma.clone().into_pyarray(py),
            w.plate.clone().into_pyarray(py),
            w.step.clone().into_pyarray(py),
        )
    }

    /// The committed poses (K, 4) at t_n.
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let k = self.sys.poses_prev.len();
        let flat: Vec<f64> = self
            .sys
            .poses_prev
            .iter()
            .flat_map(|p| [p.h, p.theta, p.hdot, p.thetadot])
            .collect();
        flat.into_pyarray(py).reshape([k, 4])
    }

    /// Replace the committed state (restart from a checkpoint).
    #[allow(clippy::too_many_arguments)]
    fn restore(
        &mut self,
        wake_x: PyReadonlyArray1<'_, f64>,
        wake_y: PyReadonlyArray1<'_, f64>,
        wake_gamma: PyReadonlyArray1<'_, f64>,
        wake_plate: PyReadonlyArray1<'_, u32>,
        wake_step: PyReadonlyArray1<'_, u32>,
        gamma: PyReadonlyArray1<'_, f64>,
        poses: PyReadonlyArray2<'_, f64>,
        step: u32,
    ) -> PyResult<()> {
        let (x, y, g) = (
            vector("wake_x", &wake_x)?,
            vector("wake_y", &wake_y)?,
            vector("wake_gamma", &wake_gamma)?,
        );
        let plate = wake_plate.as_array().to_vec();
        let wstep = wake_step.as_array().to_vec();
        let m = x.len();
        if y.len() != m || g.len() != m || plate.len() != m || wstep.len() != m {
            return Err(PyValueError::new_err(
                "wake_x, wake_y, wake_gamma, wake_plate and wake_step must have one length",
            ));
        }
        let k = self.sys.plates.len();
        if let Some(i) = plate.iter().position(|&p| p as usize >= k) {
            return Err(PyValueError::new_err(format!(
                "wake_plate[{i}] = {} but there are {k} plates",
                plate[i]
            )));
        }
        within("wake_x", &x, 0.0)?;
        within("wake_y", &y, 0.0)?;
        within("wake_gamma", &g, 0.0)?;
        let gamma = vector("gamma", &gamma)?;
        within("gamma", &gamma, 0.0)?;
        let poses = poses_from("poses", &poses, k)?;
        let sys = &mut self.sys;
        guarded(|| {
            sys.restore(Wake::from_parts(x, y, g, plate, wstep), gamma, poses, step)
                .map_err(aero_err)
        })
    }

    /// Influence matrix (S, S), S = K(N+1), at trial `poses` and time offset `tau` (for checks).
    fn influence_matrix<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        tau: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        finite_scalar("tau", tau)?;
        if tau <= 0.0 {
            return Err(PyValueError::new_err(format!("tau must be > 0, got {tau}")));
        }
        let poses = poses_from("poses", &poses, self.sys.plates.len())?;
        let sys = &self.sys;
        let (size, a) = detached(py, || sys.influence_matrix(&poses, tau))?;
        a.into_pyarray(py).reshape([size, size])
    }

    /// Smallest distance (m) between two plates at `poses`, and the pair (i, j).
    fn min_plate_distance(
        &self,
        poses: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<(f64, usize, usize)> {
        let poses = poses_from("poses", &poses, self.sys.plates.len())?;
        guarded(|| Ok(self.sys.min_plate_distance(&poses)))
    }
}

/// The SIMD path the direct kernel dispatches to on this CPU ("avx512", "avx2", "scalar", …).
#[pyfunction]
fn simd_level() -> &'static str {
    kernel::simd_level()
}

/// Number of threads rayon uses (RAYON_NUM_THREADS, else the core count).
#[pyfunction]
fn thread_count() -> usize {
    rayon::current_num_threads()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(induced_velocity, m)?)?;
    m.add_function(wrap_pyfunction!(self_induced_velocity, m)?)?;
    m.add_function(wrap_pyfunction!(thread_count, m)?)?;
    m.add_function(wrap_pyfunction!(simd_level, m)?)?;
    m.add_class::<AeroCore>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("FMM_AUTO_CROSSOVER", fmm::AUTO_CROSSOVER)?;
    m.add("FMM_AUTO_CROSSOVER_CORE", fmm::AUTO_CROSSOVER_CORE)?;
    Ok(())
}
