// Array kernels of the learning laws: see kernels.hpp.
//
// Rotations: the quaternion logarithm 2 atan(|v| / w) v / |v| and the exponential
// (sin(a/2) v / a, cos(a/2)) are evaluated by their Taylor series where the angle is
// small (|v| / |w| < 0.1, a < 0.2 rad; truncation below 1e-17 relative), which is where
// learning steps and tracking errors live, and with atan, sin and cos otherwise.
//
// Two samples (rotations) or two signals (filters) go through together as the two lanes
// of a V2, a 16-byte vector of the compiler's vector extensions (GCC and Clang: SSE2 on
// x86-64, NEON on arm64): the arithmetic is the scalar code's, lane by lane, at half the
// instructions. An odd sample or signal out is paired with itself (its lane 1 computes,
// and writes, the same values as lane 0).
#include "kernels.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

namespace ilc::kernels {
namespace {

typedef double V2 __attribute__((vector_size(16)));
typedef long long M2 __attribute__((vector_size(16)));  // lane masks and bit patterns

constexpr double kTiny = 1e-150;  // geometry._TINY

// Work space that outlives a call, one buffer per slot and thread: a freed buffer of a trial's
// size goes back to the system and costs page faults when touched again (half of a filter's time).
double* scratch(int slot, size_t size) {
  thread_local std::vector<double> buffers[3];
  std::vector<double>& buffer = buffers[slot];
  if (buffer.size() < size) buffer.resize(size);
  return buffer.data();
}

inline V2 splat(double v) { return V2{v, v}; }
inline V2 magnitude(V2 v) { return (V2)((M2)v & ~(M2)splat(-0.0)); }
inline V2 with_sign_of(V2 f, V2 w) { return (V2)((M2)f ^ ((M2)w & (M2)splat(-0.0))); }  // f * sign(w), w != 0

// Element (i, j) of a view; kUnit: the columns are adjacent (C-contiguous rows, the common
// case), indexed without a multiplication. The kernels are compiled for both layouts.
template <bool kUnit, class A>
inline auto& at(const A& a, long i, long j) {
  return a.p[i * a.rs + (kUnit ? j : j * a.cs)];
}
template <bool kUnit>
inline V2 lanes(const View& a, long k0, long k1, long col) {
  return V2{at<kUnit>(a, k0, col), at<kUnit>(a, k1, col)};
}
template <bool kUnit>
inline void store(const OutView& o, long k0, long k1, long col, V2 v) {
  at<kUnit>(o, k0, col) = v[0], at<kUnit>(o, k1, col) = v[1];
}

struct Q2 {
  V2 x, y, z, w;
};
template <bool kUnit>
inline Q2 quat(const View& a, long k0, long k1, long col) {
  return {lanes<kUnit>(a, k0, k1, col), lanes<kUnit>(a, k0, k1, col + 1), lanes<kUnit>(a, k0, k1, col + 2),
          lanes<kUnit>(a, k0, k1, col + 3)};
}

// One of a kernel's four compilations: inputs and outputs unit-strided or not.
#define ILC_LAYOUT(kernel, in_unit, out_unit) \
  ((in_unit) ? ((out_unit) ? kernel<true, true> : kernel<true, false>) : ((out_unit) ? kernel<false, true> : kernel<false, false>))

// log(R_t R_a^T) (geometry.quat_error) of two pairs of quaternions, into e[0..2].
inline void quat_log(const Q2& t, const Q2& a, V2* e) {
  const V2 w = t.w * a.w + t.x * a.x + t.y * a.y + t.z * a.z;  // q_t q_a^*
  const V2 x = a.w * t.x - t.w * a.x - t.y * a.z + t.z * a.y;
  const V2 y = a.w * t.y - t.w * a.y - t.z * a.x + t.x * a.z;
  const V2 z = a.w * t.z - t.w * a.z - t.x * a.y + t.y * a.x;
  // 2 atan(n / |w|) / n sign(w): for t = n / |w| < 0.1, atan(t) / t = sum (-u)^k / (2k + 1), u = t^2
  const V2 n2 = x * x + y * y + z * z;
  const V2 inv = splat(1.0) / magnitude(w), u = n2 * inv * inv, u2 = u * u, u4 = u2 * u2;
  const V2 s = (splat(1.0) - u / splat(3)) + u2 * (splat(1.0 / 5) - u / splat(7)) +
               u4 * ((splat(1.0 / 9) - u / splat(11)) + u2 * (splat(1.0 / 13) - u / splat(15))) +
               u4 * u4 * splat(1.0 / 17);  // Estrin's scheme: a short dependency chain
  V2 f = with_sign_of(splat(2.0) * inv * s, w);
  const M2 small = n2 < splat(0.01) * w * w;
  if (!(small[0] && small[1]))
    for (int j = 0; j < 2; ++j)
      if (!small[j]) {  // a large angle, or w = 0 (a half turn: atan(inf) = pi / 2)
        const double norm = std::max(std::sqrt(n2[j]), kTiny);
        f[j] = 2.0 * std::atan(norm / std::fabs(w[j])) / norm * (w[j] < 0 ? -1.0 : 1.0);
      }
  e[0] = x * f, e[1] = y * f, e[2] = z * f;
}

// Exp(v) q (geometry.rotvec_to_quat, quat_multiply) for a pair of rotation vectors v[0..2].
inline Q2 exp_times(const V2* v, const Q2& q) {
  const V2 u = splat(0.25) * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), u2 = u * u, u4 = u2 * u2;  // (a / 2)^2
  // a / 2 < 0.1: the series, terms beyond u^5 below 1e-21; s = sin(a / 2) / a, c = cos(a / 2)
  V2 s = splat(0.5) * ((splat(1.0) - u / splat(6)) + u2 * (splat(1.0 / 120) - u / splat(5040)) +
                       u4 * (splat(1.0 / 362880) - u / splat(39916800)));
  V2 c = (splat(1.0) - u / splat(2)) + u2 * (splat(1.0 / 24) - u / splat(720)) +
         u4 * (splat(1.0 / 40320) - u / splat(3628800));
  const M2 small = u < splat(0.01);
  if (!(small[0] && small[1]))
    for (int j = 0; j < 2; ++j)
      if (!small[j]) {
        const double angle = std::max(2.0 * std::sqrt(u[j]), kTiny), half = 0.5 * angle;
        s[j] = std::sin(half) / angle, c[j] = std::cos(half);
      }
  const V2 x1 = v[0] * s, y1 = v[1] * s, z1 = v[2] * s, w1 = c;
  return {w1 * q.x + x1 * q.w + y1 * q.z - z1 * q.y, w1 * q.y + y1 * q.w + z1 * q.x - x1 * q.z,
          w1 * q.z + z1 * q.w + x1 * q.y - y1 * q.x, w1 * q.w - x1 * q.x - y1 * q.y - z1 * q.z};
}

// Rotation matrices (row-major) of a pair of quaternions of any norm into rows k0, k1 of out (N, 9).
template <bool O>
inline void matrices(const Q2& q, const OutView& out, long k0, long k1) {
  const V2 x = q.x, y = q.y, z = q.z, w = q.w;
  const V2 s = splat(2.0) / (x * x + y * y + z * z + w * w);  // normalizes q too
  const V2 xx = x * x, yy = y * y, zz = z * z, xy = x * y, zw = z * w, xz = x * z, yw = y * w, yz = y * z, xw = x * w;
  const V2 one = splat(1.0);
  store<O>(out, k0, k1, 0, one - s * (yy + zz)), store<O>(out, k0, k1, 1, s * (xy - zw));
  store<O>(out, k0, k1, 2, s * (xz + yw)), store<O>(out, k0, k1, 3, s * (xy + zw));
  store<O>(out, k0, k1, 4, one - s * (xx + zz)), store<O>(out, k0, k1, 5, s * (yz - xw));
  store<O>(out, k0, k1, 6, s * (xz - yw)), store<O>(out, k0, k1, 7, s * (yz + xw));
  store<O>(out, k0, k1, 8, one - s * (xx + yy));
}

}  // namespace

