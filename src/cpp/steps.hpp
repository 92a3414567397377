// The priority guard's arithmetic on the cascade's partial solutions
// (hqp.control.guard.PriorityGuard.velocity is the numpy reference).
//
// With x_k the solution down to level k (rows of `partial`, L × n) and x the
// final point, each level's own step is Δ_0 = x_0, Δ_k = x_k − x_{k−1}; the
// velocity applied is v = Σ_k s_k Δ_k + s_{L−1} (x − x_{L−1}). Each level's
// damping factor μ_k follows Levenberg–Marquardt's rule on the direction of
// its step: doubled (up to max_factor) when Δ_kᵀ Δ_k⁻ < −½ ||Δ_k|| ||Δ_k⁻||
// (the step reversed from the last tick's Δ_k⁻), else divided by 1.25 (down to 1).
#pragma once

#include <Eigen/Dense>
#include <vector>

namespace hqp {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

//! Writes the steps into `steps` (L × n) and v (n); updates `mu` (size L) when
//! `last_steps` is given with the shape of `steps`. `scales` has size L.
void scaled_steps(const Eigen::Ref<const RowMatrix>& partial, const Eigen::Ref<const Eigen::VectorXd>& x,
                  const std::vector<double>& scales, const Eigen::Map<const RowMatrix>* last_steps,
                  std::vector<double>& mu, double max_factor, Eigen::Ref<RowMatrix> steps,
                  Eigen::Ref<Eigen::VectorXd> v);

}  // namespace hqp
