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

inline V2 splat(double v) { return V2{v, v}; }
inline V2 magnitude(V2 v) { return (V2)((M2)v & ~(M2)splat(-0.0)); }
inline V2 with_sign_of(V2 f, V2 w) { return (V2)((M2)f ^ ((M2)w & (M2)splat(-0.0))); }  // f * sign(w), w != 0

template <class A>
inline V2 lanes(const A& a, long k0, long k1, long col) {
  return V2{a(k0, col), a(k1, col)};
}
inline void store(const OutView& o, long k0, long k1, long col, V2 v) { o(k0, col) = v[0], o(k1, col) = v[1]; }

struct Q2 {
  V2 x, y, z, w;
};
template <class A>
inline Q2 quat(const A& a, long k0, long k1, long col) {
  return {lanes(a, k0, k1, col), lanes(a, k0, k1, col + 1), lanes(a, k0, k1, col + 2), lanes(a, k0, k1, col + 3)};
}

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
inline void matrices(const Q2& q, const OutView& out, long k0, long k1) {
  const V2 x = q.x, y = q.y, z = q.z, w = q.w;
  const V2 s = splat(2.0) / (x * x + y * y + z * z + w * w);  // normalizes q too
  const V2 xx = x * x, yy = y * y, zz = z * z, xy = x * y, zw = z * w, xz = x * z, yw = y * w, yz = y * z, xw = x * w;
  const V2 one = splat(1.0);
  store(out, k0, k1, 0, one - s * (yy + zz)), store(out, k0, k1, 1, s * (xy - zw)), store(out, k0, k1, 2, s * (xz + yw));
  store(out, k0, k1, 3, s * (xy + zw)), store(out, k0, k1, 4, one - s * (xx + zz)), store(out, k0, k1, 5, s * (yz - xw));
  store(out, k0, k1, 6, s * (xz - yw)), store(out, k0, k1, 7, s * (yz + xw)), store(out, k0, k1, 8, one - s * (xx + yy));
}

}  // namespace

// Every kernel below walks the samples in pairs (k0, k1), k1 = k0 for an odd last sample.

void pose_error(View target, View actual, OutView out) {
  for (long k0 = 0; k0 < target.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, target.rows - 1);
    V2 e[3];
    quat_log(quat(target, k0, k1, 3), quat(actual, k0, k1, 3), e);
    for (long i = 0; i < 3; ++i) {
      store(out, k0, k1, i, lanes(target, k0, k1, i) - lanes(actual, k0, k1, i));
      store(out, k0, k1, 3 + i, e[i]);
    }
  }
}

void offset_poses(View poses, View offset, OutView out) {
  for (long k0 = 0; k0 < poses.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, poses.rows - 1);
    const V2 v[3] = {lanes(offset, k0, k1, 3), lanes(offset, k0, k1, 4), lanes(offset, k0, k1, 5)};
    const Q2 q = exp_times(v, quat(poses, k0, k1, 3));
    for (long i = 0; i < 3; ++i) store(out, k0, k1, i, lanes(poses, k0, k1, i) + lanes(offset, k0, k1, i));
    store(out, k0, k1, 3, q.x), store(out, k0, k1, 4, q.y), store(out, k0, k1, 5, q.z), store(out, k0, k1, 6, q.w);
  }
}

void quat_to_matrix(View quat_in, OutView out) {
  for (long k0 = 0; k0 < quat_in.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, quat_in.rows - 1);
    matrices(quat(quat_in, k0, k1, 0), out, k0, k1);
  }
}

void offset_reference(View base, View offset, OutView position, OutView rotation, const OutView* poses,
                      const View* against, const OutView* step) {
  for (long k0 = 0; k0 < base.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, base.rows - 1);
    const V2 v[3] = {lanes(offset, k0, k1, 3), lanes(offset, k0, k1, 4), lanes(offset, k0, k1, 5)};
    const Q2 moved = exp_times(v, quat(base, k0, k1, 3));
    matrices(moved, rotation, k0, k1);
    V2 p[3];
    for (long i = 0; i < 3; ++i) {
      p[i] = lanes(base, k0, k1, i) + lanes(offset, k0, k1, i);
      store(position, k0, k1, i, p[i]);
    }
    if (poses) {
      for (long i = 0; i < 3; ++i) store(*poses, k0, k1, i, p[i]);
      store(*poses, k0, k1, 3, moved.x), store(*poses, k0, k1, 4, moved.y);
      store(*poses, k0, k1, 5, moved.z), store(*poses, k0, k1, 6, moved.w);
    }
    if (against) {
      V2 e[3];
      quat_log(moved, quat(*against, k0, k1, 3), e);
      for (long i = 0; i < 3; ++i) {
        store(*step, k0, k1, i, p[i] - lanes(*against, k0, k1, i));
        store(*step, k0, k1, 3 + i, e[i]);
      }
    }
  }
}

