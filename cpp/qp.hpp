// A dense strictly convex QP by the dual active-set method of Goldfarb and Idnani (1983).
#pragma once

#include <Eigen/Core>

namespace bipedctl
{
  /// min ½ xᵀ G x − aᵀ x  s.t.  Cᵀ x ≥ b, for G symmetric positive definite (n × n) and C
  /// (n × m): quadprog's ``solve_qp(G, a, C, b)``.
  ///
  /// The dual method starts from the unconstrained minimum x = G⁻¹ a and adds violated
  /// constraints one at a time (the most violated, by distance), keeping the active set's
  /// primal and dual feasibility: with the active normals N, L⁻¹ N = Q [R; 0] (G = L Lᵀ) and
  /// J = L⁻ᵀ Q = [J₁ J₂], a constraint p enters along z = J₂ J₂ᵀ n_p (primal) and
  /// r = R⁻¹ J₁ᵀ n_p (dual); a constraint whose multiplier would turn negative first leaves.
  /// J and R are updated by Givens rotations.
  ///
  /// Returns false when the constraints are inconsistent (a violated constraint can be
  /// neither reached nor made active: quadprog's ValueError); ``multipliers`` (m) holds the
  /// active constraints' Lagrange multipliers, zero elsewhere.
  bool solve_qp(
    const Eigen::MatrixXd & G,
    const Eigen::VectorXd & a,
    const Eigen::MatrixXd & C,
    const Eigen::VectorXd & b,
    Eigen::VectorXd & x,
    Eigen::VectorXd & multipliers);
} // namespace bipedctl