namespace {

// Every kernel walks the samples in pairs (k0, k1), k1 = k0 for an odd last sample.
// I, O: the inputs' and the outputs' columns are adjacent (see at).

template <bool I, bool O>
void pose_error_t(View target, View actual, OutView out) {
  for (long k0 = 0; k0 < target.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, target.rows - 1);
    V2 e[3];
    quat_log(quat<I>(target, k0, k1, 3), quat<I>(actual, k0, k1, 3), e);
    for (long i = 0; i < 3; ++i) {
      store<O>(out, k0, k1, i, lanes<I>(target, k0, k1, i) - lanes<I>(actual, k0, k1, i));
      store<O>(out, k0, k1, 3 + i, e[i]);
    }
  }
}

template <bool I, bool O>
bool pose_errors_t(View ref, View pose, View cmd, OutView error, OutView offset) {
  V2 finite = splat(0.0);  // the inputs times 0: stays 0 unless one of them is inf or NaN
  for (long k0 = 0; k0 < ref.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, ref.rows - 1);
    const Q2 r = quat<I>(ref, k0, k1, 3), a = quat<I>(pose, k0, k1, 3), c = quat<I>(cmd, k0, k1, 3);
    finite += (r.x + r.y + r.z + r.w + a.x + a.y + a.z + a.w + c.x + c.y + c.z + c.w) * splat(0.0);
    V2 e[3], u[3];
    quat_log(r, a, e);
    quat_log(c, r, u);
    for (long i = 0; i < 3; ++i) {
      const V2 p = lanes<I>(ref, k0, k1, i), q = lanes<I>(pose, k0, k1, i), m = lanes<I>(cmd, k0, k1, i);
      finite += (p + q + m) * splat(0.0);
      store<O>(error, k0, k1, i, p - q), store<O>(error, k0, k1, 3 + i, e[i]);
      store<O>(offset, k0, k1, i, m - p), store<O>(offset, k0, k1, 3 + i, u[i]);
    }
  }
  return finite[0] == 0.0 && finite[1] == 0.0;
}

template <bool I, bool O>
void offset_poses_t(View poses, View offset, OutView out) {
  for (long k0 = 0; k0 < poses.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, poses.rows - 1);
    const V2 v[3] = {lanes<I>(offset, k0, k1, 3), lanes<I>(offset, k0, k1, 4), lanes<I>(offset, k0, k1, 5)};
    const Q2 q = exp_times(v, quat<I>(poses, k0, k1, 3));
    for (long i = 0; i < 3; ++i) store<O>(out, k0, k1, i, lanes<I>(poses, k0, k1, i) + lanes<I>(offset, k0, k1, i));
    store<O>(out, k0, k1, 3, q.x), store<O>(out, k0, k1, 4, q.y), store<O>(out, k0, k1, 5, q.z), store<O>(out, k0, k1, 6, q.w);
  }
}

template <bool I, bool O>
void quat_to_matrix_t(View quat_in, OutView out) {
  for (long k0 = 0; k0 < quat_in.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, quat_in.rows - 1);
    matrices<O>(quat<I>(quat_in, k0, k1, 0), out, k0, k1);
  }
}

template <bool I, bool O>
void offset_reference_t(View base, View offset, OutView position, OutView rotation, const OutView* poses,
                        const View* against, const OutView* step) {
  for (long k0 = 0; k0 < base.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, base.rows - 1);
    const V2 v[3] = {lanes<I>(offset, k0, k1, 3), lanes<I>(offset, k0, k1, 4), lanes<I>(offset, k0, k1, 5)};
    const Q2 moved = exp_times(v, quat<I>(base, k0, k1, 3));
    matrices<O>(moved, rotation, k0, k1);
    V2 p[3];
    for (long i = 0; i < 3; ++i) {
      p[i] = lanes<I>(base, k0, k1, i) + lanes<I>(offset, k0, k1, i);
      store<O>(position, k0, k1, i, p[i]);
    }
    if (poses) {
      for (long i = 0; i < 3; ++i) store<O>(*poses, k0, k1, i, p[i]);
      store<O>(*poses, k0, k1, 3, moved.x), store<O>(*poses, k0, k1, 4, moved.y);
      store<O>(*poses, k0, k1, 5, moved.z), store<O>(*poses, k0, k1, 6, moved.w);
    }
    if (against) {
      V2 e[3];
      quat_log(moved, quat<I>(*against, k0, k1, 3), e);
      for (long i = 0; i < 3; ++i) {
        store<O>(*step, k0, k1, i, p[i] - lanes<I>(*against, k0, k1, i));
        store<O>(*step, k0, k1, 3 + i, e[i]);
      }
    }
  }
}

