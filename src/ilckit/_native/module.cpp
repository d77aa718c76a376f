// ilckit._loop: Python bindings (nanobind) of the compiled closed loop in loop.cpp (the learning
// kernels are another extension, ilckit._kernels, in kernels_module.cpp: no MuJoCo, no Pinocchio).
//
// The Python glue (ilckit/native.py) gathers the plant's, sensors' and controller's
// numpy arrays into dicts; this file checks every array (dtype float64, C order,
// shape, writable where the loop writes) without converting or copying any, so the
// loop reads and writes the Python objects' own memory.
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include "loop.hpp"

namespace nb = nanobind;

namespace ilc {
const char* pinocchio_version();
}

namespace {

template <class T>
using Array = nb::ndarray<T, nb::c_contig, nb::device::cpu>;

struct Model {
  std::shared_ptr<ilc::NativeModel> p;
  std::shared_ptr<std::mutex> lock = std::make_shared<std::mutex>();  // one trial at a time per model
};

std::string describe(const char* key, const std::vector<long>& shape) {
  std::string s = std::string(key) + " must be a C-contiguous float64 array of shape (";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + (shape[i] < 0 ? std::string("*") : std::to_string(shape[i]));
  return s + (shape.size() == 1 ? ",)" : ")");
}

// shape: exact sizes; a negative first size -m means "at least m rows".
template <class T>
T* array(const nb::dict& d, const char* key, const std::vector<long>& shape) {
  if (!d.contains(key)) throw nb::key_error(key);
  Array<T> a;
  if (!nb::try_cast(d[key], a, false)) throw nb::type_error((describe(key, shape) + (std::is_const_v<T> ? "" : ", writable")).c_str());
  bool ok = a.ndim() == shape.size();
  for (size_t i = 0; ok && i < shape.size(); ++i) {
    const long want = shape[i], have = static_cast<long>(a.shape(i));
    ok = (i == 0 && want < 0) ? have >= -want : have == want;
  }
  if (!ok) throw nb::value_error(describe(key, shape).c_str());
  return a.data();
}
const double* in(const nb::dict& d, const char* key, const std::vector<long>& shape) {
  return array<const double>(d, key, shape);
}
double* out(const nb::dict& d, const char* key, const std::vector<long>& shape) { return array<double>(d, key, shape); }
bool is_none(const nb::dict& d, const char* key) { return !d.contains(key) || d[key].is_none(); }

struct Progress {
  nb::object callback;
};

void progress_fn(void* ctx, long k) {
  nb::gil_scoped_acquire gil;
  if (PyErr_CheckSignals() != 0) throw nb::python_error();
  auto* p = static_cast<Progress*>(ctx);
  if (!p->callback.is_none()) p->callback(k);
}

struct Common {
  ilc::PlantIO plant;
  ilc::SensorIO sensors;
  ilc::RecordIO rec;
};

Common common(const Model& model, std::uintptr_t mj_model, std::uintptr_t mj_data, long samples, const nb::dict& plant,
              const nb::dict& sensors, const nb::dict& rec) {
  if (!model.p) throw nb::value_error("model is not initialized");
  const long n = ilc::model_nv(*model.p);
  if (ilc::model_nq(*model.p) != n) throw nb::value_error("the nominal model must have nq == nv");
  if (samples < 0) throw nb::value_error("samples must be >= 0");
  Common c;
  ilc::PlantIO& p = c.plant;
  p.m = reinterpret_cast<const mjModel*>(mj_model);
  p.d = reinterpret_cast<mjData*>(mj_data);
  if (!p.m || !p.d) throw nb::value_error("null MuJoCo model or data");
  // the robot's joints come first (native.why_not checks their addresses); a scene's own joints follow
  if (p.m->nu != n || p.m->nq < n || p.m->nv < n)
    throw nb::value_error("the MuJoCo model must have nu == the nominal model's dof <= nq, nv");
  p.substeps = nb::cast<int>(plant["substeps"]);
  if (p.substeps < 1) throw nb::value_error("substeps must be >= 1");
  p.disturbance = out(plant, "disturbance", {n});
  p.external = out(plant, "external", {n});
  if (!is_none(plant, "wrench")) {
    Array<const double> wrench;
    if (!nb::try_cast(plant["wrench"], wrench, false) || wrench.ndim() != 2 || wrench.shape(1) != 6 ||
        (wrench.shape(0) != 1 && static_cast<long>(wrench.shape(0)) < samples))
      throw nb::value_error(describe("wrench", {-1, 6}).c_str());
    p.wrench = wrench.data(), p.wrench_rows = static_cast<long>(wrench.shape(0));
    p.offset = in(plant, "offset", {n});
    p.ee_site = nb::cast<int>(plant["ee_site"]);
    if (p.ee_site < 0 || p.ee_site >= p.m->nsite) throw nb::value_error("ee_site is not a site of the MuJoCo model");
    p.jacp = out(plant, "jacp", {3, p.m->nv});
    p.jacr = out(plant, "jacr", {3, p.m->nv});
  }
  if (is_none(plant, "noise")) {
    p.noise = nullptr, p.noise_rows = 0;
  } else {
    Array<const double> noise;
    if (!nb::try_cast(plant["noise"], noise, false) || noise.ndim() != 2 || (noise.shape(0) > 0 && noise.shape(1) != (size_t)n))
      throw nb::type_error(describe("noise", {-1, n}).c_str());
    p.noise = noise.data(), p.noise_rows = static_cast<long>(noise.shape(0));
  }
  if (!is_none(plant, "phi1")) {
    p.phi1 = in(plant, "phi1", {n});
    p.phi2 = in(plant, "phi2", {n});
    p.phi2phi3 = in(plant, "phi2phi3", {n});
    p.sigmoid_offset = in(plant, "sigmoid_offset", {n});
  }
  p.base = out(plant, "base", {n});
  p.friction = out(plant, "friction", {n});

  ilc::SensorIO& s = c.sensors;
  s.resolution = is_none(sensors, "resolution") ? nullptr : in(sensors, "resolution", {n});
  s.exact_velocity = nb::cast<bool>(sensors["exact_velocity"]);
  s.alpha = nb::cast<double>(sensors["alpha"]);
  s.inv_dt = nb::cast<double>(sensors["inv_dt"]);
  s.q = out(sensors, "q", {n});
  s.qd = out(sensors, "qd", {n});
  s.prev = out(sensors, "prev", {n});
  s.raw = out(sensors, "raw", {n});

  ilc::RecordIO& r = c.rec;
  r.q = out(rec, "q", {-samples, n});
  r.qd = out(rec, "qd", {-samples, n});
  r.tau = out(rec, "tau", {-samples, n});
  r.q_true = out(rec, "q_true", {-samples, n});
  r.tau_ext = out(rec, "tau_ext", {-samples, n});
  return c;
}

template <class F>
void run_locked(const Model& model, long samples, nb::object progress, F&& body) {
  Progress ctx{std::move(progress)};
  ilc::ProgressIO pio;
  // Without a callback the loop never takes the GIL (a trial is short: Ctrl-C waits for its end).
  pio.fn = ctx.callback.is_none() ? nullptr : &progress_fn;
  pio.ctx = &ctx;
  pio.chunk = samples / 50 > 1 ? samples / 50 : 1;
  nb::gil_scoped_release release;
  std::lock_guard<std::mutex> guard(*model.lock);
  body(pio);
}

void run_impedance(const Model& model, std::uintptr_t mj_model, std::uintptr_t mj_data, long samples,
                   const nb::dict& plant, const nb::dict& sensors, const nb::dict& ctrl, const nb::dict& rec,
                   nb::object progress) {
  Common c = common(model, mj_model, mj_data, samples, plant, sensors, rec);
  const long n = ilc::model_nv(*model.p);
  ilc::ImpedanceIO io;
  io.stiffness = in(ctrl, "stiffness", {6});
  io.damping = in(ctrl, "damping", {6});
  io.position = in(ctrl, "position", {-samples, 3});
  io.rotation = in(ctrl, "rotation", {-samples, 3, 3});
  io.feedforward = in(ctrl, "feedforward", {-samples, 6});
  io.has_ff = nb::cast<bool>(ctrl["has_ff"]);
  io.coriolis = nb::cast<bool>(ctrl["coriolis"]);
  io.tau_max = in(ctrl, "tau_max", {n});
  io.force = out(ctrl, "force", {-samples, 6});
  io.pose_error = out(ctrl, "pose_error", {-samples, 6});
  c.rec.pose = out(rec, "pose", {-samples, 7});
  c.rec.twist = out(rec, "twist", {-samples, 6});
  c.rec.wrench = out(rec, "wrench_ext", {-samples, 6});
  run_locked(model, samples, std::move(progress), [&](const ilc::ProgressIO& pio) {
    ilc::run_impedance(*model.p, c.plant, c.sensors, io, c.rec, samples, pio);
  });
}

void run_franka_example(const Model& model, std::uintptr_t mj_model, std::uintptr_t mj_data, long samples,
                        const nb::dict& plant, const nb::dict& sensors, const nb::dict& ctrl, const nb::dict& rec,
                        nb::object progress) {
  Common c = common(model, mj_model, mj_data, samples, plant, sensors, rec);
  const long n = ilc::model_nv(*model.p);
  ilc::FrankaExampleIO io;
  io.stiffness = in(ctrl, "stiffness", {6});
  io.damping = in(ctrl, "damping", {6});
  io.position = in(ctrl, "position", {-samples, 3});
  io.target_quat = in(ctrl, "target_quat", {-samples, 4});
  io.demo = in(ctrl, "demo", {-samples});
  io.demo_offset = in(ctrl, "demo_offset", {-samples, 3});
  io.nullspace_stiffness = nb::cast<double>(ctrl["nullspace_stiffness"]);
  io.filter_params = nb::cast<double>(ctrl["filter_params"]);
  io.delta_tau_max = nb::cast<double>(ctrl["delta_tau_max"]);
  io.command_gain = nb::cast<double>(ctrl["command_gain"]);
  io.rate_step = nb::cast<double>(ctrl["rate_step"]);
  io.dt = nb::cast<double>(ctrl["dt"]);
  io.pinv_damping = nb::cast<double>(ctrl["pinv_damping"]);
  io.coriolis = nb::cast<bool>(ctrl["coriolis"]);
  io.quaternion_error = nb::cast<bool>(ctrl["quaternion_error"]);
  io.tau_max = in(ctrl, "tau_max", {n});
  io.p_d = out(ctrl, "p_d", {3});
  io.q_d = out(ctrl, "q_d", {4});
  io.p_0 = out(ctrl, "p_0", {3});
  io.q_ns = out(ctrl, "q_ns", {n});
  io.active = out(ctrl, "active", {1});
  io.tau_sent = out(ctrl, "tau_sent", {n});
  io.k_now = out(ctrl, "k_now", {6});
  io.d_now = out(ctrl, "d_now", {6});
  io.kns_now = out(ctrl, "kns_now", {1});
  io.force = out(ctrl, "force", {-samples, 6});
  io.pose_error = out(ctrl, "pose_error", {-samples, 6});
  io.equilibrium = out(ctrl, "equilibrium", {-samples, 7});
  io.tau_nullspace = out(ctrl, "tau_nullspace", {-samples, n});
  c.rec.pose = out(rec, "pose", {-samples, 7});
  c.rec.twist = out(rec, "twist", {-samples, 6});
  c.rec.wrench = out(rec, "wrench_ext", {-samples, 6});
  run_locked(model, samples, std::move(progress), [&](const ilc::ProgressIO& pio) {
    ilc::run_franka_example(*model.p, c.plant, c.sensors, io, c.rec, samples, pio);
  });
}

void run_computed_torque(const Model& model, std::uintptr_t mj_model, std::uintptr_t mj_data, long samples,
                         const nb::dict& plant, const nb::dict& sensors, const nb::dict& ctrl, const nb::dict& rec,
                         nb::object progress) {
  Common c = common(model, mj_model, mj_data, samples, plant, sensors, rec);
  const long n = ilc::model_nv(*model.p);
  ilc::ComputedTorqueIO io;
  io.kp = in(ctrl, "kp", {n});
  io.kd = in(ctrl, "kd", {n});
  io.q_des = in(ctrl, "q_des", {-samples, n});
  io.qd_des = in(ctrl, "qd_des", {-samples, n});
  io.qdd_des = in(ctrl, "qdd_des", {-samples, n});
  io.r = in(ctrl, "r", {-samples, n});
  io.r_dot = in(ctrl, "r_dot", {-samples, n});
  io.u_ilc = in(ctrl, "u_ilc", {-samples, n});
  io.friction = in(ctrl, "friction", {-samples, n});
  io.tau_max = in(ctrl, "tau_max", {n});
  io.u_fb = out(ctrl, "u_fb", {-samples, n});
  io.u_dob = out(ctrl, "u_dob", {-samples, n});
  io.has_dob = !is_none(ctrl, "dob");
  if (io.has_dob) {
    nb::dict dob = nb::cast<nb::dict>(ctrl["dob"]);
    io.dob.enabled = nb::cast<bool>(dob["enabled"]);
    io.dob.bq = in(dob, "bq", {3, n});
    io.dob.bu = in(dob, "bu", {3, n});
    io.dob.a = in(dob, "a", {3, n});
    io.dob.s1 = out(dob, "s1", {n});
    io.dob.s2 = out(dob, "s2", {n});
    io.dob.out = out(dob, "out", {n});
  }
  run_locked(model, samples, std::move(progress), [&](const ilc::ProgressIO& pio) {
    ilc::run_computed_torque(*model.p, c.plant, c.sensors, io, c.rec, samples, pio);
  });
}


}  // namespace

