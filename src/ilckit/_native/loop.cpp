// The closed loop, sample by sample as in ilckit.runner.run_trial (Python reference).
//
// Each step below names the Python statement it reproduces; element-wise numpy
// arithmetic is written out in the same order of IEEE operations (the build turns
// off FMA contraction), Pinocchio calls go to the same compiled library functions
// the Python bindings call, and MuJoCo steps the Python plant's own mjData. The
// operations that are not bit-identical: numpy's small BLAS products (J qd, J^T F,
// R_d R^T), which OpenBLAS sums in its own order, and, in franka's example, the bias
// torques (one Newton-Euler pass over the joint Jacobians where Python calls Pinocchio's
// nonLinearEffects and computeGeneralizedGravity) and the nullspace solve (a written-out
// Cholesky where Python calls numpy's LU solve): they differ in the last bits.
#include <cmath>
#include <limits>
#include <csetjmp>
#include <cstdio>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/spatial/explog.hpp>

#include "native_model.hpp"

// MuJoCo's thread-local log handler (the mechanism the mujoco Python bindings use
// to turn mju_error into an exception); exported by libmujoco, declared privately.
extern "C" {
MJAPI mjfLogHandler _mjPRIVATE_setTlsLogHandler(mjfLogHandler handler);
MJAPI mjfLogHandler _mjPRIVATE_getGlobalLogHandler(void);
}

