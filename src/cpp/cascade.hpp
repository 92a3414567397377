// The strict lexicographic QP cascade of backend "hqp", compiled.
//
// A line-by-line counterpart of the numpy reference implementation,
// src/hqp/backends/cascade.py (solve_cascade and its helpers): same
// null-space elimination, same closed-form step and acceptance test, same
// rules for which rows are held below and how, same tolerances. The
// reference's docstrings say why each rule is there; the comments here say
// mostly where, and why, the kernel computes differently:
// - Each level's QP is solved in a basis z = T w in which its Hessian is
//   diagonal: T = V from M = A Z's SVD (σᵢ² + λ², then λ² on M's null
//   space), or, when a QR of M proves full rank under the same floors, from
//   its triangular factor (then the curvature is 1, or λ² on the null space);
//   a level A = c I takes T = I (M = c Z: curvature c² + λ²).
//   The linear term is exactly zero on the null space, and coordinates M does
//   not touch stay axes of T, so the proximal loop that handles λ = 0 is not
//   perturbed by round-off.
// - Z ← Z N for a level of m rows is m reflections of Z (apply_q_right).
// - The QP solver is the kernel's own dual active-set method (active_set.hpp),
//   warm-started from the previous call's active sets.
// - A row of a QP's constraints, g T, is formed only when the solver needs it.
#pragma once

#include <Eigen/Dense>
#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "active_set.hpp"

namespace hqp {

// Tolerances of the reference (hqp.linalg, hqp.backends.cascade, hqp.qp).
constexpr double ATOL = 1e-10;
constexpr double RTOL = 1e-12;
constexpr double VIOLATED_ROW_TOL = 1e-6;
constexpr double FEASIBILITY_TOL = 1e-12;
constexpr double PARALLEL_TOL = 1e-12;
constexpr double PINNED_WIDTH = 1e-9;
// cascade.NEGLIGIBLE_ROW_NORM = VIOLATED_ROW_TOL / STEP_TRUST (STEP_TRUST = 10).
constexpr double NEGLIGIBLE_ROW_NORM = 1e-7;
constexpr double PROXIMAL_WEIGHT = 1e-4;
constexpr double PROXIMAL_SHRINK = 0.1;
constexpr double PROXIMAL_WEIGHT_MIN = 1e-9;
constexpr double PROXIMAL_TOL = 1e-12;
constexpr int PROXIMAL_MAX_ITER = 60;
// A level A = c I with |c| at or below this takes the general factorisation
// (the reference's rank floor is ATOL; this keeps far from it).
constexpr double IDENTITY_SCALE_MIN = 1e-6;

using StridedMatrix =
    Eigen::Map<const Eigen::MatrixXd, 0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>>;
using StridedVector = Eigen::Map<const Eigen::VectorXd, 0, Eigen::InnerStride<Eigen::Dynamic>>;

//! One level as views of the caller's arrays (zero-copy, any strides).
struct LevelInput {
  std::optional<StridedMatrix> A;  // (m, n), with b
  std::optional<StridedVector> b;
  std::optional<StridedMatrix> C;  // (p, n), with lower and upper (±inf allowed)
  std::optional<StridedVector> lower;
  std::optional<StridedVector> upper;
};

enum class Method { SVD, QP, None };

struct Options {
  //! λ ≥ 0 given for each level (cascade.solve_cascade's `damping`). As the
  //! reference does:
  //! - a level without inequality rows damps its step by
  //!   λ ||r|| / sqrt(||r||² + ρ²), r = b − A x (cascade.level_damping),
  //!   ρ = damping_scale (cascade.DAMPING_SCALE; 0: by λ itself);
  //! - a level with inequality rows is solved exactly, unless its QP's exact
  //!   step is step_ratio times longer than the step of the same QP damped
  //!   by λ and either longer than step_trust or asked by binding rows that
  //!   keep less than spanned_ratio of their norm in the freedom left
  //!   (cascade._trusted_step): then the damped step.
  std::vector<double> damping;
  double damping_scale = 0.0;
  double step_trust = std::numeric_limits<double>::infinity();
  double step_ratio = std::numeric_limits<double>::infinity();
  double spanned_ratio = 0.0;
  //! The homogeneous term φ̇: the final step moves to the optimum nearest it
  //! (empty: the minimum-norm optimum).
  Eigen::VectorXd phi_dot;
  bool warm_start = true;
  //! Cap on active-set iterations per QP; negative: automatic (generous).
  int max_qp_iterations = -1;
};

//! A level QP (or the minimum-norm QP) exactly as the reference poses it to
//! qpsolvers: min ½ yᵀP y + qᵀy s.t. G y ≤ h, A y = b, in y = (z, v).
struct ReferenceQP {
  Eigen::MatrixXd P;
  Eigen::VectorXd q;
  Eigen::MatrixXd G;
  Eigen::VectorXd h;
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
};

//! Called when the kernel's QP fails: returns true and fills y and the name of
//! the solver that produced it, or returns false (the QP counts as failed).
using Fallback = std::function<bool(const ReferenceQP&, Eigen::VectorXd& y, std::string& solver)>;

struct Result {
  Eigen::VectorXd x;
  std::vector<Method> methods;
  std::vector<std::string> solvers;  // "" when no QP was solved
  std::vector<double> times;         // seconds
  std::vector<int> failed;
  bool minimum_norm = true;
  std::vector<Eigen::VectorXd> partial;  // x once each level is solved
  std::vector<double> damping;           // λ_k of each level's step
};

//! Checks shapes and values the way hqp.Level does, and the options;
//! returns "" or a message.
std::string validate(const std::vector<LevelInput>& levels, const Options& options);

//! Inequality rows held from higher levels (cascade._Inherited), unit rows.
class Inherited {
 public:
  void reset(Eigen::Index n);
  //! Holds rows; writes the merged rows whose interval closed to `closed`.
  void add(const RowMatrix& C, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
           RowMatrix& closed);
  void include(const Eigen::VectorXd& x);
  bool holds(const Eigen::VectorXd& x);
  Eigen::Index size() const { return C_.rows(); }
  const RowMatrix& C() const { return C_; }
  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }

