//! Raw FFI declarations of Ipopt's C interface (`IpStdCInterface.h`):
//! `Number` = `f64`, `Index` = `Int` = `i32`; `Bool` is `i32` up to Ipopt
//! 3.13 (Debian's 3.11) and C `bool` from 3.14 on, chosen at build time
//! from the version linked ([`IPOPT_VERSION`]); option keywords are
//! non-const `char*`. Use the safe wrapper in `recede-ipopt` instead of
//! these.

#![allow(non_camel_case_types)]

use std::ffi::{c_char, c_void};

/// Ipopt's floating-point type.
pub type Number = f64;
/// Ipopt's index type.
pub type Index = i32;
/// Ipopt's integer type.
pub type Int = i32;
/// Ipopt's C boolean before 3.14: `int`.
#[cfg(not(ipopt_c_bool))]
mod boolean {
    /// Ipopt's C boolean: `int` before 3.14.
    pub type Bool = i32;
    /// Ipopt's true.
    pub const TRUE: Bool = 1;
    /// Ipopt's false.
    pub const FALSE: Bool = 0;
}
/// Ipopt's C boolean from 3.14 on: C `bool`.
#[cfg(ipopt_c_bool)]
mod boolean {
    /// Ipopt's C boolean: C `bool` from 3.14 on.
    pub type Bool = bool;
    /// Ipopt's true.
    pub const TRUE: Bool = true;
    /// Ipopt's false.
    pub const FALSE: Bool = false;
}
pub use boolean::{Bool, FALSE, TRUE};

/// The version of the Ipopt this crate was built against (pkg-config's, or
/// `RECEDE_IPOPT_VERSION` with `RECEDE_IPOPT_LIB_DIR`).
pub const IPOPT_VERSION: &str = env!("RECEDE_IPOPT_LINKED_VERSION");
/// Opaque user data passed through to the callbacks.
pub type UserDataPtr = *mut c_void;

/// Opaque problem object.
#[repr(C)]
pub struct IpoptProblemInfo {
    _private: [u8; 0],
}

/// Pointer to a problem object.
pub type IpoptProblem = *mut IpoptProblemInfo;

/// Objective callback.
pub type Eval_F_CB = extern "C" fn(
    n: Index,
    x: *mut Number,
    new_x: Bool,
    obj_value: *mut Number,
    user_data: UserDataPtr,
) -> Bool;
/// Gradient callback.
pub type Eval_Grad_F_CB = extern "C" fn(
    n: Index,
    x: *mut Number,
    new_x: Bool,
    grad_f: *mut Number,
    user_data: UserDataPtr,
) -> Bool;
/// Constraints callback.
pub type Eval_G_CB = extern "C" fn(
    n: Index,
    x: *mut Number,
    new_x: Bool,
    m: Index,
    g: *mut Number,
    user_data: UserDataPtr,
) -> Bool;
/// Jacobian callback: structure when `values` is null, values otherwise.
pub type Eval_Jac_G_CB = extern "C" fn(
    n: Index,
    x: *mut Number,
    new_x: Bool,
    m: Index,
    nele_jac: Index,
    i_row: *mut Index,
    j_col: *mut Index,
    values: *mut Number,
    user_data: UserDataPtr,
) -> Bool;
/// Lagrangian Hessian callback: structure when `values` is null.
pub type Eval_H_CB = extern "C" fn(
    n: Index,
    x: *mut Number,
    new_x: Bool,
    obj_factor: Number,
    m: Index,
    lambda: *mut Number,
    new_lambda: Bool,
    nele_hess: Index,
    i_row: *mut Index,
    j_col: *mut Index,
    values: *mut Number,
    user_data: UserDataPtr,
) -> Bool;
/// Called once per iteration; returning `FALSE` stops the solve.
pub type Intermediate_CB = extern "C" fn(
    alg_mod: Index,
    iter_count: Index,
    obj_value: Number,
    inf_pr: Number,
    inf_du: Number,
    mu: Number,
    d_norm: Number,
    regularization_size: Number,
    alpha_du: Number,
    alpha_pr: Number,
    ls_trials: Index,
    user_data: UserDataPtr,
) -> Bool;

/// `enum ApplicationReturnStatus` of `IpReturnCodes_inc.h`.
pub mod status {
    #![allow(missing_docs)]
    pub const SOLVE_SUCCEEDED: i32 = 0;
    pub const SOLVED_TO_ACCEPTABLE_LEVEL: i32 = 1;
    pub const INFEASIBLE_PROBLEM_DETECTED: i32 = 2;
    pub const SEARCH_DIRECTION_BECOMES_TOO_SMALL: i32 = 3;
    pub const DIVERGING_ITERATES: i32 = 4;
    pub const USER_REQUESTED_STOP: i32 = 5;
    pub const FEASIBLE_POINT_FOUND: i32 = 6;
    pub const MAXIMUM_ITERATIONS_EXCEEDED: i32 = -1;
    pub const RESTORATION_FAILED: i32 = -2;
    pub const ERROR_IN_STEP_COMPUTATION: i32 = -3;
    pub const MAXIMUM_CPUTIME_EXCEEDED: i32 = -4;
    pub const NOT_ENOUGH_DEGREES_OF_FREEDOM: i32 = -10;
    pub const INVALID_PROBLEM_DEFINITION: i32 = -11;
    pub const INVALID_OPTION: i32 = -12;
    pub const INVALID_NUMBER_DETECTED: i32 = -13;
    pub const UNRECOVERABLE_EXCEPTION: i32 = -100;
    pub const NONIPOPT_EXCEPTION_THROWN: i32 = -101;
    pub const INSUFFICIENT_MEMORY: i32 = -102;
    pub const INTERNAL_ERROR: i32 = -199;
}

unsafe extern "C" {
    /// Creates a problem; bounds are copied. Null on bad input.
    pub fn CreateIpoptProblem(
        n: Index,
        x_l: *mut Number,
        x_u: *mut Number,
        m: Index,
        g_l: *mut Number,
        g_u: *mut Number,
        nele_jac: Index,
        nele_hess: Index,
        index_style: Index,
        eval_f: Eval_F_CB,
        eval_g: Eval_G_CB,
        eval_grad_f: Eval_Grad_F_CB,
        eval_jac_g: Eval_Jac_G_CB,
        eval_h: Eval_H_CB,
    ) -> IpoptProblem;
    /// Frees a problem.
    pub fn FreeIpoptProblem(problem: IpoptProblem);
    /// Sets a string option; `FALSE` if the name or value is invalid.
    pub fn AddIpoptStrOption(problem: IpoptProblem, keyword: *mut c_char, val: *mut c_char)
    -> Bool;
    /// Sets a numeric option.
    pub fn AddIpoptNumOption(problem: IpoptProblem, keyword: *mut c_char, val: Number) -> Bool;
    /// Sets an integer option.
    pub fn AddIpoptIntOption(problem: IpoptProblem, keyword: *mut c_char, val: Int) -> Bool;
    /// Installs the per-iteration callback.
    pub fn SetIntermediateCallback(problem: IpoptProblem, cb: Intermediate_CB) -> Bool;
    /// Solves; `x` is the start on input and the solution on output.
    pub fn IpoptSolve(
        problem: IpoptProblem,
        x: *mut Number,
        g: *mut Number,
        obj_val: *mut Number,
        mult_g: *mut Number,
        mult_x_l: *mut Number,
        mult_x_u: *mut Number,
        user_data: UserDataPtr,
    ) -> i32;
}
