// Building a compiled robot::Arm from the chain description that
// assocvae.robot.Arm holds (arrays per segment), shared by the robot and
// iLQR bindings.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "registry.hpp"
#include "robot/arm.hpp"

namespace assocvae::bind {

inline std::shared_ptr<const robot::Arm> make_arm(
    const std::vector<std::string>& names, const std::vector<bool>& revolute,
    CArray<double> rotations, CArray<double> translations, CArray<double> axes,
    CArray<double> lower, CArray<double> upper, CArray<double> masses, CArray<double> coms,
    CArray<double> inertias, const std::string& base, const std::string& tip,
    CArray<double> tip_rotation, CArray<double> tip_translation) {
  const py::ssize_t k = static_cast<py::ssize_t>(names.size());
  if (static_cast<py::ssize_t>(revolute.size()) != k)
    throw py::value_error("revolute: one flag per joint");
  check_ndim(rotations, 3, "rotations");
  check_dim(rotations, 0, k, "rotations");
  check_dim(rotations, 1, 3, "rotations");
  check_dim(rotations, 2, 3, "rotations");
  check_ndim(inertias, 3, "inertias");
  check_dim(inertias, 0, k, "inertias");
  check_dim(inertias, 1, 3, "inertias");
  check_dim(inertias, 2, 3, "inertias");
  for (auto* a : {&translations, &axes, &coms}) {
    check_ndim(*a, 2, "translations/axes/coms");
    check_dim(*a, 0, k, "translations/axes/coms");
    check_dim(*a, 1, 3, "translations/axes/coms");
  }
  for (auto* a : {&lower, &upper, &masses}) {
    check_ndim(*a, 1, "lower/upper/masses");
    check_dim(*a, 0, k, "lower/upper/masses");
  }
  check_ndim(tip_rotation, 2, "tip_rotation");
  check_dim(tip_rotation, 0, 3, "tip_rotation");
  check_dim(tip_rotation, 1, 3, "tip_rotation");
  check_ndim(tip_translation, 1, "tip_translation");
  check_dim(tip_translation, 0, 3, "tip_translation");
  std::vector<robot::Segment> chain(k);
  for (py::ssize_t j = 0; j < k; ++j) {
    robot::Segment& s = chain[j];
    s.name = names[j];
    s.type = revolute[j] ? robot::JointType::Revolute : robot::JointType::Fixed;
    for (int r = 0; r < 3; ++r) {
      s.translation(r) = translations.at(j, r);
      s.axis(r) = axes.at(j, r);
      s.child.com(r) = coms.at(j, r);
      for (int c = 0; c < 3; ++c) {
        s.rotation(r, c) = rotations.at(j, r, c);
        s.child.inertia(r, c) = inertias.at(j, r, c);
      }
    }
    s.lower = lower.at(j);
    s.upper = upper.at(j);
    s.child.mass = masses.at(j);
  }
  Eigen::Matrix3d tR;
  Eigen::Vector3d tp;
  for (int r = 0; r < 3; ++r) {
    tp(r) = tip_translation.at(r);
    for (int c = 0; c < 3; ++c) tR(r, c) = tip_rotation.at(r, c);
  }
  return std::make_shared<const robot::Arm>(chain, base, tip, tR, tp);
}

}  // namespace assocvae::bind
