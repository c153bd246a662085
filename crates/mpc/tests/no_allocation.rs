//! After setup, a control step allocates nothing of its own: the only heap
//! allocations left are inside Clarabel's `solve` (its timers), the same number as a
//! bare re-solve of any QP. Counted with a global allocator in this test binary,
//! per thread: the test harness's own threads allocate too (a count of all
//! threads once read 5 against 1 in a clean CI run).

use motodyn_control::prediction::Prediction;
use motodyn_control::settings::MpcSettings;
use motodyn_linearize::trim::{TrimOptions, steady_turn};
use motodyn_model::scenario::Scenario;
use motodyn_model::{Params, S3};
use motodyn_mpc::mpc::Mpc;
use motodyn_mpc::qp::{MpcQp, QpData, QpForm, QpShape, SoftRow};
use nalgebra::{DMatrix, DVector};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// This thread's allocations (const-initialized, no destructor: touching
    /// it never allocates).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count(f: impl FnOnce()) -> usize {
    let before = allocations();
    f();
    allocations() - before
}

/// Allocations of a bare re-solve: a small QP through the same path.
fn bare_resolve() -> usize {
    let shape = QpShape {
        nx: 2,
        nu: 1,
        n: 10,
        n_soft: 1,
        n_out: 0,
        rate_limited: vec![false],
        soft_masks: vec![vec![true, true]],
        soft_sides: vec![(true, true)],
        output_masks: vec![],
        weighted: vec![true, true],
        x_scale: vec![1.0, 1.0],
        u_scale: vec![1.0],
        tol: 1e-8,
        refine: true,
        form: QpForm::Condensed,
    };
    let d = QpData {
        ad: DMatrix::from_row_slice(2, 2, &[1.0, 0.1, -0.05, 0.98]),
        bd: DMatrix::from_row_slice(2, 1, &[0.005, 0.1]),
        cd: DVector::zeros(2),
        x0: DVector::from_row_slice(&[1.0, 0.0]),
        q: vec![1.0, 0.1],
        x_ref: vec![0.0, 0.0],
        outputs: vec![],
        r: vec![0.01],
        u_ref: vec![0.0],
        rd: vec![0.0],
        u_prev: vec![0.0],
        u_lo: vec![-1.0],
        u_hi: vec![1.0],
        rate: vec![],
        soft: vec![SoftRow {
            g: vec![1.0, 0.0],
            lo: -10.0,
            hi: 10.0,
            scale: 1.0,
        }],
        rho1: 1.0,
        rho2: 1.0,
    };
    let mut qp = MpcQp::new(shape, &d).unwrap();
    qp.solve(&d).unwrap();
    count(|| {
        qp.solve(&d).unwrap();
    })
}

#[test]
fn a_control_step_allocates_nothing_beyond_clarabels_solve() {
    let clarabel = bare_resolve();
    assert!(
        clarabel <= 4,
        "a bare Clarabel re-solve allocated {clarabel} times"
    );
    let s = Scenario::reference();
    let bike = S3::new(Params::default()).unwrap();
    let t = steady_turn(&bike, 40.0, s.turn.roll, &TrimOptions::default()).unwrap();
    let pred = Prediction::new(bike, &s, t.reference());
    let mut settings = MpcSettings::default();
    settings.solver.form = QpForm::Condensed;
    let mut mpc = Mpc::new(settings, pred);
    mpc.step(&t.x, 0.0, -300.0).unwrap(); // setup
    for demand in [-300.0, -310.0, 0.0] {
        let n = count(|| {
            mpc.step(&t.x, 0.0, demand).unwrap();
        });
        println!("step allocations {n}, bare re-solve {clarabel}");
        assert_eq!(n, clarabel, "demand {demand}");
    }
}
