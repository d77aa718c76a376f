// Array kernels of the learning laws: see kernels.hpp.
//
// Rotations: the quaternion logarithm 2 atan(|v| / w) v / |v| and the exponential
// (sin(a/2) v / a, cos(a/2)) are evaluated by their Taylor series where the angle is
// small (|v| / |w| < 0.1, a < 0.2 rad; truncation below 1e-17 relative), which is where
// learning steps and tracking errors live, and with atan, sin and cos otherwise.
// The samples go through in blocks, each stage a loop over the block: the series
// loops have no branches (the compiler vectorizes them) and the rare large angles are
// redone afterwards; one sample at a time, the chain of a division and a series
// would leave the processor waiting.
#include "kernels.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

namespace ilc::kernels {
namespace {

constexpr double kTiny = 1e-150;  // geometry._TINY
constexpr long kBlock = 64;

// Quaternions of one block, as components (x, y, z, w) side by side.
struct Quats {
  double x[kBlock], y[kBlock], z[kBlock], w[kBlock];
};

template <class V>
void gather(const V& a, long k0, long m, long col, Quats& q) {
  for (long j = 0; j < m; ++j)
    q.x[j] = a(k0 + j, col), q.y[j] = a(k0 + j, col + 1), q.z[j] = a(k0 + j, col + 2), q.w[j] = a(k0 + j, col + 3);
}

// e = log(R_t R_a^T) (geometry.quat_error) for m quaternion pairs, into e (x, y, z per sample as Quats x, y, z).
void quat_log(const Quats& t, const Quats& a, long m, Quats& e) {
  double f[kBlock];
  for (long j = 0; j < m; ++j) {  // q_t q_a^*
    const double xt = t.x[j], yt = t.y[j], zt = t.z[j], wt = t.w[j], xa = a.x[j], ya = a.y[j], za = a.z[j],
                 wa = a.w[j];
    e.w[j] = wt * wa + xt * xa + yt * ya + zt * za;
    e.x[j] = wa * xt - wt * xa - yt * za + zt * ya;
    e.y[j] = wa * yt - wt * ya - zt * xa + xt * za;
    e.z[j] = wa * zt - wt * za - xt * ya + yt * xa;
  }
  // 2 atan(n / |w|) / n sign(w): for t = n / |w| < 0.1, atan(t) / t = sum (-u)^k / (2k + 1), u = t^2
  for (long j = 0; j < m; ++j) {
    const double n2 = e.x[j] * e.x[j] + e.y[j] * e.y[j] + e.z[j] * e.z[j], w = e.w[j];
    const double inv = 1.0 / std::fabs(w), u = n2 * inv * inv, u2 = u * u, u4 = u2 * u2;
    const double s = (1.0 - u / 3) + u2 * (1.0 / 5 - u / 7) + u4 * ((1.0 / 9 - u / 11) + u2 * (1.0 / 13 - u / 15)) +
                     u4 * u4 * (1.0 / 17);  // Estrin's scheme: a short dependency chain
    f[j] = 2.0 * inv * s * (w < 0 ? -1.0 : 1.0);
  }
  for (long j = 0; j < m; ++j) {
    const double n2 = e.x[j] * e.x[j] + e.y[j] * e.y[j] + e.z[j] * e.z[j], w = e.w[j];
    if (!(n2 < 0.01 * w * w)) {  // a large angle, or w = 0 (a half turn: atan(inf) = pi / 2)
      const double norm = std::max(std::sqrt(n2), kTiny);
      f[j] = 2.0 * std::atan(norm / std::fabs(w)) / norm * (w < 0 ? -1.0 : 1.0);
    }
  }
  for (long j = 0; j < m; ++j) e.x[j] *= f[j], e.y[j] *= f[j], e.z[j] *= f[j];
}

// out = Exp(v) q (geometry.rotvec_to_quat, quat_multiply) for m rotation vectors v (x, y, z of Quats).
void exp_times(const Quats& v, const Quats& q, long m, Quats& out) {
  double s[kBlock], c[kBlock];  // sin(a / 2) / a and cos(a / 2)
  for (long j = 0; j < m; ++j) {  // a / 2 < 0.1, u = (a / 2)^2: the series, terms beyond u^5 below 1e-21
    const double u = 0.25 * (v.x[j] * v.x[j] + v.y[j] * v.y[j] + v.z[j] * v.z[j]), u2 = u * u, u4 = u2 * u2;
    s[j] = 0.5 * ((1.0 - u / 6) + u2 * (1.0 / 120 - u / 5040) + u4 * (1.0 / 362880 - u / 39916800));
    c[j] = (1.0 - u / 2) + u2 * (1.0 / 24 - u / 720) + u4 * (1.0 / 40320 - u / 3628800);
  }
  for (long j = 0; j < m; ++j) {
    const double u = 0.25 * (v.x[j] * v.x[j] + v.y[j] * v.y[j] + v.z[j] * v.z[j]);
    if (!(u < 0.01)) {
      const double angle = std::max(2.0 * std::sqrt(u), kTiny), half = 0.5 * angle;
      s[j] = std::sin(half) / angle, c[j] = std::cos(half);
    }
  }
  for (long j = 0; j < m; ++j) {
    const double x1 = v.x[j] * s[j], y1 = v.y[j] * s[j], z1 = v.z[j] * s[j], w1 = c[j];
    const double x2 = q.x[j], y2 = q.y[j], z2 = q.z[j], w2 = q.w[j];
    out.x[j] = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2;
    out.y[j] = w1 * y2 + y1 * w2 + z1 * x2 - x1 * z2;
    out.z[j] = w1 * z2 + z1 * w2 + x1 * y2 - y1 * x2;
    out.w[j] = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2;
  }
}

// Rotation matrices (row-major) of m quaternions of any norm into rows k0.. of out (N, 9).
void matrices(const Quats& q, long m, OutView out, long k0) {
  for (long j = 0; j < m; ++j) {
    const double x = q.x[j], y = q.y[j], z = q.z[j], w = q.w[j];
    const double s = 2.0 / (x * x + y * y + z * z + w * w);  // normalizes q too
    const double xx = x * x, yy = y * y, zz = z * z, xy = x * y, zw = z * w, xz = x * z, yw = y * w, yz = y * z,
                 xw = x * w;
    const long k = k0 + j;
    out(k, 0) = 1 - s * (yy + zz), out(k, 1) = s * (xy - zw), out(k, 2) = s * (xz + yw);
    out(k, 3) = s * (xy + zw), out(k, 4) = 1 - s * (xx + zz), out(k, 5) = s * (yz - xw);
    out(k, 6) = s * (xz - yw), out(k, 7) = s * (yz + xw), out(k, 8) = 1 - s * (xx + yy);
  }
}

}  // namespace

void pose_error(View target, View actual, OutView out) {
  Quats t, a, e;
  for (long k0 = 0; k0 < target.rows; k0 += kBlock) {
    const long m = std::min(kBlock, target.rows - k0);
    gather(target, k0, m, 3, t), gather(actual, k0, m, 3, a);
    quat_log(t, a, m, e);
    for (long j = 0; j < m; ++j) {
      const long k = k0 + j;
      for (long i = 0; i < 3; ++i) out(k, i) = target(k, i) - actual(k, i);
      out(k, 3) = e.x[j], out(k, 4) = e.y[j], out(k, 5) = e.z[j];
    }
  }
}

void offset_poses(View poses, View offset, OutView out) {
  Quats v, q, moved;
  for (long k0 = 0; k0 < poses.rows; k0 += kBlock) {
    const long m = std::min(kBlock, poses.rows - k0);
    gather(offset, k0, m, 3, v), gather(poses, k0, m, 3, q);
    exp_times(v, q, m, moved);
    for (long j = 0; j < m; ++j) {
      const long k = k0 + j;
      for (long i = 0; i < 3; ++i) out(k, i) = poses(k, i) + offset(k, i);
      out(k, 3) = moved.x[j], out(k, 4) = moved.y[j], out(k, 5) = moved.z[j], out(k, 6) = moved.w[j];
    }
  }
}

void quat_to_matrix(View quat, OutView out) {
  Quats q;
  for (long k0 = 0; k0 < quat.rows; k0 += kBlock) {
    const long m = std::min(kBlock, quat.rows - k0);
    gather(quat, k0, m, 0, q);
    matrices(q, m, out, k0);
  }
}

void offset_reference(View base, View offset, OutView position, OutView rotation, const OutView* poses,
                      const View* against, const OutView* step) {
  Quats v, q, moved, g, e;
  for (long k0 = 0; k0 < base.rows; k0 += kBlock) {
    const long m = std::min(kBlock, base.rows - k0);
    gather(offset, k0, m, 3, v), gather(base, k0, m, 3, q);
    exp_times(v, q, m, moved);
    matrices(moved, m, rotation, k0);
    for (long j = 0; j < m; ++j)
      for (long i = 0; i < 3; ++i) position(k0 + j, i) = base(k0 + j, i) + offset(k0 + j, i);
    if (poses)
      for (long j = 0; j < m; ++j) {
        const long k = k0 + j;
        for (long i = 0; i < 3; ++i) (*poses)(k, i) = position(k, i);
        (*poses)(k, 3) = moved.x[j], (*poses)(k, 4) = moved.y[j], (*poses)(k, 5) = moved.z[j], (*poses)(k, 6) = moved.w[j];
      }
    if (against) {
      gather(*against, k0, m, 3, g);
      quat_log(moved, g, m, e);
      for (long j = 0; j < m; ++j) {
        const long k = k0 + j;
        for (long i = 0; i < 3; ++i) (*step)(k, i) = position(k, i) - (*against)(k, i);
        (*step)(k, 3) = e.x[j], (*step)(k, 4) = e.y[j], (*step)(k, 5) = e.z[j];
      }
    }
  }
}

double irlc_step(View ref, View pose, View twist, const View* ref_rate, const double* r_gain, const double* gain,
                 const double* damping, const double* t, OutView step) {
  Quats a, b, e;
  double integral = 0.0, previous = 0.0, err[6];
  for (long k0 = 0; k0 < ref.rows; k0 += kBlock) {
    const long m = std::min(kBlock, ref.rows - k0);
    gather(ref, k0, m, 3, a), gather(pose, k0, m, 3, b);
    quat_log(a, b, m, e);
    for (long j = 0; j < m; ++j) {
      const long k = k0 + j;
      for (long i = 0; i < 3; ++i) err[i] = ref(k, i) - pose(k, i);
      err[3] = e.x[j], err[4] = e.y[j], err[5] = e.z[j];
      double weighted = 0.0;  // zeta^T D zeta
      for (long i = 0; i < 6; ++i) {
        double z = err[i] * r_gain[i];
        z = ref_rate ? z + ((*ref_rate)(k, i) - twist(k, i)) : z - twist(k, i);
        weighted += z * z * damping[i];
        step(k, i) = gain[i] * z;
      }
      if (k > 0) integral += (t[k] - t[k - 1]) * (weighted + previous) / 2.0;
      previous = weighted;
    }
  }
  return integral;
}

namespace {

// Direct form II transposed of rows r0 .. r0 + kRows - 1, the order and the number of
// rows fixed at compile time, so that the states stay in registers (the loops unroll):
// one recurrence is a chain of dependent operations, and rows side by side fill the
// processor's idle slots (6 rows cost 2.4 times one row).
template <long kOrder, long kRows>
void df2t(const double* b, const double* a, View x, long r0, const double* state, OutView out, bool reverse) {
  constexpr long q = kOrder, taps = kOrder + 1;
  double bb[kRows][taps], aa[kRows][taps], z[kRows][q];
  for (long r = 0; r < kRows; ++r)
    for (long i = 0; i < taps; ++i) {
      bb[r][i] = b[(r0 + r) * taps + i], aa[r][i] = a[(r0 + r) * taps + i];
      if (i < q) z[r][i] = state[(r0 + r) * q + i];
    }
  const long n = x.cols;
  const double* xp = x.p + r0 * x.rs + (reverse ? (n - 1) * x.cs : 0);
  double* op = out.p + r0 * out.rs + (reverse ? (n - 1) * out.cs : 0);
  const long xs = reverse ? -x.cs : x.cs, os = reverse ? -out.cs : out.cs;  // from sample to sample
  for (long s = 0; s < n; ++s, xp += xs, op += os) {
#pragma GCC unroll 8
    for (long r = 0; r < kRows; ++r) {
      const double xk = xp[r * x.rs];
      const double y = z[r][0] + bb[r][0] * xk;
#pragma GCC unroll 4
      for (long i = 0; i + 1 < q; ++i) z[r][i] = z[r][i + 1] + xk * bb[r][i + 1] - y * aa[r][i + 1];
      z[r][q - 1] = xk * bb[r][q] - y * aa[r][q];
      op[r * out.rs] = y;
    }
  }
}

using Chunk = void (*)(const double*, const double*, View, long, const double*, OutView, bool);

template <long kOrder, long... kCounts>
constexpr Chunk chunk(long rows, std::integer_sequence<long, kCounts...>) {
  Chunk table[] = {&df2t<kOrder, kCounts + 1>...};
  return table[rows - 1];
}

constexpr long kMaxRows = 6;  // rows per chunk: beyond 6 the states no longer fit in registers

template <long kOrder>
void df2t_rows(const double* b, const double* a, View x, const double* state, OutView out, bool reverse) {
  for (long r0 = 0; r0 < x.rows; r0 += kMaxRows) {
    const long rows = std::min(kMaxRows, x.rows - r0);
    chunk<kOrder>(rows, std::make_integer_sequence<long, kMaxRows>{})(b, a, x, r0, state, out, reverse);
  }
}

// Any order: the same recurrence with the order and the states at run time.
void df2t_any(const double* b, const double* a, long q, View x, double* state, OutView out, bool reverse) {
  const long m = x.rows, n = x.cols, taps = q + 1;
  for (long s = 0; s < n; ++s) {
    const long k = reverse ? n - 1 - s : s;
    for (long r = 0; r < m; ++r) {
      const double xk = x(r, k), *br = b + r * taps, *ar = a + r * taps;
      double* z = state + r * q;
      const double y = z[0] + br[0] * xk;
      for (long i = 0; i + 1 < q; ++i) z[i] = z[i + 1] + xk * br[i + 1] - y * ar[i + 1];
      z[q - 1] = xk * br[q] - y * ar[q];
      out(r, k) = y;
    }
  }
}

}  // namespace

void lfilter(View b_in, View a_in, View x, View zi, OutView out, bool reverse) {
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
      for (long k = 0; k < n; ++k) out(r, k) = b[r] * x(r, k);
    return;
  }
  std::vector<double> state(static_cast<size_t>(m * order));
  for (long r = 0; r < m; ++r)
    for (long i = 0; i < order; ++i) state[r * order + i] = zi(r, i);
  switch (order) {
    case 1: df2t_rows<1>(b.data(), a.data(), x, state.data(), out, reverse); break;
    case 2: df2t_rows<2>(b.data(), a.data(), x, state.data(), out, reverse); break;
    case 3: df2t_rows<3>(b.data(), a.data(), x, state.data(), out, reverse); break;
    default: df2t_any(b.data(), a.data(), order, x, state.data(), out, reverse);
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