namespace ilc {
namespace {

using Vector = Eigen::VectorXd;
using Matrix6x = pinocchio::Data::Matrix6x;

// ---------------------------------------------------------------- what each object declares
// Each struct is one Python class's LOOP_FIELDS (ilckit.loop_fields), read from its Fields by name
// once per trial: a new parameter is its declaration in the class, a member here and its use below.

// Plant.step: disturbance, optional sigmoid friction, substeps of mj_step (ilckit.sim.plant.Plant).
struct PlantIO {
  const mjModel* m = nullptr;
  mjData* d = nullptr;
  int substeps = 1;
  double* disturbance = nullptr;  // (n) offset + external
  const double* noise = nullptr;  // (noise_rows, n)
  long noise_rows = 0;
  double* external = nullptr;     // (n) J^T F of the external wrench, added to tau_ext
  const double* offset = nullptr;  // (n) the mismatch's torque offset
  // run_trial's external wrench at every sample: force [N], moment [N m] at the TCP, base frame
  const double* wrench = nullptr;  // (wrench_rows, 6) or nullptr for none
  long wrench_rows = 0;            // 1: constant; else one row per sample
  int ee_site = -1;                // the TCP site of mj_jacSite
  double* jacp = nullptr;          // (3, nv) scratch of the plant
  double* jacr = nullptr;          // (3, nv) scratch of the plant
  // sigmoid friction; phi1 == nullptr for none
  const double* phi1 = nullptr;
  const double* phi2 = nullptr;
  const double* phi2phi3 = nullptr;
  const double* sigmoid_offset = nullptr;
  double* base = nullptr;      // (n) scratch of the plant
  double* friction = nullptr;  // (n) scratch of the plant
};

// The sizes loop.cpp's arithmetic needs: per sample (at least one row per sample), per joint, exact.
struct Sizes {
  long samples;
  long n;   // the robot's joints
  long nv;  // the MuJoCo model's degrees of freedom
  Dim per_sample() const { return {samples, true}; }
};

PlantIO plant_io(const LoopFields& f, const Sizes& z) {
  const Fields& p = f.plant;
  PlantIO io;
  io.m = f.m, io.d = f.d;
  io.substeps = static_cast<int>(p.integer("substeps"));
  if (io.substeps < 1) throw std::invalid_argument("substeps must be >= 1");
  io.disturbance = p.out("disturbance", {{z.n}});
  io.external = p.out("external", {{z.n}});
  io.offset = p.in("offset", {{z.n}});
  io.ee_site = static_cast<int>(p.integer("ee_site"));
  io.jacp = p.out("jacp", {{3}, {z.nv}});
  io.jacr = p.out("jacr", {{3}, {z.nv}});
  io.noise = p.optional_in("noise", {{0, true}, {z.n}});
  io.noise_rows = p.rows("noise");
  io.phi1 = p.optional_in("phi1", {{z.n}});
  io.phi2 = p.optional_in("phi2", {{z.n}});
  io.phi2phi3 = p.optional_in("phi2phi3", {{z.n}});
  io.sigmoid_offset = p.optional_in("sigmoid_offset", {{z.n}});
  if (io.phi1 && !(io.phi2 && io.phi2phi3 && io.sigmoid_offset))
    throw std::invalid_argument("the sigmoid friction needs phi1, phi2, phi2phi3 and sigmoid_offset");
  io.base = p.out("base", {{z.n}});
  io.friction = p.out("friction", {{z.n}});
  io.wrench = f.trial.optional_in("wrench", {{1, true}, {6}});
  io.wrench_rows = f.trial.rows("wrench");
  if (io.wrench && io.wrench_rows != 1 && io.wrench_rows < z.samples)
    throw std::invalid_argument("the trial's wrench must have one row, or one per sample");
  if (io.wrench && (io.ee_site < 0 || io.ee_site >= io.m->nsite))
    throw std::invalid_argument("ee_site is not a site of the MuJoCo model");
  return io;
}

// SensorState.sample (ilckit.sim.sensors.SensorState).
struct SensorIO {
  const double* resolution = nullptr;  // (n) or nullptr: exact positions
  bool exact_velocity = false;
  double alpha = 0.0;
  double inv_dt = 1000.0;
  double* q = nullptr;     // (n) state
  double* qd = nullptr;    // (n) state
  double* prev = nullptr;  // (n) state
  double* raw = nullptr;   // (n) scratch
};

SensorIO sensor_io(const Fields& s, const Sizes& z) {
  SensorIO io;
  io.resolution = s.optional_in("resolution", {{z.n}});
  io.exact_velocity = s.flag("exact_velocity");
  io.alpha = s.number("alpha");
  io.inv_dt = s.number("inv_dt");
  io.q = s.out("q", {{z.n}});
  io.qd = s.out("qd", {{z.n}});
  io.prev = s.out("prev", {{z.n}});
  io.raw = s.out("raw", {{z.n}});
  return io;
}

// What run_trial records per sample (ilckit.native.TRIAL_FIELDS).
struct RecordIO {
  double* q = nullptr;  // (N, n) each
  double* qd = nullptr;
  double* tau = nullptr;
  double* q_true = nullptr;
  double* tau_ext = nullptr;
  // the Cartesian controllers' (LOOP_RECORDS): the TCP pose (N, 7), twist (N, 6) and external wrench (N, 6)
  // at the controller's kinematics (what model.cartesian_signals computes after the loop otherwise)
  double* pose = nullptr;
  double* twist = nullptr;
  double* wrench = nullptr;
};

RecordIO record_io(const Fields& t, const Sizes& z) {
  RecordIO io;
  const Need per_joint{z.per_sample(), {z.n}};
  io.q = t.out("q", per_joint);
  io.qd = t.out("qd", per_joint);
  io.tau = t.out("tau", per_joint);
  io.q_true = t.out("q_true", per_joint);
  io.tau_ext = t.out("tau_ext", per_joint);
  return io;
}

// A Cartesian controller records the trial's kinematics (its Python class's LOOP_RECORDS).
RecordIO with_cartesian_records(RecordIO io, const Fields& t, const Sizes& z) {
  io.pose = t.out("pose", {z.per_sample(), {7}});
  io.twist = t.out("twist", {z.per_sample(), {6}});
  io.wrench = t.out("wrench_ext", {z.per_sample(), {6}});
  return io;
}

// CartesianImpedance.torque (ilckit.control.impedance).
struct ImpedanceIO {
  const double* stiffness = nullptr;    // (6)
  const double* damping = nullptr;      // (6)
  const double* position = nullptr;     // (N, 3)
  const double* rotation = nullptr;     // (N, 3, 3)
  const double* feedforward = nullptr;  // (N, 6)
  bool has_ff = false;
  bool coriolis = false;
  const double* tau_max = nullptr;  // (n)
  double* force = nullptr;          // (N, 6) term
  double* pose_error = nullptr;     // (N, 6) term
};

ImpedanceIO impedance_io(const Fields& c, const Sizes& z) {
  ImpedanceIO io;
  io.stiffness = c.in("stiffness", {{6}});
  io.damping = c.in("damping", {{6}});
  io.position = c.in("position", {z.per_sample(), {3}});
  io.rotation = c.in("rotation", {z.per_sample(), {3}, {3}});
  io.feedforward = c.in("feedforward", {z.per_sample(), {6}});
  io.has_ff = c.flag("has_ff");
  io.coriolis = c.flag("coriolis");
  io.tau_max = c.in("tau_max", {{z.n}});
  io.force = c.out("force", {z.per_sample(), {6}});
  io.pose_error = c.out("pose_error", {z.per_sample(), {6}});
  return io;
}

// FrankaExampleImpedance.torque (franka_example_controllers' Cartesian impedance example, a stack's profile).
struct FrankaExampleIO {
  const double* stiffness = nullptr;    // (6) target K
  const double* damping = nullptr;      // (6) target D
  const double* position = nullptr;     // (N, 3) the streamed target that reached period k
  const double* target_quat = nullptr;  // (N, 4) its quaternion (x, y, z, w), sign continuous
  const double* demo = nullptr;         // (N) 1 where the demo target replaces the stream's position
  const double* demo_offset = nullptr;  // (N, 3) the demo target's offset from the activation position
  double nullspace_stiffness = 0.0, filter_params = 1.0, pinv_damping = 0.0;
  double delta_tau_max = 0.0;  // the controller's rate limit per period [N m]; inf: none
  double command_gain = 1.0;   // the hardware low-pass gain; 1: none
  double rate_step = 0.0;      // the hardware rate limit per period [N m]; inf: none
  double dt = 1e-3;            // the control period [s]
  bool coriolis = true;
  bool quaternion_error = true;     // -R vec(Q^-1 Q_d); false: log(R R_d^T)
  const double* tau_max = nullptr;  // (n)
  double* p_d = nullptr;            // (3) state: the filtered equilibrium
  double* q_d = nullptr;            // (4) state
  double* p_0 = nullptr;            // (3) state: the position at activation
  double* q_ns = nullptr;           // (n) state: the nullspace equilibrium
  double* active = nullptr;         // (1) state: 1 once activated
  double* tau_sent = nullptr;       // (n) state: tau_J_d, the last command received (gravity excluded)
  double* k_now = nullptr;          // (6) state: the filtered K
  double* d_now = nullptr;          // (6) state: the filtered D
  double* kns_now = nullptr;        // (1) state: the filtered nullspace stiffness
  double* force = nullptr;          // (N, 6) terms
  double* pose_error = nullptr;     // (N, 6)
  double* equilibrium = nullptr;    // (N, 7)
  double* tau_nullspace = nullptr;  // (N, n)
};

FrankaExampleIO franka_example_io(const Fields& c, const Sizes& z) {
  FrankaExampleIO io;
  io.stiffness = c.in("stiffness", {{6}});
  io.damping = c.in("damping", {{6}});
  io.position = c.in("position", {z.per_sample(), {3}});
  io.target_quat = c.in("target_quat", {z.per_sample(), {4}});
  io.demo = c.in("demo", {z.per_sample()});
  io.demo_offset = c.in("demo_offset", {z.per_sample(), {3}});
  io.nullspace_stiffness = c.number("nullspace_stiffness");
  io.filter_params = c.number("filter_params");
  io.delta_tau_max = c.number("delta_tau_max");
  io.command_gain = c.number("command_gain");
  io.rate_step = c.number("rate_step");
  io.dt = c.number("dt");
  io.pinv_damping = c.number("pinv_damping");
  io.coriolis = c.flag("coriolis");
  io.quaternion_error = c.flag("quaternion_error");
  io.tau_max = c.in("tau_max", {{z.n}});
  io.p_d = c.out("p_d", {{3}});
  io.q_d = c.out("q_d", {{4}});
  io.p_0 = c.out("p_0", {{3}});
  io.q_ns = c.out("q_ns", {{z.n}});
  io.active = c.out("active", {{1}});
  io.tau_sent = c.out("tau_sent", {{z.n}});
  io.k_now = c.out("k_now", {{6}});
  io.d_now = c.out("d_now", {{6}});
  io.kns_now = c.out("kns_now", {{1}});
  io.force = c.out("force", {z.per_sample(), {6}});
  io.pose_error = c.out("pose_error", {z.per_sample(), {6}});
  io.equilibrium = c.out("equilibrium", {z.per_sample(), {7}});
  io.tau_nullspace = c.out("tau_nullspace", {z.per_sample(), {z.n}});
  return io;
}

// DisturbanceObserver.step (ilckit.control.dob).
struct DobIO {
  bool enabled = true;
  const double* bq = nullptr;  // (3, n)
  const double* bu = nullptr;  // (3, n)
  const double* a = nullptr;   // (3, n)
  double* s1 = nullptr;        // (n) state
  double* s2 = nullptr;        // (n) state
  double* out = nullptr;       // (n) state
};

DobIO dob_io(const Fields& o, const Sizes& z) {
  DobIO io;
  io.enabled = o.flag("enabled");
  io.bq = o.in("bq", {{3}, {z.n}});
  io.bu = o.in("bu", {{3}, {z.n}});
  io.a = o.in("a", {{3}, {z.n}});
  io.s1 = o.out("s1", {{z.n}});
  io.s2 = o.out("s2", {{z.n}});
  io.out = o.out("out", {{z.n}});
  return io;
}

// ComputedTorque.torque (ilckit.control.computed_torque), with its observer where it has one.
struct ComputedTorqueIO {
  const double* kp = nullptr;  // (n)
  const double* kd = nullptr;  // (n)
  const double* q_des = nullptr;    // (N, n) each
  const double* qd_des = nullptr;
  const double* qdd_des = nullptr;
  const double* r = nullptr;
  const double* r_dot = nullptr;
  const double* u_ilc = nullptr;
  const double* friction = nullptr;  // (N, n) nominal friction F0(qd_d)
  const double* tau_max = nullptr;   // (n)
  double* u_fb = nullptr;            // (N, n) term
  double* u_dob = nullptr;           // (N, n) term
  bool has_dob = false;
  DobIO dob;
};

ComputedTorqueIO computed_torque_io(const Fields& c, const Sizes& z) {
  const Need per_joint{z.per_sample(), {z.n}};
  ComputedTorqueIO io;
  io.kp = c.in("kp", {{z.n}});
  io.kd = c.in("kd", {{z.n}});
  io.q_des = c.in("q_des", per_joint);
  io.qd_des = c.in("qd_des", per_joint);
  io.qdd_des = c.in("qdd_des", per_joint);
  io.r = c.in("r", per_joint);
  io.r_dot = c.in("r_dot", per_joint);
  io.u_ilc = c.in("u_ilc", per_joint);
  io.friction = c.in("friction", per_joint);
  io.tau_max = c.in("tau_max", {{z.n}});
  io.u_fb = c.out("u_fb", per_joint);
  io.u_dob = c.out("u_dob", per_joint);
  const Fields* dob = c.group("dob");
  io.has_dob = dob != nullptr;
  if (dob) io.dob = dob_io(*dob, z);
  return io;
}

// ---------------------------------------------------------------- cartesian signals (helpers)
// geometry.matrix_to_quat for one matrix: Shepperd's method, w >= 0.
void matrix_to_quat(const Eigen::Matrix3d& m, double* out) {
  const double m00 = m(0, 0), m11 = m(1, 1), m22 = m(2, 2);
  const double pivots[4] = {m00 + m11 + m22, m00, m11, m22};
  int pick = 0;
  for (int i = 1; i < 4; ++i)
    if (pivots[i] > pivots[pick]) pick = i;  // np.argmax: first maximum
  double c[4];
  switch (pick) {
    case 0:
      c[0] = m(2, 1) - m(1, 2), c[1] = m(0, 2) - m(2, 0), c[2] = m(1, 0) - m(0, 1), c[3] = 1 + m00 + m11 + m22;
      break;
    case 1:
      c[0] = 1 + m00 - m11 - m22, c[1] = m(0, 1) + m(1, 0), c[2] = m(0, 2) + m(2, 0), c[3] = m(2, 1) - m(1, 2);
      break;
    case 2:
      c[0] = m(0, 1) + m(1, 0), c[1] = 1 - m00 + m11 - m22, c[2] = m(1, 2) + m(2, 1), c[3] = m(0, 2) - m(2, 0);
      break;
    default:
      c[0] = m(0, 2) + m(2, 0), c[1] = m(1, 2) + m(2, 1), c[2] = 1 - m00 - m11 + m22, c[3] = m(1, 0) - m(0, 1);
  }
  const double norm = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3]);
  const double sign = c[3] / norm < 0 ? -1.0 : 1.0;
  for (int i = 0; i < 4; ++i) out[i] = c[i] / norm * sign;
}

