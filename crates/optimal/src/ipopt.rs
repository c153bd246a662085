//! IPOPT through its C interface (`IpStdCInterface.h`), linked dynamically (see
//! build.rs). Checked against the 3.11 and 3.14 headers: the only difference that
//! matters is `Bool`, `int` before 3.14 and C99 `bool` from it (cfg `ipopt_c_bool`).
//!
//! Every callback runs the problem's code inside `catch_unwind`: a panic must not
//! unwind into C. It is kept, the solve stops (the intermediate callback returns
//! false) and [`solve`] raises it again on the caller's side. MUMPS, IPOPT's
//! linear solver, is not thread-safe in 3.11: solves take a process-wide lock.

use crate::OptimalError;
use crate::nlp::{Nlp, OptionValue, Options, Solution, Status, optimality};
use std::ffi::CString;
use std::os::raw::{c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;

#[cfg(ipopt_c_bool)]
type CBool = bool;
#[cfg(not(ipopt_c_bool))]
type CBool = c_int;

#[cfg(ipopt_c_bool)]
fn from_c(b: CBool) -> bool {
    b
}
#[cfg(not(ipopt_c_bool))]
fn from_c(b: CBool) -> bool {
    b != 0
}
#[cfg(ipopt_c_bool)]
fn to_c(b: bool) -> CBool {
    b
}
#[cfg(not(ipopt_c_bool))]
fn to_c(b: bool) -> CBool {
    b as c_int
}

type Index = c_int;
type Number = f64;

#[repr(C)]
struct IpoptProblemInfo {
    _private: [u8; 0],
}
type IpoptProblem = *mut IpoptProblemInfo;

type EvalF = extern "C" fn(Index, *mut Number, CBool, *mut Number, *mut c_void) -> CBool;
type EvalGradF = extern "C" fn(Index, *mut Number, CBool, *mut Number, *mut c_void) -> CBool;
type EvalG = extern "C" fn(Index, *mut Number, CBool, Index, *mut Number, *mut c_void) -> CBool;
type EvalJacG = extern "C" fn(
    Index,
    *mut Number,
    CBool,
    Index,
    Index,
    *mut Index,
    *mut Index,
    *mut Number,
    *mut c_void,
) -> CBool;
type EvalH = extern "C" fn(
    Index,
    *mut Number,
    CBool,
    Number,
    Index,
    *mut Number,
    CBool,
    Index,
    *mut Index,
    *mut Index,
    *mut Number,
    *mut c_void,
) -> CBool;
type IntermediateCb = extern "C" fn(
    Index,
    Index,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Index,
    *mut c_void,
) -> CBool;

unsafe extern "C" {
    fn CreateIpoptProblem(
        n: Index,
        x_l: *mut Number,
        x_u: *mut Number,
        m: Index,
        g_l: *mut Number,
        g_u: *mut Number,
        nele_jac: Index,
        nele_hess: Index,
        index_style: Index,
        eval_f: EvalF,
        eval_g: EvalG,
        eval_grad_f: EvalGradF,
        eval_jac_g: EvalJacG,
        eval_h: EvalH,
    ) -> IpoptProblem;
    fn FreeIpoptProblem(p: IpoptProblem);
    fn AddIpoptStrOption(p: IpoptProblem, keyword: *mut c_char, val: *mut c_char) -> CBool;
    fn AddIpoptNumOption(p: IpoptProblem, keyword: *mut c_char, val: Number) -> CBool;
    fn AddIpoptIntOption(p: IpoptProblem, keyword: *mut c_char, val: c_int) -> CBool;
    fn SetIntermediateCallback(p: IpoptProblem, cb: IntermediateCb) -> CBool;
    fn IpoptSolve(
        p: IpoptProblem,
        x: *mut Number,
        g: *mut Number,
        obj_val: *mut Number,
        mult_g: *mut Number,
        mult_x_l: *mut Number,
        mult_x_u: *mut Number,
        user_data: *mut c_void,
    ) -> c_int;
}

/// What the callbacks see: the problem, and what the solve learns on the way.
struct Context<'a> {
    problem: &'a mut dyn Nlp,
    jacobian: Vec<(usize, usize)>,
    hessian: Option<Vec<(usize, usize)>>,
    iterations: usize,
    panic: Option<Box<dyn std::any::Any + Send>>,
}

