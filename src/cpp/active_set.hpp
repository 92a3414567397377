// Dense dual active-set QP solver (Goldfarb & Idnani, 1983) for diagonal Hessians.
//
//     min ½ yᵀ diag(h) y + aᵀ y   s.t.   E y = e,   N y ≥ c
//
// Written from the paper's algorithm: start at the unconstrained minimum, add
// the most violated constraint with a primal-dual step, drop an active one
// when its multiplier would turn negative, and keep the factorisation
// J = L⁻ᵀ Q, R (Jᵀ N_active = [R; 0]) up to date with Givens rotations,
// so no system is ever re-factorised.
//
// Every QP of the cascade has a diagonal Hessian in the basis the cascade
// chooses (see cascade.cpp), which makes L diagonal. Nothing here throws or
// aborts: failures come back as a status.
//
// When a guessed active set is given (a warm start), its equality-constrained
// solution is computed first by one QR and accepted if it satisfies the
// optimality conditions; that is the common case in a control loop.
#pragma once

#include <Eigen/Dense>
#include <vector>

#include "small_qr.hpp"

namespace hqp {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

enum class QPStatus { Optimal, Infeasible, IterationLimit, NumericalFailure };

//! Constraint rows n_i of a QP in y = (w, v), kept as n_i = [g_i T, s_i e_{k_i}]:
//! g_i a row in the cascade's z coordinates (z = T w; T = I when absent) and
//! an optional signed unit entry on one slack variable v_{k_i}. Forming every
//! g_i T would cost rows × r² per QP; a row is formed when the solver first
//! needs it (the active ones, a few), and N y is computed as G (T w) + S v.
class ConstraintRows {
 public:
  //! Empties the set for `count` rows over nv = r + slacks variables;
  //! the caller then fills G (count × r), c, slack and sign, and calls finish().
  void reset(Eigen::Index count, Eigen::Index r, Eigen::Index nv, const Eigen::MatrixXd* T);
  void finish();

  RowMatrix G;
  Eigen::VectorXd c;        // bounds: n_i y ≥ c_i (inequalities) or = c_i (equalities)
  std::vector<int> slack;   // index k_i into v, or -1
  std::vector<double> sign;

  Eigen::Index size() const { return G.rows(); }
  //! Row i of N (nv entries), formed on first use.
  Eigen::Map<const Eigen::VectorXd> row(Eigen::Index i);
  //! out = N y.
  void product(const Eigen::VectorXd& y, Eigen::VectorXd& out);
  //! Norm of row i, taken in z coordinates (the geometry of the cascade's problem).
  double norm(Eigen::Index i) const { return norms_[i]; }

 private:
  const Eigen::MatrixXd* T_ = nullptr;
  Eigen::Index r_ = 0, nv_ = 0;
  RowMatrix formed_;
  std::vector<char> is_formed_;
  Eigen::VectorXd norms_, t_;
};

const char* to_string(QPStatus status);

class DualActiveSetQP {
 public:
  //! Solves the QP. `h` > 0 elementwise. Rows of `E`/`N` are constraints.
  //! `warm` lists inequality indices to try as the starting active set: they
  //! are added as equalities and, if any multiplier comes out negative, the
  //! solve restarts cold, so the answer is the cold-start answer either way.
  QPStatus solve(const Eigen::VectorXd& h, const Eigen::VectorXd& a, ConstraintRows& E,
                 ConstraintRows& N, const std::vector<int>* warm, int max_iter);

  const Eigen::VectorXd& y() const { return y_; }
  //! Indices (rows of N) of the inequalities active at the solution.
  const std::vector<int>& active_inequalities() const { return active_ineq_; }
  //! Iterations (constraint additions and drops) of the last solve after the warm start.
  int iterations() const { return iterations_; }

 private:
  // Solves the equality-constrained QP on E and the guessed inequalities by
  // one QR and accepts it if it is the QP's optimum (all rows kept, guessed
  // multipliers ≥ 0). The common case in a control loop and in the proximal
  // loop, where the active set does not change.
  bool solve_guess(const Eigen::VectorXd& h, const Eigen::VectorXd& a, ConstraintRows& E,
                   ConstraintRows& N, const std::vector<int>& warm);
  void reset(const Eigen::VectorXd& h, const Eigen::VectorXd& a);
  bool add_equalities(ConstraintRows& E);
  bool warm_start(ConstraintRows& N, const std::vector<int>& warm);
  // d = Jᵀ n, z = J₂ d₂ (primal step), r = R⁻¹ d₁ (dual step); returns ‖d₂‖².
  double directions(const Eigen::Ref<const Eigen::VectorXd>& n);
  void append_active(int id, double multiplier);  // uses d_ of the same constraint
  void drop_active(int position);

  int nv_ = 0;
  int q_ = 0;  // number of active constraints
  Eigen::MatrixXd J_;
  Eigen::MatrixXd R_;
  Eigen::VectorXd y_, d_, z_, r_, u_, slack_;
  std::vector<int> active_;  // constraint ids: equality i -> -(i + 1), inequality j -> j
  std::vector<char> is_active_;
  std::vector<char> ignored_;  // rows violated by round-off only (see kRoundOff)
  std::vector<int> active_ineq_;
  Eigen::VectorXd hinv_sqrt_, t_, rhs_;
  Eigen::VectorXd col_norms_, a_hat_, w_;
  Eigen::MatrixXd Bfull_;
  std::vector<Eigen::Index> touched_;
  SmallQR qr_;  // of H^{-1/2} N_guessᵀ
  std::vector<int> guess_;
  int iterations_ = 0;
};

}  // namespace hqp
