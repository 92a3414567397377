// The lexicographic cascade; see cascade.hpp and src/hqp/backends/cascade.py.
#include "cascade.hpp"
#include "factor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace hqp {

namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

constexpr double kInf = std::numeric_limits<double>::infinity();
const char* const kKernelSolver = "hqp-kernel";

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// out = M X through a map with unit inner stride, column- or row-major, which
// Eigen hands to its product kernels as is: for a map with a run-time inner
// stride (the type of the caller's arrays) Eigen first copies M into a
// temporary, every product.
template <class Rhs, class Out>
void multiply(const StridedMatrix& M, const Rhs& X, Out& out) {
  using ColMap = Eigen::Map<const MatrixXd, 0, Eigen::OuterStride<>>;
  using RowMap = Eigen::Map<const RowMatrix, 0, Eigen::OuterStride<>>;
  if (M.innerStride() == 1) {
    out.noalias() = ColMap(M.data(), M.rows(), M.cols(), Eigen::OuterStride<>(M.outerStride())) * X;
  } else if (M.outerStride() == 1) {  // a numpy array in C order
    out.noalias() = RowMap(M.data(), M.rows(), M.cols(), Eigen::OuterStride<>(M.innerStride())) * X;
  } else {
    out.noalias() = M * X;
  }
}
template <class Rhs, class Out>
void multiply(const RowMatrix& M, const Rhs& X, Out& out) {
  out.noalias() = M * X;
}

// rows Z with round-off zeroed: cascade._project. `identity` skips the product
// while Z is still the identity (the first levels). Rows with few non-zeros
// (joint limits, a posture task's identity, selections) are sums of a few rows
// of Z, which is much cheaper than their share of a dense product.
template <class Rows, class Out>
void project(const Rows& rows, const MatrixXd& Z, bool identity, Out& out) {
  const Index m = rows.rows();
  const Index n = rows.cols();
  if (identity) {
    out = rows;
  } else {
    out.setZero(m, Z.cols());
    Index dense = 0;
    for (Index i = 0; i < m; ++i) {
      Index nnz = 0;
      for (Index j = 0; j < n; ++j) nnz += rows(i, j) != 0.0 ? 1 : 0;
      if (4 * nnz > n) {
        ++dense;
        continue;
      }
      for (Index j = 0; j < n; ++j) {
        if (rows(i, j) != 0.0) out.row(i) += rows(i, j) * Z.row(j);
      }
    }
    if (dense == m && m > 0 && Z.cols() > 0) {
      multiply(rows, Z, out);
    } else if (dense > 0 && Z.cols() > 0) {
      RowMatrix gathered(dense, n);
      std::vector<Index> which;
      which.reserve(static_cast<size_t>(dense));
      for (Index i = 0; i < m; ++i) {
        Index nnz = 0;
        for (Index j = 0; j < n; ++j) nnz += rows(i, j) != 0.0 ? 1 : 0;
        if (4 * nnz > n) {
          gathered.row(Index(which.size())) = rows.row(i);
          which.push_back(i);
        }
      }
      const MatrixXd product = gathered * Z;
      for (size_t k = 0; k < which.size(); ++k) out.row(which[k]) = product.row(Index(k));
    }
  }
  for (Index i = 0; i < out.rows(); ++i) {
    const double threshold = ATOL * std::max(1.0, rows.row(i).norm());
    for (Index j = 0; j < out.cols(); ++j) {
      if (std::abs(out(i, j)) <= threshold) out(i, j) = 0.0;
    }
  }
}

// Every entry finite, read in memory order: a numpy array in C order is a
// map whose inner (column-wise) stride is the row length, and Eigen's
// allFinite would walk it across rows, element by element.
bool all_finite(const StridedMatrix& M) {
  const double* data = M.data();
  const Index inner = M.innerStride(), outer = M.outerStride();
  const bool by_rows = inner > outer;  // M(i, j) = data[i * inner + j * outer]
  const Index slow = by_rows ? M.rows() : M.cols(), fast = by_rows ? M.cols() : M.rows();
  const Index slow_step = by_rows ? inner : outer, fast_step = by_rows ? outer : inner;
  for (Index a = 0; a < slow; ++a) {
    const double* p = data + a * slow_step;
    if (fast_step == 1) {  // a contiguous line: Eigen's vectorised test
      if (!Eigen::Map<const VectorXd>(p, fast).allFinite()) return false;
      continue;
    }
    for (Index b = 0; b < fast; ++b) {
      if (!std::isfinite(p[b * fast_step])) return false;
    }
  }
  return true;
}

// c when A is c I (square, |c| > IDENTITY_SCALE_MIN), else 0.
double identity_scale(const StridedMatrix& A) {
  const Index n = A.rows();
  if (n == 0 || A.cols() != n) return 0.0;
  const double c = A(0, 0);
  if (!(std::abs(c) > IDENTITY_SCALE_MIN)) return 0.0;
  for (Index j = 0; j < n; ++j) {
    for (Index i = 0; i < n; ++i) {
      if (A(i, j) != (i == j ? c : 0.0)) return 0.0;
    }
  }
  return c;
}

