// Array kernels of the learning laws (plain C++, no Python). Each is the numpy or
// scipy code it replaces (named below) done in one loop over the samples; results
// agree with that reference to rounding (tests/test_kernels.py). ilckit/kernels.py
// is the Python side.
#pragma once

namespace ilc::kernels {

// A 2-D float64 array view; strides in elements (any layout numpy hands over).
struct View {
  const double* p;
  long rows, cols, rs, cs;
  double operator()(long i, long j) const { return p[i * rs + j * cs]; }
};
struct OutView {
  double* p;
  long rows, cols, rs, cs;
  double& operator()(long i, long j) const { return p[i * rs + j * cs]; }
};

// geometry.pose_error_series: (p_t - p, log(R_t R^T)) per row of two (N, 7) pose
// arrays (x, y, z, qx, qy, qz, qw) into (N, 6).
void pose_error(View target, View actual, OutView out);

// pose_error(ref, pose) into error and pose_error(cmd, ref) into offset, in one pass over ref;
// true if every input value is finite (the sum of the inputs times 0 is 0 then, NaN otherwise),
// so that the caller need not check them in a pass of its own.
bool pose_errors(View ref, View pose, View cmd, OutView error, OutView offset);

// geometry.offset_poses: (p + d_p, Exp(d_r) R) per row, (N, 7) and (N, 6) into (N, 7).
void offset_poses(View poses, View offset, OutView out);

// geometry.quat_to_matrix: rotation matrices of (N, 4) quaternions (any norm) into (N, 9).
void quat_to_matrix(View quat, OutView out);

// learning.base.reference_through(offset_poses(base, offset)) and the step it makes:
// positions (N, 3) and rotation matrices (N, 9) of the moved poses; if `poses` is not
// null the moved poses (N, 7); if `against` is not null, step = pose_error(moved, against) (N, 6).
void offset_reference(View base, View offset, OutView position, OutView rotation, const OutView* poses,
                      const View* against, const OutView* step);

// IRLC: zeta = R e - xi_dot (+ ref_rate if given) with e = pose_error(ref, pose) (eq. 14),
// step = gain zeta (N, 6); returns the trapezoidal integral of zeta^T D zeta over t (eq. 21, no beta).
// *finite: whether every value of ref, pose and twist is finite.
double irlc_step(View ref, View pose, View twist, const View* ref_rate, const double* r_gain, const double* gain,
                 const double* damping, const double* t, OutView step, bool* finite);

// scipy.signal.lfilter(b[r], a[r], x[r], zi=zi[r]) for every row r of x (m, N) into out (m, N);
// b and a (m or 1, taps) (pad the shorter with zeros; one row: the same filter for every
// signal), a[:, 0] != 0; zi (m, taps - 1).
// reverse: run each row from its last sample to its first (out = lfilter(x[::-1])[::-1]).
// trim: out (m, N - 2 trim) receives samples trim .. N - trim - 1 only (orders up to 16).
void lfilter(View b, View a, View x, View zi, OutView out, bool reverse, long trim);

// scipy.signal.filtfilt / sosfiltfilt of every row of x (m, N) into out (m, N): odd extension
// by padlen samples, a cascade of `sections` filters forwards (zi scaled by the first padded
// value) and backwards (by the last), the padding dropped. b, a: (sections, rows_coef, taps),
// zi: (sections, rows_zi, taps - 1), rows_coef and rows_zi 1 (every signal) or m (one each).
void zero_phase(long sections, const double* b, const double* a, const double* zi, long rows_coef, long rows_zi,
                long taps, View x, long padlen, OutView out);

// The Q/L law's new offsets (learning/ql_ilc.py, QLILC.update) into out (6, N) from the
// (N, 7) poses: e = pose_error(ref, pose) and u = pose_error(cmd, ref) per DOF; (1 - H) e
// (complement: b0 b1 a0 a1 zi); G~^-1 on it advanced by each DOF's lead (inverse_b, inverse_a
// (6, taps), inverse_zi (6, taps - 1)), the last lead samples held; + u; then Q forwards and
// backwards (low_pass: b0 b1 a0 a1 zi, odd padding by padlen). Returns whether every pose value
// read was finite.
bool ql_correction(View ref, View pose, View cmd, const double* complement, const double* inverse_b,
                   const double* inverse_a, const double* inverse_zi, long taps, const long* leads,
                   const double* low_pass, long padlen, OutView out);

// Norm-optimal ILC as a finite-horizon LQ problem (the lifted normal equations solved exactly):
// du minimizes sum_k we (y_k - r_k)^2 + wu (u_k + du_k)^2 + wd du_k^2 with y = G du from a zero
// state, G(z) = C (zI - A)^-1 B + D of order n <= 8 (A row-major n x n).
// riccati_gains: the feedback K (N x n) and 1 / H (N) of the backward Riccati recursion (wr = wu + wd);
// they depend on the model, the weights and N only.
void riccati_gains(const double* A, const double* B, const double* C, double D, long n, double we, double wr, long N,
                   double* K, double* hinv);
// riccati_solve: du (N, m) for the targets sign * r (N, m) and the inputs u (N, m) of m models of
// one order n, stacked: A (m, n, n), B, C (m, n), D (m), K (m, N, n), hinv (m, N); total: write
// u + du instead.
void riccati_solve(long m, long n, const double* A, const double* B, const double* C, const double* D,
                   const double* K, const double* hinv, double we, double wu, double sign, bool total, View r, View u,
                   OutView du);

// Norm-optimal ILC on the Cartesian reference of six DOFs, one pass each way over the (N, 7)
// poses: r = pose_error(ref, pose), u = pose_error(cmd, ref), and u + du into u_new (N, 6), with
// the stacked models and Riccati feedback of riccati_solve (m = 6). Returns whether every pose
// value read was finite.
bool norm_optimal_reference(View ref, View pose, View cmd, long n, const double* A, const double* B, const double* C,
                            const double* D, const double* K, const double* hinv, double we, double wu,
                            OutView u_new);

// P- and PD-type ILC per row r of u, e (m, N): out = u + sign (gp e + gd e_dot)(k + lead), e_dot
// by np.gradient with sample period dt, the last `lead` samples holding (gd = 0: P-type).
void pd_update(View u, View e, double sign, const double* gp, const double* gd, double dt, long lead, OutView out);

// max |x| of every column of x (N, m) into out (m,).
void abs_max_columns(View x, double* out);

// sqrt(mean(x^2)) of every column of x (N, m) into out (m,) (N > 0).
void rms_columns(View x, double* out);

// True if every value of a contiguous buffer is finite.
bool all_finite(const double* p, long size);

// One pass over a time column: the first non-finite sample (or -1), the first step
// t[k+1] - t[k] <= 0 (or -1), and the mean (np.mean(np.diff(t)) to the bit), smallest and
// largest step.
void time_steps(const double* t, long n, long* nonfinite, long* nonpositive, double* mean_step, double* min_step,
                double* max_step);

}  // namespace ilc::kernels
