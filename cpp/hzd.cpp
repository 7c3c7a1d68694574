#include "hzd.hpp"

#include <cmath>
#include <limits>

#include <Eigen/LU>
#include <Eigen/SVD>

namespace bipedctl
{
  namespace
  {
    /// B_{k,M}(s) = C(M, k) s^k (1 − s)^(M−k), k = 0 … M, as bezier.bernstein forms it.
    Eigen::VectorXd bernstein(Eigen::Index degree, double s)
    {
      Eigen::VectorXd basis(degree + 1);
      double binomial = 1.0; // C(M, k), exact in double for the degrees gaits use
      for (Eigen::Index k = 0; k <= degree; ++k)
      {
        basis[k] = binomial * std::pow(s, static_cast<double>(k))
                   * std::pow(1.0 - s, static_cast<double>(degree - k));
        binomial = binomial * static_cast<double>(degree - k) / static_cast<double>(k + 1);
      }
      return basis;
    }
  } // namespace

  VirtualConstraints::VirtualConstraints(
    const RowMatrix & output_matrix,
    const Eigen::VectorXd & phase_weights,
    double theta_plus_rad,
    double phase_span_rad,
    const RowMatrix & alpha)
  : H0_(output_matrix)
  , c_(phase_weights)
  , theta_plus_(theta_plus_rad)
  , delta_(phase_span_rad)
  , alpha_(alpha)
  {
    const Eigen::Index m = alpha.cols() - 1;
    first_ = alpha.rightCols(m) - alpha.leftCols(m);
    second_ = first_.rightCols(m - 1) - first_.leftCols(m - 1);
  }

  HzdTorque VirtualConstraints::torque(
    const Eigen::Ref<const RowMatrix> & actuated,
    const Eigen::Ref<const Eigen::VectorXd> & theta,
    const Eigen::Ref<const Eigen::VectorXd> & dtheta,
    const Eigen::Ref<const RowMatrix> & D,
    const Eigen::Ref<const Eigen::VectorXd> & h,
    double kp_per_s2,
    double kd_per_s) const
  {
    const Eigen::Index m = alpha_.cols() - 1;
    HzdTorque result;
    // VirtualConstraints.outputs
    result.s = (c_.dot(theta) - theta_plus_) / delta_;
    const double s = result.s, ds = c_.dot(dtheta) / delta_;
    const Eigen::VectorXd slope = static_cast<double>(m) * (first_ * bernstein(m - 1, s));
    const RowMatrix jacobian = H0_ - (slope * c_.transpose()) / delta_;
    result.y = H0_ * theta - alpha_ * bernstein(m, s);
    const Eigen::VectorXd second =
      static_cast<double>(m * (m - 1)) * (second_ * bernstein(m - 2, s));
    const Eigen::VectorXd drift = -second * (ds * ds);
    result.dy = jacobian * dtheta;
    // hzd_torque
    const Eigen::PartialPivLU<Eigen::MatrixXd> lu(D);
    const Eigen::MatrixXd decoupling = jacobian * lu.solve(Eigen::MatrixXd(actuated));
    const Eigen::VectorXd singular = Eigen::JacobiSVD<Eigen::MatrixXd>(decoupling).singularValues();
    const double smallest = singular[singular.size() - 1];
    result.condition =
      smallest > 0.0 ? singular[0] / smallest : std::numeric_limits<double>::infinity();
    const Eigen::VectorXd v = -kp_per_s2 * result.y - kd_per_s * result.dy;
    const Eigen::VectorXd rhs = v + jacobian * lu.solve(Eigen::VectorXd(h)) - drift;
    const Eigen::VectorXd u = decoupling.partialPivLu().solve(rhs);
    result.torque = actuated * u;
    return result;
  }
} // namespace bipedctl