template <bool I, bool O>
double irlc_step_t(View ref, View pose, View twist, const View* ref_rate, const double* r_gain, const double* gain,
                   const double* damping, const double* t, OutView step, bool* finite_inputs) {
  double integral = 0.0, previous = 0.0;
  V2 finite = splat(0.0);  // the inputs times 0: stays 0 unless one of them is inf or NaN
  for (long k0 = 0; k0 < ref.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, ref.rows - 1);
    V2 err[6];
    const Q2 qr = quat<I>(ref, k0, k1, 3), qp = quat<I>(pose, k0, k1, 3);
    finite += (qr.x + qr.y + qr.z + qr.w + qp.x + qp.y + qp.z + qp.w) * splat(0.0);
    for (long i = 0; i < 3; ++i) {
      const V2 a = lanes<I>(ref, k0, k1, i), b = lanes<I>(pose, k0, k1, i);
      finite += (a + b) * splat(0.0);
      err[i] = a - b;
    }
    quat_log(qr, qp, err + 3);
    V2 weighted = splat(0.0);  // zeta^T D zeta
    for (long i = 0; i < 6; ++i) {
      V2 z = err[i] * splat(r_gain[i]);
      const V2 rate = lanes<I>(twist, k0, k1, i);
      finite += rate * splat(0.0);
      z = ref_rate ? z + (lanes<I>(*ref_rate, k0, k1, i) - rate) : z - rate;
      weighted += z * z * splat(damping[i]);
      store<O>(step, k0, k1, i, splat(gain[i]) * z);
    }
    if (k0 > 0) integral += (t[k0] - t[k0 - 1]) * (weighted[0] + previous) / 2.0;  // trapezoids, in order
    if (k1 > k0) integral += (t[k1] - t[k0]) * (weighted[1] + weighted[0]) / 2.0;
    previous = weighted[1];
  }
  *finite_inputs = finite[0] == 0.0 && finite[1] == 0.0;
  return integral;
}

}  // namespace

void pose_error(View target, View actual, OutView out) {
  ILC_LAYOUT(pose_error_t, target.cs == 1 && actual.cs == 1, out.cs == 1)(target, actual, out);
}

bool pose_errors(View ref, View pose, View cmd, OutView error, OutView offset) {
  const bool in = ref.cs == 1 && pose.cs == 1 && cmd.cs == 1;
  return ILC_LAYOUT(pose_errors_t, in, error.cs == 1 && offset.cs == 1)(ref, pose, cmd, error, offset);
}

void offset_poses(View poses, View offset, OutView out) {
  ILC_LAYOUT(offset_poses_t, poses.cs == 1 && offset.cs == 1, out.cs == 1)(poses, offset, out);
}

void quat_to_matrix(View quat, OutView out) { ILC_LAYOUT(quat_to_matrix_t, quat.cs == 1, out.cs == 1)(quat, out); }

void offset_reference(View base, View offset, OutView position, OutView rotation, const OutView* poses,
                      const View* against, const OutView* step) {
  const bool in = base.cs == 1 && offset.cs == 1 && (!against || against->cs == 1);
  const bool out = position.cs == 1 && rotation.cs == 1 && (!poses || poses->cs == 1) && (!step || step->cs == 1);
  ILC_LAYOUT(offset_reference_t, in, out)(base, offset, position, rotation, poses, against, step);
}

double irlc_step(View ref, View pose, View twist, const View* ref_rate, const double* r_gain, const double* gain,
                 const double* damping, const double* t, OutView step, bool* finite) {
  const bool in = ref.cs == 1 && pose.cs == 1 && twist.cs == 1 && (!ref_rate || ref_rate->cs == 1);
  return ILC_LAYOUT(irlc_step_t, in, step.cs == 1)(ref, pose, twist, ref_rate, r_gain, gain, damping, t, step, finite);
}

