#include "sliding.hpp"

#include <algorithm>
#include <cmath>

namespace bipedctl
{
  namespace
  {
    /// base^exponent, noting an overflow (a finite base whose power is infinite).
    double power(double base, double exponent, bool & overflow)
    {
      const double value = std::pow(base, exponent);
      if (std::isinf(value) && std::isfinite(base))
        overflow = true;
      return value;
    }

    /// The base, or the floor where the base is below it ("not x < floor" keeps a NaN).
    double floored(double base, double floor)
    {
      return !(base < floor) ? base : floor;
    }
  } // namespace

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
    double boundary_layer)
  {
    const double alpha = surface.alpha, beta = surface.beta, w1 = surface.w1, w2 = surface.w2;
    const double to_equivalent = -1.0 / (beta * w2), alpha_w1 = alpha * w1;
    const double floor_eq = beta > 2.0 ? surface.rate_floor : 0.0;
    const double floor_error = alpha < 1.0 ? surface.error_floor : 0.0;
    const double floor_weight = beta < 1.0 ? surface.rate_floor : 0.0;
    const double p_eq = 2.0 - beta, p_error = alpha - 1.0, p_weight = beta - 1.0;
    const Eigen::Index n = theta.size();
    SlidingTorque result;
    result.surface.resize(n);
    result.adaptation_drive.resize(n);
    Eigen::VectorXd equivalent_command(n), auxiliary_command(n);
    for (Eigen::Index i = 0; i < n; ++i)
    {
      const double e = theta[i] - theta_d[i], r = dtheta[i] - dtheta_d[i];
      const double abs_e = std::abs(e), abs_r = std::abs(r);
      bool overflow = false;
      const double s = e + w1 * std::copysign(power(abs_e, alpha, overflow), e)
                       + w2 * std::copysign(power(abs_r, beta, overflow), r);
      const double rate_term = power(floored(abs_r, floor_eq), p_eq, overflow);
      const double error_term = power(floored(abs_e, floor_error), p_error, overflow);
      const double weight = power(floored(abs_r, floor_weight), p_weight, overflow);
      if (overflow && result.overflow_joint < 0)
        result.overflow_joint = static_cast<int>(i);
      const double drive = rate_term * (1.0 + alpha_w1 * error_term);
      equivalent_command[i] =
        ddtheta_d[i] + (r != 0.0 ? to_equivalent * std::copysign(drive, r) : 0.0);
      const double switching =
        boundary_layer > 0.0 ? std::min(1.0, std::max(-1.0, s / boundary_layer))
                             : (s != 0.0 ? std::copysign(1.0, s) : 0.0);
      auxiliary_command[i] = -(reaching_gain[i] * s + switching_gain[i] * switching);
      result.adaptation_drive[i] = std::abs(s) * weight;
      result.surface[i] = s;
    }
    result.equivalent = D * equivalent_command + bias;
    result.auxiliary = D * auxiliary_command;
    result.torque = result.equivalent + result.auxiliary;
    return result;
  }
} // namespace bipedctl
