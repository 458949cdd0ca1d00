// Eigen type aliases used across the engine. numpy arrays are C-ordered, so
// matrices that cross the Python boundary are row-major.
#pragma once

#include <Eigen/Core>

namespace assocvae {

using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Eigen::MatrixXd;
using Eigen::MatrixXf;
using Eigen::VectorXd;
using Eigen::VectorXf;

template <typename M>
using CRef = const Eigen::Ref<const M>&;

}  // namespace assocvae