namespace {

// Direct form II transposed of kPairs pairs of signals over `count` samples: x and out advance
// by xs and os per sample, signal r sits r * x_rs (r * o_rs) after the first; rows[2p], rows[2p+1]
// are the signals of pair p (equal for a signal paired with itself). `state` (per signal, order
// values) is read and written back, so a filter can go on in a second call. The order and the
// pairs are fixed at compile time (kOrder = 0: the order at run time, one pair), so that the
// states stay in registers: one recurrence is a chain of dependent operations, and signals
// side by side fill the processor's idle slots.
struct Run {
  const double* x;
  long x_rs, xs;
  double* out;
  long o_rs, os, count;
};

template <long kOrder, long kPairs>
void df2t(const double* b, const double* a, long order, const long* rows, const Run& run, double* state) {
  constexpr long kMax = kOrder > 0 ? kOrder : 16;
  const long q = kOrder > 0 ? kOrder : order, taps = q + 1;
  V2 bb[kPairs][kMax + 1], aa[kPairs][kMax + 1], z[kPairs][kMax];
  long xo[kPairs][2], oo[kPairs][2];
  for (long p = 0; p < kPairs; ++p) {
    const long r0 = rows[2 * p], r1 = rows[2 * p + 1];
    for (long i = 0; i < taps; ++i) {
      bb[p][i] = V2{b[r0 * taps + i], b[r1 * taps + i]}, aa[p][i] = V2{a[r0 * taps + i], a[r1 * taps + i]};
      if (i < q) z[p][i] = V2{state[r0 * q + i], state[r1 * q + i]};
    }
    xo[p][0] = r0 * run.x_rs, xo[p][1] = r1 * run.x_rs, oo[p][0] = r0 * run.o_rs, oo[p][1] = r1 * run.o_rs;
  }
  const double* xp = run.x;
  double* op = run.out;
  for (long s = 0; s < run.count; ++s, xp += run.xs, op += run.os) {
#pragma GCC unroll 4
    for (long p = 0; p < kPairs; ++p) {
      const V2 xk{xp[xo[p][0]], xp[xo[p][1]]};
      const V2 y = z[p][0] + bb[p][0] * xk;
#pragma GCC unroll 4
      for (long i = 0; i + 1 < q; ++i) z[p][i] = z[p][i + 1] + xk * bb[p][i + 1] - y * aa[p][i + 1];
      z[p][q - 1] = xk * bb[p][q] - y * aa[p][q];
      op[oo[p][0]] = y[0], op[oo[p][1]] = y[1];
    }
  }
  for (long p = 0; p < kPairs; ++p)
    for (long i = 0; i < q; ++i) state[rows[2 * p] * q + i] = z[p][i][0], state[rows[2 * p + 1] * q + i] = z[p][i][1];
}

using Chunk = void (*)(const double*, const double*, long, const long*, const Run&, double*);

constexpr long kMaxPairs = 3;  // pairs per chunk: beyond 3 (6 signals) the states no longer fit in registers

template <long kOrder, long... kCounts>
Chunk chunk(long pairs, std::integer_sequence<long, kCounts...>) {
  static constexpr Chunk table[] = {&df2t<kOrder, kCounts + 1>...};
  return table[pairs - 1];
}

template <long kOrder>
Chunk pick(long pairs) {
  return chunk<kOrder>(pairs, std::make_integer_sequence<long, kMaxPairs>{});
}

}  // namespace

namespace {

// A bank of filters, one (b, a) per signal normalized by a[0] (one given row: the same for
// every signal), with the running state of each: filtering a signal in pieces gives what
// filtering it whole does.
struct Bank {
  long m, taps, order;
  std::vector<double> b, a, state;
};

Bank make_bank(View b_in, View a_in, long m) {
  Bank f{m, b_in.cols, b_in.cols - 1, std::vector<double>(static_cast<size_t>(m * b_in.cols)),
         std::vector<double>(static_cast<size_t>(m * b_in.cols)),
         std::vector<double>(static_cast<size_t>(m * std::max(b_in.cols - 1, 1L)))};
  for (long r = 0; r < m; ++r) {
    const long c = b_in.rows == 1 ? 0 : r;
    const double a0 = a_in(c, 0);
    for (long i = 0; i < f.taps; ++i) {
      f.b[r * f.taps + i] = b_in(c, i), f.a[r * f.taps + i] = a_in(c, i);
      if (a0 != 1.0) f.b[r * f.taps + i] /= a0, f.a[r * f.taps + i] /= a0;
    }
  }
  return f;
}

// `count` samples of every signal through the bank: signal r's samples at x + r x_rs, stepping
// by xs, into out + r o_rs, stepping by os (os = 0: into a sink that keeps none).
void advance(Bank& f, const double* x, long x_rs, long xs, double* out, long o_rs, long os, long count) {
  if (count <= 0) return;
  if (f.order == 0) {
    for (long r = 0; r < f.m; ++r)
      for (long k = 0; k < count; ++k) out[r * o_rs + k * os] = f.b[r] * x[r * x_rs + k * xs];
    return;
  }
  const long per_chunk = f.order <= 3 ? 2 * kMaxPairs : 2;
  for (long r0 = 0; r0 < f.m; r0 += per_chunk) {
    const long n = std::min(per_chunk, f.m - r0), pairs = (n + 1) / 2;
    long rows[2 * kMaxPairs];
    for (long i = 0; i < 2 * pairs; ++i) rows[i] = r0 + std::min(i, n - 1);  // an odd signal out pairs with itself
    const long q = f.order;
    Chunk run = q == 1 ? pick<1>(pairs) : q == 2 ? pick<2>(pairs) : q == 3 ? pick<3>(pairs) : &df2t<0, 1>;
    run(f.b.data(), f.a.data(), q, rows, Run{x, x_rs, xs, out, o_rs, os, count}, f.state.data());
  }
}

void advance(Bank& f, View x, OutView out) { advance(f, x.p, x.rs, x.cs, out.p, out.rs, out.cs, x.cols); }

}  // namespace

void lfilter(View b_in, View a_in, View x, View zi, OutView out, bool reverse, long trim) {
  const long m = x.rows, n = x.cols;
  Bank f = make_bank(b_in, a_in, m);
  for (long r = 0; r < m; ++r)
    for (long i = 0; i < f.order; ++i) f.state[r * f.order + i] = zi(r, i);
  double sink = 0.0;  // where the trimmed samples go
  const long xs = reverse ? -x.cs : x.cs, os = reverse ? -out.cs : out.cs;
  const double* x0 = x.p + (reverse ? (n - 1) * x.cs : 0);
  double* o0 = out.p + (reverse ? (n - 2 * trim - 1) * out.cs : 0);
  // the samples in processing order: `trim` into the sink, the kept ones into out, `trim` into the sink
  advance(f, x0, x.rs, xs, &sink, 0, 0, trim);
  advance(f, x0 + trim * xs, x.rs, xs, o0, out.rs, os, n - 2 * trim);
  advance(f, x0 + (n - trim) * xs, x.rs, xs, &sink, 0, 0, trim);
}