inline double row_violation(double value, double lower, double upper) {
  return std::max(lower - value, 0.0) + std::max(value - upper, 0.0);
}

bool level_rows_hold(const LevelInput& level, const VectorXd& x, VectorXd& values) {
  if (!level.C || level.C->rows() == 0) return true;
  multiply(*level.C, x, values);
  const auto& lower = *level.lower;
  const auto& upper = *level.upper;
  for (Index i = 0; i < values.size(); ++i) {
    if (!(row_violation(values[i], lower[i], upper[i]) <= FEASIBILITY_TOL)) return false;
  }
  return true;
}

int iteration_cap(const Options& options, Index nv, Index rows) {
  if (options.max_qp_iterations >= 0) return options.max_qp_iterations;
  return static_cast<int>(100 + 10 * (nv + rows));
}

// Active-set guess for this call: the rows of N whose keys were active last time.
void map_warm_start(LevelWork& w, const std::vector<int64_t>& warm_keys, Index table_size,
                    bool enabled) {
  w.warm.clear();
  if (!enabled || warm_keys.empty()) return;
  w.lookup.assign(static_cast<size_t>(table_size), -1);
  for (size_t k = 0; k < w.keys.size(); ++k) w.lookup[static_cast<size_t>(w.keys[k])] = int(k);
  for (int64_t key : warm_keys) {
    if (key >= 0 && key < table_size && w.lookup[static_cast<size_t>(key)] >= 0) {
      w.warm.push_back(w.lookup[static_cast<size_t>(key)]);
    }
  }
}

bool same_elements(std::vector<int> a, std::vector<int> b) {
  if (a.size() != b.size()) return false;
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  return a == b;
}

void remember_active_set(LevelWork& w, std::vector<int64_t>& warm_keys) {
  warm_keys.clear();
  for (int i : w.qp.active_inequalities()) warm_keys.push_back(w.keys[static_cast<size_t>(i)]);
}

}  // namespace

// ---------------------------------------------------------------- validation

std::string validate(const std::vector<LevelInput>& levels, const Options& options) {
  if (options.damping.size() != levels.size()) {
    return "damping has " + std::to_string(options.damping.size()) + " entries for " +
           std::to_string(levels.size()) + " levels";
  }
  for (double lam : options.damping) {
    if (!std::isfinite(lam) || lam < 0.0) {
      return "damping must be finite and >= 0, got " + std::to_string(lam);
    }
  }
  if (!std::isfinite(options.damping_scale) || options.damping_scale < 0.0 ||
      !(options.step_trust >= 0.0) || !(options.step_ratio >= 0.0) ||
      !(options.spanned_ratio >= 0.0)) {
    return "damping_scale must be finite and >= 0, step_trust, step_ratio, spanned_ratio >= 0";
  }
  if (levels.empty()) return "the hierarchy has no levels";
  Index n = -1;
  for (size_t k = 0; k < levels.size(); ++k) {
    const LevelInput& L = levels[k];
    const std::string label = "level " + std::to_string(k) + ": ";
    if (L.A.has_value() != L.b.has_value()) return label + "A and b go together";
    if (L.C.has_value() != (L.lower.has_value() && L.upper.has_value())) {
      return label + "C needs both lower and upper (use ±inf for a missing side)";
    }
    if (!L.A && !L.C) return label + "needs equality rows (A, b) and/or inequality rows (C, ...)";
    for (const auto* M : {L.A ? &*L.A : nullptr, L.C ? &*L.C : nullptr}) {
      if (M == nullptr) continue;
      if (n < 0) n = M->cols();
      if (M->cols() != n) {
        return label + "has " + std::to_string(M->cols()) + " columns, expected " +
               std::to_string(n);
      }
      if (!all_finite(*M)) return label + "A and C must be finite";
    }
    if (L.A) {
      if (L.b->size() != L.A->rows()) {
        return label + "b has " + std::to_string(L.b->size()) + " entries but A has " +
               std::to_string(L.A->rows()) + " rows";
      }
      if (!L.b->allFinite()) return label + "b must be finite";
    }
    if (L.C) {
      const Index p = L.C->rows();
      if (L.lower->size() != p || L.upper->size() != p) {
        return label + "lower and upper need " + std::to_string(p) + " entries (rows of C)";
      }
      for (Index i = 0; i < p; ++i) {
        const double lo = (*L.lower)[i];
        const double hi = (*L.upper)[i];
        if (std::isnan(lo) || std::isnan(hi)) return label + "NaN bound";
        if (lo > hi) return label + "lower > upper in row " + std::to_string(i);
        if (lo == kInf || hi == -kInf) {
          return label + "row " + std::to_string(i) + " has bounds no finite value satisfies";
        }
      }
    }
  }
  if (n <= 0) return "the levels have 0 columns";
  if (options.phi_dot.size() != 0 &&
      (options.phi_dot.size() != n || !options.phi_dot.allFinite())) {
    return "phi_dot must be a finite vector of " + std::to_string(n) + " entries";
  }
  return "";
}

