// ilckit._kernels: Python bindings (nanobind) of the learning laws' array kernels in kernels.cpp.
//
// Standard C++ only: no MuJoCo, no Pinocchio, no Eigen. A law that learns from a recorded trial
// imports this extension alone (ilckit.kernels), so it runs where neither simulator is installed.
#include <optional>
#include <string>
#include <vector>

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>

#include "kernels.hpp"

namespace nb = nanobind;

namespace {

template <class T>
using Array = nb::ndarray<T, nb::c_contig, nb::device::cpu>;

// --- learning kernels (kernels.hpp): 2-D float64 arrays of any strides, outputs written in place
using Any2 = nb::ndarray<const double, nb::ndim<2>, nb::device::cpu>;
using Out2 = nb::ndarray<double, nb::ndim<2>, nb::device::cpu>;
using Vec = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using OutVec = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

ilc::kernels::View view(const Any2& a, long cols, const char* name, long rows = -1) {
  if ((cols >= 0 && a.shape(1) != static_cast<size_t>(cols)) || (rows >= 0 && a.shape(0) != static_cast<size_t>(rows)))
    throw nb::value_error((std::string(name) + " has the wrong shape").c_str());
  return {a.data(), static_cast<long>(a.shape(0)), static_cast<long>(a.shape(1)), static_cast<long>(a.stride(0)),
          static_cast<long>(a.stride(1))};
}
ilc::kernels::OutView out_view(Out2& a, long rows, long cols, const char* name) {
  if (a.shape(0) != static_cast<size_t>(rows) || a.shape(1) != static_cast<size_t>(cols))
    throw nb::value_error((std::string(name) + " has the wrong shape").c_str());
  return {a.data(), rows, cols, static_cast<long>(a.stride(0)), static_cast<long>(a.stride(1))};
}
const double* vec(const Vec& v, size_t size, const char* name) {
  if (v.size() != size) throw nb::value_error((std::string(name) + " must have " + std::to_string(size) + " values").c_str());
  return v.data();
}

void bind_kernels(nb::module_& m) {
  m.def(
      "pose_error",
      [](Any2 target, Any2 actual, Out2 out) {
        auto t = view(target, 7, "target");
        auto a = view(actual, 7, "actual", t.rows);
        auto o = out_view(out, t.rows, 6, "out");
        nb::gil_scoped_release release;
        ilc::kernels::pose_error(t, a, o);
      },
      nb::arg("target"), nb::arg("actual"), nb::arg("out").noconvert(),
      "pose_error(target (N, 7), actual (N, 7), out (N, 6)): geometry.pose_error_series.");
  m.def(
      "pose_errors",
      [](Any2 ref, Any2 pose, Any2 cmd, Out2 error, Out2 offset) {
        auto r = view(ref, 7, "ref");
        auto p = view(pose, 7, "pose", r.rows);
        auto c = view(cmd, 7, "cmd", r.rows);
        auto e = out_view(error, r.rows, 6, "error");
        auto o = out_view(offset, r.rows, 6, "offset");
        nb::gil_scoped_release release;
        return ilc::kernels::pose_errors(r, p, c, e, o);
      },
      nb::arg("ref"), nb::arg("pose"), nb::arg("cmd"), nb::arg("error").noconvert(), nb::arg("offset").noconvert(),
      "pose_errors(ref, pose, cmd, error, offset) -> finite: pose_error(ref, pose), pose_error(cmd, ref), (N, 6).");
  m.def(
      "offset_poses",
      [](Any2 poses, Any2 offset, Out2 out) {
        auto p = view(poses, 7, "poses");
        auto d = view(offset, 6, "offset", p.rows);
        auto o = out_view(out, p.rows, 7, "out");
        nb::gil_scoped_release release;
        ilc::kernels::offset_poses(p, d, o);
      },
      nb::arg("poses"), nb::arg("offset"), nb::arg("out").noconvert(),
      "offset_poses(poses (N, 7), offset (N, 6), out (N, 7)): geometry.offset_poses.");
  m.def(
      "quat_to_matrix",
      [](Any2 quat, Out2 out) {
        auto q = view(quat, 4, "quat");
        auto o = out_view(out, q.rows, 9, "out");
        nb::gil_scoped_release release;
        ilc::kernels::quat_to_matrix(q, o);
      },
      nb::arg("quat"), nb::arg("out").noconvert(), "quat_to_matrix(quat (N, 4), out (N, 9)): geometry.quat_to_matrix.");
  m.def(
      "offset_reference",
      [](Any2 base, Any2 offset, Out2 position, Out2 rotation, std::optional<Out2> poses, std::optional<Any2> against,
         std::optional<Out2> step) {
        auto b = view(base, 7, "base");
        const long n = b.rows;
        auto d = view(offset, 6, "offset", n);
        auto p = out_view(position, n, 3, "position");
        auto r = out_view(rotation, n, 9, "rotation");
        std::optional<ilc::kernels::OutView> pv, sv;
        std::optional<ilc::kernels::View> av;
        if (poses) pv = out_view(*poses, n, 7, "poses");
        if (against.has_value() != step.has_value()) throw nb::value_error("offset_reference: give against and step together");
        if (against) av = view(*against, 7, "against", n), sv = out_view(*step, n, 6, "step");
        nb::gil_scoped_release release;
        ilc::kernels::offset_reference(b, d, p, r, pv ? &*pv : nullptr, av ? &*av : nullptr, sv ? &*sv : nullptr);
      },
      nb::arg("base"), nb::arg("offset"), nb::arg("position").noconvert(), nb::arg("rotation").noconvert(),
      nb::arg("poses").noconvert().none(), nb::arg("against").none(), nb::arg("step").noconvert().none(),
      "offset_reference(base, offset, position, rotation, poses, against, step): see kernels.hpp.");
  m.def(
      "irlc_step",
      [](Any2 ref, Any2 pose, Any2 twist, std::optional<Any2> ref_rate, Vec r_gain, Vec gain, Vec damping, Vec t,
         Out2 step) {
        auto rv = view(ref, 7, "ref_pose");
        const long n = rv.rows;
        auto pv = view(pose, 7, "pose", n);
        auto tw = view(twist, 6, "twist", n);
        std::optional<ilc::kernels::View> rr;
        if (ref_rate) rr = view(*ref_rate, 6, "ref_rate", n);
        const double *r = vec(r_gain, 6, "r_gain"), *g = vec(gain, 6, "gain"), *d = vec(damping, 6, "damping");
        const double* tt = vec(t, n, "t");
        auto s = out_view(step, n, 6, "step");
        bool finite = true;
        double integral;
        {
          nb::gil_scoped_release release;
          integral = ilc::kernels::irlc_step(rv, pv, tw, rr ? &*rr : nullptr, r, g, d, tt, s, &finite);
        }
        return nb::make_tuple(integral, finite);
      },
      nb::arg("ref_pose"), nb::arg("pose"), nb::arg("twist"), nb::arg("ref_rate").none(), nb::arg("r_gain"),
      nb::arg("gain"), nb::arg("damping"), nb::arg("t"), nb::arg("step").noconvert(),
      "irlc_step(...) -> (integral of zeta^T D zeta, inputs finite); step = gain zeta: see kernels.hpp.");
  m.def(
      "lfilter",
      [](Any2 b, Any2 a, Any2 x, Any2 zi, Out2 out, bool reverse, long trim) {
        auto xv = view(x, -1, "x");
        auto bv = view(b, -1, "b");
        const long taps = bv.cols;
        if (taps < 1 || taps > 17 || (bv.rows != 1 && bv.rows != xv.rows))
          throw nb::value_error("lfilter: b must be (1 or m, taps), at most 17 taps");
        if (trim < 0 || 2 * trim > xv.cols) throw nb::value_error("lfilter: trim must be in [0, N / 2]");
        auto av = view(a, taps, "a", bv.rows);
        for (long r = 0; r < av.rows; ++r)
          if (av(r, 0) == 0.0) throw nb::value_error("lfilter: a[0] must not be 0");
        auto z = view(zi, taps - 1, "zi", xv.rows);
        auto o = out_view(out, xv.rows, xv.cols - 2 * trim, "out");
        nb::gil_scoped_release release;
        ilc::kernels::lfilter(bv, av, xv, z, o, reverse, trim);
      },
      nb::arg("b"), nb::arg("a"), nb::arg("x"), nb::arg("zi"), nb::arg("out").noconvert(), nb::arg("reverse"),
      nb::arg("trim"),
      "lfilter(b (1 or m, taps), a, x (m, N), zi (m, taps - 1), out (m, N - 2 trim), reverse, trim): "
      "scipy.signal.lfilter per row.");
  m.def(
      "zero_phase",
      [](nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu> b,
         nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu> a,
         nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu> zi, Any2 x, long padlen, Out2 out) {
        auto xv = view(x, -1, "x");
        const long sections = static_cast<long>(b.shape(0)), rows = static_cast<long>(b.shape(1));
        const long taps = static_cast<long>(b.shape(2));
        if (sections < 1 || taps < 2 || taps > 17 || (rows != 1 && rows != xv.rows) || a.shape(0) != b.shape(0) ||
            a.shape(1) != b.shape(1) || a.shape(2) != b.shape(2))
          throw nb::value_error("zero_phase: b and a (sections, 1 or m, taps), 2 to 17 taps");
        const long zrows = static_cast<long>(zi.shape(1));
        if (zi.shape(0) != b.shape(0) || (zrows != 1 && zrows != xv.rows) || zi.shape(2) != static_cast<size_t>(taps - 1))
          throw nb::value_error("zero_phase: zi (sections, 1 or m, taps - 1)");
        for (long i = 0; i < sections * rows; ++i)
          if (a.data()[i * taps] == 0.0) throw nb::value_error("zero_phase: a[0] must not be 0");
        if (padlen < 0 || padlen >= xv.cols) throw nb::value_error("zero_phase: padlen must be in [0, N)");
        auto o = out_view(out, xv.rows, xv.cols, "out");
        nb::gil_scoped_release release;
        ilc::kernels::zero_phase(sections, b.data(), a.data(), zi.data(), rows, zrows, taps, xv, padlen, o);
      },
      nb::arg("b"), nb::arg("a"), nb::arg("zi"), nb::arg("x"), nb::arg("padlen"), nb::arg("out").noconvert(),
      "zero_phase(b, a, zi, x (m, N), padlen, out (m, N)): filtfilt / sosfiltfilt per row (see kernels.hpp).");
  m.def(
      "ql_correction",
      [](Any2 ref, Any2 pose, Any2 cmd, Vec complement, Array<const double> inverse_b, Array<const double> inverse_a,
         Array<const double> inverse_zi, nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> leads,
         Vec low_pass, long padlen, Out2 out) {
        auto r = view(ref, 7, "ref");
        const long n = r.rows;
        auto p = view(pose, 7, "pose", n);
        auto c = view(cmd, 7, "cmd", n);
        if (inverse_b.ndim() != 2 || inverse_b.shape(0) != 6 || inverse_a.ndim() != 2 ||
            inverse_a.shape(0) != 6 || inverse_a.shape(1) != inverse_b.shape(1) || inverse_b.shape(1) < 2 ||
            inverse_b.shape(1) > 17 || inverse_zi.ndim() != 2 || inverse_zi.shape(0) != 6 ||
            inverse_zi.shape(1) != inverse_b.shape(1) - 1)
          throw nb::value_error("ql_correction: inverse_b, inverse_a (6, taps), inverse_zi (6, taps - 1), 2 to 17 taps");
        const long taps = static_cast<long>(inverse_b.shape(1));
        for (long i = 0; i < 6; ++i)
          if (inverse_a.data()[i * taps] == 0.0) throw nb::value_error("ql_correction: a[0] must not be 0");
        if (leads.size() != 6) throw nb::value_error("ql_correction: one lead per DOF");
        for (size_t i = 0; i < 6; ++i)
          if (leads.data()[i] < 0 || leads.data()[i] >= n) throw nb::value_error("ql_correction: leads in [0, N)");
        const double* cp = vec(complement, 5, "complement");
        const double* q = vec(low_pass, 5, "low_pass");
        if (cp[2] == 0.0 || q[2] == 0.0) throw nb::value_error("ql_correction: a[0] must not be 0");
        if (padlen < 0 || padlen >= std::min(n, 512L))  // the odd padding is built from the first tile
          throw nb::value_error("ql_correction: padlen must be in [0, min(N, 512))");
        auto o = out_view(out, 6, n, "out");
        std::vector<long> lead(leads.data(), leads.data() + 6);
        nb::gil_scoped_release release;
        return ilc::kernels::ql_correction(r, p, c, cp, inverse_b.data(), inverse_a.data(), inverse_zi.data(), taps,
                                           lead.data(), q, padlen, o);
      },
      nb::arg("ref"), nb::arg("pose"), nb::arg("cmd"), nb::arg("complement"), nb::arg("inverse_b"),
      nb::arg("inverse_a"), nb::arg("inverse_zi"), nb::arg("leads"), nb::arg("low_pass"), nb::arg("padlen"),
      nb::arg("out").noconvert(), "ql_correction(...) -> poses finite: the Q/L law's new offsets (see kernels.hpp).");
  auto state_space = [](const Any2& A, const Vec& B, const Vec& C) {
    const long n = static_cast<long>(B.size());
    if (n < 1 || n > 8 || A.shape(0) != static_cast<size_t>(n) || A.shape(1) != static_cast<size_t>(n) ||
        C.size() != static_cast<size_t>(n) || A.stride(1) != 1 || A.stride(0) != n)
      throw nb::value_error("riccati: A (n, n) C-contiguous, B and C (n,), 1 <= n <= 8");
    return n;
  };
  m.def(
      "riccati_gains",
      [state_space](Any2 A, Vec B, Vec C, double D, double we, double wr, Out2 K, OutVec hinv) {
        const long n = state_space(A, B, C), N = static_cast<long>(hinv.size());
        if (K.shape(0) != static_cast<size_t>(N) || K.shape(1) != static_cast<size_t>(n) || K.stride(1) != 1 ||
            K.stride(0) != n)
          throw nb::value_error("riccati_gains: K (N, n) C-contiguous");
        if (!(we > 0) || !(wr > 0)) throw nb::value_error("riccati_gains: we > 0 and wu + wd > 0");
        nb::gil_scoped_release release;
        ilc::kernels::riccati_gains(A.data(), B.data(), C.data(), D, n, we, wr, N, K.data(), hinv.data());
      },
      nb::arg("A"), nb::arg("B"), nb::arg("C"), nb::arg("D"), nb::arg("we"), nb::arg("wr"), nb::arg("K").noconvert(),
      nb::arg("hinv").noconvert(), "riccati_gains(A, B, C, D, we, wu + wd, K (N, n), hinv (N,)): see kernels.hpp.");
  m.def(
      "riccati_solve",
      [](nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu> A, Any2 B, Any2 C, Vec D,
         nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu> K, Any2 hinv, double we, double wu,
         double sign, bool total, Any2 r, Any2 u, Out2 du) {
        const long m = static_cast<long>(A.shape(0)), n = static_cast<long>(A.shape(1)), N = static_cast<long>(r.shape(0));
        auto contiguous = [](const Any2& a, long rows, long cols) {
          return a.shape(0) == static_cast<size_t>(rows) && a.shape(1) == static_cast<size_t>(cols) && a.stride(1) == 1 &&
                 a.stride(0) == cols;
        };
        if (n < 1 || n > 8 || A.shape(2) != static_cast<size_t>(n) || !contiguous(B, m, n) || !contiguous(C, m, n) ||
            D.size() != static_cast<size_t>(m) || K.shape(0) != static_cast<size_t>(m) ||
            K.shape(1) != static_cast<size_t>(N) || K.shape(2) != static_cast<size_t>(n) || !contiguous(hinv, m, N))
          throw nb::value_error("riccati_solve: A (m, n, n), B, C (m, n), D (m,), K (m, N, n), hinv (m, N); n <= 8");
        auto rv = view(r, m, "r", N);
        auto uv = view(u, m, "u", N);
        auto dv = out_view(du, N, m, "du");
        nb::gil_scoped_release release;
        ilc::kernels::riccati_solve(m, n, A.data(), B.data(), C.data(), D.data(), K.data(), hinv.data(), we, wu, sign,
                                    total, rv, uv, dv);
      },
      nb::arg("A"), nb::arg("B"), nb::arg("C"), nb::arg("D"), nb::arg("K"), nb::arg("hinv"), nb::arg("we"),
      nb::arg("wu"), nb::arg("sign"), nb::arg("total"), nb::arg("r"), nb::arg("u"), nb::arg("du").noconvert(),
      "riccati_solve(A, B, C, D, K, hinv, we, wu, sign, total, r (N, m), u (N, m), du (N, m)): see kernels.hpp.");
  m.def(
      "norm_optimal_reference",
      [](Any2 ref, Any2 pose, Any2 cmd, nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu> A, Any2 B,
         Any2 C, Vec D, nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu> K, Any2 hinv, double we,
         double wu, Out2 u_new) {
        auto r = view(ref, 7, "ref");
        const long N = r.rows, n = static_cast<long>(A.shape(1));
        auto p = view(pose, 7, "pose", N);
        auto c = view(cmd, 7, "cmd", N);
        auto contiguous = [](const Any2& a, long rows, long cols) {
          return a.shape(0) == static_cast<size_t>(rows) && a.shape(1) == static_cast<size_t>(cols) && a.stride(1) == 1 &&
                 a.stride(0) == cols;
        };
        if (A.shape(0) != 6 || n < 1 || n > 8 || A.shape(2) != static_cast<size_t>(n) || !contiguous(B, 6, n) ||
            !contiguous(C, 6, n) || D.size() != 6 || K.shape(0) != 6 || K.shape(1) != static_cast<size_t>(N) ||
            K.shape(2) != static_cast<size_t>(n) || !contiguous(hinv, 6, N))
          throw nb::value_error("norm_optimal_reference: A (6, n, n), B, C (6, n), D (6,), K (6, N, n), hinv (6, N)");
        auto o = out_view(u_new, N, 6, "u_new");
        nb::gil_scoped_release release;
        return ilc::kernels::norm_optimal_reference(r, p, c, n, A.data(), B.data(), C.data(), D.data(), K.data(),
                                                    hinv.data(), we, wu, o);
      },
      nb::arg("ref"), nb::arg("pose"), nb::arg("cmd"), nb::arg("A"), nb::arg("B"), nb::arg("C"), nb::arg("D"),
      nb::arg("K"), nb::arg("hinv"), nb::arg("we"), nb::arg("wu"), nb::arg("u_new").noconvert(),
      "norm_optimal_reference(ref, pose, cmd, A, B, C, D, K, hinv, we, wu, u_new) -> poses finite (kernels.hpp).");
  m.def(
      "pd_update",
      [](Any2 u, Any2 e, double sign, Vec gp, Vec gd, double dt, long lead, Out2 out) {
        auto uv = view(u, -1, "u");
        auto ev = view(e, uv.cols, "e", uv.rows);
        auto o = out_view(out, uv.rows, uv.cols, "out");
        if (lead < 0 || !(dt > 0)) throw nb::value_error("pd_update: lead >= 0 and dt > 0");
        const double *p = vec(gp, uv.rows, "gp"), *d = vec(gd, uv.rows, "gd");
        nb::gil_scoped_release release;
        ilc::kernels::pd_update(uv, ev, sign, p, d, dt, lead, o);
      },
      nb::arg("u"), nb::arg("e"), nb::arg("sign"), nb::arg("gp"), nb::arg("gd"), nb::arg("dt"), nb::arg("lead"),
      nb::arg("out").noconvert(), "pd_update(u (m, N), e (m, N), sign, gp, gd, dt, lead, out (m, N)): P/PD-type ILC.");
  m.def(
      "abs_max_columns",
      [](Any2 x, OutVec out) {
        auto xv = view(x, -1, "x");
        if (out.size() != static_cast<size_t>(xv.cols)) throw nb::value_error("abs_max_columns: out needs one value per column");
        ilc::kernels::abs_max_columns(xv, out.data());
      },
      nb::arg("x"), nb::arg("out").noconvert(), "abs_max_columns(x (N, m), out (m,)): max |x| per column.");
  m.def(
      "rms_columns",
      [](Any2 x, OutVec out) {
        auto xv = view(x, -1, "x");
        if (out.size() != static_cast<size_t>(xv.cols) || xv.rows == 0)
          throw nb::value_error("rms_columns: x needs rows, out one value per column");
        ilc::kernels::rms_columns(xv, out.data());
      },
      nb::arg("x"), nb::arg("out").noconvert(), "rms_columns(x (N, m), out (m,)): sqrt(mean(x^2)) per column.");
  m.def(
      "all_finite",
      [](nb::ndarray<const double, nb::c_contig, nb::device::cpu> a) {
        return ilc::kernels::all_finite(a.data(), static_cast<long>(a.size()));
      },
      nb::arg("array"), "all_finite(array): True if every value of a C-contiguous float64 array is finite.");
  m.def(
      "time_steps",
      [](Vec t) {
        long nonfinite, nonpositive;
        double mean, lo, hi;
        ilc::kernels::time_steps(t.data(), static_cast<long>(t.size()), &nonfinite, &nonpositive, &mean, &lo, &hi);
        return nb::make_tuple(nonfinite, nonpositive, mean, lo, hi);
      },
      nb::arg("t"), "time_steps(t) -> (first non-finite, first step <= 0, mean, min, max step); -1: none.");
}

}  // namespace

NB_MODULE(_kernels, m) {
  m.doc() = "ilckit's compiled learning kernels (standard C++ only); use them through ilckit.kernels.";
  bind_kernels(m);
}
