// Goldfarb–Idnani dual active-set method; see active_set.hpp.
#include "active_set.hpp"

#include <cmath>
#include <limits>

namespace hqp {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// A constraint whose normal has less than this fraction of its (J-transformed)
// length outside the span of the active normals counts as linearly dependent
// on them: a primal step along it would be pure round-off.
constexpr double kDependent = 1e-11;
// An inequality counts as violated when below its bound by more than this,
// relative to the magnitudes that enter its slack (FEASIBILITY_TOL's order).
constexpr double kViolated = 1e-12;
// A violated row that depends on the active ones with no multiplier to give
// way means infeasibility, unless the violation is round-off of a vertex
// solution (many active rows, ill-conditioned): below this it is let be.
constexpr double kRoundOff = 1e-9;
// Multipliers this negative after a warm start mean the guessed active set is
// wrong (rather than round-off on a degenerate constraint).
constexpr double kNegativeMultiplier = 1e-12;

// Rotation (c, s) with [c s; -s c] [a; b] = [rho; 0].
inline void givens(double a, double b, double& c, double& s, double& rho) {
  if (b == 0.0) {
    c = 1.0;
    s = 0.0;
    rho = a;
    return;
  }
  rho = std::sqrt(a * a + b * b);
  c = a / rho;
  s = b / rho;
}

// Columns (i, j) of M times [c -s; s c].
inline void rotate_columns(Eigen::MatrixXd& M, Eigen::Index i, Eigen::Index j, double c,
                           double s) {
  double* mi = M.col(i).data();
  double* mj = M.col(j).data();
  const Eigen::Index n = M.rows();
  for (Eigen::Index k = 0; k < n; ++k) {
    const double a = mi[k];
    const double b = mj[k];
    mi[k] = c * a + s * b;
    mj[k] = -s * a + c * b;
  }
}

}  // namespace

void ConstraintRows::reset(Eigen::Index count, Eigen::Index r, Eigen::Index nv,
                           const Eigen::MatrixXd* T) {
  T_ = T;
  r_ = r;
  nv_ = nv;
  G.setZero(count, r);
  c.resize(count);
  slack.assign(static_cast<size_t>(count), -1);
  sign.assign(static_cast<size_t>(count), 1.0);
  formed_.resize(count, nv);
  is_formed_.assign(static_cast<size_t>(count), 0);
}

void ConstraintRows::finish() {
  norms_.resize(G.rows());
  for (Eigen::Index i = 0; i < G.rows(); ++i) {
    const double extra = slack[static_cast<size_t>(i)] >= 0 ? 1.0 : 0.0;
    norms_[i] = std::sqrt(G.row(i).squaredNorm() + extra);
  }
}

Eigen::Map<const Eigen::VectorXd> ConstraintRows::row(Eigen::Index i) {
  double* out = formed_.row(i).data();
  if (!is_formed_[static_cast<size_t>(i)]) {
    Eigen::Map<Eigen::VectorXd> n(out, nv_);
    if (T_ != nullptr) {
      n.head(r_).noalias() = T_->transpose() * G.row(i).transpose();
    } else {
      n.head(r_) = G.row(i).transpose();
    }
    n.tail(nv_ - r_).setZero();
    const int k = slack[static_cast<size_t>(i)];
    if (k >= 0) n[r_ + k] = sign[static_cast<size_t>(i)];
    is_formed_[static_cast<size_t>(i)] = 1;
  }
  return Eigen::Map<const Eigen::VectorXd>(out, nv_);
}

void ConstraintRows::product(const Eigen::VectorXd& y, Eigen::VectorXd& out) {
  if (T_ != nullptr) {
    t_.noalias() = *T_ * y.head(r_);
    out.noalias() = G * t_;
  } else {
    out.noalias() = G * y.head(r_);
  }
  for (Eigen::Index i = 0; i < G.rows(); ++i) {
    const int k = slack[static_cast<size_t>(i)];
    if (k >= 0) out[i] += sign[static_cast<size_t>(i)] * y[r_ + k];
  }
}