double irlc_step(View ref, View pose, View twist, const View* ref_rate, const double* r_gain, const double* gain,
                 const double* damping, const double* t, OutView step) {
  double integral = 0.0, previous = 0.0;
  for (long k0 = 0; k0 < ref.rows; k0 += 2) {
    const long k1 = std::min(k0 + 1, ref.rows - 1);
    V2 err[6];
    for (long i = 0; i < 3; ++i) err[i] = lanes(ref, k0, k1, i) - lanes(pose, k0, k1, i);
    quat_log(quat(ref, k0, k1, 3), quat(pose, k0, k1, 3), err + 3);
    V2 weighted = splat(0.0);  // zeta^T D zeta
    for (long i = 0; i < 6; ++i) {
      V2 z = err[i] * splat(r_gain[i]);
      z = ref_rate ? z + (lanes(*ref_rate, k0, k1, i) - lanes(twist, k0, k1, i)) : z - lanes(twist, k0, k1, i);
      weighted += z * z * splat(damping[i]);
      store(step, k0, k1, i, splat(gain[i]) * z);
    }
    if (k0 > 0) integral += (t[k0] - t[k0 - 1]) * (weighted[0] + previous) / 2.0;  // trapezoids, in order
    if (k1 > k0) integral += (t[k1] - t[k0]) * (weighted[1] + weighted[0]) / 2.0;
    previous = weighted[1];
  }
  return integral;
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

void lfilter(View b_in, View a_in, View x, View zi, OutView out, bool reverse, long trim) {
  const long m = x.rows, n = x.cols, taps = b_in.cols, order = taps - 1;
  // coefficients per row (one row of b and a: the same filter for every signal), normalized by a[0]
  std::vector<double> b(static_cast<size_t>(m * taps)), a(static_cast<size_t>(m * taps));
  for (long r = 0; r < m; ++r) {
    const long c = b_in.rows == 1 ? 0 : r;
    const double a0 = a_in(c, 0);
    for (long i = 0; i < taps; ++i) {
      b[r * taps + i] = b_in(c, i), a[r * taps + i] = a_in(c, i);
      if (a0 != 1.0) b[r * taps + i] /= a0, a[r * taps + i] /= a0;
    }
  }
  if (order == 0) {
    for (long r = 0; r < m; ++r)
      for (long k = trim; k < n - trim; ++k) out(r, k - trim) = b[r] * x(r, k);
    return;
  }
  std::vector<double> state(static_cast<size_t>(m * order)), sink(static_cast<size_t>(m));
  for (long r = 0; r < m; ++r)
    for (long i = 0; i < order; ++i) state[r * order + i] = zi(r, i);
  const long xs = reverse ? -x.cs : x.cs, os = reverse ? -out.cs : out.cs;
  const long per_chunk = order <= 3 ? 2 * kMaxPairs : 2;
  for (long r0 = 0; r0 < m; r0 += per_chunk) {
    const long count = std::min(per_chunk, m - r0), pairs = (count + 1) / 2;
    long rows[2 * kMaxPairs];
    for (long i = 0; i < 2 * pairs; ++i) rows[i] = r0 + std::min(i, count - 1);  // an odd signal out pairs with itself
    Chunk f = order == 1 ? pick<1>(pairs) : order == 2 ? pick<2>(pairs) : order == 3 ? pick<3>(pairs) : &df2t<0, 1>;
    const double* x0 = x.p + (reverse ? (n - 1) * x.cs : 0);
    double* o0 = out.p + (reverse ? (n - 2 * trim - 1) * out.cs : 0);
    // the samples in processing order: `trim` into the sink, the kept ones into out, `trim` into the sink
    f(b.data(), a.data(), order, rows, Run{x0, x.rs, xs, sink.data(), 1, 0, trim}, state.data());
    f(b.data(), a.data(), order, rows, Run{x0 + trim * xs, x.rs, xs, o0, out.rs, os, n - 2 * trim}, state.data());
    f(b.data(), a.data(), order, rows, Run{x0 + (n - trim) * xs, x.rs, xs, sink.data(), 1, 0, trim}, state.data());
  }
}

void abs_max_columns(View x, double* out) {
  for (long j = 0; j < x.cols; ++j) {  // column by column: the running maximum stays in a register
    double best = 0.0;
    for (long k = 0; k < x.rows; ++k) {
      const double v = std::fabs(x(k, j));
      best = v <= best ? best : v;  // NaN propagates, as numpy's max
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

// numpy's pairwise summation of a contiguous float64 array (np.add.reduce, hence np.mean),
// the same additions in the same order: blocks of 128 summed in 8 lanes, halves recursively.
double pairwise_sum(const double* a, long n) {
  if (n < 8) {
    double res = 0.0;
    for (long i = 0; i < n; ++i) res += a[i];
    return res;
  }
  if (n <= 128) {
    double r[8];
    for (long j = 0; j < 8; ++j) r[j] = a[j];
    long i = 8;
    for (; i < n - (n % 8); i += 8)
      for (long j = 0; j < 8; ++j) r[j] += a[i + j];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i];
    return res;
  }
  long n2 = n / 2;
  n2 -= n2 % 8;
  return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
}

}  // namespace

void time_steps(const double* t, long n, long* nonfinite, long* nonpositive, double* mean_step, double* min_step,
                double* max_step) {
  *nonfinite = -1, *nonpositive = -1;
  *mean_step = NAN, *min_step = INFINITY, *max_step = -INFINITY;
  for (long k = 0; k < n; ++k)
    if (!std::isfinite(t[k])) {
      *nonfinite = k;
      return;
    }
  if (n < 2) return;
  std::vector<double> steps(static_cast<size_t>(n - 1));
  for (long k = 0; k + 1 < n; ++k) {
    const double h = t[k + 1] - t[k];
    steps[k] = h;
    if (!(h > 0) && *nonpositive < 0) *nonpositive = k;
    *min_step = std::min(*min_step, h), *max_step = std::max(*max_step, h);
  }
  *mean_step = pairwise_sum(steps.data(), n - 1) / static_cast<double>(n - 1);  // np.mean(np.diff(t))
}

}  // namespace ilc::kernels