// ---------------------------------------------------------------- inherited rows

void Inherited::reset(Index n) {
  C_.resize(0, n);
  lower_.resize(0);
  upper_.resize(0);
}

void Inherited::add(const RowMatrix& C, const VectorXd& lower, const VectorXd& upper,
                    RowMatrix& closed) {
  const Index n = C_.cols();
  const Index old = C_.rows();
  Index live = 0;
  for (Index i = 0; i < C.rows(); ++i) live += C.row(i).norm() > ATOL ? 1 : 0;
  if (live == 0) {  // a constant row is feasible by construction
    closed.resize(0, n);
    return;
  }
  Index total = old + live;
  all_.resize(total, n);
  lo_.resize(total);
  hi_.resize(total);
  all_.topRows(old) = C_;
  lo_.head(old) = lower_;
  hi_.head(old) = upper_;
  Index k = old;
  for (Index i = 0; i < C.rows(); ++i) {
    const double norm = C.row(i).norm();
    if (!(norm > ATOL)) continue;
    Index leading = 0;
    while (leading < n && !(std::abs(C(i, leading)) > ATOL * norm)) ++leading;
    if (leading == n) leading = 0;  // argmax of an all-false row, as numpy does
    const double sign = C(i, leading) > 0.0 ? 1.0 : (C(i, leading) < 0.0 ? -1.0 : 0.0);
    all_.row(k) = C.row(i) * (sign / norm);
    lo_[k] = (sign > 0.0 ? lower[i] : -upper[i]) / norm;
    hi_[k] = (sign > 0.0 ? upper[i] : -lower[i]) / norm;
    ++k;
  }

  // Parallel unit rows (dot > 1 − PARALLEL_TOL) are within 1.5e-6 of each
  // other, so their projections on a fixed direction are too: sorting by the
  // projection finds every such pair without forming all_ all_ᵀ.
  if (direction_.size() != n) {
    direction_.resize(n);
    for (Index j = 0; j < n; ++j) direction_[j] = 1.0 / double(j + 1);
  }
  key_.noalias() = all_ * direction_;
  const double window = 1e-5 * direction_.norm();
  order_.resize(static_cast<size_t>(total));
  std::iota(order_.begin(), order_.end(), 0);
  std::sort(order_.begin(), order_.end(), [&](int a, int b) { return key_[a] < key_[b]; });
  rep_.resize(static_cast<size_t>(total));
  std::iota(rep_.begin(), rep_.end(), 0);  // every unit row is parallel to itself
  bool any_parallel = false;
  for (size_t a = 0; a < order_.size(); ++a) {
    const int i = order_[a];
    for (size_t b = a + 1; b < order_.size(); ++b) {
      const int j = order_[b];
      if (key_[j] - key_[i] > window) break;
      if (all_.row(i).dot(all_.row(j)) > 1.0 - PARALLEL_TOL) {
        const int hi_index = std::max(i, j);
        rep_[hi_index] = std::min(rep_[hi_index], std::min(i, j));
        any_parallel = true;
      }
    }
  }
  if (any_parallel) {  // intersect the intervals of each group, keep its first row
    std::vector<int>& position = position_;
    position.assign(static_cast<size_t>(total), -1);
    for (int i : rep_) position[static_cast<size_t>(i)] = 0;
    Index groups = 0;
    for (Index i = 0; i < total; ++i) {
      if (position[static_cast<size_t>(i)] == 0) position[static_cast<size_t>(i)] = int(groups++);
      else position[static_cast<size_t>(i)] = -1;
    }
    VectorXd merged_lo = VectorXd::Constant(groups, -kInf);
    VectorXd merged_hi = VectorXd::Constant(groups, kInf);
    for (Index i = 0; i < total; ++i) {
      const int g = position[static_cast<size_t>(rep_[static_cast<size_t>(i)])];
      merged_lo[g] = std::max(merged_lo[g], lo_[i]);
      merged_hi[g] = std::min(merged_hi[g], hi_[i]);
    }
    for (Index i = 0; i < total; ++i) {  // firsts ascend, so this compacts in place
      const int g = position[static_cast<size_t>(i)];
      if (g >= 0 && g != i) all_.row(g) = all_.row(i);
    }
    all_.conservativeResize(groups, n);
    lo_ = merged_lo;
    hi_ = merged_hi;
    total = groups;
  }

  Index n_closed = 0;
  for (Index i = 0; i < total; ++i) n_closed += hi_[i] - lo_[i] <= PINNED_WIDTH ? 1 : 0;
  closed.resize(n_closed, n);
  C_.resize(total - n_closed, n);
  lower_.resize(total - n_closed);
  upper_.resize(total - n_closed);
  Index ic = 0, io = 0;
  for (Index i = 0; i < total; ++i) {
    if (hi_[i] - lo_[i] <= PINNED_WIDTH) {
      closed.row(ic++) = all_.row(i);
    } else {
      C_.row(io) = all_.row(i);
      lower_[io] = lo_[i];
      upper_[io] = hi_[i];
      ++io;
    }
  }
}