bool any_nonzero(const double* x, int n) {
  for (int i = 0; i < n; ++i)
    if (x[i] != 0.0) return true;  // NaN too
  return false;
}

// tau_ext = J^T F  ->  F = (J^T)^-1 tau_ext for a square J with |det J| > 1e-9, else least squares
// (np.linalg.pinv(J^T, rcond=1e-10) @ tau_ext), as ilckit.model.cartesian_signals.
void wrench_from_torque(const Matrix6x& J, const double* tau_ext, double* f) {
  const long n = J.cols();
  const Eigen::Map<const Vector> t(tau_ext, n);
  Eigen::Matrix<double, 6, 1> F;
  bool square = n == 6;
  Eigen::PartialPivLU<Eigen::Matrix<double, 6, 6>> lu;
  if (square) {
    lu.compute(Eigen::Matrix<double, 6, 6>(J.transpose()));
    square = std::abs(lu.determinant()) > 1e-9;
  }
  if (square) {
    F = lu.solve(t);
  } else {
    const Eigen::MatrixXd jt = J.transpose();
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(jt, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Vector& sv = svd.singularValues();
    const double cutoff = 1e-10 * (sv.size() ? sv.maxCoeff() : 0.0);
    Vector ut = svd.matrixU().transpose() * t;
    for (int i = 0; i < sv.size(); ++i) ut[i] = sv[i] > cutoff ? ut[i] / sv[i] : 0.0;
    F = svd.matrixV() * ut;
  }
  for (int i = 0; i < 6; ++i) f[i] = F[i];
}

// The trial's external wrench at sample k from its tau_ext row and the controller's J at the same q.
void record_wrench(const RecordIO& rec, const Matrix6x& jac, long k, int n) {
  double* f = rec.wrench + 6 * k;
  if (any_nonzero(rec.tau_ext + k * n, n)) {
    wrench_from_torque(jac, rec.tau_ext + k * n, f);
  } else {
    for (int i = 0; i < 6; ++i) f[i] = 0.0;
  }
}

// The bias torques of franka's example, C(q, qd) qd and g(q), in one pass over the joint Jacobians and
// placements computeJointJacobians left in d (no second kinematics pass): the Newton-Euler recursion in world
// axes at the origin with qdd = 0,
//   v_j = v_parent + S_j qd_j,  a_j = a_parent + v_j x (S_j qd_j),  f_j = Y_j a_j + v_j x* (Y_j v_j),
//   C qd_j = S_j . (sum of f over the subtree of j),  g_j = -S_j . (sum of (m g0, c x m g0) over the subtree),
// with S_j the world joint axes (d.J's columns, linear part first) and Y_j body j's inertia at its COM c,
// Y (l, w) = (h, I_c w + c x h), h = m (l + w x c), I_c w = R (I (R^T w)). Equal to pinocchio's
// nonLinearEffects - computeGeneralizedGravity and computeGeneralizedGravity to rounding (1e-13) for
// joints whose axes are fixed in their body (every joint of a URDF: revolute, continuous, prismatic;
// d/dt S_j = v_j x S_j). A joint with a configuration-dependent subspace (universal, spherical ZYX, ...)
// has a bias term this pass omits: there `exact` is false and the caller uses Pinocchio's algorithms.
struct BiasPass {
  using Vec3 = Eigen::Vector3d;
  using Vec3s = std::vector<Vec3, Eigen::aligned_allocator<Vec3>>;
  std::vector<int> parent, idx, nv;  // read once: the joint models' idx_v() and nv() are variant visits
  bool exact = true;                 // every joint moves along axes fixed in its body (nv = 1)
  std::vector<double> mass;
  Vec3s lever, vl, va, al, aa, fl, fa, gl, ga;
  std::vector<Eigen::Matrix3d, Eigen::aligned_allocator<Eigen::Matrix3d>> rotational;  // about the COM, local axes

  // R x, R^T x and I x written out (Eigen's general 3 x 3 products are calls here)
  static Vec3 rotate(const Eigen::Matrix3d& R, const Vec3& x) {
    return {R(0, 0) * x[0] + R(0, 1) * x[1] + R(0, 2) * x[2], R(1, 0) * x[0] + R(1, 1) * x[1] + R(1, 2) * x[2],
            R(2, 0) * x[0] + R(2, 1) * x[1] + R(2, 2) * x[2]};
  }
  static Vec3 unrotate(const Eigen::Matrix3d& R, const Vec3& x) {
    return {R(0, 0) * x[0] + R(1, 0) * x[1] + R(2, 0) * x[2], R(0, 1) * x[0] + R(1, 1) * x[1] + R(2, 1) * x[2],
            R(0, 2) * x[0] + R(1, 2) * x[1] + R(2, 2) * x[2]};
  }
  static Vec3 local(const Eigen::Matrix3d& I, const Vec3& x) { return rotate(I, x); }

  explicit BiasPass(const pinocchio::Model& m)
      : parent(m.njoints), idx(m.njoints), nv(m.njoints), mass(m.njoints), lever(m.njoints),
        vl(m.njoints, Vec3::Zero()), va(m.njoints, Vec3::Zero()), al(m.njoints, Vec3::Zero()),
        aa(m.njoints, Vec3::Zero()), fl(m.njoints, Vec3::Zero()), fa(m.njoints, Vec3::Zero()),
        gl(m.njoints, Vec3::Zero()), ga(m.njoints, Vec3::Zero()), rotational(m.njoints) {
    for (int j = 0; j < m.njoints; ++j) {
      parent[j] = m.parents[j];
      idx[j] = j > 0 ? m.joints[j].idx_v() : 0;
      nv[j] = j > 0 ? m.joints[j].nv() : 0;
      if (nv[j] > 1) exact = false;
      mass[j] = m.inertias[j].mass();
      lever[j] = m.inertias[j].lever();
      rotational[j] = m.inertias[j].inertia().matrix();
    }
  }

  void operator()(const pinocchio::Model& m, const pinocchio::Data& d, const Vector& qd, bool coriolis, Vector& c,
                  Vector& g) {
    const Vec3 g0 = m.gravity.linear();
    for (int j = 1; j < m.njoints; ++j) {
      const int p = parent[j], first = idx[j], count = nv[j];
      const Eigen::Matrix3d& R = d.oMi[j].rotation();
      const Vec3 com = rotate(R, lever[j]) + d.oMi[j].translation();
      const Vec3 weight = mass[j] * g0;
      gl[j] = weight;
      ga[j] = com.cross(weight);
      if (!coriolis) continue;
      Vec3 sl = Vec3::Zero(), sa = Vec3::Zero();
      for (int k = first; k < first + count; ++k) {
        const double* col = d.J.data() + 6 * k;  // column-major 6 x nv: linear, then angular
        for (int i = 0; i < 3; ++i) sl[i] += col[i] * qd[k], sa[i] += col[3 + i] * qd[k];
      }
      vl[j] = vl[p] + sl;
      va[j] = va[p] + sa;
      al[j] = al[p] + va[j].cross(sl) + vl[j].cross(sa);
      aa[j] = aa[p] + va[j].cross(sa);
      const Vec3 hv = mass[j] * (vl[j] + va[j].cross(com));
      const Vec3 lv = rotate(R, local(rotational[j], unrotate(R, va[j]))) + com.cross(hv);
      const Vec3 ha = mass[j] * (al[j] + aa[j].cross(com));
      const Vec3 la = rotate(R, local(rotational[j], unrotate(R, aa[j]))) + com.cross(ha);
      fl[j] = ha + va[j].cross(hv);
      fa[j] = la + va[j].cross(lv) + vl[j].cross(hv);
    }
    for (int j = m.njoints - 1; j > 0; --j) {
      const int p = parent[j], first = idx[j], count = nv[j];
      for (int k = first; k < first + count; ++k) {
        const double* col = d.J.data() + 6 * k;
        double gk = 0.0;
        for (int i = 0; i < 3; ++i) gk += col[i] * gl[j][i] + col[3 + i] * ga[j][i];
        g[k] = -gk;
        if (!coriolis) continue;
        double ck = 0.0;
        for (int i = 0; i < 3; ++i) ck += col[i] * fl[j][i] + col[3 + i] * fa[j][i];
        c[k] = ck;
      }
      if (p > 0) {
        gl[p] += gl[j], ga[p] += ga[j];
        if (coriolis) fl[p] += fl[j], fa[p] += fa[j];
      }
    }
  }
};

// ---------------------------------------------------------------- MuJoCo errors
thread_local std::jmp_buf mj_jump;
thread_local char mj_message[1100];
thread_local mjfLogHandler mj_previous = nullptr;

void log_handler(const mjLogMessage* msg) {
  if (msg->level >= mjLOG_ERROR) {
    // "function: subject", as mujoco.FatalError reads
    std::snprintf(mj_message, sizeof(mj_message), "%s%s%s", msg->func ? msg->func : "", msg->func ? ": " : "",
                  msg->subject);
    std::longjmp(mj_jump, 1);
  }
  // warnings and info go where they would have gone without us
  mjfLogHandler next = mj_previous ? mj_previous : _mjPRIVATE_getGlobalLogHandler();
  if (next) next(msg);
}

// mj_step with mju_error caught; no objects with destructors in this frame (setjmp),
// and never inlined into one that has them.
__attribute__((noinline)) bool guarded_step(const mjModel* m, mjData* d) {
  if (setjmp(mj_jump) == 0) {
    mj_step(m, d);
    return true;
  }
  return false;
}

struct LogGuard {
  LogGuard() { mj_previous = _mjPRIVATE_setTlsLogHandler(&log_handler); }
  ~LogGuard() { _mjPRIVATE_setTlsLogHandler(mj_previous); mj_previous = nullptr; }
};

void step_physics(const PlantIO& p) {
  if (!guarded_step(p.m, p.d)) throw MujocoError(mj_message);
}

// ---------------------------------------------------------------- plant + sensors
// Plant.set_external_wrench(wrench[row]): external = Jp^T f + Jr^T m at the current state, then
// disturbance = offset + external (the products summed in numpy's order: first term, then += ).
void set_external_wrench(const PlantIO& p, long row, int n) {
  const double* w = p.wrench + 6 * row;
  mj_jacSite(p.m, p.d, p.jacp, p.jacr, p.ee_site);
  const int nv = p.m->nv;
  for (int i = 0; i < n; ++i) {
    double force = p.jacp[i] * w[0];
    force += p.jacp[nv + i] * w[1];
    force += p.jacp[2 * nv + i] * w[2];
    double moment = p.jacr[i] * w[3];
    moment += p.jacr[nv + i] * w[4];
    moment += p.jacr[2 * nv + i] * w[5];
    p.external[i] = force + moment;
    p.disturbance[i] = p.offset[i] + p.external[i];
  }
}

// Plant.step(tau, k) followed by SensorState.sample(qpos, qvel).
void plant_step(const PlantIO& p, const SensorIO& s, const double* tau, long k, int n) {
  mjData* d = p.d;
  for (int i = 0; i < n; ++i) d->ctrl[i] = tau[i];  // self._ctrl[:] = tau
  double* base = p.base;
  if (k < p.noise_rows) {  // np.add(self._disturbance, self._noise[k], out=base)
    const double* noise = p.noise + k * n;
    for (int i = 0; i < n; ++i) base[i] = p.disturbance[i] + noise[i];
  } else {
    for (int i = 0; i < n; ++i) base[i] = p.disturbance[i];
  }
  if (p.phi1 == nullptr) {
    for (int i = 0; i < n; ++i) d->qfrc_applied[i] = base[i];
    for (int j = 0; j < p.substeps; ++j) step_physics(p);
  } else {
    double* f = p.friction;
    for (int j = 0; j < p.substeps; ++j) {
      for (int i = 0; i < n; ++i) {
        double x = p.phi2[i] * d->qvel[i];  // np.multiply(phi2, qvel, out=friction)
        x = x + p.phi2phi3[i];              // friction += phi2phi3
        x = 1.0 / (1.0 + std::exp(-x));     // expit(friction, out=friction)
        x = x * p.phi1[i];                  // friction *= phi1
        f[i] = x;
        double applied = base[i] - x;           // np.subtract(base, friction, out=applied)
        applied = applied + p.sigmoid_offset[i];  // applied += self._sigmoid_offset
        d->qfrc_applied[i] = applied;
      }
      step_physics(p);
    }
  }
  // sensors.sample(qpos, qvel)
  double *q = s.q, *qd = s.qd, *prev = s.prev;
  const double* qpos = d->qpos;
  for (int i = 0; i < n; ++i) prev[i] = q[i];
  if (s.resolution == nullptr) {
    for (int i = 0; i < n; ++i) q[i] = qpos[i];
  } else {  // np.divide, np.rint (half to even), *= resolution
    for (int i = 0; i < n; ++i) q[i] = std::nearbyint(qpos[i] / s.resolution[i]) * s.resolution[i];
  }
  if (s.exact_velocity) {
    for (int i = 0; i < n; ++i) qd[i] = d->qvel[i];
  } else if (s.alpha != 0.0) {
    const double c = (1.0 - s.alpha) * s.inv_dt;
    for (int i = 0; i < n; ++i) {
      double raw = q[i] - prev[i];  // np.subtract(q, prev, out=raw)
      raw = raw * c;                // raw *= (1 - alpha) * inv_dt
      s.raw[i] = raw;
      double v = qd[i] * s.alpha;  // qd *= alpha
      qd[i] = v + raw;             // qd += raw
    }
  } else {
    for (int i = 0; i < n; ++i) qd[i] = (q[i] - prev[i]) * s.inv_dt;
  }
}

// ---------------------------------------------------------------- controllers
// numpy's minimum and maximum (NaN propagates)
inline double np_minimum(double a, double b) { return std::isnan(a) || a <= b ? a : b; }
inline double np_maximum(double a, double b) { return std::isnan(a) || a >= b ? a : b; }

// The impedance controller's kinematics at the sensed q are the trial's: it records the pose and
// twist as it computes them, and after the step the external wrench at the same J.
struct Impedance {
  NativeModel& nm;
  const ImpedanceIO io;  // by value: built from the fields for this trial
  const RecordIO& rec;
  int n;
  Vector q, qd;
  Matrix6x jac;

  Impedance(NativeModel& m, const ImpedanceIO& c, const RecordIO& r, int dof)
      : nm(m), io(c), rec(r), n(dof), q(dof), qd(dof), jac(6, dof) {}

  void after_step(long k) { record_wrench(rec, jac, k, n); }

  void torque(const double* q_in, const double* qd_in, long k, double* tau) {
    const pinocchio::Model& m = nm.model;
    pinocchio::Data& d = nm.data;
    for (int i = 0; i < n; ++i) q[i] = q_in[i], qd[i] = qd_in[i];
    pinocchio::computeJointJacobians(m, d, q);
    const pinocchio::SE3& placement = pinocchio::updateFramePlacement(m, d, nm.ee);
    jac.setZero();  // as the Python binding of getFrameJacobian does
    pinocchio::getFrameJacobian(m, d, nm.ee, pinocchio::LOCAL_WORLD_ALIGNED, jac);
    double* error = io.pose_error + 6 * k;
    const double* pd = io.position + 3 * k;
    const double* rd = io.rotation + 9 * k;
    const auto& p = placement.translation();
    const auto& r = placement.rotation();
    for (int i = 0; i < 3; ++i) error[i] = pd[i] - p[i];
    Eigen::Matrix3d relative;  // R_d R^T
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) relative(i, j) = rd[3 * i] * r(j, 0) + rd[3 * i + 1] * r(j, 1) + rd[3 * i + 2] * r(j, 2);
    const Eigen::Vector3d w = pinocchio::log3(relative);
    for (int i = 0; i < 3; ++i) error[3 + i] = w[i];
    double* force = io.force + 6 * k;
    for (int i = 0; i < 6; ++i) force[i] = io.stiffness[i] * error[i];
    double* twist = rec.twist + 6 * k;  // the trial's twist J(q) qd, as model.cartesian_signals records it
    for (int i = 0; i < 6; ++i) {
      double v = 0.0;
      for (int j = 0; j < n; ++j) v += jac(i, j) * qd[j];
      twist[i] = v;
      force[i] = force[i] - v * io.damping[i];
    }
    double* pose = rec.pose + 7 * k;  // and its pose
    for (int i = 0; i < 3; ++i) pose[i] = p[i];
    matrix_to_quat(r, pose + 3);
    if (io.has_ff) {
      const double* ff = io.feedforward + 6 * k;
      for (int i = 0; i < 6; ++i) force[i] = force[i] + ff[i];
    }
    for (int j = 0; j < n; ++j) {
      double t = 0.0;
      for (int i = 0; i < 6; ++i) t += jac(i, j) * force[i];
      tau[j] = t;
    }
    const Vector& extra = io.coriolis ? pinocchio::nonLinearEffects(m, d, q, qd) : pinocchio::computeGeneralizedGravity(m, d, q);
    for (int j = 0; j < n; ++j) {
      double t = tau[j] + extra[j];
      t = np_minimum(t, io.tau_max[j]);   // np.minimum(tau, tau_max)
      t = np_maximum(t, -io.tau_max[j]);  // np.maximum(tau, -tau_max)
      tau[j] = t;
    }
  }
};

