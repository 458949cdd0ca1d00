// Central finite differences of a Problem's dynamics and costs, the oracle
// against which analytic derivatives are checked:
//
//   f_x[:, i] ~ (f(x + h e_i, u) - f(x - h e_i, u)) / 2h,   likewise f_u, l_x, l_u,
//
// and, for Hessians, differences of the analytic gradients
//   l_xx[:, i] ~ (l_x(x + h e_i) - l_x(x - h e_i)) / 2h   (exact-Hessian problems only;
//   Gauss-Newton Hessians are compared with their own definition instead).
#pragma once

#include "ilqr/ilqr.hpp"

namespace assocvae::ilqr {

/// fx, fu, lx, lu of step t by central differences with step h (the Hessian
/// fields of `out` are filled by differencing the analytic gradients).
void numdiff_step(Problem& p, int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u, double h,
                  StepDerivatives& out);

/// Terminal gradient (and Hessian from differenced analytic gradients).
void numdiff_terminal(Problem& p, CRef<Eigen::VectorXd> x, double h, Eigen::Ref<Eigen::VectorXd> lx,
                      Eigen::Ref<Eigen::MatrixXd> lxx);

}  // namespace assocvae::ilqr