void Inherited::include(const VectorXd& x) {
  if (C_.rows() == 0) return;
  values_.noalias() = C_ * x;
  lower_ = lower_.cwiseMin(values_);
  upper_ = upper_.cwiseMax(values_);
}

bool Inherited::holds(const VectorXd& x) {
  if (C_.rows() == 0) return true;
  values_.noalias() = C_ * x;
  for (Index i = 0; i < values_.size(); ++i) {
    if (!(row_violation(values_[i], lower_[i], upper_[i]) <= FEASIBILITY_TOL)) return false;
  }
  return true;
}

// ---------------------------------------------------------------- the cascade

void Cascade::reset_warm_start() {
  std::lock_guard<std::mutex> lock(mutex_);
  for (LevelWork& w : work_) {
    w.warm_keys.clear();
    w.warm_keys_damped.clear();
  }
  final_.warm_keys.clear();
}

const LevelInput& Cascade::limit_level(const LevelInput& level, LevelWork& w, bool relax) {
  if (!level.C) return level;
  const auto& C = *level.C;
  const auto& lower = *level.lower;
  const auto& upper = *level.upper;
  const Index p = C.rows();
  const double floor = NEGLIGIBLE_ROW_NORM * NEGLIGIBLE_ROW_NORM;
  const double trust = options_->step_trust;
  const double ratio = options_->spanned_ratio;  // rows spanned above: the trusted step's
  // Per row: 0 dropped (negligible), 1 kept, 2 kept with its violated bound
  // relaxed to its value at x (hopeless within a trusted step).
  std::vector<char>& keep = flags_;
  keep.assign(static_cast<size_t>(p), 1);
  Index kept = 0, relaxed = 0;
  for (Index i = 0; i < p; ++i) {
    const double full = C.row(i).squaredNorm();
    if (!(full > floor)) {
      keep[size_t(i)] = 0;
      continue;
    }
    ++kept;
    if (!relax) continue;
    const double value = C.row(i).dot(x_);
    const double viol = std::max(lower[i] - value, 0.0) + std::max(value - upper[i], 0.0);
    if (!(viol > VIOLATED_ROW_TOL)) continue;
    const double free = Z_identity_ ? full : (C.row(i) * Z_).squaredNorm();
    if (viol * viol > trust * trust * free && free >= ratio * ratio * full) {
      keep[size_t(i)] = 2;
      ++relaxed;
    }
  }
  if (kept == p && relaxed == 0) return level;
  w.kept_C.resize(kept, C.cols());
  w.kept_lower.resize(kept);
  w.kept_upper.resize(kept);
  for (Index i = 0, j = 0; i < p; ++i) {
    if (keep[size_t(i)] == 0) continue;
    w.kept_C.row(j) = C.row(i);
    w.kept_lower[j] = lower[i];
    w.kept_upper[j] = upper[i];
    if (keep[size_t(i)] == 2) {  // relaxed to its value, as a unit row
      const double value = C.row(i).dot(x_);
      const double scale = 1.0 / C.row(i).norm();
      w.kept_C.row(j) *= scale;
      w.kept_lower[j] = std::min(lower[i], value) * scale;
      w.kept_upper[j] = std::max(upper[i], value) * scale;
    }
    ++j;
  }
  w.kept = std::make_unique<LevelInput>();  // rare: a fresh one each time
  LevelInput& out = *w.kept;
  if (level.A) {
    out.A.emplace(*level.A);
    out.b.emplace(*level.b);
  }
  // Column-major copies: inner stride 1, outer stride the number of rows.
  out.C.emplace(w.kept_C.data(), kept, C.cols(),
                Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>(kept, 1));
  out.lower.emplace(w.kept_lower.data(), kept, Eigen::InnerStride<Eigen::Dynamic>(1));
  out.upper.emplace(w.kept_upper.data(), kept, Eigen::InnerStride<Eigen::Dynamic>(1));
  return out;
}

