// A dense strictly convex QP by the dual active-set method of Goldfarb and Idnani (1983).
#pragma once

#include <Eigen/Core>

namespace bipedctl
{
  /// How a solve ended: quadprog's answer, or the two cases it raises ValueError for
  /// (inconsistent constraints, a G that is not positive definite). ``not_terminated`` (the
  /// iteration limit, a guard against cycling) has no quadprog counterpart: quadprog has no
  /// such limit, so a caller lets the Python path answer.
  enum class QpStatus
  {
    solved,
    inconsistent,
    not_positive_definite,
    not_terminated,
  };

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
  /// Returns how it ended; when ``solved``, ``multipliers`` (m) holds the active
  /// constraints' Lagrange multipliers, zero elsewhere.
  QpStatus solve_qp(
    const Eigen::MatrixXd & G,
    const Eigen::VectorXd & a,
    const Eigen::MatrixXd & C,
    const Eigen::VectorXd & b,
    Eigen::VectorXd & x,
    Eigen::VectorXd & multipliers);
} // namespace bipedctl
