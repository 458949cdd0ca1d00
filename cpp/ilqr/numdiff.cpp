#include "ilqr/numdiff.hpp"

#include "common/error.hpp"

namespace assocvae::ilqr {

void numdiff_step(Problem& p, int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u, double h,
                  StepDerivatives& out) {
  const int n = p.state_dim(), m = p.control_dim();
  ASSOCVAE_CHECK(x.size() == n && u.size() == m, "numdiff_step: x must have ", n, " and u ", m,
                 " values");
  ASSOCVAE_CHECK(h > 0, "numdiff_step: h must be > 0");
  out.resize(n, m);
  Eigen::VectorXd fp(n), fm(n);
  StepDerivatives dp, dm;
  dp.resize(n, m);
  dm.resize(n, m);
  // Central differences in coordinate i of the state (wrt_x) or of the control.
  auto column = [&](bool wrt_x, int i) {
    Eigen::VectorXd xp = x, xm = x, up = u, um = u;
    (wrt_x ? xp : up)[i] += h;
    (wrt_x ? xm : um)[i] -= h;
    const double lp = p.step(t, xp, up, fp), lm = p.step(t, xm, um, fm);
    p.step_derivatives(t, xp, up, dp);
    p.step_derivatives(t, xm, um, dm);
    (wrt_x ? out.fx : out.fu).col(i) = (fp - fm) / (2 * h);
    (wrt_x ? out.lx : out.lu)[i] = (lp - lm) / (2 * h);
    if (wrt_x) {
      out.lxx.col(i) = (dp.lx - dm.lx) / (2 * h);
      out.lux.col(i) = (dp.lu - dm.lu) / (2 * h);
    } else {
      out.luu.col(i) = (dp.lu - dm.lu) / (2 * h);
    }
  };
  for (int i = 0; i < n; ++i) column(true, i);
  for (int i = 0; i < m; ++i) column(false, i);
}

void numdiff_terminal(Problem& p, CRef<Eigen::VectorXd> x, double h, Eigen::Ref<Eigen::VectorXd> lx,
                      Eigen::Ref<Eigen::MatrixXd> lxx) {
  const int n = p.state_dim();
  ASSOCVAE_CHECK(x.size() == n && lx.size() == n && lxx.rows() == n && lxx.cols() == n,
                 "numdiff_terminal: sizes must match the state dimension ", n);
  ASSOCVAE_CHECK(h > 0, "numdiff_terminal: h must be > 0");
  Eigen::VectorXd xp, xm, gp(n), gm(n);
  Eigen::MatrixXd H(n, n);
  for (int i = 0; i < n; ++i) {
    xp = x;
    xm = x;
    xp[i] += h;
    xm[i] -= h;
    lx[i] = (p.terminal(xp) - p.terminal(xm)) / (2 * h);
    p.terminal_derivatives(xp, gp, H);
    p.terminal_derivatives(xm, gm, H);
    lxx.col(i) = (gp - gm) / (2 * h);
  }
}

}  // namespace assocvae::ilqr