void zero_phase(long sections, const double* b, const double* a, const double* zi, long rows_coef, long rows_zi,
                long taps, View x, long padlen, OutView out) {
  const long m = x.rows, n = x.cols, width = n + 2 * padlen, order = taps - 1;
  // odd extension by padlen samples at both ends (scipy's odd_ext)
  double* buf = scratch(0, static_cast<size_t>(m * width));
  std::vector<double> start(static_cast<size_t>(m * (order > 0 ? order : 1)));
  for (long r = 0; r < m; ++r) {
    double* row = &buf[r * width];
    const double first = x(r, 0), last = x(r, n - 1);
    for (long j = 0; j < padlen; ++j) row[j] = 2 * first - x(r, padlen - j);
    for (long k = 0; k < n; ++k) row[padlen + k] = x(r, k);
    for (long j = 0; j < padlen; ++j) row[padlen + n + j] = 2 * last - x(r, n - 2 - j);
  }
  const View in{buf, m, width, width, 1};
  const OutView inplace{buf, m, width, width, 1};
  // zi scaled by each signal's value at the start (forwards) or at the end (backwards)
  auto pass = [&](long s, bool reverse, const std::vector<double>& level, const OutView& target, long trim) {
    for (long r = 0; r < m; ++r)
      for (long i = 0; i < order; ++i) start[r * order + i] = zi[(s * rows_zi + (rows_zi == 1 ? 0 : r)) * order + i] * level[r];
    const View bv{b + s * rows_coef * taps, rows_coef, taps, taps, 1}, av{a + s * rows_coef * taps, rows_coef, taps, taps, 1};
    lfilter(bv, av, in, View{start.data(), m, order, order, 1}, target, reverse, trim);
  };
  std::vector<double> level(static_cast<size_t>(m));
  for (long r = 0; r < m; ++r) level[r] = buf[r * width];
  for (long s = 0; s < sections; ++s) pass(s, false, level, inplace, 0);
  for (long r = 0; r < m; ++r) level[r] = buf[r * width + width - 1];
  for (long s = 0; s < sections; ++s) pass(s, true, level, s == sections - 1 ? out : inplace, s == sections - 1 ? padlen : 0);
}

bool ql_correction(View ref, View pose, View cmd, const double* complement, const double* inverse_b,
                   const double* inverse_a, const double* inverse_zi, long taps, const long* leads,
                   const double* low_pass, long padlen, OutView out) {
  // The causal stages (the pose errors, (1 - H), G~^-1 with its lead, + offset, Q forwards) run
  // tile by tile, each tile through all of them while it is in the cache; Q backwards then runs
  // over the whole. kRow: the tile buffers' row stride; a multiple of 4 KiB would make the
  // processor see false dependencies between the rows' loads and stores (3.7 times slower filters).
  constexpr long m = 6, kTile = 512, kRow = kTile + 9;
  const long n = ref.rows, p = padlen, width = n + 2 * p, order = taps - 1;
  const long lead_max = *std::max_element(leads, leads + m), window = kTile + lead_max;
  Bank comp = make_bank(View{complement, 1, 2, 2, 1}, View{complement + 2, 1, 2, 2, 1}, m);
  Bank inv = make_bank(View{inverse_b, m, taps, taps, 1}, View{inverse_a, m, taps, taps, 1}, m);
  Bank lp = make_bank(View{low_pass, 1, 2, 2, 1}, View{low_pass + 2, 1, 2, 2, 1}, m);
  double* forward = scratch(1, static_cast<size_t>(m * width));  // Q forwards over the padded signal
  // e: the tracking error of the samples computed in this tile; c, u: (1 - H) e and the offset
  // from sample t0 on (c, u run up to lead_max samples ahead of the tile)
  std::vector<double> e(static_cast<size_t>(m * window)), c(static_cast<size_t>(m * window)),
      u(static_cast<size_t>(m * window)), in(static_cast<size_t>(m * kRow)), raw(static_cast<size_t>(m * kRow)),
      pad(static_cast<size_t>(m * std::max(p, 1L))), tail(static_cast<size_t>(m * (p + 1))), held(m);
  bool finite = true;
  long computed = 0;  // errors known for [0, computed)
  for (long t0 = 0; t0 < n; t0 += kTile) {
    const long count = std::min(kTile, n - t0), want = std::min(t0 + count + lead_max, n), fresh = want - computed;
    if (t0 > 0)  // keep what the last tile computed ahead of this one
      for (long r = 0; r < m; ++r) {
        std::copy(&c[r * window + kTile], &c[r * window + kTile + computed - t0], &c[r * window]);
        std::copy(&u[r * window + kTile], &u[r * window + kTile + computed - t0], &u[r * window]);
      }
    // the pose errors of samples [computed, want): e = pose_error(ref, pose), u = pose_error(cmd, ref)
    const auto rows = [computed, fresh](const View& v) { return View{v.p + computed * v.rs, fresh, 7, v.rs, v.cs}; };
    finite &= pose_errors(rows(ref), rows(pose), rows(cmd), OutView{e.data(), fresh, 6, 1, window},
                          OutView{&u[computed - t0], fresh, 6, 1, window});
    if (t0 == 0)
      for (long r = 0; r < m; ++r) comp.state[r] = complement[4] * e[r * window];  // (1 - H) in steady state for e[0]
    advance(comp, View{e.data(), m, fresh, window, 1}, OutView{&c[computed - t0], m, fresh, window, 1});
    computed = want;
    // G~^-1 on the error advanced by each row's lead (past the end: the last sample, as numpy's held input)
    for (long r = 0; r < m; ++r) {
      const double* row = &c[r * window + leads[r]];
      const long known = std::max(std::min(count, n - t0 - leads[r]), 0L);  // inputs up to sample n - 1
      std::copy(row, row + known, &in[r * kRow]);
      std::fill(&in[r * kRow] + known, &in[r * kRow] + count, c[r * window + n - 1 - t0]);
    }
    if (t0 == 0)
      for (long r = 0; r < m; ++r)
        for (long i = 0; i < order; ++i) inv.state[r * order + i] = inverse_zi[r * order + i] * in[r * kRow];
    advance(inv, View{in.data(), m, count, kRow, 1}, OutView{raw.data(), m, count, kRow, 1});
    for (long r = 0; r < m; ++r) {
      double* v = &raw[r * kRow];
      const double* o = &u[r * window];
      const long measured = std::clamp(n - leads[r] - t0, 0L, count);  // samples with a measured error ahead
      if (measured > 0 && t0 + measured == n - leads[r]) held[r] = v[measured - 1];
      for (long j = measured; j < count; ++j) v[j] = held[r];
      for (long j = 0; j < count; ++j) v[j] += o[j];
      for (long k = std::max(t0, n - 1 - p); k < t0 + count; ++k) tail[r * (p + 1) + k - (n - 1 - p)] = v[k - t0];
    }
    if (t0 == 0) {  // Q starts on the odd extension at the left end, in steady state for its first value
      for (long r = 0; r < m; ++r)
        for (long i = 0; i < p; ++i) pad[r * p + i] = 2 * raw[r * kRow] - raw[r * kRow + p - i];
      for (long r = 0; r < m; ++r) lp.state[r] = low_pass[4] * (p > 0 ? pad[r * p] : raw[r * kRow]);
      advance(lp, View{pad.data(), m, p, p, 1}, OutView{forward, m, p, width, 1});
    }
    advance(lp, View{raw.data(), m, count, kRow, 1}, OutView{forward + p + t0, m, count, width, 1});
  }
  for (long r = 0; r < m; ++r)  // the odd extension at the right end
    for (long i = 0; i < p; ++i) pad[r * p + i] = 2 * tail[r * (p + 1) + p] - tail[r * (p + 1) + p - 1 - i];
  advance(lp, View{pad.data(), m, p, p, 1}, OutView{forward + p + n, m, p, width, 1});
  // Q backwards, in steady state for the last forward value, without the padding
  std::vector<double> zi(static_cast<size_t>(m));
  for (long r = 0; r < m; ++r) zi[r] = low_pass[4] * forward[r * width + width - 1];
  lfilter(View{low_pass, 1, 2, 2, 1}, View{low_pass + 2, 1, 2, 2, 1}, View{forward, m, width, width, 1},
          View{zi.data(), m, 1, 1, 1}, out, true, p);
  return finite;
}

