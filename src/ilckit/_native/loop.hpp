// The compiled closed loop of ilckit.runner.run_trial: plain C++ over raw buffers.
//
// Every buffer is owned by Python (numpy arrays of the plant, its sensors, the
// controller and the trial) and is row-major float64. Each object's class declares the
// fields the loop reads (ilckit.loop_fields); module.cpp checks every array against that
// declaration and fills a Fields by name; loop.cpp reads them by name and runs the same
// arithmetic, in the same order, as the Python reference loop (ilckit.sim.plant,
// ilckit.sim.sensors, ilckit.control).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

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

// One size loop.cpp needs of an array's axis: exactly `size`, or at least `size` (rows: one per sample).
struct Dim {
  long size = 0;
  bool at_least = false;
};
using Need = std::vector<Dim>;

// One object's fields for the compiled loop, by name: what its Python class declares (LOOP_FIELDS,
// ilckit.loop_fields), each array checked by module.cpp against the declared shape (resolved here from
// the trial's samples and the models' sizes). loop.cpp reads each field by name once, before the first
// sample, saying the shape its arithmetic needs (checked against the array itself, so a declaration
// that promises less than loop.cpp reads is refused, never read out of bounds) and whether it may be
// absent (optional_in). Asking for an undeclared name, or leaving a declared one unread
// (check_all_read), is an error naming the class and the field. The arrays are the Python objects'
// own memory.
class Fields {
 public:
  Fields() = default;
  Fields(std::string owner, std::string declared_in) : owner_(std::move(owner)), declared_in_(std::move(declared_in)) {}
  const std::string& owner() const { return owner_; }

  void put_array(const std::string& name, double* data, std::vector<long> shape, bool writable) {
    Entry& e = add(name);
    e.kind = writable ? Kind::out : Kind::in, e.data = data, e.shape = std::move(shape);
  }
  void put_number(const std::string& name, double value) { add(name).kind = Kind::number, entries_[name].value = value; }
  void put_flag(const std::string& name, bool value) { add(name).kind = Kind::flag, entries_[name].value = value; }
  void put_integer(const std::string& name, long value) {
    add(name).kind = Kind::integer, entries_[name].value = static_cast<double>(value);
  }
  void put_group(const std::string& name, std::shared_ptr<Fields> group) {
    Entry& e = add(name);
    e.kind = Kind::group, e.group = std::move(group);
  }

  // an array the loop reads, of at least the shape it needs; never absent
  const double* in(const char* name, const Need& need) const { return present(array(name, Kind::in, need), name); }
  // an array the loop reads, or nullptr where the (optional) field is None
  const double* optional_in(const char* name, const Need& need) const { return array(name, Kind::in, need).data; }
  // an array the loop writes; never absent
  double* out(const char* name, const Need& need) const { return present(array(name, Kind::out, need), name); }
  // the rows an array has (its first size; 0 for None)
  long rows(const char* name) const {
    const Entry& e = find(name);
    if (e.kind != Kind::in && e.kind != Kind::out) throw wrong(name, "an array");
    return e.data && !e.shape.empty() ? e.shape[0] : 0;
  }
  double number(const char* name) const { return get(name, Kind::number).value; }
  bool flag(const char* name) const { return get(name, Kind::flag).value != 0.0; }
  long integer(const char* name) const { return static_cast<long>(get(name, Kind::integer).value); }
  // another object's fields; nullptr where the (optional) group is None
  const Fields* group(const char* name) const { return get(name, Kind::group).group.get(); }

  // every declared field was read by loop.cpp (in a group too)
  void check_all_read() const {
    std::string unread;
    for (const auto& [name, e] : entries_) {
      if (!e.read) unread += (unread.empty() ? "" : ", ") + name;
      if (e.group) e.group->check_all_read();
    }
    if (!unread.empty())
      throw std::invalid_argument(declared_in_ + " declares loop fields that loop.cpp never reads: " + unread);
  }

 private:
  enum class Kind { in, out, number, flag, integer, group };
  struct Entry {
    Kind kind = Kind::number;
    double* data = nullptr;
    std::vector<long> shape;
    double value = 0.0;
    std::shared_ptr<Fields> group;
    mutable bool read = false;
  };
  Entry& add(const std::string& name) {
    if (entries_.count(name)) throw std::invalid_argument(declared_in_ + " declares " + name + " twice");
    return entries_[name];
  }
  std::invalid_argument wrong(const char* name, const char* what) const {
    return std::invalid_argument(owner_ + "." + name + " is declared as another kind; loop.cpp reads it as " + what);
  }
  const Entry& find(const char* name) const {
    const auto it = entries_.find(name);
    if (it == entries_.end())
      throw std::invalid_argument("loop.cpp reads " + owner_ + "." + name + ", which " + declared_in_ +
                                  " does not declare");
    it->second.read = true;
    return it->second;
  }
  const Entry& get(const char* name, Kind kind) const {
    const Entry& e = find(name);
    if (e.kind != kind) {
      static const char* what[] = {"an array it reads", "an array it writes", "a number", "a flag", "an integer",
                                   "a group"};
      throw wrong(name, what[static_cast<int>(kind)]);
    }
    return e;
  }
  static std::string text(const std::vector<long>& shape) {
    std::string s = "(";
    for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
    return s + (shape.size() == 1 ? ",)" : ")");
  }
  static std::string text(const Need& need) {
    std::string s = "(";
    for (size_t i = 0; i < need.size(); ++i) s += (i ? ", " : "") + std::string(need[i].at_least ? ">=" : "") + std::to_string(need[i].size);
    return s + (need.size() == 1 ? ",)" : ")");
  }
  const Entry& array(const char* name, Kind kind, const Need& need) const {
    const Entry& e = get(name, kind);
    if (!e.data) return e;
    bool ok = e.shape.size() == need.size();
    for (size_t i = 0; ok && i < need.size(); ++i) ok = need[i].at_least ? e.shape[i] >= need[i].size : e.shape[i] == need[i].size;
    if (!ok)
      throw std::invalid_argument("loop.cpp reads " + owner_ + "." + name + " as shape " + text(need) +
                                  "; the array is " + text(e.shape) + " (see " + declared_in_ + ")");
    return e;
  }
  template <class E>
  double* present(const E& e, const char* name) const {
    if (!e.data) throw std::invalid_argument(owner_ + "." + name + " is None; loop.cpp needs it (" + declared_in_ + ")");
    return e.data;
  }
  std::string owner_, declared_in_;
  std::map<std::string, Entry> entries_;
};

// The objects of one trial, each by its declared fields: the plant, its sensors, the controller, and
// the trial's own (what run_trial records, the external wrench it applies).
struct LoopFields {
  const mjModel* m = nullptr;
  mjData* d = nullptr;
  Fields plant, sensors, controller, trial;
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

// The closed loop of the controller loop.cpp knows as `controller` (its Python class's LOOP) for `samples`
// periods; throws std::invalid_argument for an unknown controller or fields that do not match.
void run_loop(const std::string& controller, NativeModel& model, const LoopFields& fields, long samples,
              const ProgressIO& progress);
// The controllers run_loop runs, by the names their Python classes declare as LOOP.
std::vector<std::string> loop_controllers();

// model.cartesian_signals: TCP pose (N, 7: x y z qx qy qz qw), twist (N, 6) and
// external wrench (N, 6) from joint samples q, qd (N, n) and tau_ext (N, n).
void cartesian_signals(NativeModel& model, const double* q, const double* qd, const double* tau_ext, long samples,
                       double* pose, double* twist, double* wrench);

}  // namespace ilc
