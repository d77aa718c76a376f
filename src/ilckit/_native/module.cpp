// ilckit._loop: Python bindings (nanobind) of the compiled closed loop in loop.cpp (the learning
// kernels are another extension, ilckit._kernels, in kernels_module.cpp: no MuJoCo, no Pinocchio).
//
// The Python glue (ilckit/native.py) packs each object's fields as its class declares them
// (LOOP_FIELDS, ilckit.loop_fields); this file checks every array (dtype float64, C order,
// the declared shape, writable where the loop writes) without converting or copying any, so
// the loop reads and writes the Python objects' own memory, and knows no field by name.
#include <cstdint>
#include <limits>
#include <mutex>
#include <utility>
#include <vector>
#include <optional>
#include <string>

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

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

// The sizes a declared shape's names resolve to, here (not in Python): the trial's samples, the robot's
// joints (the nominal model's nv) and the MuJoCo model's nv.
struct Sizes {
  long samples, n, nv;
};

// A declared shape (ilckit.loop_fields: ints, "n", "nv", and first "N", "*" or "1|N") against an array's.
bool matches(const nb::list& declared, const std::vector<long>& have, const Sizes& z, std::string& text) {
  bool ok = nb::len(declared) == have.size();
  text = "(";
  size_t i = 0;
  for (nb::handle size : declared) {
    const long got = i < have.size() ? have[i] : -1;
    if (nb::isinstance<nb::str>(size)) {
      const std::string name = nb::cast<std::string>(size);
      if (name == "n" || name == "nv") {
        const long want = name == "n" ? z.n : z.nv;
        ok = ok && got == want, text += std::to_string(want);
      } else if (i == 0 && name == "N") {
        ok = ok && got >= z.samples, text += ">=" + std::to_string(z.samples);
      } else if (i == 0 && name == "*") {
        text += "*";
      } else if (i == 0 && name == "1|N") {
        ok = ok && (got == 1 || got >= z.samples), text += "1 or >=" + std::to_string(z.samples);
      } else {
        throw nb::value_error(("unknown size '" + name + "' in a loop field's shape").c_str());
      }
    } else {
      const long want = nb::cast<long>(size);
      ok = ok && got == want, text += std::to_string(want);
    }
    text += ++i < nb::len(declared) ? ", " : "";
  }
  text += i == 1 ? ",)" : ")";
  return ok;
}

// The array `value` as the loop's (its own memory) and its shape, checked against the declared shape.
template <class T>
std::pair<T*, std::vector<long>> array(nb::handle value, const std::string& key, const nb::list& declared,
                                       const Sizes& z) {
  Array<T> a;
  std::string text;
  const bool cast = nb::try_cast(value, a, false);
  std::vector<long> have;
  for (size_t i = 0; cast && i < a.ndim(); ++i) have.push_back(static_cast<long>(a.shape(i)));
  const bool ok = matches(declared, have, z, text);
  const std::string message = key + " must be a C-contiguous float64 array of shape " + text;
  if (!cast) throw nb::type_error((message + (std::is_const_v<T> ? "" : ", writable")).c_str());
  if (!ok) throw nb::value_error(message.c_str());
  return {a.data(), have};
}

struct Progress {
  nb::object callback;
};

void progress_fn(void* ctx, long k) {
  nb::gil_scoped_acquire gil;
  if (PyErr_CheckSignals() != 0) throw nb::python_error();
  auto* p = static_cast<Progress*>(ctx);
  if (!p->callback.is_none()) p->callback(k);
}