void riccati_gains(const double* A, const double* B, const double* C, double D, long n, double we, double wr, long N,
                   double* K, double* hinv) {
  // P_N = 0; H = R + B'PB, G = S' + B'PA, K = G / H, P <- Q + A'PA - G'G / H
  constexpr long kMax = 8;
  double P[kMax][kMax] = {}, PA[kMax][kMax], PB[kMax], G[kMax], next[kMax][kMax];
  const double R = we * D * D + wr;
  for (long k = N - 1; k >= 0; --k) {
    for (long i = 0; i < n; ++i) {
      PB[i] = 0.0;
      for (long j = 0; j < n; ++j) PB[i] += P[i][j] * B[j];
      for (long j = 0; j < n; ++j) {
        PA[i][j] = 0.0;
        for (long l = 0; l < n; ++l) PA[i][j] += P[i][l] * A[l * n + j];
      }
    }
    double H = R;
    for (long i = 0; i < n; ++i) H += B[i] * PB[i];
    for (long j = 0; j < n; ++j) {
      G[j] = we * C[j] * D;  // S' = we D C
      for (long i = 0; i < n; ++i) G[j] += B[i] * PA[i][j];
    }
    hinv[k] = 1.0 / H;
    for (long j = 0; j < n; ++j) K[k * n + j] = G[j] / H;
    for (long i = 0; i < n; ++i)
      for (long j = 0; j < n; ++j) {
        double v = we * C[i] * C[j] - G[i] * G[j] / H;  // Q - G'G / H
        for (long l = 0; l < n; ++l) v += A[l * n + i] * PA[l][j];  // + A'PA
        next[i][j] = v;
      }
    for (long i = 0; i < n; ++i)
      for (long j = 0; j < n; ++j) P[i][j] = 0.5 * (next[i][j] + next[j][i]);  // symmetric to rounding
  }
}

namespace {

// riccati_solve for models of order kN, two per V2 (models m0 + 2p and m0 + 2p + 1, an odd one
// out paired with itself), kPairs pairs side by side: each model's recursion is a chain of
// dependent operations, and the processor overlaps the chains. The passes run over ranges of
// samples and keep their states (p backwards, x forwards), so a caller can feed them tile by tile;
// r(k - base, d), u(k - base, d): the views' rows are samples from `base` on.
template <long kN, long kPairs>
struct Riccati {
  long d[kPairs][2], N;
  V2 a[kPairs][kN][kN], b[kPairs][kN], c[kPairs][kN], dd[kPairs], p[kPairs][kN], x[kPairs][kN];
  const double *K, *hinv;
  double* g;
  V2 mwe, vwu;

  Riccati(long m0, long count, const double* A, const double* B, const double* C, const double* D,
          const double* K_, const double* hinv_, long N_, double we, double wu, double* g_)
      : N(N_), K(K_), hinv(hinv_), g(g_), mwe(splat(-we)), vwu(splat(wu)) {
    for (long q = 0; q < kPairs; ++q) {
      d[q][0] = m0 + std::min(2 * q, count - 1), d[q][1] = m0 + std::min(2 * q + 1, count - 1);
      const long d0 = d[q][0], d1 = d[q][1];
      for (long i = 0; i < kN; ++i) {
        b[q][i] = V2{B[d0 * kN + i], B[d1 * kN + i]}, c[q][i] = V2{C[d0 * kN + i], C[d1 * kN + i]};
        p[q][i] = splat(0.0), x[q][i] = splat(0.0);
        for (long l = 0; l < kN; ++l) a[q][i][l] = V2{A[(d0 * kN + i) * kN + l], A[(d1 * kN + i) * kN + l]};
      }
      dd[q] = V2{D[d0], D[d1]};
    }
  }

