// Factorisations of the cascade; see factor.hpp.
#include "factor.hpp"

#include <algorithm>
#include <cmath>

namespace hqp {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// Singular values (sorted descending) above max(ATOL, RTOL σ_max): linalg._rank_cut.
Index rank_cut(const VectorXd& s) {
  if (s.size() == 0) return 0;
  const double floor = std::max(ATOL, RTOL * s[0]);
  Index rank = 0;
  for (Index i = 0; i < s.size(); ++i) rank += s[i] > floor ? 1 : 0;
  return rank;
}

namespace {

// Frobenius norm of the upper triangle of the leading k×k block (Householder
// QR keeps its reflectors below the diagonal).
double upper_norm(const MatrixXd& QR, Index k) {
  double sum = 0.0;
  for (Index j = 0; j < k; ++j) sum += QR.col(j).head(j + 1).squaredNorm();
  return std::sqrt(sum);
}

// Whether the triangular factor R of a QR of M proves rank(M) = k under the
// reference's floors: σ_min ≥ 1/‖R⁻¹‖_F and σ_max ≤ ‖R‖_F, so the test below
// implies σ_min > max(ATOL, RTOL σ_max). Fills Rinv = R⁻¹. When it fails the
// caller takes the SVD, which decides the rank exactly as linalg does.
bool certified_full_rank(const MatrixXd& QR, Index k, MatrixXd& Rinv) {
  if (k == 0) return false;
  Rinv.setIdentity(k, k);
  QR.topLeftCorner(k, k).triangularView<Eigen::Upper>().solveInPlace(Rinv);
  if (!Rinv.allFinite()) return false;
  const double sigma_min_bound = 1.0 / Rinv.norm();
  return sigma_min_bound > std::max(ATOL, RTOL * upper_norm(QR, k));
}

// Upper-triangular R̃ with R̃ᵀR̃ = SᵀS + λ²I, S square upper triangular (k×k):
// the QR of [S; λI], so that the damped Hessian is never formed.
template <class Square>
void damped_factor(const Square& S, double lam, SmallQR& qr, MatrixXd& Rd) {
  const Index k = S.cols();
  MatrixXd& stacked = qr.matrix();
  stacked.setZero(2 * k, k);
  stacked.topRows(k) = S;
  stacked.bottomRows(k).diagonal().setConstant(lam);
  qr.factorize();
  Rd = qr.matrixQR().topRows(k).triangularView<Eigen::Upper>();
}

// The SVD the reference takes (Jacobi: the most accurate, and the rank floors
// see the same singular values to round-off).
void svd_of(const MatrixXd& M, LevelWork& w, bool thin_u, VectorXd& s, const MatrixXd*& U,
            const MatrixXd*& V) {
  w.svd.compute(M, (thin_u ? Eigen::ComputeThinU : 0) | Eigen::ComputeFullV);
  s = w.svd.singularValues();
  U = &w.svd.matrixU();
  V = &w.svd.matrixV();
}

// The factorisation of `M` (its columns all non-zero) into w.rank, w.T, w.hw,
// w.aw, w.Nm.
void factor_columns(const MatrixXd& M, LevelWork& w, double lam) {
  const Index m = M.rows();
  const Index r = M.cols();
  w.T_identity = false;
  w.hw.setZero(r);
  w.aw.setZero(r);
  const double lam2 = lam * lam;
  if (m >= r) {  // M = Q R: full column rank means no null space
    w.qr.compute(M);
    if (certified_full_rank(w.qr.matrixQR(), r, w.Rinv)) {
      w.rank = r;
      w.Uty = w.rhs;  // Qᵀ rhs
      w.qr.apply_qt(w.Uty);
      const auto R = w.qr.matrixQR().topLeftCorner(r, r).triangularView<Eigen::Upper>();
      if (lam == 0.0) {  // ŵ = R z: ½||ŵ − Qᵀrhs||²
        w.T = w.Rinv;
        w.aw = -w.Uty.head(r);
      } else {  // ŵ = R̃ z, R̃ᵀR̃ = RᵀR + λ²I
        damped_factor(R, lam, w.qr_damped, w.Rd);
        w.T.setIdentity(r, r);
        w.Rd.triangularView<Eigen::Upper>().solveInPlace(w.T);
        w.aw.noalias() = R.transpose() * w.Uty.head(r);
        w.Rd.triangularView<Eigen::Upper>().transpose().solveInPlace(w.aw);
        w.aw = -w.aw;
      }
      w.hw.setOnes();
      w.Nm.resize(r, 0);
      return;
    }
  } else {  // Mᵀ = Q R, M = Rᵀ Q₁ᵀ: full row rank leaves the null space Q₂
    w.qr.compute(M.transpose());
    if (certified_full_rank(w.qr.matrixQR(), m, w.Rinv)) {
      w.rank = m;
      w.Nm_from_reflectors = true;
      // T = Q [L 0; 0 I] (L m × m) is formed only if the level's QP needs it
      // (ensure_basis): the closed-form step and Z's update take Q's reflectors.
      w.T_lazy = true;
      const auto R = w.qr.matrixQR().topLeftCorner(m, m).triangularView<Eigen::Upper>();
      if (lam == 0.0) {  // ŵ₁ = Rᵀ Q₁ᵀ z = M z: ½||ŵ₁ − rhs||²
        w.L = w.Rinv.transpose();
        w.aw.head(m) = -w.rhs;
      } else {  // ŵ₁ = R̃ Q₁ᵀ z, R̃ᵀR̃ = R Rᵀ + λ²I
        // [Rᵀ; λI] is lower-over-diagonal; its QR gives R̃ all the same.
        damped_factor(R.transpose(), lam, w.qr_damped, w.Rd);
        w.L.setIdentity(m, m);
        w.Rd.triangularView<Eigen::Upper>().solveInPlace(w.L);
        w.aw.head(m).noalias() = R * w.rhs;
        w.Rd.triangularView<Eigen::Upper>().transpose().solveInPlace(w.aw.head(m));
        w.aw.head(m) = -w.aw.head(m);
      }
      w.hw.head(m).setOnes();
      w.hw.tail(r - m).setConstant(lam2);
      return;
    }
  }
  // The reference's way: one SVD, singular values at or below the floor cut.
  VectorXd s;
  const MatrixXd* U = nullptr;
  const MatrixXd* V = nullptr;
  svd_of(M, w, true, s, U, V);
  w.rank = rank_cut(s);
  w.T = *V;
  w.Uty.noalias() = U->leftCols(w.rank).transpose() * w.rhs;
  for (Index i = 0; i < r; ++i) w.hw[i] = lam2 + (i < w.rank ? s[i] * s[i] : 0.0);
  for (Index i = 0; i < w.rank; ++i) w.aw[i] = -s[i] * w.Uty[i];
  w.Nm = V->rightCols(r - w.rank);
}

}  // namespace

void ensure_basis(LevelWork& w) {
  if (!w.T_lazy) return;
  const Index r = w.qr.rows();
  const Index m = w.qr.cols();
  w.qr.full_q(w.Q);
  w.T.resize(r, r);
  w.T.leftCols(m).noalias() = w.Q.leftCols(m) * w.L;
  w.T.rightCols(r - m) = w.Q.rightCols(r - m);
  w.Nm = w.Q.rightCols(r - m);
  w.T_lazy = false;
}

void closed_form_step(LevelWork& w) {
  const Index r = w.hw.size();
  w.Uty.resize(r);
  for (Index i = 0; i < r; ++i) w.Uty[i] = w.hw[i] > 0.0 ? -w.aw[i] / w.hw[i] : 0.0;
  if (w.T_identity) {
    w.z = w.Uty;
  } else if (w.T_lazy) {  // z = Q [L u₁; u₂], u₂ = 0 (no gradient on M's null space)
    const Index m = w.qr.cols();
    w.z.setZero(r);
    w.z.head(m).noalias() = w.L * w.Uty.head(m);
    w.z.tail(r - m) = w.Uty.tail(r - m);
    w.qr.apply_q(w.z);
  } else {
    w.z.noalias() = w.T * w.Uty;
  }
}

void factor(LevelWork& w, double lam) {
  const Index r = w.M.cols();
  w.Nm_from_reflectors = false;
  w.T_lazy = false;
  if (w.identity_scale != 0.0 && w.M.rows() >= r) {
    // A = c I: M = c Z, and Z's columns are orthonormal, so MᵀM = c² I: every
    // singular value is |c| (above the rank floor), T = I, no null space. A
    // posture task over all joints, often the last level and the largest.
    const double c = w.identity_scale;
    w.rank = r;
    w.T_identity = true;
    w.hw.setConstant(r, c * c + lam * lam);
    w.aw.noalias() = -(w.M.transpose() * w.rhs);
    w.Nm.resize(r, 0);
    return;
  }
  // A coordinate of z that M does not touch is flat for the level (zero
  // curvature, zero gradient): it stays an axis of the basis T exactly. Mixed
  // into the other flat directions by the factorisation, it would couple to
  // the inequality rows and drift under the proximal loop's round-off.
  w.columns.clear();
  for (Index j = 0; j < r; ++j) {
    if ((w.M.col(j).array() != 0.0).any()) w.columns.push_back(j);
  }
  const Index rc = Index(w.columns.size());
  if (rc == r) {
    factor_columns(w.M, w, lam);
    return;
  }
  w.Mc.resize(w.M.rows(), rc);
  for (Index k = 0; k < rc; ++k) w.Mc.col(k) = w.M.col(w.columns[size_t(k)]);
  if (rc > 0) {
    factor_columns(w.Mc, w, lam);
  } else {
    w.rank = 0;
    w.T.resize(0, 0);
    w.hw.resize(0);
    w.aw.resize(0);
    w.Nm.resize(0, 0);
  }
  ensure_basis(w);  // the embedding needs T and Nm themselves
  w.Nm_from_reflectors = false;
  // Embed: the factored columns, then one axis per untouched coordinate.
  w.Tc.swap(w.T);
  w.T.setZero(r, r);
  w.Nc.swap(w.Nm);
  w.Nm.setZero(r, w.Nc.cols() + (r - rc));
  const Eigen::VectorXd hw = w.hw, aw = w.aw;
  w.hw.setConstant(r, lam * lam);
  w.aw.setZero(r);
  w.hw.head(rc) = hw;
  w.aw.head(rc) = aw;
  for (Index k = 0; k < rc; ++k) {
    const Index i = w.columns[size_t(k)];
    w.T.row(i).head(rc) = w.Tc.row(k);
    w.Nm.row(i).head(w.Nc.cols()) = w.Nc.row(k);
  }
  for (Index j = 0, extra = 0; j < r; ++j) {
    if ((w.M.col(j).array() != 0.0).any()) continue;
    w.T(j, rc + extra) = 1.0;
    w.Nm(j, w.Nc.cols() + extra) = 1.0;
    ++extra;
  }
  w.T_identity = false;
}

// Orthonormal null-space basis of K (rows × r), as linalg.nullspace_basis:
// by a QR when it certifies full rank, by the SVD otherwise. Zero rows (held
// rows that no longer depend on z) change neither the rank nor the null space.
void null_basis(const MatrixXd& K_in, LevelWork& w, MatrixXd& out) {
  const Index r = K_in.cols();
  Index live = 0;
  for (Index i = 0; i < K_in.rows(); ++i) live += (K_in.row(i).array() != 0.0).any() ? 1 : 0;
  MatrixXd K(live, r);
  for (Index i = 0, j = 0; i < K_in.rows(); ++i) {
    if ((K_in.row(i).array() != 0.0).any()) K.row(j++) = K_in.row(i);
  }
  if (live == 0) {
    out.setIdentity(r, r);
    return;
  }
  if (live >= r) {
    w.qr.compute(K);
    if (certified_full_rank(w.qr.matrixQR(), r, w.Rinv)) {
      out.resize(r, 0);
      return;
    }
  } else {
    w.qr.compute(K.transpose());
    if (certified_full_rank(w.qr.matrixQR(), live, w.Rinv)) {
      w.qr.full_q(w.Q);
      out = w.Q.rightCols(r - live);
      return;
    }
  }
  VectorXd s;
  const MatrixXd* U = nullptr;
  const MatrixXd* V = nullptr;
  svd_of(K, w, false, s, U, V);
  out = V->rightCols(r - rank_cut(s));
}


}  // namespace hqp
