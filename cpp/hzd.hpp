// The HZD law's torque by input-output linearisation of virtual constraints: the twin of
// bipedctl.hzd.output_linearization.hzd_torque (and of VirtualConstraints.outputs).
#pragma once

#include <Eigen/Core>

#include "sliding.hpp"

namespace bipedctl
{
  /// Tθ of the law and what it logs, at one sample.
  struct HzdTorque
  {
    Eigen::VectorXd torque, y, dy;
    double condition = 0.0, s = 0.0;
  };

  /// Virtual constraints y = H₀θ − h_d(s), s = (cθ − θ⁺)/δ, h_d a Bézier polynomial of
  /// coefficients α (outputs × (M + 1)); held once per gait.
  class VirtualConstraints
  {
  public:
    VirtualConstraints(
      const RowMatrix & output_matrix,
      const Eigen::VectorXd & phase_weights,
      double theta_plus_rad,
      double phase_span_rad,
      const RowMatrix & alpha);

    /// With ẏ = J_y θ̇, J_y = H₀ − h_d'(s) c/δ, ÿ = J_y θ̈ − h_d''(s) ṡ², A = J_y D⁻¹ B_a:
    ///   u = A⁻¹(−K_p y − K_d ẏ + J_y D⁻¹ h + h_d'' ṡ²),  Tθ = B_a u,
    /// and cond₂(A) = σ_max/σ_min (∞ for σ_min = 0). The operations are the Python
    /// reference's, in its order; D⁻¹ and A⁻¹ by LU with partial pivoting as LAPACK's gesv,
    /// the singular values by Jacobi rotations instead of LAPACK's gesdd.
    HzdTorque torque(
      const Eigen::Ref<const RowMatrix> & actuated,
      const Eigen::Ref<const Eigen::VectorXd> & theta,
      const Eigen::Ref<const Eigen::VectorXd> & dtheta,
      const Eigen::Ref<const RowMatrix> & D,
      const Eigen::Ref<const Eigen::VectorXd> & h,
      double kp_per_s2,
      double kd_per_s) const;

    Eigen::Index outputs() const
    {
      return H0_.rows();
    }

  private:
    RowMatrix H0_;
    Eigen::VectorXd c_;
    double theta_plus_, delta_;
    RowMatrix alpha_, first_, second_;
  };
} // namespace bipedctl