  // backwards over k = hi - 1 .. lo: g_k = rho_k + B'p_{k+1}, p_k = q_k + A'p_{k+1} - K_k' g_k,
  // q = -we r C', rho = -we r D + wu u (r scaled by sign)
  void backward(long lo, long hi, double sign, const View& r, long r_base, const View& u, long u_base) {
    for (long k = hi - 1; k >= lo; --k)
#pragma GCC unroll 4
      for (long q = 0; q < kPairs; ++q) {
        const long d0 = d[q][0], d1 = d[q][1];
        const V2 rk = splat(sign) * V2{r(k - r_base, d0), r(k - r_base, d1)}, uk{u(k - u_base, d0), u(k - u_base, d1)};
        V2 gk = mwe * rk * dd[q] + vwu * uk;
        for (long i = 0; i < kN; ++i) gk += b[q][i] * p[q][i];
        V2 next[kN];
        for (long l = 0; l < kN; ++l) {
          V2 v = mwe * rk * c[q][l] - V2{K[(d0 * N + k) * kN + l], K[(d1 * N + k) * kN + l]} * gk;
          for (long i = 0; i < kN; ++i) v += a[q][i][l] * p[q][i];
          next[l] = v;
        }
        for (long l = 0; l < kN; ++l) p[q][l] = next[l];
        g[d0 * N + k] = gk[0], g[d1 * N + k] = gk[1];
      }
  }

  // forwards over k = lo .. hi - 1 (from x_0 = 0 at k = 0): v_k = -(K_k x_k + g_k / H_k),
  // x_{k+1} = A x_k + B v_k; du(k) = v_k, or u_k + v_k if total
  void forward(long lo, long hi, bool total, const View& u, long u_base, const OutView& du, long du_base) {
    for (long k = lo; k < hi; ++k)
#pragma GCC unroll 4
      for (long q = 0; q < kPairs; ++q) {
        const long d0 = d[q][0], d1 = d[q][1];
        V2 v = V2{g[d0 * N + k], g[d1 * N + k]} * V2{hinv[d0 * N + k], hinv[d1 * N + k]};
        for (long l = 0; l < kN; ++l) v += V2{K[(d0 * N + k) * kN + l], K[(d1 * N + k) * kN + l]} * x[q][l];
        v = -v;
        const V2 written = total ? v + V2{u(k - u_base, d0), u(k - u_base, d1)} : v;
        du(k - du_base, d0) = written[0], du(k - du_base, d1) = written[1];
        V2 next[kN];
        for (long i = 0; i < kN; ++i) {
          V2 xi = b[q][i] * v;
          for (long l = 0; l < kN; ++l) xi += a[q][i][l] * x[q][l];
          next[i] = xi;
        }
        for (long i = 0; i < kN; ++i) x[q][i] = next[i];
      }
  }
};

template <long kN, long kPairs>
void riccati_pairs(long m0, long count, const double* A, const double* B, const double* C, const double* D,
                   const double* K, const double* hinv, double we, double wu, double sign, bool total, const View& r,
                   const View& u, const OutView& du, double* g) {
  Riccati<kN, kPairs> solve(m0, count, A, B, C, D, K, hinv, r.rows, we, wu, g);
  solve.backward(0, r.rows, sign, r, 0, u, 0);
  solve.forward(0, r.rows, total, u, 0, du, 0);
}

template <long kN>
void riccati_many(long m, const double* A, const double* B, const double* C, const double* D, const double* K,
                  const double* hinv, double we, double wu, double sign, bool total, const View& r, const View& u,
                  const OutView& du) {
  double* g = scratch(0, static_cast<size_t>(r.rows * m));
  for (long m0 = 0; m0 < m; m0 += 6) {  // up to 3 pairs of models at once
    const long count = std::min(6L, m - m0), pairs = (count + 1) / 2;
    if (pairs == 3)
      riccati_pairs<kN, 3>(m0, count, A, B, C, D, K, hinv, we, wu, sign, total, r, u, du, g);
    else if (pairs == 2)
      riccati_pairs<kN, 2>(m0, count, A, B, C, D, K, hinv, we, wu, sign, total, r, u, du, g);
    else
      riccati_pairs<kN, 1>(m0, count, A, B, C, D, K, hinv, we, wu, sign, total, r, u, du, g);
  }
}

// norm_optimal_reference for models of order kN: the pose errors tile by tile, backwards (their
// error into a tile, their offset kept for the forward pass), then the forward pass.
template <long kN>
bool norm_optimal_reference_t(View ref, View pose, View cmd, const double* A, const double* B, const double* C,
                              const double* D, const double* K, const double* hinv, double we, double wu,
                              OutView u_new) {
  constexpr long kTile = 512, kRow = kTile + 9;  // kRow: off 4 KiB strides (see ql_correction)
  const long N = ref.rows;
  double* g = scratch(0, static_cast<size_t>(N * 6));
  double* offset = scratch(2, static_cast<size_t>(N * 6));  // (N, 6): pose_error(cmd, ref)
  std::vector<double> error(static_cast<size_t>(6 * kRow));
  Riccati<kN, 3> solve(0, 6, A, B, C, D, K, hinv, N, we, wu, g);
  bool finite = true;
  for (long hi = N; hi > 0; hi -= kTile) {
    const long lo = std::max(hi - kTile, 0L), count = hi - lo;
    const auto rows = [lo, count](const View& v) { return View{v.p + lo * v.rs, count, 7, v.rs, v.cs}; };
    finite &= pose_errors(rows(ref), rows(pose), rows(cmd), OutView{error.data(), count, 6, 1, kRow},
                          OutView{offset + lo * 6, count, 6, 6, 1});
    solve.backward(lo, hi, 1.0, View{error.data(), count, 6, 1, kRow}, lo, View{offset, N, 6, 6, 1}, 0);
  }
  solve.forward(0, N, true, View{offset, N, 6, 6, 1}, 0, u_new, 0);
  return finite;
}

using NormOptimalReference = bool (*)(View, View, View, const double*, const double*, const double*, const double*,
                                      const double*, const double*, double, double, OutView);

template <long... kOrders>
NormOptimalReference norm_optimal_order(long n, std::integer_sequence<long, kOrders...>) {
  static constexpr NormOptimalReference table[] = {&norm_optimal_reference_t<kOrders + 1>...};
  return table[n - 1];
}

using RiccatiMany = void (*)(long, const double*, const double*, const double*, const double*, const double*,
                             const double*, double, double, double, bool, const View&, const View&, const OutView&);

template <long... kOrders>
RiccatiMany riccati_order(long n, std::integer_sequence<long, kOrders...>) {
  static constexpr RiccatiMany table[] = {&riccati_many<kOrders + 1>...};
  return table[n - 1];
}

}  // namespace

