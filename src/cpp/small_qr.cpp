// Householder QR; see small_qr.hpp.
#include "small_qr.hpp"

namespace hqp {

void SmallQR::factorize() {
  const Eigen::Index m = QR_.rows();
  const Eigen::Index k = QR_.cols();
  tau_.setZero(k);
  for (Eigen::Index j = 0; j < k && j < m; ++j) {
    const Eigen::Index below = m - j - 1;
    auto v = QR_.col(j).tail(below);
    const double sigma = v.squaredNorm();
    const double alpha = QR_(j, j);
    if (sigma == 0.0) continue;  // already triangular below: H_j = I
    const double norm = std::sqrt(alpha * alpha + sigma);
    // β of the sign opposite to α, so that α − β never cancels.
    const double beta = alpha <= 0.0 ? norm : -norm;
    v *= 1.0 / (alpha - beta);
    const double t = (beta - alpha) / beta;
    tau_[j] = t;
    QR_(j, j) = beta;
    // Apply H_j to the remaining columns.
    for (Eigen::Index c = j + 1; c < k; ++c) {
      auto y = QR_.col(c).tail(below);
      const double s = t * (QR_(j, c) + v.dot(y));
      QR_(j, c) -= s;
      y -= s * v;
    }
  }
}

void SmallQR::full_q(Eigen::MatrixXd& Q) const {
  const Eigen::Index m = QR_.rows();
  Q.setIdentity(m, m);
  // Q = H₀ … H_{k−1} I, built from the last reflector back (each touches rows j..m).
  for (Eigen::Index j = QR_.cols() - 1; j >= 0; --j) {
    const double t = tau_[j];
    if (t == 0.0) continue;
    const Eigen::Index below = m - j - 1;
    const auto v = QR_.col(j).tail(below);
    for (Eigen::Index c = j; c < m; ++c) {
      auto y = Q.col(c).tail(below);
      const double s = t * (Q(j, c) + v.dot(y));
      Q(j, c) -= s;
      y -= s * v;
    }
  }
}

void SmallQR::apply_q_right(Eigen::MatrixXd& Z) const {
  const Eigen::Index m = QR_.rows();
  Eigen::VectorXd u(Z.rows());
  // Z Q = ((Z H₀) H₁) …; Z H_j = Z − τ_j (Z v_j) v_jᵀ touches columns j..m.
  for (Eigen::Index j = 0; j < QR_.cols(); ++j) {
    const double t = tau_[j];
    if (t == 0.0) continue;
    const Eigen::Index below = m - j - 1;
    const auto v = QR_.col(j).tail(below);
    u = Z.col(j);
    u.noalias() += Z.middleCols(j + 1, below) * v;
    u *= t;
    Z.col(j) -= u;
    Z.middleCols(j + 1, below).noalias() -= u * v.transpose();
  }
}

}  // namespace hqp
