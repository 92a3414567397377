// Factorisations of the cascade: rank decisions, closed-form steps, null spaces.
// Kept apart from cascade.cpp so that the SVD and QR templates compile in parallel.
#pragma once

#include "cascade.hpp"

namespace hqp {

//! Number of singular values (sorted descending) above max(ATOL, RTOL σ_max).
Eigen::Index rank_cut(const Eigen::VectorXd& s);

//! Factorises w.M (m×r, m ≥ 1) for the closed-form step and the level's QP:
//! fills w.rank, the null space w.Nm, and the basis z = T w in which the
//! objective ½||M z − rhs||² + ½λ²||z||² is ½ wᵀ diag(hw) w + awᵀ w + const.
void factor(LevelWork& w, double lam);

//! Forms w.T and w.Nm when factor() left them as w.qr's reflectors (w.T_lazy).
void ensure_basis(LevelWork& w);

//! The unconstrained minimum of the level's objective: w.Uty (in the basis
//! T) and w.z = T w.Uty, from T or from w.qr's reflectors.
void closed_form_step(LevelWork& w);

//! Orthonormal basis of the null space of K (rows × r), as linalg.nullspace_basis.
//! `out` must not be one of w's factorisation matrices (w.Q, w.Rinv), used as scratch.
void null_basis(const Eigen::MatrixXd& K, LevelWork& w, Eigen::MatrixXd& out);

}  // namespace hqp