void riccati_solve(long m, long n, const double* A, const double* B, const double* C, const double* D,
                   const double* K, const double* hinv, double we, double wu, double sign, bool total, View r, View u,
                   OutView du) {
  riccati_order(n, std::make_integer_sequence<long, 8>{})(m, A, B, C, D, K, hinv, we, wu, sign, total, r, u, du);
}

bool norm_optimal_reference(View ref, View pose, View cmd, long n, const double* A, const double* B, const double* C,
                            const double* D, const double* K, const double* hinv, double we, double wu,
                            OutView u_new) {
  return norm_optimal_order(n, std::make_integer_sequence<long, 8>{})(ref, pose, cmd, A, B, C, D, K, hinv, we, wu,
                                                                      u_new);
}

void pd_update(View u, View e, double sign, const double* gp, const double* gd, double dt, long lead, OutView out) {
  const long m = u.rows, n = u.cols;
  for (long r = 0; r < m; ++r) {
    // u + s (gp e + gd e_dot)(k + lead), e_dot by np.gradient (central, one-sided at the ends)
    const double p = gp[r], d = gd[r];
    auto value = [&](long k) {
      double rate = 0.0;
      if (n > 1) rate = k == 0 ? (e(r, 1) - e(r, 0)) / dt : k == n - 1 ? (e(r, n - 1) - e(r, n - 2)) / dt
                                                                      : (e(r, k + 1) - e(r, k - 1)) / (2.0 * dt);
      return p * e(r, k) + d * rate;
    };
    for (long k = 0; k < n; ++k) out(r, k) = u(r, k) + sign * value(std::min(k + lead, n - 1));
  }
}

void abs_max_columns(View x, double* out) {
  for (long j = 0; j < x.cols; ++j) {  // column by column: the running maximum stays in a register
    double best = 0.0;
    for (long k = 0; k < x.rows; ++k) {
      const double v = std::fabs(x(k, j));
      best = (v > best || v != v) ? v : best;  // a NaN stays (v > NaN is false), as numpy's max
    }
    out[j] = best;
  }
}

void rms_columns(View x, double* out) {
  for (long j = 0; j < x.cols; ++j) {
    double sums[4] = {0, 0, 0, 0};  // four sums: the additions overlap
    long k = 0;
    for (; k + 4 <= x.rows; k += 4)
      for (long i = 0; i < 4; ++i) sums[i] += x(k + i, j) * x(k + i, j);
    double total = (sums[0] + sums[1]) + (sums[2] + sums[3]);
    for (; k < x.rows; ++k) total += x(k, j) * x(k, j);
    out[j] = std::sqrt(total / static_cast<double>(x.rows));
  }
}

bool all_finite(const double* p, long size) {
  // x * 0 is (+-)0 for a finite x and NaN for inf or NaN; eight sums keep the loop vectorizable
  double sums[8] = {0, 0, 0, 0, 0, 0, 0, 0}, total = 0.0;
  long i = 0;
  for (; i + 8 <= size; i += 8)
    for (int j = 0; j < 8; ++j) sums[j] += p[i + j] * 0.0;
  for (; i < size; ++i) total += p[i] * 0.0;
  for (double s : sums) total += s;
  return total == 0.0;
}

namespace {

// numpy's pairwise summation of x[0], ..., x[n - 1] (np.add.reduce, hence np.mean), the same
// additions in the same order: blocks of 128 summed in 8 lanes, halves recursively.
template <class F>
double pairwise_sum(const F& x, long first, long n) {
  if (n < 8) {
    double res = 0.0;
    for (long i = 0; i < n; ++i) res += x(first + i);
    return res;
  }
  if (n <= 128) {
    double r[8];
    for (long j = 0; j < 8; ++j) r[j] = x(first + j);
    long i = 8;
    for (; i < n - (n % 8); i += 8)
      for (long j = 0; j < 8; ++j) r[j] += x(first + i + j);
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += x(first + i);
    return res;
  }
  long n2 = n / 2;
  n2 -= n2 % 8;
  return pairwise_sum(x, first, n2) + pairwise_sum(x, first + n2, n - n2);
}

}  // namespace

void time_steps(const double* t, long n, long* nonfinite, long* nonpositive, double* mean_step, double* min_step,
                double* max_step) {
  *nonfinite = -1, *nonpositive = -1;
  *mean_step = NAN, *min_step = INFINITY, *max_step = -INFINITY;
  if (n < 2) {
    if (n == 1 && !std::isfinite(t[0])) *nonfinite = 0;
    return;
  }
  // one branch-free pass: the steps' extremes in two lanes, t times 0 for finiteness (0, or NaN)
  V2 lo = splat(INFINITY), hi = splat(-INFINITY), finite = splat(0.0);
  long k = 0;
  for (; k + 2 < n; k += 2) {
    const V2 a{t[k], t[k + 1]}, b{t[k + 1], t[k + 2]}, h = b - a;
    lo = h < lo ? h : lo, hi = h > hi ? h : hi, finite += a * splat(0.0);
  }
  double low = std::min(lo[0], lo[1]), high = std::max(hi[0], hi[1]), zero = finite[0] + finite[1];
  for (; k + 1 < n; ++k) {
    const double h = t[k + 1] - t[k];
    low = std::min(low, h), high = std::max(high, h), zero += t[k] * 0.0;
  }
  zero += t[n - 1] * 0.0;
  if (zero != 0.0) {  // a NaN or inf: find the first
    for (long i = 0; i < n; ++i)
      if (!std::isfinite(t[i])) {
        *nonfinite = i;
        return;
      }
  }
  *min_step = low, *max_step = high;
  if (!(low > 0))
    for (long i = 0; i + 1 < n; ++i)
      if (!(t[i + 1] - t[i] > 0)) {
        *nonpositive = i;
        break;
      }
  const auto step = [t](long i) { return t[i + 1] - t[i]; };
  *mean_step = pairwise_sum(step, 0, n - 1) / static_cast<double>(n - 1);  // np.mean(np.diff(t))
}

}  // namespace ilc::kernels