Result Cascade::solve(const std::vector<LevelInput>& levels, const Options& options,
                      const Fallback& fallback) {
  std::lock_guard<std::mutex> lock(mutex_);
  const LevelInput& first = levels.front();
  const Index n = first.A ? first.A->cols() : first.C->cols();
  if (n != n_ || work_.size() != levels.size()) {  // another shape: fresh workspaces
    work_.clear();
    work_.resize(levels.size());
    final_ = LevelWork();
    n_ = n;
  }
  if (!options.warm_start) {
    for (LevelWork& w : work_) {
      w.warm_keys.clear();
      w.warm_keys_damped.clear();
    }
    final_.warm_keys.clear();
  }
  options_ = &options;
  x_.setZero(n);
  Z_.setIdentity(n, n);
  Z_identity_ = true;
  inherited_.reset(n);

  Result result;
  result.methods.reserve(levels.size());
  result.partial.reserve(levels.size());
  result.damping.reserve(levels.size());
  result.solvers.reserve(levels.size());
  result.times.reserve(levels.size());

  for (size_t k = 0; k < levels.size(); ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    LevelWork& w = work_[k];
    const Index r = Z_.cols();
    // cascade._without_negligible_rows, then (damped) _hopeless_rows_relaxed.
    const LevelInput& level = limit_level(levels[k], w, r > 0 && options.damping[k] > 0.0);
    if (r == 0) {
      result.methods.push_back(Method::None);
      result.solvers.emplace_back();
      result.damping.push_back(0.0);
      result.partial.push_back(x_);
      result.times.push_back(seconds_since(t0));
      continue;
    }
    const Index m = level.A ? level.A->rows() : 0;
    if (m > 0) {
      project(*level.A, Z_, Z_identity_, w.M);
      multiply(*level.A, x_, w.rhs);
      w.rhs = *level.b - w.rhs;
      w.identity_scale = identity_scale(*level.A);
    } else {
      w.M.resize(0, r);
      w.identity_scale = 0.0;
      w.rhs.resize(0);
    }
    double lam = level_damping(options.damping[k], level, w);
    // cascade._damped_start: a damped equality level's step starts from the part
    // of x the levels above fix, x0 = x − Z Zᵀ x, with λ read from there
    // (λ > 0: equality rows only, level_damping gives limit levels 0).
    bool shifted = false;
    if (lam > 0.0) {
      w.x_above = x_;
      w.rhs_above = w.rhs;
      if (Z_identity_) {
        x_.setZero();
      } else {
        w.Ztx.noalias() = Z_.transpose() * w.x_above;
        x_.noalias() -= Z_ * w.Ztx;
      }
      multiply(*level.A, x_, w.rhs);
      w.rhs = *level.b - w.rhs;
      const double lam0 = level_damping(options.damping[k], level, w);
      if (lam0 > 0.0) {
        lam = lam0;
        shifted = true;
      } else {
        x_ = w.x_above;
        w.rhs = w.rhs_above;
      }
    }
    // Closed-form damped least-squares step (linalg.damped_solve_and_nullspace):
    // the unconstrained minimum of the level's objective in the basis T.
    objective(w, lam);
    closed_form_step(w);
    w.xt = x_;
    w.xt.noalias() += Z_ * w.z;

    std::string solver;
    if (level_rows_hold(level, w.xt, w.values) && inherited_.holds(w.xt)) {
      result.methods.push_back(Method::SVD);
    } else {
      result.methods.push_back(Method::QP);
      bool solved = level_qp(level, w, lam, options, fallback, solver, w.warm_keys);
      const double raw = options.damping[k];
      if (solved && level.C && raw > 0.0) {
        // cascade._trusted_step: a limit level is solved exactly unless that
        // takes a step far longer than the damped one, where it is already long
        // or its binding rows are nearly spanned above (a singularity).
        const double norm = w.z.norm();
        if (norm > options.step_trust || binding_rows_spanned(level, w)) {
          w.z_exact = w.z;
          std::string exact_solver = solver;
          objective(w, raw);
          if (level_qp(level, w, raw, options, fallback, solver, w.warm_keys_damped) &&
              norm > options.step_ratio * w.z.norm()) {
            lam = raw;
          } else {
            w.z = w.z_exact;
            solver = exact_solver;
          }
        }
      }
      if (!solved) {
        // Keep the higher levels' solution and hold nothing for this level.
        if (shifted) x_ = w.x_above;
        result.damping.push_back(lam);
        result.solvers.push_back(solver);
        result.failed.push_back(static_cast<int>(k));
        result.partial.push_back(x_);
        result.times.push_back(seconds_since(t0));
        continue;
      }
      w.xt = x_;
      w.xt.noalias() += Z_ * w.z;
    }
    result.solvers.push_back(solver);
    result.damping.push_back(lam);
    x_ = w.xt;
    result.partial.push_back(x_);

    // Hold this level's optimum for every level below.
    Index n_held = 0;
    if (level.C) {
      const Index p = level.C->rows();
      const auto& lower = *level.lower;
      const auto& upper = *level.upper;
      multiply(*level.C, x_, w.values);
      Index n_pinned = 0;
      std::vector<char>& pinned = flags_;
      pinned.assign(static_cast<size_t>(p), 0);
      for (Index i = 0; i < p; ++i) {
        pinned[size_t(i)] = row_violation(w.values[i], lower[i], upper[i]) > VIOLATED_ROW_TOL ||
                            upper[i] - lower[i] <= PINNED_WIDTH;
        n_pinned += pinned[size_t(i)];
      }
      w.pinned_rows.resize(n_pinned, n);
      w.free_rows.resize(p - n_pinned, n);
      w.lo.resize(p - n_pinned);
      w.hi.resize(p - n_pinned);
      for (Index i = 0, ip = 0, jf = 0; i < p; ++i) {
        if (pinned[size_t(i)]) {
          w.pinned_rows.row(ip++) = level.C->row(i);
        } else {
          // Widen to the values reached, so that x stays feasible below.
          w.free_rows.row(jf) = level.C->row(i);
          w.lo[jf] = std::min(lower[i], w.values[i]);
          w.hi[jf] = std::max(upper[i], w.values[i]);
          ++jf;
        }
      }
      project(w.pinned_rows, Z_, Z_identity_, w.held_a);
      inherited_.add(w.free_rows, w.lo, w.hi, w.closed_rows);
      project(w.closed_rows, Z_, Z_identity_, w.held_b);
      n_held = w.held_a.rows() + w.held_b.rows();
    }
    inherited_.include(x_);
    if (n_held > 0) {  // rows besides A_k to hold: one more SVD on all of them
      w.K.resize(m + n_held, r);
      w.K.topRows(m) = w.M;
      w.K.middleRows(m, w.held_a.rows()) = w.held_a;
      w.K.bottomRows(w.held_b.rows()) = w.held_b;
      null_basis(w.K, w, w.Nk);
      update_basis(w.Nk);
    } else if (m > 0) {  // A_k alone: its null space came with the step
      if (w.Nm_from_reflectors && !Z_identity_) {
        update_basis_reflected(w);
      } else {
        ensure_basis(w);
        update_basis(w.Nm);
      }
    }
    result.times.push_back(seconds_since(t0));
  }

  result.minimum_norm = minimum_norm(options, fallback);
  result.x = x_;
  return result;
}