const char* to_string(QPStatus status) {
  switch (status) {
    case QPStatus::Optimal:
      return "optimal";
    case QPStatus::Infeasible:
      return "infeasible";
    case QPStatus::IterationLimit:
      return "iteration limit";
    case QPStatus::NumericalFailure:
      return "numerical failure";
  }
  return "unknown";
}

void DualActiveSetQP::reset(const Eigen::VectorXd& h, const Eigen::VectorXd& a) {
  nv_ = static_cast<int>(h.size());
  q_ = 0;
  // G = diag(h) = L Lᵀ with L = diag(√h): J = L⁻ᵀ is diagonal too.
  J_.setZero(nv_, nv_);
  for (int i = 0; i < nv_; ++i) J_(i, i) = 1.0 / std::sqrt(h[i]);
  R_.setZero(nv_, nv_);
  y_ = -a.cwiseQuotient(h);  // unconstrained minimum
  d_.resize(nv_);
  z_.resize(nv_);
  u_.setZero(nv_);
  active_.clear();
}

double DualActiveSetQP::directions(const Eigen::Ref<const Eigen::VectorXd>& n) {
  d_.noalias() = J_.transpose() * n;
  const int free = nv_ - q_;
  if (free > 0) {
    z_.noalias() = J_.rightCols(free) * d_.tail(free);
  } else {
    z_.setZero();
  }
  if (q_ > 0) {
    r_ = R_.topLeftCorner(q_, q_).triangularView<Eigen::Upper>().solve(d_.head(q_));
  } else {
    r_.resize(0);
  }
  return free > 0 ? d_.tail(free).squaredNorm() : 0.0;
}

void DualActiveSetQP::append_active(int id, double multiplier) {
  // Rotate d's tail onto its first entry, carrying J along, so that
  // Jᵀ [N_active n] = [R d₁; 0 ρ; 0 0] stays upper triangular.
  for (int j = nv_ - 1; j > q_; --j) {
    double c, s, rho;
    givens(d_[j - 1], d_[j], c, s, rho);
    if (s == 0.0) continue;
    d_[j - 1] = rho;
    d_[j] = 0.0;
    rotate_columns(J_, j - 1, j, c, s);
  }
  R_.col(q_).head(q_ + 1) = d_.head(q_ + 1);
  u_[q_] = multiplier;
  active_.push_back(id);
  ++q_;
}

void DualActiveSetQP::drop_active(int position) {
  // Remove the column, then restore the triangle row pair by row pair.
  for (int col = position; col < q_ - 1; ++col) {
    R_.col(col).head(q_) = R_.col(col + 1).head(q_);
    u_[col] = u_[col + 1];
    active_[col] = active_[col + 1];
  }
  R_.col(q_ - 1).setZero();
  active_.pop_back();
  for (int j = position; j < q_ - 1; ++j) {
    double c, s, rho;
    givens(R_(j, j), R_(j + 1, j), c, s, rho);
    if (s == 0.0) continue;
    for (int k = j; k < q_ - 1; ++k) {
      const double a = R_(j, k);
      const double b = R_(j + 1, k);
      R_(j, k) = c * a + s * b;
      R_(j + 1, k) = -s * a + c * b;
    }
    R_(j + 1, j) = 0.0;
    rotate_columns(J_, j, j + 1, c, s);
  }
  --q_;
  u_[q_] = 0.0;
}

bool DualActiveSetQP::add_equalities(ConstraintRows& E) {
  for (Eigen::Index i = 0; i < E.size(); ++i) {
    const auto n = E.row(i);
    const double dd2 = directions(n);
    const double residual = n.dot(y_) - E.c[i];
    if (dd2 <= kDependent * kDependent * d_.squaredNorm()) {
      // Dependent on the equalities already held: consistent or infeasible.
      const double scale = 1.0 + std::abs(E.c[i]) + n.norm() * y_.norm();
      if (std::abs(residual) > 1e3 * kViolated * scale) return false;
      continue;
    }
    const double t = -residual / dd2;
    y_ += t * z_;
    if (q_ > 0) u_.head(q_) -= t * r_;
    append_active(-static_cast<int>(i) - 1, t);
  }
  return true;
}