/// Runs `f` on the context unless an earlier callback panicked; a panic is kept
/// and the callback reports failure.
fn guarded(user: *mut c_void, f: impl FnOnce(&mut Context) -> bool) -> CBool {
    // SAFETY: `user` is the `&mut Context` that `solve` passed to IpoptSolve, alive
    // for the whole solve; IPOPT calls back on the solving thread, one at a time.
    let ctx = unsafe { &mut *(user as *mut Context) };
    if ctx.panic.is_some() {
        return to_c(false);
    }
    match catch_unwind(AssertUnwindSafe(|| f(ctx))) {
        Ok(ok) => to_c(ok),
        Err(p) => {
            ctx.panic = Some(p);
            to_c(false)
        }
    }
}

fn slice<'a>(p: *mut Number, len: Index) -> &'a [f64] {
    // SAFETY: IPOPT passes arrays of the lengths it was given (n or m).
    if len == 0 {
        &[]
    } else {
        unsafe { std::slice::from_raw_parts(p, len as usize) }
    }
}
fn slice_mut<'a>(p: *mut Number, len: Index) -> &'a mut [f64] {
    if len == 0 {
        &mut []
    } else {
        unsafe { std::slice::from_raw_parts_mut(p, len as usize) }
    }
}

extern "C" fn eval_f(
    n: Index,
    x: *mut Number,
    new_x: CBool,
    obj: *mut Number,
    user: *mut c_void,
) -> CBool {
    guarded(user, |c| {
        match c.problem.objective(slice(x, n), from_c(new_x)) {
            Ok(v) => {
                // SAFETY: one Number IPOPT owns.
                unsafe { *obj = v };
                true
            }
            Err(_) => false,
        }
    })
}

extern "C" fn eval_grad_f(
    n: Index,
    x: *mut Number,
    new_x: CBool,
    grad: *mut Number,
    user: *mut c_void,
) -> CBool {
    guarded(user, |c| {
        c.problem
            .gradient(slice(x, n), from_c(new_x), slice_mut(grad, n))
            .is_ok()
    })
}

extern "C" fn eval_g(
    n: Index,
    x: *mut Number,
    new_x: CBool,
    m: Index,
    g: *mut Number,
    user: *mut c_void,
) -> CBool {
    guarded(user, |c| {
        c.problem
            .constraints(slice(x, n), from_c(new_x), slice_mut(g, m))
            .is_ok()
    })
}

fn structure(pattern: &[(usize, usize)], rows: *mut Index, cols: *mut Index) {
    // SAFETY: arrays of nele entries, the length given at creation.
    let (r, k) = unsafe {
        (
            std::slice::from_raw_parts_mut(rows, pattern.len()),
            std::slice::from_raw_parts_mut(cols, pattern.len()),
        )
    };
    for (i, &(row, col)) in pattern.iter().enumerate() {
        r[i] = row as Index;
        k[i] = col as Index;
    }
}

extern "C" fn eval_jac_g(
    n: Index,
    x: *mut Number,
    new_x: CBool,
    _m: Index,
    nele: Index,
    rows: *mut Index,
    cols: *mut Index,
    values: *mut Number,
    user: *mut c_void,
) -> CBool {
    guarded(user, |c| {
        if values.is_null() {
            structure(&c.jacobian, rows, cols);
            true
        } else {
            c.problem
                .jacobian_values(slice(x, n), from_c(new_x), slice_mut(values, nele))
                .is_ok()
        }
    })
}

extern "C" fn eval_h(
    n: Index,
    x: *mut Number,
    new_x: CBool,
    sigma: Number,
    m: Index,
    lambda: *mut Number,
    _new_lambda: CBool,
    nele: Index,
    rows: *mut Index,
    cols: *mut Index,
    values: *mut Number,
    user: *mut c_void,
) -> CBool {
    guarded(user, |c| {
        let Some(pattern) = &c.hessian else {
            // (Never called with the limited-memory approximation; IPOPT 3.11
            // needs the function all the same.)
            return false;
        };
        if values.is_null() {
            structure(pattern, rows, cols);
            true
        } else {
            c.problem
                .hessian_values(
                    slice(x, n),
                    from_c(new_x),
                    sigma,
                    slice(lambda, m),
                    slice_mut(values, nele),
                )
                .is_ok()
        }
    })
}