// geometry.quat_to_matrix of one quaternion (x, y, z, w): normalize, then R = I + 2 w [v]x + 2 [v]x^2.
Eigen::Matrix3d quat_to_matrix(const double* quat) {
  const double norm = std::sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
  const double x = quat[0] / norm, y = quat[1] / norm, z = quat[2] / norm, w = quat[3] / norm;
  Eigen::Matrix3d r;
  r << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
      2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),   //
      2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return r;
}

// Eigen's Quaterniond::slerp(a, q1) from q0, as franka_example.slerp: into q0.
void slerp_into(double* q0, const double* q1, double a) {
  const double d = q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3];
  const double abs_d = std::abs(d);
  double s0, s1;
  if (abs_d >= 1.0 - std::numeric_limits<double>::epsilon()) {
    s0 = 1.0 - a, s1 = a;
  } else {
    const double theta = std::acos(abs_d), sin_theta = std::sin(theta);
    s0 = std::sin((1.0 - a) * theta) / sin_theta, s1 = std::sin(a * theta) / sin_theta;
  }
  if (d < 0) s1 = -s1;
  for (int i = 0; i < 4; ++i) q0[i] = s0 * q0[i] + s1 * q1[i];
}

// x = A^-1 b for a symmetric positive definite 6 x 6 A by Cholesky, written out (Eigen's LLT is a call per
// factorization and per solve here, and costs more than the arithmetic).
void solve_spd6(const Eigen::Matrix<double, 6, 6>& a, const Eigen::Matrix<double, 6, 1>& b, double* x) {
  double l[6][6], y[6];
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j <= i; ++j) {
      double sum = a(i, j);
      for (int k = 0; k < j; ++k) sum -= l[i][k] * l[j][k];
      l[i][j] = i == j ? std::sqrt(sum) : sum / l[j][j];
    }
  }
  for (int i = 0; i < 6; ++i) {
    double sum = b[i];
    for (int k = 0; k < i; ++k) sum -= l[i][k] * y[k];
    y[i] = sum / l[i][i];
  }
  for (int i = 5; i >= 0; --i) {
    double sum = y[i];
    for (int k = i + 1; k < 6; ++k) sum -= l[k][i] * x[k];
    x[i] = sum / l[i][i];
  }
}