// One object's declared fields (ilckit.native packs them from its class's LOOP_FIELDS): a list of
// (name, kind, value, shape), the shape as declared; every array checked here, none converted or copied.
std::shared_ptr<ilc::Fields> fields(const std::string& owner, const std::string& declared_in,
                                    const nb::list& declared, const Sizes& z) {
  auto f = std::make_shared<ilc::Fields>(owner, declared_in);
  for (nb::handle item : declared) {
    const nb::tuple t = nb::cast<nb::tuple>(item);
    if (t.size() != 4) throw nb::value_error("a loop field is (name, kind, value, shape)");
    const std::string name = nb::cast<std::string>(t[0]), kind = nb::cast<std::string>(t[1]);
    const nb::handle value = t[2];
    const std::string key = owner + "." + name;
    if (kind == "in" || kind == "out") {
      const nb::list shape = nb::cast<nb::list>(t[3]);
      if (value.is_none()) {
        f->put_array(name, nullptr, {}, kind == "out");
      } else if (kind == "in") {
        auto [data, have] = array<const double>(value, key, shape, z);
        f->put_array(name, const_cast<double*>(data), std::move(have), false);  // Fields::in hands it back const
      } else {
        auto [data, have] = array<double>(value, key, shape, z);
        f->put_array(name, data, std::move(have), true);
      }
    } else if (kind == "number") {
      f->put_number(name, nb::cast<double>(value));
    } else if (kind == "flag") {
      f->put_flag(name, nb::cast<bool>(value));
    } else if (kind == "integer") {
      f->put_integer(name, nb::cast<long>(value));
    } else if (kind == "group") {
      if (value.is_none()) {
        f->put_group(name, nullptr);
      } else {  // (where its fields are declared, its fields)
        const nb::tuple group = nb::cast<nb::tuple>(value);
        if (group.size() != 2) throw nb::value_error((key + ": a group is (declared in, fields)").c_str());
        f->put_group(name, fields(key, nb::cast<std::string>(group[0]), nb::cast<nb::list>(group[1]), z));
      }
    } else {
      throw nb::value_error((key + ": unknown loop field kind " + kind).c_str());
    }
  }
  return f;
}

void run_loop(const Model& model, const std::string& controller, std::uintptr_t mj_model, std::uintptr_t mj_data,
              long samples, long n, const nb::tuple& owners, const nb::list& plant, const nb::list& sensors,
              const nb::list& ctrl, const nb::list& trial, nb::object progress) {
  if (!model.p) throw nb::value_error("model is not initialized");
  if (ilc::model_nv(*model.p) != n || ilc::model_nq(*model.p) != n)
    throw nb::value_error("the nominal model must have nq == nv == the plant's joints");
  if (samples < 0) throw nb::value_error("samples must be >= 0");
  if (owners.size() != 4)
    throw nb::value_error("owners: (name, declaration) of the plant, sensors, controller and trial");
  ilc::LoopFields f;
  f.m = reinterpret_cast<const mjModel*>(mj_model);
  f.d = reinterpret_cast<mjData*>(mj_data);
  if (!f.m || !f.d) throw nb::value_error("null MuJoCo model or data");
  // the robot's joints come first (native.why_not checks their addresses); a scene's own joints follow
  if (f.m->nu != n || f.m->nq < n || f.m->nv < n)
    throw nb::value_error("the MuJoCo model must have nu == the nominal model's dof <= nq, nv");
  const Sizes z{samples, n, f.m->nv};
  const nb::list* lists[] = {&plant, &sensors, &ctrl, &trial};
  ilc::Fields* targets[] = {&f.plant, &f.sensors, &f.controller, &f.trial};
  for (size_t i = 0; i < 4; ++i) {
    const nb::tuple owner = nb::cast<nb::tuple>(owners[i]);  // (its name, where its fields are declared)
    if (owner.size() != 2) throw nb::value_error("owners: (name, declaration) of the plant, sensors, controller and trial");
    *targets[i] = *fields(nb::cast<std::string>(owner[0]), nb::cast<std::string>(owner[1]), *lists[i], z);
  }
  Progress ctx{std::move(progress)};
  ilc::ProgressIO pio;
  // Without a callback the loop never takes the GIL (a trial is short: Ctrl-C waits for its end).
  pio.fn = ctx.callback.is_none() ? nullptr : &progress_fn;
  pio.ctx = &ctx;
  pio.chunk = samples / 50 > 1 ? samples / 50 : 1;
  nb::gil_scoped_release release;
  std::lock_guard<std::mutex> guard(*model.lock);
  ilc::run_loop(controller, *model.p, f, samples, pio);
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
  m.attr("CONTROLLERS") = nb::tuple(nb::cast(ilc::loop_controllers()));
  m.def("run_loop", &run_loop, nb::arg("model"), nb::arg("controller"), nb::arg("mj_model"), nb::arg("mj_data"),
        nb::arg("samples"), nb::arg("n"), nb::arg("owners"), nb::arg("plant"), nb::arg("sensors"),
        nb::arg("controller_fields"), nb::arg("trial"), nb::arg("progress").none(),
        "Closed loop of the controller loop.cpp knows by `controller` on the plant for `samples` periods; "
        "each object's fields as ilckit.native packs them from its LOOP_FIELDS.");
}