bool DualActiveSetQP::warm_start(ConstraintRows& N, const std::vector<int>& warm) {
  // Each step lands on the equality-constrained minimum of the set so far,
  // with the stationarity multipliers; it is a valid dual start only if the
  // inequality multipliers end up non-negative.
  for (int j : warm) {
    if (j < 0 || j >= N.size() || is_active_[j] || q_ >= nv_) continue;
    const auto n = N.row(j);
    const double dd2 = directions(n);
    if (dd2 <= kDependent * kDependent * d_.squaredNorm()) continue;
    const double t = -(n.dot(y_) - N.c[j]) / dd2;
    y_ += t * z_;
    if (q_ > 0) u_.head(q_) -= t * r_;
    append_active(j, t);
    is_active_[j] = 1;
  }
  double umax = 0.0;
  for (int k = 0; k < q_; ++k) umax = std::max(umax, std::abs(u_[k]));
  for (int k = 0; k < q_; ++k) {
    if (active_[k] < 0) continue;
    if (u_[k] < -kNegativeMultiplier * (1.0 + umax)) return false;
    u_[k] = std::max(u_[k], 0.0);
  }
  return y_.allFinite();
}

bool DualActiveSetQP::solve_guess(const Eigen::VectorXd& h, const Eigen::VectorXd& a,
                                  ConstraintRows& E, ConstraintRows& N,
                                  const std::vector<int>& warm) {
  const Eigen::Index m = N.size();
  const Eigen::Index ne = E.size();
  guess_.clear();
  for (int j : warm) {
    if (j < 0 || j >= m || is_active_[j]) continue;
    is_active_[j] = 1;
    guess_.push_back(j);
  }
  const Eigen::Index q = ne + static_cast<Eigen::Index>(guess_.size());
  if (q == 0 || q > nv_) return false;
  // In ŷ = H^{1/2} y the objective is ½||ŷ||² + âᵀŷ with â = H^{-1/2} a and
  // the held rows are B ŷ = c_A with B = N_A H^{-1/2}. With Bᵀ = Q R:
  // Rᵀ t = c_A + B â, ŷ = −â + Q t, and the multipliers are u = R⁻¹ t.
  // Coordinates no held row touches are left out of the QR (there ŷ = −â
  // exactly): a reflector through them would put round-off there, which
  // H^{-1/2} magnifies where the curvature is only the proximal μ.
  hinv_sqrt_ = h.cwiseSqrt().cwiseInverse();
  a_hat_ = a.cwiseProduct(hinv_sqrt_);
  Bfull_.resize(nv_, q);
  rhs_.resize(q);
  for (Eigen::Index i = 0; i < ne; ++i) {
    Bfull_.col(i) = E.row(i).cwiseProduct(hinv_sqrt_);
    rhs_[i] = E.c[i];
  }
  for (size_t g = 0; g < guess_.size(); ++g) {
    const Eigen::Index k = ne + static_cast<Eigen::Index>(g);
    Bfull_.col(k) = N.row(guess_[g]).cwiseProduct(hinv_sqrt_);
    rhs_[k] = N.c[guess_[g]];
  }
  col_norms_ = Bfull_.colwise().norm().transpose();
  rhs_.noalias() += Bfull_.transpose() * a_hat_;
  touched_.clear();
  for (Eigen::Index i = 0; i < nv_; ++i) {
    if ((Bfull_.row(i).array() != 0.0).any()) touched_.push_back(i);
  }
  const Eigen::Index nt = static_cast<Eigen::Index>(touched_.size());
  if (nt < q) return false;
  Eigen::MatrixXd& Bt = qr_.matrix();
  Bt.resize(nt, q);
  for (Eigen::Index i = 0; i < nt; ++i) Bt.row(i) = Bfull_.row(touched_[size_t(i)]);
  qr_.factorize();
  const auto R = qr_.matrixQR().topLeftCorner(q, q);
  for (Eigen::Index k = 0; k < q; ++k) {
    // The same independence test as the active-set steps (‖d₂‖ vs ‖d‖).
    if (!(std::abs(R(k, k)) > kDependent * col_norms_[k])) return false;
  }
  t_ = R.triangularView<Eigen::Upper>().transpose().solve(rhs_);
  w_.setZero(nt);
  w_.head(q) = t_;
  qr_.apply_q(w_);
  y_ = -a_hat_;
  for (Eigen::Index i = 0; i < nt; ++i) y_[touched_[size_t(i)]] += w_[i];
  y_.array() *= hinv_sqrt_.array();
  // One step of refinement on the held rows, their residual taken in y: the
  // scaling by H^{-1/2} mixes curvatures 1 and μ, and left alone the rows
  // would hold only to ~1e-12.
  for (Eigen::Index i = 0; i < ne; ++i) rhs_[i] = E.c[i] - E.row(i).dot(y_);
  for (size_t g = 0; g < guess_.size(); ++g) {
    rhs_[ne + static_cast<Eigen::Index>(g)] = N.c[guess_[g]] - N.row(guess_[g]).dot(y_);
  }
  R.triangularView<Eigen::Upper>().transpose().solveInPlace(rhs_);
  t_ += rhs_;
  w_.setZero(nt);
  w_.head(q) = rhs_;
  qr_.apply_q(w_);
  for (Eigen::Index i = 0; i < nt; ++i) {
    const Eigen::Index j = touched_[size_t(i)];
    y_[j] += w_[i] * hinv_sqrt_[j];
  }
  u_ = R.triangularView<Eigen::Upper>().solve(t_);
  if (!y_.allFinite() || !u_.allFinite()) return false;

  const double umax = u_.size() > 0 ? u_.cwiseAbs().maxCoeff() : 0.0;
  for (Eigen::Index k = ne; k < q; ++k) {
    if (u_[k] < -kNegativeMultiplier * (1.0 + umax)) return false;
  }
  N.product(y_, slack_);
  slack_ -= N.c;
  const double ynorm = y_.norm();
  for (Eigen::Index i = 0; i < m; ++i) {
    if (is_active_[i] || N.norm(i) == 0.0) continue;
    if (slack_[i] < -kViolated * (1.0 + std::abs(N.c[i]) + N.norm(i) * ynorm)) return false;
  }
  active_ineq_ = guess_;
  return true;
}