// franka_example_controllers' Cartesian impedance example (ilckit.control.franka_example) through a stack's
// torque path, the same arithmetic; like the impedance loop it records the trial's pose, twist and wrench
// from its kinematics.
struct FrankaExample {
  NativeModel& nm;
  const FrankaExampleIO io;  // by value: built from the fields for this trial
  const RecordIO& rec;
  int n;
  Vector q, qd, v, ns, gravity, coriolis, tau_d;  // preallocated: no heap allocation per sample
  Matrix6x jac;
  BiasPass bias;

  FrankaExample(NativeModel& m, const FrankaExampleIO& c, const RecordIO& r, int dof)
      : nm(m), io(c), rec(r), n(dof), q(dof), qd(dof), v(dof), ns(dof), gravity(dof), coriolis(dof), tau_d(dof),
        jac(6, dof), bias(m.model) {}

  void after_step(long k) { record_wrench(rec, jac, k, n); }

  void torque(const double* q_in, const double* qd_in, long k, double* tau) {
    const pinocchio::Model& m = nm.model;
    pinocchio::Data& d = nm.data;
    for (int i = 0; i < n; ++i) q[i] = q_in[i], qd[i] = qd_in[i];
    pinocchio::computeJointJacobians(m, d, q);
    const pinocchio::SE3& placement = pinocchio::updateFramePlacement(m, d, nm.ee);
    jac.setZero();
    pinocchio::getFrameJacobian(m, d, nm.ee, pinocchio::LOCAL_WORLD_ALIGNED, jac);
    const auto& p = placement.translation();
    const auto& r = placement.rotation();
    if (io.active[0] == 0.0) {  // activation: the measured pose is equilibrium and demo origin, q the nullspace target
      for (int i = 0; i < 3; ++i) io.p_d[i] = p[i], io.p_0[i] = p[i];
      matrix_to_quat(r, io.q_d);
      for (int i = 0; i < n; ++i) io.q_ns[i] = q_in[i];
      io.active[0] = 1.0;
    }
    double* eq = io.equilibrium + 7 * k;
    for (int i = 0; i < 3; ++i) eq[i] = io.p_d[i];
    for (int i = 0; i < 4; ++i) eq[3 + i] = io.q_d[i];
    double error[6];
    for (int i = 0; i < 3; ++i) error[i] = p[i] - io.p_d[i];
    double* pose = rec.pose + 7 * k;
    for (int i = 0; i < 3; ++i) pose[i] = p[i];
    matrix_to_quat(r, pose + 3);  // the measured orientation, recorded and used below
    if (io.quaternion_error) {  // -R vec(Q^-1 Q_d), Q on Q_d's hemisphere (franka_example.quaternion_error)
      double qm[4] = {pose[3], pose[4], pose[5], pose[6]};
      const double* qd_ = io.q_d;
      if (qd_[0] * qm[0] + qd_[1] * qm[1] + qd_[2] * qm[2] + qd_[3] * qm[3] < 0.0)
        for (int i = 0; i < 4; ++i) qm[i] = -qm[i];
      const double norm2 = qm[0] * qm[0] + qm[1] * qm[1] + qm[2] * qm[2] + qm[3] * qm[3];
      const double v1[3] = {-qm[0] / norm2, -qm[1] / norm2, -qm[2] / norm2}, w1 = qm[3] / norm2;
      const double* v2 = qd_;
      const double w2 = qd_[3];
      const double vec[3] = {
          w1 * v2[0] + w2 * v1[0] + (v1[1] * v2[2] - v1[2] * v2[1]),
          w1 * v2[1] + w2 * v1[1] + (v1[2] * v2[0] - v1[0] * v2[2]),
          w1 * v2[2] + w2 * v1[2] + (v1[0] * v2[1] - v1[1] * v2[0]),
      };
      for (int i = 0; i < 3; ++i) error[3 + i] = -(r(i, 0) * vec[0] + r(i, 1) * vec[1] + r(i, 2) * vec[2]);
    } else {
      const Eigen::Matrix3d relative = r * quat_to_matrix(io.q_d).transpose();  // R R_d^T
      const Eigen::Vector3d w = pinocchio::log3(relative);
      for (int i = 0; i < 3; ++i) error[3 + i] = w[i];
    }
    double* pose_error = io.pose_error + 6 * k;
    for (int i = 0; i < 6; ++i) pose_error[i] = -error[i];
    double* force = io.force + 6 * k;
    double* twist = rec.twist + 6 * k;
    for (int i = 0; i < 6; ++i) {
      double t = 0.0;
      for (int j = 0; j < n; ++j) t += jac(i, j) * qd[j];
      twist[i] = t;
      force[i] = -io.k_now[i] * error[i] - io.d_now[i] * t;
    }
    // nullspace: (I - J^T (J J^T + lambda^2 I)^-1 J) (k_ns (q_ns - q) - 2 sqrt(k_ns) dq)
    // (small products written out: Eigen's general kernels cost more than the arithmetic at n = 7)
    Eigen::Matrix<double, 6, 6> gram;
    for (int i = 0; i < 6; ++i)
      for (int l = 0; l <= i; ++l) {
        double g = 0.0;
        for (int j = 0; j < n; ++j) g += jac(i, j) * jac(l, j);
        gram(i, l) = gram(l, i) = g;
      }
    for (int i = 0; i < 6; ++i) gram(i, i) += io.pinv_damping * io.pinv_damping;
    const double kns = io.kns_now[0];
    const double kd_ns = 2.0 * std::sqrt(kns);
    for (int j = 0; j < n; ++j) v[j] = kns * (io.q_ns[j] - q[j]) - kd_ns * qd[j];
    Eigen::Matrix<double, 6, 1> jv;
    for (int i = 0; i < 6; ++i) {
      double t = 0.0;
      for (int j = 0; j < n; ++j) t += jac(i, j) * v[j];
      jv[i] = t;
    }
    double x[6];
    solve_spd6(gram, jv, x);  // J J^T + lambda^2 I: symmetric positive definite
    double* tau_ns = io.tau_nullspace + k * n;
    if (bias.exact) {
      bias(m, d, qd, io.coriolis, coriolis, gravity);  // d.J and d.oMi from computeJointJacobians above
    } else {  // a joint with a bias term: Pinocchio's algorithms (a second kinematics pass)
      gravity = pinocchio::computeGeneralizedGravity(m, d, q);
      if (io.coriolis) coriolis = pinocchio::nonLinearEffects(m, d, q, qd) - gravity;
    }
    for (int j = 0; j < n; ++j) {
      double back = 0.0, task = 0.0;
      for (int i = 0; i < 6; ++i) back += jac(i, j) * x[i], task += jac(i, j) * force[i];
      ns[j] = v[j] - back;
      tau_d[j] = task;
    }
    for (int j = 0; j < n; ++j) {
      tau_ns[j] = ns[j];
      tau_d[j] = tau_d[j] + ns[j];
    }
    if (io.coriolis)
      for (int j = 0; j < n; ++j) tau_d[j] = tau_d[j] + coriolis[j];
    // the torque path against tau_J_d: the controller's rate limit, the hardware low-pass, libfranka's rate limit
    const bool saturate = std::isfinite(io.delta_tau_max), lowpass = io.command_gain != 1.0;
    const bool limit = std::isfinite(io.rate_step);
    const double h = io.dt, rate = io.rate_step / h, g = io.command_gain;
    for (int j = 0; j < n; ++j) {
      const double last = io.tau_sent[j];
      double command = tau_d[j];
      if (saturate) command = last + np_minimum(np_maximum(command - last, -io.delta_tau_max), io.delta_tau_max);
      if (lowpass) command = g * command + (1.0 - g) * last;
      if (limit) command = last + np_minimum(np_maximum((command - last) / h, -rate), rate) * h;
      io.tau_sent[j] = command;
      tau[j] = np_minimum(np_maximum(command + gravity[j], -io.tau_max[j]), io.tau_max[j]);
    }
    // the gain and equilibrium filters, after the command
    const double a = io.filter_params;
    for (int i = 0; i < 6; ++i) {
      io.k_now[i] = a * io.stiffness[i] + (1.0 - a) * io.k_now[i];
      io.d_now[i] = a * io.damping[i] + (1.0 - a) * io.d_now[i];
    }
    io.kns_now[0] = a * io.nullspace_stiffness + (1.0 - a) * kns;
    const bool demo = io.demo[k] != 0.0;
    for (int i = 0; i < 3; ++i) {
      const double target = demo ? io.p_0[i] + io.demo_offset[3 * k + i] : io.position[3 * k + i];
      io.p_d[i] = a * target + (1.0 - a) * io.p_d[i];
    }
    slerp_into(io.q_d, io.target_quat + 4 * k, a);
  }
};