template <class Basis>
void Cascade::update_basis(const Basis& N) {
  if (Z_identity_) {
    Z_ = N;
  } else {
    Z_next_.resize(Z_.rows(), N.cols());
    if (N.cols() > 0) Z_next_.noalias() = Z_ * N;
    Z_.swap(Z_next_);
  }
  Z_identity_ = false;
}

void Cascade::update_basis_reflected(const LevelWork& w) {
  // Z Q₂ = the last r − m columns of Z Q: m rank-one updates of Z instead of
  // a product with the formed r × (r − m) basis (a level of a few rows on
  // many columns: the mid-chain and tip-angle levels of a long chain).
  const Index keep = w.qr.rows() - w.qr.cols();  // r − m
  w.qr.apply_q_right(Z_);
  Z_next_ = Z_.rightCols(keep);
  Z_.swap(Z_next_);
}

double Cascade::level_damping(double lam, const LevelInput& level, const LevelWork& w) const {
  if (lam == 0.0 || level.C || w.rhs.size() == 0) return 0.0;
  const double r = std::sqrt(w.rhs.dot(w.rhs));
  const double rho = options_->damping_scale;
  if (rho == 0.0) return r > 0.0 ? lam : 0.0;  // constant λ
  return lam * r / std::sqrt(r * r + rho * rho);
}

bool Cascade::binding_rows_spanned(const LevelInput& level, LevelWork& w) {
  const double ratio = options_->spanned_ratio;
  if (!(ratio > 0.0) || !level.C) return false;
  // At the point the levels above reached: the rows the level must act on.
  multiply(*level.C, x_, w.values);
  for (Index i = 0; i < level.C->rows(); ++i) {
    const bool binding = w.values[i] >= (*level.upper)[i] - VIOLATED_ROW_TOL ||
                         w.values[i] <= (*level.lower)[i] + VIOLATED_ROW_TOL;
    if (!binding) continue;
    const double full = level.C->row(i).squaredNorm();
    const double kept = Z_identity_ ? full : (level.C->row(i) * Z_).squaredNorm();
    if (kept < ratio * ratio * full) return true;
  }
  return false;
}

void Cascade::objective(LevelWork& w, double lam) {
  const Index r = Z_.cols();
  if (w.M.rows() > 0) {
    factor(w, lam);
  } else {  // no equality rows: z itself, ½λ²||z||²
    w.rank = 0;
    w.T_identity = true;
    w.T_lazy = false;
    w.hw.setConstant(r, lam * lam);
    w.aw.setZero(r);
  }
}

// A held row that no longer depends on z (w.GZ, projected) is constant and
// feasible: dropped. Flags the others in flags_; returns their finite bounds.
Index Cascade::flag_live_inherited(const LevelWork& w) {
  const Index nh = inherited_.size();
  std::vector<char>& live = flags_;
  live.assign(static_cast<size_t>(nh), 0);
  Index count = 0;
  for (Index j = 0; j < nh; ++j) {
    live[size_t(j)] = (w.GZ.row(j).array() != 0.0).any();
    if (live[size_t(j)]) {
      count += std::isfinite(inherited_.upper()[j]) + std::isfinite(inherited_.lower()[j]);
    }
  }
  return count;
}