extern "C" fn intermediate(
    _alg_mod: Index,
    iter: Index,
    _obj: Number,
    _inf_pr: Number,
    _inf_du: Number,
    _mu: Number,
    _d_norm: Number,
    _reg: Number,
    _alpha_du: Number,
    _alpha_pr: Number,
    _ls: Index,
    user: *mut c_void,
) -> CBool {
    // SAFETY: as in `guarded`.
    let ctx = unsafe { &mut *(user as *mut Context) };
    ctx.iterations = iter.max(0) as usize;
    to_c(ctx.panic.is_none())
}

static SOLVER: Mutex<()> = Mutex::new(());

/// The problem's creation and options, freed on every path.
struct Handle(IpoptProblem);
impl Drop for Handle {
    fn drop(&mut self) {
        // SAFETY: created by CreateIpoptProblem, freed once.
        unsafe { FreeIpoptProblem(self.0) }
    }
}

fn c_string(s: &str) -> Result<CString, OptimalError> {
    CString::new(s).map_err(|_| OptimalError::BadOption {
        name: s.into(),
        value: "a NUL byte".into(),
    })
}

fn set(h: &Handle, name: &str, value: &OptionValue) -> Result<(), OptimalError> {
    let mut key = c_string(name)?.into_bytes_with_nul();
    let key = key.as_mut_ptr() as *mut c_char;
    // SAFETY: NUL-terminated strings that outlive the call; IPOPT copies them.
    let ok = unsafe {
        match value {
            OptionValue::Str(v) => {
                let mut v = c_string(v)?.into_bytes_with_nul();
                AddIpoptStrOption(h.0, key, v.as_mut_ptr() as *mut c_char)
            }
            OptionValue::Num(v) => AddIpoptNumOption(h.0, key, *v),
            OptionValue::Int(v) => AddIpoptIntOption(h.0, key, *v),
        }
    };
    if from_c(ok) {
        Ok(())
    } else {
        let value = match value {
            OptionValue::Str(v) => v.clone(),
            OptionValue::Num(v) => format!("{v:e}"),
            OptionValue::Int(v) => v.to_string(),
        };
        Err(OptimalError::BadOption {
            name: name.into(),
            value,
        })
    }
}