QPStatus DualActiveSetQP::solve(const Eigen::VectorXd& h, const Eigen::VectorXd& a,
                                ConstraintRows& E, ConstraintRows& N,
                                const std::vector<int>* warm, int max_iter) {
  iterations_ = 0;
  active_ineq_.clear();
  const Eigen::Index m = N.size();
  const Eigen::VectorXd& c = N.c;
  if (!(h.array() > 0.0).all() || !h.allFinite() || !a.allFinite()) {
    return QPStatus::NumericalFailure;
  }
  is_active_.assign(static_cast<size_t>(m), 0);

  nv_ = static_cast<int>(h.size());
  if (warm != nullptr && !warm->empty() && m > 0) {
    if (solve_guess(h, a, E, N, *warm)) return QPStatus::Optimal;
    is_active_.assign(static_cast<size_t>(m), 0);
  }
  ignored_.assign(static_cast<size_t>(m), 0);
  bool restart = false;
  reset(h, a);
  if (!add_equalities(E)) return QPStatus::Infeasible;
  if (warm != nullptr && !warm->empty() && m > 0) {
    if (!warm_start(N, *warm)) {
      // Wrong guess: start again from the unconstrained minimum.
      is_active_.assign(static_cast<size_t>(m), 0);
      reset(h, a);
      add_equalities(E);
    }
  }

  while (true) {
    if (restart) {  // cold, without the rows found to be violated by round-off only
      restart = false;
      is_active_.assign(static_cast<size_t>(m), 0);
      reset(h, a);
      add_equalities(E);
    }
    // Most violated inactive inequality, measured in distance to its plane.
    int p = -1;
    double worst = 0.0;
    if (m > 0) {
      N.product(y_, slack_);
      slack_ -= c;
      const double ynorm = y_.norm();
      for (Eigen::Index i = 0; i < m; ++i) {
        if (is_active_[i] || ignored_[i]) continue;
        const double s = slack_[i];
        if (!std::isfinite(s)) return QPStatus::NumericalFailure;
        const double tol = kViolated * (1.0 + std::abs(c[i]) + N.norm(i) * ynorm);
        if (s >= -tol || N.norm(i) == 0.0) continue;
        const double scaled = s / N.norm(i);
        if (scaled < worst) {
          worst = scaled;
          p = static_cast<int>(i);
        }
      }
    }
    if (p < 0) break;

    // Step until constraint p is satisfied, dropping blocking constraints.
    double u_plus = 0.0;
    double s_p = slack_[p];
    while (true) {
      if (++iterations_ > max_iter) return QPStatus::IterationLimit;
      const double dd2 = directions(N.row(p));
      const bool dependent = dd2 <= kDependent * kDependent * d_.squaredNorm();
      // Partial step: the first active inequality whose multiplier reaches 0.
      double t1 = kInf;
      int l = -1;
      for (int k = 0; k < q_; ++k) {
        if (active_[k] < 0 || r_[k] <= 0.0) continue;
        const double ratio = u_[k] / r_[k];
        if (ratio < t1) {
          t1 = ratio;
          l = k;
        }
      }
      // s_p < 0 except for round-off after a partial step; never step back.
      const double t2 = dependent ? kInf : std::max(0.0, -s_p) / dd2;
      const double t = std::min(t1, t2);
      if (t == kInf) {
        const double scale = 1.0 + std::abs(c[p]) + N.norm(p) * y_.norm();
        if (!(std::abs(s_p) <= kRoundOff * scale)) return QPStatus::Infeasible;
        ignored_[p] = 1;
        restart = true;
        break;
      }
      if (!std::isfinite(t)) return QPStatus::NumericalFailure;
      if (q_ > 0) u_.head(q_) -= t * r_;
      u_plus += t;
      if (t2 == kInf) {  // dual step only
        is_active_[active_[l]] = 0;
        drop_active(l);
        continue;
      }
      y_ += t * z_;
      if (t2 <= t1) {  // full step: p becomes active
        append_active(p, u_plus);
        is_active_[p] = 1;
        break;
      }
      is_active_[active_[l]] = 0;
      drop_active(l);
      s_p = N.row(p).dot(y_) - c[p];
    }
    if (!y_.allFinite()) return QPStatus::NumericalFailure;
  }

  for (int k = 0; k < q_; ++k) {
    if (active_[k] >= 0) active_ineq_.push_back(active_[k]);
  }
  if (!y_.allFinite()) return QPStatus::NumericalFailure;
  // Polish: the same active set solved afresh by one QR, free of the
  // round-off the rotations accumulated. A warm start that guesses this set
  // computes exactly this, so warm and cold starts agree to the last digits.
  if (iterations_ > 0 && !active_ineq_.empty()) {
    const Eigen::VectorXd y_active_set = y_;
    const std::vector<int> found = active_ineq_;
    is_active_.assign(static_cast<size_t>(m), 0);
    if (!solve_guess(h, a, E, N, found)) {
      y_ = y_active_set;
      active_ineq_ = found;
    }
  }
  return QPStatus::Optimal;
}

}  // namespace hqp
