// The dual active-set QP of qp.hpp.
#include "qp.hpp"

#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Cholesky>

namespace bipedctl
{
  namespace
  {
    constexpr double kInfinity = std::numeric_limits<double>::infinity();

    /// The rotation (c, s) taking (a, b) to (hypot(a, b), 0).
    bool givens(double a, double b, double & c, double & s)
    {
      if (b == 0.0)
        return false;
      const double h = std::hypot(a, b);
      c = a / h;
      s = b / h;
      return true;
    }

    /// Columns i and j of J (or rows of R) rotated by (c, s).
    template<typename Left, typename Right>
    void rotate(Left && left, Right && right, double c, double s)
    {
      for (Eigen::Index k = 0; k < left.size(); ++k)
      {
        const double l = left[k], r = right[k];
        left[k] = c * l + s * r;
        right[k] = -s * l + c * r;
      }
    }
  } // namespace

  QpStatus solve_qp(
    const Eigen::MatrixXd & G,
    const Eigen::VectorXd & a,
    const Eigen::MatrixXd & C,
    const Eigen::VectorXd & b,
    Eigen::VectorXd & x,
    Eigen::VectorXd & multipliers)
  {
    const Eigen::Index n = G.rows(), m = C.cols();
    Eigen::LLT<Eigen::MatrixXd> cholesky(G);
    if (cholesky.info() != Eigen::Success)
      return QpStatus::not_positive_definite;
    // J = L⁻ᵀ, so J Jᵀ = G⁻¹; with no constraint active, Q = I.
    Eigen::MatrixXd J = cholesky.matrixU().solve(Eigen::MatrixXd::Identity(n, n));
    x = J * (J.transpose() * a);
    Eigen::MatrixXd R = Eigen::MatrixXd::Zero(n, n);
    Eigen::VectorXd u = Eigen::VectorXd::Zero(n);  // multipliers of the active set
    std::vector<Eigen::Index> active;
    std::vector<bool> is_active(static_cast<std::size_t>(m), false);
    Eigen::VectorXd norms = C.colwise().norm().transpose();
    multipliers = Eigen::VectorXd::Zero(m);
    const int max_iterations = static_cast<int>(50 * (n + m) + 50);
    int iterations = 0;

    auto drop = [&](Eigen::Index k) {
      const Eigen::Index q = static_cast<Eigen::Index>(active.size());
      for (Eigen::Index j = k; j < q - 1; ++j)
        R.col(j).head(q) = R.col(j + 1).head(q);
      for (Eigen::Index j = k; j < q - 1; ++j)
      {
        double c, s;
        if (!givens(R(j, j), R(j + 1, j), c, s))
          continue;
        for (Eigen::Index column = j; column < q - 1; ++column)
        {
          const double top = R(j, column), bottom = R(j + 1, column);
          R(j, column) = c * top + s * bottom;
          R(j + 1, column) = -s * top + c * bottom;
        }
        rotate(J.col(j), J.col(j + 1), c, s);
      }
      R.col(q - 1).setZero();
      R.row(q - 1).setZero();
      is_active[static_cast<std::size_t>(active[static_cast<std::size_t>(k)])] = false;
      active.erase(active.begin() + k);
      for (Eigen::Index j = k; j < q - 1; ++j)
        u[j] = u[j + 1];
      u[q - 1] = 0.0;
    };

    auto add = [&](Eigen::Index p, Eigen::VectorXd & d) {
      const Eigen::Index q = static_cast<Eigen::Index>(active.size());
      for (Eigen::Index i = n - 1; i > q; --i)
      {
        double c, s;
        if (!givens(d[i - 1], d[i], c, s))
          continue;
        d[i - 1] = std::hypot(d[i - 1], d[i]);
        d[i] = 0.0;
        rotate(J.col(i - 1), J.col(i), c, s);
      }
      R.col(q).head(q + 1) = d.head(q + 1);
      active.push_back(p);
      is_active[static_cast<std::size_t>(p)] = true;
    };

    while (true)
    {
      // The most violated constraint, by its distance (slack over the normal's length).
      Eigen::Index p = -1;
      double worst = 0.0;
      for (Eigen::Index i = 0; i < m; ++i)
      {
        if (is_active[static_cast<std::size_t>(i)] || norms[i] == 0.0)
          continue;
        const double slack = C.col(i).dot(x) - b[i];
        const double scale = std::abs(b[i]) + norms[i] * x.cwiseAbs().maxCoeff();
        if (slack >= -1e-15 * scale)
          continue;
        if (slack / norms[i] < worst)
        {
          worst = slack / norms[i];
          p = i;
        }
      }
      if (p < 0)
        break;
      double u_p = 0.0;
      while (true)
      {
        if (++iterations > max_iterations)
          return QpStatus::not_terminated;
        const Eigen::Index q = static_cast<Eigen::Index>(active.size());
        Eigen::VectorXd d = J.transpose() * C.col(p);
        const Eigen::VectorXd z = J.rightCols(n - q) * d.tail(n - q);
        const Eigen::VectorXd r =
          R.topLeftCorner(q, q).triangularView<Eigen::Upper>().solve(d.head(q));
        double t1 = kInfinity;
        Eigen::Index k = -1;
        for (Eigen::Index j = 0; j < q; ++j)
          if (r[j] > 0.0 && u[j] / r[j] < t1)
          {
            t1 = u[j] / r[j];
            k = j;
          }
        const double curvature = z.dot(C.col(p));  // ‖J₂ᵀ n_p‖²
        double t2 = kInfinity;
        if (curvature > 1e-24 * d.squaredNorm())
          t2 = -(C.col(p).dot(x) - b[p]) / curvature;
        const double t = std::min(t1, t2);
        if (t == kInfinity)
          return QpStatus::inconsistent;  // p can be neither reached nor made active
        u.head(q) -= t * r;
        u_p += t;
        if (t2 == kInfinity)
        {  // a dual step only: p is dependent on the active set; one of them leaves
          drop(k);
          continue;
        }
        x += t * z;
        if (t == t2)
        {
          add(p, d);
          u[q] = u_p;
          break;
        }
        drop(k);
      }
    }
    for (std::size_t j = 0; j < active.size(); ++j)
      multipliers[active[j]] = u[static_cast<Eigen::Index>(j)];
    return QpStatus::solved;
  }
} // namespace bipedctl