// The live inherited rows as N y ≥ c from row k on (uppers, then lowers: an
// upper bound is −row ≥ −bound), warm-start key stride·j + offset + side.
void Cascade::append_inherited(LevelWork& w, Index& k, int stride, int offset) const {
  const Index nh = inherited_.size();
  for (int side = 0; side < 2; ++side) {
    const double sign = side == 0 ? -1.0 : 1.0;
    for (Index j = 0; j < nh; ++j) {
      const double bound = side == 0 ? inherited_.upper()[j] : inherited_.lower()[j];
      if (!flags_[size_t(j)] || !std::isfinite(bound)) continue;
      w.N.G.row(k) = sign * w.GZ.row(j);
      w.N.c[k] = sign * (bound - w.Gx[j]);
      w.keys[size_t(k++)] = stride * j + offset + side;
    }
  }
}

bool Cascade::level_qp(const LevelInput& level, LevelWork& w, double lam, const Options& options,
                       const Fallback& fallback, std::string& solver,
                       std::vector<int64_t>& warm_keys) {
  const Index r = Z_.cols();
  const Index m = w.M.rows();
  const Index p = level.C ? level.C->rows() : 0;
  const Index nv = r + p;
  const Index nh = inherited_.size();
  ensure_basis(w);
  const MatrixXd* T = w.T_identity ? nullptr : &w.T;  // z = T w

  // Objective ½||M z − rhs||² + ½||v||² (+ ½λ²||z||²) in (w, v): diagonal.
  w.h.resize(nv);
  w.a.setZero(nv);
  w.h.head(r) = w.hw;
  w.a.head(r) = w.aw;
  w.h.tail(p).setOnes();

  // This level's rows (with their slack) and the inherited ones, in z.
  if (p > 0) {
    project(*level.C, Z_, Z_identity_, w.CZ);
    multiply(*level.C, x_, w.Cx);
  }
  if (nh > 0) {
    project(inherited_.C(), Z_, Z_identity_, w.GZ);
    w.Gx.noalias() = inherited_.C() * x_;
  }
  const auto pinned = [&](Index i) {
    return (*level.upper)[i] - (*level.lower)[i] <= PINNED_WIDTH;
  };
  Index ne = 0, ni = 0;
  for (Index i = 0; i < p; ++i) {
    if (pinned(i)) {
      ++ne;
    } else {
      ni += std::isfinite((*level.upper)[i]) + std::isfinite((*level.lower)[i]);
    }
  }
  ni += flag_live_inherited(w);
  // Rows in the reference's order (uppers, then lowers; the level's, then the
  // inherited ones), as N y ≥ c: an upper bound is −row ≥ −bound.
  w.E.reset(ne, r, nv, T);
  w.N.reset(ni, r, nv, T);
  w.keys.resize(static_cast<size_t>(ni));
  Index ie = 0, k = 0;
  for (int side = 0; side < 2; ++side) {
    const double sign = side == 0 ? -1.0 : 1.0;
    for (Index i = 0; i < p; ++i) {
      const double bound = side == 0 ? (*level.upper)[i] : (*level.lower)[i];
      if (pinned(i) || !std::isfinite(bound)) continue;
      w.N.G.row(k) = sign * w.CZ.row(i);
      w.N.slack[size_t(k)] = int(i);
      w.N.sign[size_t(k)] = sign;
      w.N.c[k] = sign * (bound - w.Cx[i]);
      w.keys[size_t(k++)] = 4 * i + side;
    }
  }
  append_inherited(w, k, 4, 2);
  for (Index i = 0; i < p; ++i) {  // zero width: an equality row
    if (!pinned(i)) continue;
    w.E.G.row(ie) = w.CZ.row(i);
    w.E.slack[size_t(ie)] = int(i);
    w.E.c[ie++] = 0.5 * (((*level.lower)[i] - w.Cx[i]) + ((*level.upper)[i] - w.Cx[i]));
  }
  w.E.finish();
  w.N.finish();
  map_warm_start(w, warm_keys, 4 * std::max(p, nh), options.warm_start);
  const int cap = iteration_cap(options, nv, ni + ne);

  QPStatus status;
  if ((w.h.array() > 0.0).all()) {  // λ > 0 or M of full column rank: strictly convex
    status = w.qp.solve(w.h, w.a, w.E, w.N, &w.warm, cap);
    w.y = w.qp.y();
  } else {
    // Proximal-point loop of hqp.qp: min f(y) + μ/2 ||y − y_j||², μ shrinking,
    // each solve warm-started from the previous one's active set.
    const double scale = std::max(1.0, w.h.maxCoeff());
    double mu = PROXIMAL_WEIGHT * scale;
    const double mu_min = PROXIMAL_WEIGHT_MIN * scale;
    double last_step = kInf;
    w.y.setZero(nv);
    status = QPStatus::Optimal;
    for (int it = 0; it < PROXIMAL_MAX_ITER; ++it) {
      w.y_prev = w.y;
      w.h_mu = w.h.array() + mu;
      w.a_mu = w.a - mu * w.y_prev;
      status = w.qp.solve(w.h_mu, w.a_mu, w.E, w.N, &w.warm, cap);
      if (status != QPStatus::Optimal) break;
      w.y = w.qp.y();
      // A vertex (as many independent active rows as variables) that was
      // already the answer of the previous iteration is the fixed point: the
      // step is zero but for round-off, which the test below may not see.
      const bool vertex = ne + Index(w.qp.active_inequalities().size()) == nv;
      const bool same_set = it > 0 && same_elements(w.warm, w.qp.active_inequalities());
      w.warm = w.qp.active_inequalities();
      if (vertex && same_set) break;
      const double step = (w.y - w.y_prev).norm();
      if (step <= PROXIMAL_TOL * (1.0 + w.y.norm())) break;
      // At the smallest μ a step that no longer shrinks is the loop's noise
      // floor (round-off in the multipliers over μ), not progress: going on
      // would only let the weakly held directions drift.
      if (mu == mu_min && same_set && step > 0.5 * last_step) break;
      last_step = step;
      mu = std::max(mu * PROXIMAL_SHRINK, mu_min);
    }
  }
  if (status == QPStatus::Optimal && w.y.allFinite()) {
    remember_active_set(w, warm_keys);
    if (T != nullptr) {
      w.z.noalias() = *T * w.y.head(r);
    } else {
      w.z = w.y.head(r);
    }
    solver = kKernelSolver;
    return true;
  }
  warm_keys.clear();
  solver.clear();
  if (!fallback) return false;

  // The level's QP as cascade._level_qp poses it (G y ≤ h, A y = b, in y =
  // (z, v)), for the reference's solvers.
  ReferenceQP ref;
  ref.P.setZero(nv, nv);
  if (m > 0) ref.P.topLeftCorner(r, r).noalias() = w.M.transpose() * w.M;
  ref.P.topLeftCorner(r, r).diagonal().array() += lam * lam;
  ref.P.bottomRightCorner(p, p).setIdentity();
  ref.q.setZero(nv);
  if (m > 0) ref.q.head(r).noalias() = -(w.M.transpose() * w.rhs);
  ref.G.setZero(ni, nv);
  ref.G.leftCols(r) = -w.N.G;
  ref.h = -w.N.c;
  ref.A.setZero(ne, nv);
  ref.A.leftCols(r) = w.E.G;
  ref.b = w.E.c;
  for (Index i = 0; i < ni; ++i) {
    if (w.N.slack[size_t(i)] >= 0) ref.G(i, r + w.N.slack[size_t(i)]) = -w.N.sign[size_t(i)];
  }
  for (Index i = 0; i < ne; ++i) ref.A(i, r + w.E.slack[size_t(i)]) = 1.0;
  Eigen::VectorXd y;
  if (fallback(ref, y, solver) && y.size() == nv && y.allFinite()) {
    w.z = y.head(r);
    return true;
  }
  solver.clear();
  return false;
}