 private:
  RowMatrix C_;
  Eigen::VectorXd lower_, upper_;
  // Scratch of add(), kept to avoid reallocating every tick.
  RowMatrix all_;
  Eigen::VectorXd lo_, hi_, key_, direction_, values_;
  std::vector<int> order_, rep_, position_;
};

//! Per-level workspace, reused from call to call while the shapes stay.
struct LevelWork {
  Eigen::MatrixXd M;  // A Z, round-off zeroed
  Eigen::VectorXd rhs, z, xt, values, Uty;
  // Factorisation of M: rank, null space Nm, and the QP basis z = T w in
  // which the objective is ½ wᵀ diag(hw) w + awᵀ w (+ const).
  Eigen::Index rank = 0;
  bool T_identity = false;
  // c when the level's A is c I (n × n, |c| > IDENTITY_SCALE_MIN), else 0:
  // then M = c Z has orthogonal columns of norm |c| and needs no factorisation.
  double identity_scale = 0.0;
  // Nm is Q₂ of qr (the QR of Mᵀ): Z Nm is formed from qr's reflectors.
  bool Nm_from_reflectors = false;
  // T = Q [L 0; 0 I] and Nm = Q₂ not formed yet (Q: qr's reflectors; see
  // ensure_basis in factor.hpp).
  bool T_lazy = false;
  Eigen::MatrixXd L;
  Eigen::MatrixXd T, Nm, Nk, Q, Rinv, Rd;  // Nk: null space of [M; held rows]
  Eigen::MatrixXd Mc, Tc, Nc;               // M's non-zero columns, their factors
  std::vector<Eigen::Index> columns;
  Eigen::VectorXd hw, aw;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd;
  SmallQR qr, qr_damped;
  // The QP in y = (w, v): its rows in z (CZ level's, GZ inherited), as
  // E y = e and N y ≥ c.
  Eigen::MatrixXd CZ, GZ, K;
  ConstraintRows E, N;
  RowMatrix pinned_rows, free_rows, closed_rows, held_a, held_b;
  Eigen::VectorXd h, a, h_mu, a_mu, y, y_prev, Cx, Gx, lo, hi;
  std::vector<int64_t> keys;       // identity of each row of N, for the warm start
  // Active sets of the last solve with this shape: the level's QP, and its
  // damped twin (a limit level at an algorithmic singularity).
  std::vector<int64_t> warm_keys, warm_keys_damped;
  Eigen::VectorXd z_exact;
  Eigen::VectorXd x_above, Ztx, rhs_above;  // the damped start (cascade._damped_start)
  std::vector<int> warm, lookup;
  DualActiveSetQP qp;
  // The level as limit_level() rewrote it (negligible rows out, hopeless ones relaxed).
  Eigen::MatrixXd kept_C;
  Eigen::VectorXd kept_lower, kept_upper;
  std::unique_ptr<LevelInput> kept;  // a pointer: LevelInput's Maps cannot be assigned
};

class Cascade {
 public:
  //! Solves the hierarchy. `levels` must have passed validate(). Thread-safe
  //! (calls on one object are serialised: they share the warm start).
  Result solve(const std::vector<LevelInput>& levels, const Options& options,
               const Fallback& fallback);
  //! Forgets the active sets remembered for warm starts.
  void reset_warm_start();

 private:
  // The level's objective for damping λ: w.T, w.hw, w.aw (and w.rank, w.Nm).
  void objective(LevelWork& w, double lam);
  // Returns false if the level's QP failed (and the fallback too).
  Eigen::Index flag_live_inherited(const LevelWork& w);
  void append_inherited(LevelWork& w, Eigen::Index& k, int stride, int offset) const;
  bool level_qp(const LevelInput& level, LevelWork& w, double lam, const Options& options,
                const Fallback& fallback, std::string& solver,
                std::vector<int64_t>& warm_keys);
  bool minimum_norm(const Options& options, const Fallback& fallback);
  // cascade._binding_rows_spanned: a row binding at x nearly spanned above.
  bool binding_rows_spanned(const LevelInput& level, LevelWork& w);
  // cascade.level_damping: λ_k of an equality level's step.
  double level_damping(double lam, const LevelInput& level, const LevelWork& w) const;
  // `level`, or w.kept: without the rows of norm ≤ NEGLIGIBLE_ROW_NORM
  // (cascade._without_negligible_rows; an empty C when none is left) and, if
  // `relax`, with the bounds of its hopeless rows relaxed to their values at x
  // (cascade._hopeless_rows_relaxed).
  const LevelInput& limit_level(const LevelInput& level, LevelWork& w, bool relax);
  // Z ← Z N (N: an orthonormal null-space basis in the current z coordinates).
  template <class Basis>
  void update_basis(const Basis& N);
  // Z ← Z Q₂ from w.qr's reflectors (w.Nm_from_reflectors).
  void update_basis_reflected(const LevelWork& w);

  std::mutex mutex_;
  const Options* options_ = nullptr;  // of the solve under way
  Eigen::Index n_ = 0;
  Eigen::VectorXd x_;
  Eigen::MatrixXd Z_, Z_next_;
  bool Z_identity_ = true;  // Z is still I: products with it are skipped
  std::vector<char> flags_;  // per-row scratch
  Inherited inherited_;
  std::vector<LevelWork> work_;
  LevelWork final_;  // the minimum-norm step
};

}  // namespace hqp
