// Householder QR of a tall matrix (m ≥ k), in place, for the small blocks of
// the cascade (tens of rows): Eigen's HouseholderQR spends more on setting up
// its blocked kernels and temporaries than on the arithmetic at that size.
//
// A = Q [R; 0], Q = H₀ H₁ … H_{k−1}, H_j = I − τ_j v_j v_jᵀ with v_j[j] = 1
// and v_j below the diagonal of column j (LAPACK's geqr2 layout).
#pragma once

#include <Eigen/Dense>
#include <cmath>

namespace hqp {

class SmallQR {
 public:
  //! Factorises `A` (m × k, m ≥ k), which it copies.
  template <class Matrix>
  void compute(const Matrix& A) {
    QR_ = A;
    factorize();
  }
  //! Factorises QR() in place (fill it with the matrix first).
  Eigen::MatrixXd& matrix() { return QR_; }
  void factorize();

  Eigen::Index rows() const { return QR_.rows(); }
  Eigen::Index cols() const { return QR_.cols(); }
  //! R is the upper triangle of the leading k × k block.
  const Eigen::MatrixXd& matrixQR() const { return QR_; }

  //! x ← Q x (x of length m).
  template <class Vector>
  void apply_q(Vector& x) const {
    for (Eigen::Index j = QR_.cols() - 1; j >= 0; --j) reflect(j, x);
  }
  //! x ← Qᵀ x.
  template <class Vector>
  void apply_qt(Vector& x) const {
    for (Eigen::Index j = 0; j < QR_.cols(); ++j) reflect(j, x);
  }
  //! The full m × m orthogonal factor Q.
  void full_q(Eigen::MatrixXd& Q) const;
  //! Z ← Z Q (Z with m columns): k rank-one updates, 4·rows(Z)·m·k flops,
  //! where the product with the formed Q would take 2·rows(Z)·m².
  void apply_q_right(Eigen::MatrixXd& Z) const;

 private:
  template <class Vector>
  void reflect(Eigen::Index j, Vector& x) const {
    const double t = tau_[j];
    if (t == 0.0) return;
    const Eigen::Index below = QR_.rows() - j - 1;
    const auto v = QR_.col(j).tail(below);
    auto xb = x.segment(j + 1, below);
    const double s = t * (x[j] + v.dot(xb));
    x[j] -= s;
    xb -= s * v;
  }

  Eigen::MatrixXd QR_;
  Eigen::VectorXd tau_;
};

}  // namespace hqp