bool Cascade::minimum_norm(const Options& options, const Fallback& fallback) {
  const Index r = Z_.cols();
  if (r == 0) return true;
  LevelWork& w = final_;
  // The point nearest φ̇ (default 0): offset = x − φ̇.
  if (options.phi_dot.size() != 0) {
    w.rhs = x_ - options.phi_dot;
    w.a.noalias() = Z_.transpose() * w.rhs;
  } else {
    w.a.noalias() = Z_.transpose() * x_;
  }
  w.xt = x_;
  w.xt.noalias() -= Z_ * w.a;
  if (inherited_.holds(w.xt)) {
    x_ = w.xt;
    return true;
  }
  // min ½||x + Z z − φ̇||² = ½ zᵀz + (Zᵀ(x − φ̇))ᵀz + const, keeping the inherited rows.
  const Index nh = inherited_.size();
  project(inherited_.C(), Z_, Z_identity_, w.GZ);
  w.Gx.noalias() = inherited_.C() * x_;
  const Index ni = flag_live_inherited(w);
  w.E.reset(0, r, r, nullptr);
  w.N.reset(ni, r, r, nullptr);
  w.keys.resize(static_cast<size_t>(ni));
  Index k = 0;
  append_inherited(w, k, 2, 0);
  w.E.finish();
  w.N.finish();
  map_warm_start(w, w.warm_keys, 2 * nh, options.warm_start);
  w.h.setOnes(r);
  const QPStatus status =
      w.qp.solve(w.h, w.a, w.E, w.N, &w.warm, iteration_cap(options, r, ni));
  if (status == QPStatus::Optimal) {
    remember_active_set(w, w.warm_keys);
    x_.noalias() += Z_ * w.qp.y();
    return true;
  }
  w.warm_keys.clear();
  if (!fallback) return false;
  ReferenceQP ref;
  ref.P.setIdentity(r, r);
  ref.q = w.a;
  ref.G = -w.N.G;  // G z ≤ h form
  ref.h = -w.N.c;
  ref.A.resize(0, r);
  ref.b.resize(0);
  Eigen::VectorXd y;
  std::string solver;
  if (fallback(ref, y, solver) && y.size() == r && y.allFinite()) {
    x_.noalias() += Z_ * y;
    return true;
  }
  return false;
}

}  // namespace hqp
