// NativeModel from a URDF string, exactly as ilckit.model.NominalModel builds it:
// pinocchio.buildModelFromXML(urdf) (fixed base) with the robot's armature.
#include <pinocchio/parsers/urdf.hpp>

#include "native_model.hpp"

namespace ilc {

std::shared_ptr<NativeModel> build_model(const std::string& urdf_xml, const double* armature, int n_armature,
                                         const std::string& ee_frame) {
  pinocchio::Model model;
  pinocchio::urdf::buildModelFromXML(urdf_xml, model);
  if (n_armature != model.nv) {
    throw std::invalid_argument("armature has " + std::to_string(n_armature) + " values, the model has " +
                                std::to_string(model.nv) + " velocities");
  }
  for (int i = 0; i < model.nv; ++i) model.armature[i] = armature[i];
  // the link's (BODY) frame: a joint may have the link's name (SO-100's "gripper"), and its frame differs
  if (!model.existFrame(ee_frame, pinocchio::BODY)) {
    throw std::invalid_argument("link '" + ee_frame + "' is not in the URDF model");
  }
  const pinocchio::FrameIndex ee = model.getFrameId(ee_frame, pinocchio::BODY);
  return std::make_shared<NativeModel>(std::move(model), ee);
}

const char* pinocchio_version() { return PINOCCHIO_VERSION; }

int model_nq(const NativeModel& m) { return m.model.nq; }
int model_nv(const NativeModel& m) { return m.model.nv; }
long model_ee_id(const NativeModel& m) { return static_cast<long>(m.ee); }

}  // namespace ilc
