// The terminal sliding torque (27)-(30) shared by ANFTSM and NFTSM: the twin of
// bipedctl.controllers.sliding.terminal_sliding_torque.
#pragma once

#include <Eigen/Core>

namespace bipedctl
{
  /// NumPy's C order: a 5×5 D₀ from Python maps without a copy.
  using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  /// Surface (27) of one phase: its exponents, weights and the floors of its negative powers.
  struct TerminalSurface
  {
    double alpha, beta, w1, w2, rate_floor, error_floor;
  };

  /// What the law needs at one sample: Tθ = T_eq + T_au, S, T_eq, T_au and |S| |ė|^(β−1).
  struct SlidingTorque
  {
    Eigen::VectorXd torque, surface, equivalent, auxiliary, adaptation_drive;
    /// The first joint whose power overflowed (Python's float ** raises there), or -1.
    int overflow_joint = -1;
  };

  /// Per joint, with e = θ − θ_d and ė = θ̇ − θ̇_d,
  ///   S = e + w₁ |e|^α sign(e) + w₂ |ė|^β sign(ė),
  ///   ë_eq = −1/(β w₂) |ė|^(2−β) (1 + α w₁ |e|^(α−1)) sign(ė),
  /// then T_eq = D₀ (θ̈_d + ë_eq) + bias, T_au = −D₀ (w S + K sign(S)) (sat(S/φ) for a
  /// boundary layer φ > 0; φ ≤ 0: the literal sign). The operations and their order are the
  /// Python reference's, one rounding each.
  SlidingTorque terminal_sliding_torque(
    const Eigen::Ref<const Eigen::VectorXd> & theta,
    const Eigen::Ref<const Eigen::VectorXd> & theta_d,
    const Eigen::Ref<const Eigen::VectorXd> & dtheta,
    const Eigen::Ref<const Eigen::VectorXd> & dtheta_d,
    const Eigen::Ref<const Eigen::VectorXd> & ddtheta_d,
    const Eigen::Ref<const RowMatrix> & D,
    const Eigen::Ref<const Eigen::VectorXd> & bias,
    const TerminalSurface & surface,
    const Eigen::Ref<const Eigen::VectorXd> & reaching_gain,
    const Eigen::Ref<const Eigen::VectorXd> & switching_gain,
    double boundary_layer);
} // namespace bipedctl
