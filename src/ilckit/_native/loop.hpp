// The compiled closed loop of ilckit.runner.run_trial: plain C++ over raw buffers.
//
// Every buffer is owned by Python (numpy arrays of the plant, its sensors, the
// controller and the trial) and is row-major float64. module.cpp checks shapes and
// fills these structs; loop.cpp runs the same arithmetic, in the same order, as the
// Python reference loop (ilckit.sim.plant, ilckit.sim.sensors, ilckit.control).
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include <mujoco/mujoco.h>

namespace ilc {

// A Pinocchio model and data (opaque here; defined in native_model.hpp).
struct NativeModel;

std::shared_ptr<NativeModel> build_model(const std::string& urdf_xml, const double* armature, int n_armature,
                                         const std::string& ee_frame);
int model_nq(const NativeModel& m);
int model_nv(const NativeModel& m);
long model_ee_id(const NativeModel& m);
// rnea(q, v, a) into tau (nv), and the TCP placement (position 3, rotation 3x3 row-major) at q.
void model_rnea(NativeModel& m, const double* q, const double* v, const double* a, double* tau);
void model_frame_pose(NativeModel& m, const double* q, double* position, double* rotation);
// log3 of a row-major 3x3 rotation (for checks against pinocchio's Python log3).
void model_log3(const double* rotation, double* out);

// Plant.step: disturbance, optional sigmoid friction, substeps of mj_step.
struct PlantIO {
  const mjModel* m = nullptr;
  mjData* d = nullptr;
  int substeps = 1;
  double* disturbance = nullptr;        // (n) offset + external
  const double* noise = nullptr;        // (noise_rows, n)
  long noise_rows = 0;
  double* external = nullptr;           // (n) J^T F of the external wrench, added to tau_ext
  // Plant.set_external_wrench at every sample (run_trial's wrench=); wrench == nullptr for none
  const double* offset = nullptr;   // (n) the mismatch's torque offset
  const double* wrench = nullptr;   // (wrench_rows, 6): force [N], moment [N m] at the TCP, base frame
  long wrench_rows = 0;             // 1: constant; else one row per sample
  int ee_site = -1;                 // the TCP site of mj_jacSite
  double* jacp = nullptr;           // (3, nv) scratch of the plant
  double* jacr = nullptr;           // (3, nv) scratch of the plant
  // sigmoid friction; phi1 == nullptr for none
  const double* phi1 = nullptr;
  const double* phi2 = nullptr;
  const double* phi2phi3 = nullptr;
  const double* sigmoid_offset = nullptr;
  double* base = nullptr;      // (n) scratch of the plant
  double* friction = nullptr;  // (n) scratch of the plant
};

// SensorState.sample.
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

// What run_trial records per sample.
struct RecordIO {
  double* q = nullptr;  // (N, n) each
  double* qd = nullptr;
  double* tau = nullptr;
  double* q_true = nullptr;
  double* tau_ext = nullptr;
  // run_impedance only: the TCP pose (N, 7), twist (N, 6) and external wrench (N, 6) at the
  // controller's kinematics (what model.cartesian_signals computes after the loop otherwise)
  double* pose = nullptr;
  double* twist = nullptr;
  double* wrench = nullptr;
};

// CartesianImpedance.torque.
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

// DisturbanceObserver.step.
struct DobIO {
  bool enabled = true;
  const double* bq = nullptr;  // (3, n)
  const double* bu = nullptr;  // (3, n)
  const double* a = nullptr;   // (3, n)
  double* s1 = nullptr;        // (n) state
  double* s2 = nullptr;        // (n) state
  double* out = nullptr;       // (n) state
};

// ComputedTorque.torque.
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

// Called after sample k whenever k % chunk == 0 (the caller takes the GIL, checks
// signals, reports progress; it may throw to abort the trial).
struct ProgressIO {
  void (*fn)(void* ctx, long k) = nullptr;
  void* ctx = nullptr;
  long chunk = 1;
};

// Thrown when MuJoCo raises an error inside mj_step.
struct MujocoError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

void run_impedance(NativeModel& model, const PlantIO& plant, const SensorIO& sensors, const ImpedanceIO& ctrl,
                   const RecordIO& rec, long samples, const ProgressIO& progress);
void run_franka_example(NativeModel& model, const PlantIO& plant, const SensorIO& sensors, const FrankaExampleIO& ctrl,
                        const RecordIO& rec, long samples, const ProgressIO& progress);
void run_computed_torque(NativeModel& model, const PlantIO& plant, const SensorIO& sensors,
                         const ComputedTorqueIO& ctrl, const RecordIO& rec, long samples, const ProgressIO& progress);

// model.cartesian_signals: TCP pose (N, 7: x y z qx qy qz qw), twist (N, 6) and
// external wrench (N, 6) from joint samples q, qd (N, n) and tau_ext (N, n).
void cartesian_signals(NativeModel& model, const double* q, const double* qd, const double* tau_ext, long samples,
                       double* pose, double* twist, double* wrench);

}  // namespace ilc