struct ComputedTorque {
  NativeModel& nm;
  const ComputedTorqueIO io;  // by value: built from the fields for this trial
  int n;
  Vector q, qd, acc;
  std::vector<double> error, u;

  ComputedTorque(NativeModel& m, const ComputedTorqueIO& c, int dof)
      : nm(m), io(c), n(dof), q(dof), qd(dof), acc(dof), error(dof), u(dof) {}

  void after_step(long) {}  // no kinematics here: the trial's Cartesian signals come after the loop

  void torque(const double* q_in, const double* qd_in, long k, double* tau) {
    const long row = k * n;
    double* u_fb = io.u_fb + row;
    for (int i = 0; i < n; ++i) {
      q[i] = q_in[i], qd[i] = qd_in[i];
      error[i] = io.q_des[row + i] - q_in[i];  // error = q_d[k] - q
      // u_fb = kp (error - r) + kd (qd_d - qd - r_dot)
      const double p_term = io.kp[i] * (error[i] - io.r[row + i]);
      const double d_term = io.kd[i] * ((io.qd_des[row + i] - qd_in[i]) - io.r_dot[row + i]);
      u_fb[i] = p_term + d_term;
      acc[i] = (io.qdd_des[row + i] + u_fb[i]) - io.u_ilc[row + i];  // acc = qdd_d + u_fb - u_ilc
    }
    if (io.has_dob) {
      const DobIO& o = io.dob;
      if (o.enabled) {  // transposed direct form II, DisturbanceObserver.step
        for (int i = 0; i < n; ++i) {
          const double e = error[i];
          const double ui = io.u_ilc[row + i] - u_fb[i];
          const double y = (o.bq[i] * e + o.bu[i] * ui) + o.s1[i];
          o.s1[i] = ((o.bq[n + i] * e + o.bu[n + i] * ui) - o.a[n + i] * y) + o.s2[i];
          o.s2[i] = (o.bq[2 * n + i] * e + o.bu[2 * n + i] * ui) - o.a[2 * n + i] * y;
          o.out[i] = y;
        }
      }
      double* u_dob = io.u_dob + row;
      for (int i = 0; i < n; ++i) {
        u_dob[i] = o.out[i];
        acc[i] = acc[i] + o.out[i];
      }
    }
    const Vector& t = pinocchio::rnea(nm.model, nm.data, q, qd, acc);
    const double* friction = io.friction + row;
    for (int i = 0; i < n; ++i) {
      double v = t[i] + friction[i];
      v = np_minimum(np_maximum(v, -io.tau_max[i]), io.tau_max[i]);  // np.clip
      tau[i] = v;
    }
  }
};