NB_MODULE(_loop, m) {
  m.doc() = "ilckit's compiled closed loop (Pinocchio + MuJoCo C API); use it through ilckit.native.";
  m.attr("MUJOCO_HEADER_VERSION") = mjVERSION_HEADER;
  m.attr("PINOCCHIO_VERSION") = ilc::pinocchio_version();
  nb::exception<ilc::MujocoError>(m, "MujocoError", PyExc_RuntimeError);
  m.def("mujoco_version", []() { return mj_version(); }, "mj_version() of the loaded libmujoco.");

  nb::class_<Model>(m, "Model", "Pinocchio model built from URDF XML with the given armature (as NominalModel).")
      .def(
          "__init__",
          [](Model* self, const std::string& urdf, Array<const double> armature, const std::string& ee_frame) {
            if (armature.ndim() != 1) throw nb::value_error("armature must be 1-D");
            new (self) Model{ilc::build_model(urdf, armature.data(), static_cast<int>(armature.shape(0)), ee_frame)};
          },
          nb::arg("urdf"), nb::arg("armature"), nb::arg("ee_frame"))
      .def_prop_ro("nq", [](const Model& s) { return ilc::model_nq(*s.p); })
      .def_prop_ro("nv", [](const Model& s) { return ilc::model_nv(*s.p); })
      .def_prop_ro("ee_id", [](const Model& s) { return ilc::model_ee_id(*s.p); })
      .def(
          "rnea",
          [](Model& s, Array<const double> q, Array<const double> v, Array<const double> a, Array<double> tau) {
            const size_t n = ilc::model_nv(*s.p);
            for (size_t size : {q.size(), v.size(), a.size(), tau.size()})
              if (size != n) throw nb::value_error("rnea: every vector must have nv values");
            std::lock_guard<std::mutex> guard(*s.lock);
            ilc::model_rnea(*s.p, q.data(), v.data(), a.data(), tau.data());
          },
          nb::arg("q"), nb::arg("v"), nb::arg("a"), nb::arg("out").noconvert(),
          "rnea(q, v, a, out): inverse dynamics into out.")
      .def(
          "frame_pose",
          [](Model& s, Array<const double> q, Array<double> position, Array<double> rotation) {
            if (q.size() != (size_t)ilc::model_nq(*s.p) || position.size() != 3 || rotation.size() != 9)
              throw nb::value_error("frame_pose: q (nq,), position (3,), rotation (3, 3)");
            std::lock_guard<std::mutex> guard(*s.lock);
            ilc::model_frame_pose(*s.p, q.data(), position.data(), rotation.data());
          },
          nb::arg("q"), nb::arg("position").noconvert(), nb::arg("rotation").noconvert(),
          "frame_pose(q, position, rotation): TCP placement at q into the two outputs.")
      .def(
          "cartesian_signals",
          [](Model& s, Array<const double> q, Array<const double> qd, Array<const double> tau_ext, Array<double> pose,
             Array<double> twist, Array<double> wrench) {
            const size_t n = ilc::model_nv(*s.p), rows = q.ndim() == 2 ? q.shape(0) : 0;
            auto check = [&](const auto& a, size_t cols, const char* name) {
              if (a.ndim() != 2 || a.shape(0) != rows || a.shape(1) != cols)
                throw nb::value_error((std::string("cartesian_signals: ") + name + " has the wrong shape").c_str());
            };
            check(q, n, "q"), check(qd, n, "qd"), check(tau_ext, n, "tau_ext");
            check(pose, 7, "pose"), check(twist, 6, "twist"), check(wrench, 6, "wrench");
            nb::gil_scoped_release release;
            std::lock_guard<std::mutex> guard(*s.lock);
            ilc::cartesian_signals(*s.p, q.data(), qd.data(), tau_ext.data(), static_cast<long>(rows), pose.data(),
                                   twist.data(), wrench.data());
          },
          nb::arg("q"), nb::arg("qd"), nb::arg("tau_ext"), nb::arg("pose").noconvert(), nb::arg("twist").noconvert(),
          nb::arg("wrench").noconvert(),
          "cartesian_signals(q, qd, tau_ext, pose, twist, wrench): model.cartesian_signals into the outputs.");

  m.def(
      "log3",
      [](Array<const double> r, Array<double> out) {
        if (r.size() != 9 || out.size() != 3) throw nb::value_error("log3: rotation (3, 3), out (3,)");
        ilc::model_log3(r.data(), out.data());
      },
      nb::arg("rotation"), nb::arg("out").noconvert(), "log3(R, out): pinocchio's log3 compiled here (for checks).");
  m.def("run_impedance", &run_impedance, nb::arg("model"), nb::arg("mj_model"), nb::arg("mj_data"), nb::arg("samples"),
        nb::arg("plant"), nb::arg("sensors"), nb::arg("controller"), nb::arg("record"), nb::arg("progress").none(),
        "Closed loop of CartesianImpedance on the plant for `samples` periods.");
  m.def("run_franka_example", &run_franka_example, nb::arg("model"), nb::arg("mj_model"), nb::arg("mj_data"),
        nb::arg("samples"), nb::arg("plant"), nb::arg("sensors"), nb::arg("controller"), nb::arg("record"),
        nb::arg("progress").none(), "Closed loop of FrankaExampleImpedance on the plant for `samples` periods.");
  m.def("run_computed_torque", &run_computed_torque, nb::arg("model"), nb::arg("mj_model"), nb::arg("mj_data"),
        nb::arg("samples"), nb::arg("plant"), nb::arg("sensors"), nb::arg("controller"), nb::arg("record"),
        nb::arg("progress").none(), "Closed loop of ComputedTorque (+ DOB) on the plant for `samples` periods.");
}
