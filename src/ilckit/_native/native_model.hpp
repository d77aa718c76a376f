// The Pinocchio side of NativeModel (included by model.cpp and loop.cpp only).
#pragma once

#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include "loop.hpp"

namespace ilc {

struct NativeModel {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::FrameIndex ee = 0;
  explicit NativeModel(pinocchio::Model m, pinocchio::FrameIndex ee_id) : model(std::move(m)), data(model), ee(ee_id) {}
};

}  // namespace ilc