// ---------------------------------------------------------------- the loop
template <class Controller>
void run(Controller& ctrl, const PlantIO& plant, const SensorIO& sensors, const RecordIO& rec, long samples, int n,
         const ProgressIO& progress) {
  LogGuard guard;
  const mjData* d = plant.d;
  for (long k = 0; k < samples; ++k) {
    const long row = k * n;
    if (plant.wrench) set_external_wrench(plant, plant.wrench_rows == 1 ? 0 : k, n);
    for (int i = 0; i < n; ++i) {
      rec.q[row + i] = sensors.q[i];
      rec.qd[row + i] = sensors.qd[i];
      rec.q_true[row + i] = d->qpos[i];
    }
    double* tau = rec.tau + row;
    ctrl.torque(sensors.q, sensors.qd, k, tau);
    plant_step(plant, sensors, tau, k, n);
    for (int i = 0; i < n; ++i) rec.tau_ext[row + i] = d->qfrc_constraint[i] + plant.external[i];
    // joint friction loss is a constraint too but not an external torque: remove its rows (unit Jacobian)
    for (int r = 0; r < d->nefc; ++r) {
      if (d->efc_type[r] == mjCNSTR_FRICTION_DOF && d->efc_id[r] < n) rec.tau_ext[row + d->efc_id[r]] -= d->efc_force[r];
    }
    ctrl.after_step(k);
    if (progress.fn && k % progress.chunk == 0) progress.fn(progress.ctx, k);
  }
}

}  // namespace