/// Solves `problem` from its initial point.
pub fn solve(problem: &mut dyn Nlp, options: &Options) -> Result<Solution, OptimalError> {
    let (n, m) = (problem.num_variables(), problem.num_constraints());
    if n == 0 || n > Index::MAX as usize || m > Index::MAX as usize {
        return Err(OptimalError::BadProblem(format!(
            "{n} variables and {m} constraints"
        )));
    }
    let (mut x_l, mut x_u) = (vec![0.0; n], vec![0.0; n]);
    let (mut g_l, mut g_u) = (vec![0.0; m], vec![0.0; m]);
    problem.bounds(&mut x_l, &mut x_u);
    problem.constraint_bounds(&mut g_l, &mut g_u);
    let mut x = vec![0.0; n];
    problem.initial_point(&mut x);
    crate::check_problem(&x_l, &x_u, &g_l, &g_u, &x)?;
    let jacobian = problem.jacobian_structure();
    let hessian = problem.hessian_structure();
    for (what, pattern, rows, lower) in [
        ("Jacobian", Some(&jacobian), m, false),
        ("Hessian", hessian.as_ref(), n, true),
    ] {
        if let Some(p) = pattern
            && let Some(&(r, c)) = p
                .iter()
                .find(|&&(r, c)| r >= rows || c >= n || (lower && c > r))
        {
            return Err(OptimalError::BadProblem(format!(
                "the {what}'s entry ({r}, {c}) is outside its {rows} x {n}{}",
                if lower { " lower triangle" } else { "" }
            )));
        }
    }
    if m > 0 && jacobian.is_empty() {
        return Err(OptimalError::BadProblem(format!(
            "{m} constraints and an empty Jacobian"
        )));
    }
    let _lock = SOLVER.lock().unwrap_or_else(|e| e.into_inner());
    let started = std::time::Instant::now();
    // SAFETY: the arrays have the lengths passed; IPOPT copies the bounds.
    let raw = unsafe {
        CreateIpoptProblem(
            n as Index,
            x_l.as_mut_ptr(),
            x_u.as_mut_ptr(),
            m as Index,
            g_l.as_mut_ptr(),
            g_u.as_mut_ptr(),
            jacobian.len() as Index,
            hessian.as_ref().map_or(0, |h| h.len()) as Index,
            0,
            eval_f,
            eval_g,
            eval_grad_f,
            eval_jac_g,
            eval_h,
        )
    };
    if raw.is_null() {
        return Err(OptimalError::BadProblem(
            "IPOPT did not accept the problem's sizes and bounds".into(),
        ));
    }
    let handle = Handle(raw);
    let mut all: Vec<(String, OptionValue)> = vec![
        ("tol".into(), OptionValue::Num(options.tol)),
        (
            "constr_viol_tol".into(),
            OptionValue::Num(options.constr_viol_tol),
        ),
        (
            "max_iter".into(),
            OptionValue::Int(options.max_iter.min(i32::MAX as usize) as i32),
        ),
        ("print_level".into(), OptionValue::Int(options.print_level)),
        ("sb".into(), OptionValue::Str("yes".into())),
    ];
    if hessian.is_none() {
        all.push((
            "hessian_approximation".into(),
            OptionValue::Str("limited-memory".into()),
        ));
    }
    let warm = problem
        .initial_multipliers()
        .filter(|(l, zl, zu)| l.len() == m && zl.len() == n && zu.len() == n);
    if warm.is_some() {
        for (name, v) in [
            ("mu_init", 1e-6),
            ("warm_start_bound_push", 1e-9),
            ("warm_start_bound_frac", 1e-9),
            ("warm_start_slack_bound_push", 1e-9),
            ("warm_start_slack_bound_frac", 1e-9),
            ("warm_start_mult_bound_push", 1e-9),
        ] {
            all.push((name.into(), OptionValue::Num(v)));
        }
        all.push((
            "warm_start_init_point".into(),
            OptionValue::Str("yes".into()),
        ));
    }
    all.extend(options.extra.iter().cloned());
    for (name, value) in &all {
        set(&handle, name, value)?;
    }
    // SAFETY: a valid problem and a callback of the declared type.
    unsafe { SetIntermediateCallback(handle.0, intermediate) };
    let mut ctx = Context {
        problem,
        jacobian,
        hessian,
        iterations: 0,
        panic: None,
    };
    let (mut g, mut obj) = (vec![0.0; m], f64::NAN);
    let (mut lambda, mut z_l, mut z_u) =
        warm.unwrap_or_else(|| (vec![0.0; m], vec![0.0; n], vec![0.0; n]));
    // SAFETY: the arrays have lengths n and m; `ctx` outlives the call.
    let code = unsafe {
        IpoptSolve(
            handle.0,
            x.as_mut_ptr(),
            g.as_mut_ptr(),
            &mut obj,
            lambda.as_mut_ptr(),
            z_l.as_mut_ptr(),
            z_u.as_mut_ptr(),
            &mut ctx as *mut Context as *mut c_void,
        )
    };
    drop(handle);
    let solve_s = started.elapsed().as_secs_f64();
    if let Some(p) = ctx.panic.take() {
        std::panic::resume_unwind(p);
    }
    let status = Status::from_code(code);
    let (kkt_residual, max_violation, g_at_x) = optimality(ctx.problem, &x, &lambda, &z_l, &z_u);
    Ok(Solution {
        status,
        x,
        objective: obj,
        g: if g_at_x.iter().all(|v| v.is_finite()) {
            g_at_x
        } else {
            g
        },
        lambda,
        z_l,
        z_u,
        iterations: ctx.iterations,
        kkt_residual,
        max_violation,
        solve_s,
    })
}
