#include "steps.hpp"

#include <algorithm>
#include <cmath>

namespace hqp {

void scaled_steps(const Eigen::Ref<const RowMatrix>& partial, const Eigen::Ref<const Eigen::VectorXd>& x,
                  const std::vector<double>& scales, const Eigen::Map<const RowMatrix>* last_steps,
                  std::vector<double>& mu, double max_factor, Eigen::Ref<RowMatrix> steps,
                  Eigen::Ref<Eigen::VectorXd> v) {
  const Eigen::Index L = partial.rows();
  steps = partial;
  for (Eigen::Index k = L - 1; k > 0; --k) steps.row(k) -= partial.row(k - 1);
  v = scales[size_t(L - 1)] * (x - partial.row(L - 1).transpose());
  for (Eigen::Index k = 0; k < L; ++k) v += scales[size_t(k)] * steps.row(k).transpose();
  if (last_steps == nullptr || last_steps->rows() != L || last_steps->cols() != steps.cols()) {
    return;
  }
  for (Eigen::Index k = 0; k < L; ++k) {
    const double s = steps.row(k).squaredNorm();
    const double s_last = last_steps->row(k).squaredNorm();
    const double dot = steps.row(k).dot(last_steps->row(k));
    const double norm = std::sqrt(s * s_last);
    double& m = mu[size_t(k)];
    if (norm > 0.0 && dot < -0.5 * norm) {
      m = std::min(max_factor, 2.0 * m);  // the step reversed
    } else {
      m = std::max(1.0, m / 1.25);
    }
  }
}

}  // namespace hqp