namespace {

// Each controller loop.cpp runs: its struct built from the fields, then the loop. A new controller is
// one function here and one row of kControllers.
template <class Controller>
void checked_run(Controller& ctrl, const LoopFields& fields, const PlantIO& plant, const SensorIO& sensors,
                 const RecordIO& rec, const Sizes& z, const ProgressIO& progress) {
  for (const Fields* f : {&fields.plant, &fields.sensors, &fields.controller, &fields.trial}) f->check_all_read();
  run(ctrl, plant, sensors, rec, z.samples, static_cast<int>(z.n), progress);
}

using RunFn = void (*)(NativeModel&, const LoopFields&, const PlantIO&, const SensorIO&, const RecordIO&,
                       const Sizes&, const ProgressIO&);

void run_impedance(NativeModel& model, const LoopFields& f, const PlantIO& plant, const SensorIO& sensors,
                   const RecordIO& base, const Sizes& z, const ProgressIO& progress) {
  const RecordIO rec = with_cartesian_records(base, f.trial, z);
  Impedance c(model, impedance_io(f.controller, z), rec, static_cast<int>(z.n));
  checked_run(c, f, plant, sensors, rec, z, progress);
}

void run_franka_example(NativeModel& model, const LoopFields& f, const PlantIO& plant, const SensorIO& sensors,
                        const RecordIO& base, const Sizes& z, const ProgressIO& progress) {
  const RecordIO rec = with_cartesian_records(base, f.trial, z);
  FrankaExample c(model, franka_example_io(f.controller, z), rec, static_cast<int>(z.n));
  checked_run(c, f, plant, sensors, rec, z, progress);
}

void run_computed_torque(NativeModel& model, const LoopFields& f, const PlantIO& plant, const SensorIO& sensors,
                         const RecordIO& rec, const Sizes& z, const ProgressIO& progress) {
  ComputedTorque c(model, computed_torque_io(f.controller, z), static_cast<int>(z.n));
  checked_run(c, f, plant, sensors, rec, z, progress);
}

// name (the Python class's LOOP) -> its run
const std::pair<const char*, RunFn> kControllers[] = {
    {"impedance", &run_impedance},
    {"franka_example", &run_franka_example},
    {"computed_torque", &run_computed_torque},
};

}  // namespace

std::vector<std::string> loop_controllers() {
  std::vector<std::string> names;
  for (const auto& [name, _] : kControllers) names.emplace_back(name);
  return names;
}

void run_loop(const std::string& controller, NativeModel& model, const LoopFields& fields, long samples,
              const ProgressIO& progress) {
  const Sizes z{samples, model.model.nv, fields.m->nv};
  for (const auto& [name, fn] : kControllers) {
    if (controller != name) continue;
    const PlantIO plant = plant_io(fields, z);
    const SensorIO sensors = sensor_io(fields.sensors, z);
    const RecordIO rec = record_io(fields.trial, z);
    fn(model, fields, plant, sensors, rec, z, progress);
    return;
  }
  throw std::invalid_argument("loop.cpp runs no controller named " + controller);
}

// ---------------------------------------------------------------- checks
void model_rnea(NativeModel& m, const double* q, const double* v, const double* a, double* tau) {
  const int n = m.model.nv;
  Vector qv = Eigen::Map<const Vector>(q, n), vv = Eigen::Map<const Vector>(v, n), av = Eigen::Map<const Vector>(a, n);
  const Vector& t = pinocchio::rnea(m.model, m.data, qv, vv, av);
  for (int i = 0; i < n; ++i) tau[i] = t[i];
}

void model_frame_pose(NativeModel& m, const double* q, double* position, double* rotation) {
  Vector qv = Eigen::Map<const Vector>(q, m.model.nq);
  pinocchio::computeJointJacobians(m.model, m.data, qv);
  const pinocchio::SE3& placement = pinocchio::updateFramePlacement(m.model, m.data, m.ee);
  for (int i = 0; i < 3; ++i) {
    position[i] = placement.translation()[i];
    for (int j = 0; j < 3; ++j) rotation[3 * i + j] = placement.rotation()(i, j);
  }
}

void model_log3(const double* rotation, double* out) {
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = rotation[3 * i + j];
  const Eigen::Vector3d w = pinocchio::log3(r);
  for (int i = 0; i < 3; ++i) out[i] = w[i];
}

// ---------------------------------------------------------------- cartesian signals

void cartesian_signals(NativeModel& nm, const double* q, const double* qd, const double* tau_ext, long samples,
                       double* pose, double* twist, double* wrench) {
  const pinocchio::Model& m = nm.model;
  pinocchio::Data& d = nm.data;
  const int n = m.nv;
  Vector qk(n), vk(n);
  Matrix6x J = Matrix6x::Zero(6, n);
  for (long k = 0; k < samples; ++k) {
    for (int i = 0; i < n; ++i) qk[i] = q[k * n + i], vk[i] = qd[k * n + i];
    // pose and twist J qd from one kinematics pass with velocities (the frame's velocity at its
    // origin in base-frame axes is J_LWA qd); the Jacobian only where there is a torque to map
    pinocchio::forwardKinematics(m, d, qk, vk);
    const pinocchio::SE3& placement = pinocchio::updateFramePlacement(m, d, nm.ee);
    for (int i = 0; i < 3; ++i) pose[7 * k + i] = placement.translation()[i];
    matrix_to_quat(placement.rotation(), pose + 7 * k + 3);
    const pinocchio::Motion v = pinocchio::getFrameVelocity(m, d, nm.ee, pinocchio::LOCAL_WORLD_ALIGNED);
    for (int i = 0; i < 3; ++i) twist[6 * k + i] = v.linear()[i], twist[6 * k + 3 + i] = v.angular()[i];
    // tau_ext = J^T F  ->  F = (J^T)^-1 tau_ext for a square J with |det J| > 1e-9, else least squares;
    // no external torque, no wrench
    double* f = wrench + 6 * k;
    if (!any_nonzero(tau_ext + k * n, n)) {
      for (int i = 0; i < 6; ++i) f[i] = 0.0;
      continue;
    }
    pinocchio::computeJointJacobians(m, d, qk);
    J.setZero();
    pinocchio::getFrameJacobian(m, d, nm.ee, pinocchio::LOCAL_WORLD_ALIGNED, J);
    wrench_from_torque(J, tau_ext + k * n, f);
  }
}

}  // namespace ilc
