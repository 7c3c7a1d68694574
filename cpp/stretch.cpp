// Quiet stretches (stretch.hpp): each step is the twin of the Python sample it replaces,
// in the Python loop's order (bipedctl.hybrid.closed_loop.ClosedLoop.sense/act/_integrate).
#include "stretch.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/LU>

namespace bipedctl
{
  Vector model_bias(bool ssp, const RootedModel::Reduced & model)
  {
    if (ssp)
      return model.h;
    // NominalModel._closed_chain: L₁ = Jᵀ (J D⁻¹ Jᵀ)⁻¹, P = I − L₁ L₂ with L₂ = J D⁻¹.
    const Eigen::MatrixXd D = model.D, J = model.swing_foot_jacobian;
    const Eigen::MatrixXd d_inv_jt = D.partialPivLu().solve(Eigen::MatrixXd(J.transpose()));
    const Eigen::MatrixXd l1 = Eigen::MatrixXd(J * d_inv_jt).partialPivLu().solve(J).transpose();
    const Eigen::MatrixXd projector =
      Eigen::MatrixXd::Identity(D.rows(), D.cols()) - l1 * d_inv_jt.transpose();
    return projector * model.h + l1 * model.swing_foot_drift;
  }

  // -- ANFTSM ---------------------------------------------------------------------------

  AnftsmTwin::AnftsmTwin(
    const TerminalSurface & ssp_surface,
    const TerminalSurface & dsp_surface,
    const Vector & w_ssp,
    const Vector & w_dsp,
    const Vector & xi_ssp,
    const Vector & xi_dsp,
    const Vector & eps_ssp,
    const Vector & eps_dsp,
    double boundary_layer,
    bool shared_estimates)
  : surfaces_{ssp_surface, dsp_surface}
  , w_{w_ssp, w_dsp}
  , xi_{xi_ssp, xi_dsp}
  , eps_{eps_ssp, eps_dsp}
  , boundary_layer_(boundary_layer)
  , shared_(shared_estimates)
  {
    for (Matrix & estimate : state_.delta_hat)
      estimate = Matrix::Zero(3, 5);
    state_.pending_rate = Matrix::Zero(3, 5);
    state_.surface = state_.switching_gain = state_.equivalent = state_.auxiliary =
      Vector::Zero(5);
    trial_ = state_;
  }

  void AnftsmTwin::load(
    const Matrix & delta_hat_ssp,
    const Matrix & delta_hat_dsp,
    int pending_phase,
    const Matrix & pending_rate,
    const Vector & surface,
    const Vector & switching_gain,
    const Vector & equivalent,
    const Vector & auxiliary)
  {
    state_.delta_hat[0] = delta_hat_ssp;
    state_.delta_hat[1] = delta_hat_dsp;
    state_.pending_phase = pending_phase;
    state_.pending_rate = pending_rate;
    state_.surface = surface;
    state_.switching_gain = switching_gain;
    state_.equivalent = equivalent;
    state_.auxiliary = auxiliary;
  }

  bool AnftsmTwin::compute(
    bool ssp,
    const Vector & theta,
    const Vector & dtheta,
    const Vector & theta_d,
    const Vector & dtheta_d,
    const Vector & ddtheta_d,
    const RootedModel::Reduced & model,
    double dt_s,
    Vector & torque)
  {
    trial_ = state_;
    State & s = trial_;
    // _advance_estimates: δ̂ += dt · rate of the previous sample's phase (31).
    if (s.pending_phase >= 0)
    {
      const Matrix step = dt_s * s.pending_rate;
      s.delta_hat[s.pending_phase] += step;
      if (shared_)
        s.delta_hat[1 - s.pending_phase] = s.delta_hat[s.pending_phase];
    }
    const int phase = ssp ? 0 : 1;
    Matrix regressor(3, 5); // rows: 1, |θ|, |θ̇|² of (30)–(31)
    regressor.row(0).setOnes();
    regressor.row(1) = theta.cwiseAbs().transpose();
    regressor.row(2) = dtheta.cwiseProduct(dtheta).transpose();
    const Matrix weighted = s.delta_hat[phase].cwiseProduct(regressor);
    const Vector gain = (weighted.row(0) + weighted.row(1) + weighted.row(2)).transpose() + xi_[phase];
    const SlidingTorque result = terminal_sliding_torque(
      theta, theta_d, dtheta, dtheta_d, ddtheta_d, model.D, model_bias(ssp, model),
      surfaces_[phase], w_[phase], gain, boundary_layer_);
    if (result.overflow_joint >= 0 || !result.torque.allFinite())
      return false; // the Python law raises, or the loop refuses its Tθ, saying why
    Matrix rate(3, 5);
    for (Eigen::Index j = 0; j < 3; ++j)
      for (Eigen::Index i = 0; i < 5; ++i)
        rate(j, i) = (eps_[phase][j] * regressor(j, i)) * result.adaptation_drive[i];
    s.pending_phase = phase;
    s.pending_rate = rate;
    s.surface = result.surface;
    s.switching_gain = gain;
    s.equivalent = result.equivalent;
    s.auxiliary = result.auxiliary;
    torque = result.torque;
    return true;
  }

  void AnftsmTwin::commit()
  {
    state_ = trial_;
  }

  void AnftsmTwin::write_internals(double * out) const
  {
    // ANFTSM.internals(): S, delta_hat_rate, switching_gain, T_eq, T_au, δ̂_ssp, δ̂_dsp.
    const State & s = state_;
    auto put = [&out](const auto & values) {
      for (Eigen::Index r = 0; r < values.rows(); ++r)
        for (Eigen::Index c = 0; c < values.cols(); ++c)
          *out++ = values(r, c);
    };
    put(s.surface);
    put(s.pending_rate);
    put(s.switching_gain);
    put(s.equivalent);
    put(s.auxiliary);
    put(s.delta_hat[0]);
    put(s.delta_hat[1]);
  }

  // -- CTC ------------------------------------------------------------------------------

  CtcTwin::CtcTwin(const Vector & kp_per_s2, const Vector & kd_per_s)
  : kp_(kp_per_s2)
  , kd_(kd_per_s)
  {
  }

  bool CtcTwin::compute(
    bool ssp,
    const Vector & theta,
    const Vector & dtheta,
    const Vector & theta_d,
    const Vector & dtheta_d,
    const Vector & ddtheta_d,
    const RootedModel::Reduced & model,
    double,
    Vector & torque)
  {
    const Vector acceleration = (ddtheta_d - kd_.cwiseProduct(dtheta - dtheta_d))
                                - kp_.cwiseProduct(theta - theta_d);
    torque = model.D * acceleration + model_bias(ssp, model);
    return torque.allFinite();
  }

  // -- NFTSM ----------------------------------------------------------------------------

  NftsmTwin::NftsmTwin(
    const TerminalSurface & ssp_surface,
    const TerminalSurface & dsp_surface,
    const Vector & w_ssp,
    const Vector & w_dsp,
    const Vector & k_ssp,
    const Vector & k_dsp,
    double boundary_layer)
  : surfaces_{ssp_surface, dsp_surface}
  , w_{w_ssp, w_dsp}
  , k_{k_ssp, k_dsp}
  , boundary_layer_(boundary_layer)
  {
  }

  bool NftsmTwin::compute(
    bool ssp,
    const Vector & theta,
    const Vector & dtheta,
    const Vector & theta_d,
    const Vector & dtheta_d,
    const Vector & ddtheta_d,
    const RootedModel::Reduced & model,
    double,
    Vector & torque)
  {
    const int phase = ssp ? 0 : 1;
    const SlidingTorque result = terminal_sliding_torque(
      theta, theta_d, dtheta, dtheta_d, ddtheta_d, model.D, model_bias(ssp, model),
      surfaces_[phase], w_[phase], k_[phase], boundary_layer_);
    if (result.overflow_joint >= 0 || !result.torque.allFinite())
      return false;
    trial_ << result.surface, result.equivalent, result.auxiliary;
    torque = result.torque;
    return true;
  }

  void NftsmTwin::write_internals(double * out) const
  {
    for (Eigen::Index i = 0; i < internals_.size(); ++i)
      out[i] = internals_[i];
  }

  // -- SMC ------------------------------------------------------------------------------

  SmcTwin::SmcTwin(const Vector & lambda_per_s, const Vector & k_rad_per_s2, double boundary_layer)
  : lambda_(lambda_per_s)
  , k_(k_rad_per_s2)
  , boundary_layer_(boundary_layer)
  {
  }

  bool SmcTwin::compute(
    bool ssp,
    const Vector & theta,
    const Vector & dtheta,
    const Vector & theta_d,
    const Vector & dtheta_d,
    const Vector & ddtheta_d,
    const RootedModel::Reduced & model,
    double,
    Vector & torque)
  {
    const Vector error_rate = dtheta - dtheta_d;
    trial_ = error_rate + lambda_.cwiseProduct(theta - theta_d);
    if (!trial_.allFinite()) // np.clip keeps a NaN that std::min/max would clip away
      return false;
    Vector switching(trial_.size());
    for (Eigen::Index i = 0; i < trial_.size(); ++i) // np.clip(S / φ, −1, 1)
      switching[i] = std::min(1.0, std::max(-1.0, trial_[i] / boundary_layer_));
    const Vector acceleration =
      (ddtheta_d - lambda_.cwiseProduct(error_rate)) - k_.cwiseProduct(switching);
    torque = model.D * acceleration + model_bias(ssp, model);
    return torque.allFinite();
  }

  void SmcTwin::write_internals(double * out) const
  {
    for (Eigen::Index i = 0; i < surface_.size(); ++i)
      out[i] = surface_[i];
  }

  // -- the stretch ------------------------------------------------------------------------

  Stretch::Stretch(
    std::shared_ptr<ActuationCore> actuation,
    std::shared_ptr<RootedModel> left,
    std::shared_ptr<RootedModel> right,
    const StretchSetup & setup)
  : actuation_(std::move(actuation))
  , models_{std::move(left), std::move(right)}
  , setup_(setup)
  {
  }

  StretchEnd Stretch::run(
    CoulombStepper & plant,
    LawTwin & law,
    const StretchPhase & phase,
    const Eigen::Ref<const Matrix> & reference_theta,
    const Eigen::Ref<const Matrix> & reference_dtheta,
    const Eigen::Ref<const Matrix> & reference_ddtheta,
    const Eigen::Ref<const Matrix> & reference_hip,
    const Eigen::Ref<const Matrix> & reference_foot,
    int plan_id,
    const std::vector<int> & binding_codes,
    long max_samples,
    double t_end_s,
    double quiet_until_s,
    StretchState & state,
    Eigen::Ref<Matrix> rows) const
  {
    const StretchSetup & k = setup_;
    const Eigen::Index nq = plant.nq(), nv = plant.nv(), points = plant.point_forces.rows();
    const Eigen::Index actuators = k.selection.cols();
    // Log.fields, then the law's internals: a row must fill the log exactly.
    const Eigen::Index width = 6 + nq + nv + 6 * 5 + 2 * actuators + 2 + 6 + 2 + 2 + 4 + 2
                               + 3 * points + law.internals_size();
    if (rows.cols() != width)
      throw std::invalid_argument(
        "the log's rows are " + std::to_string(rows.cols()) + " wide, a stretch's "
        + std::to_string(width) + ": the law's internals() must be its twin's ("
        + std::to_string(law.internals_size()) + " numbers)");
    if (k.selection.rows() != nv || k.theta_of_q[0].cols() != nv || k.theta_of_q[1].cols() != nv
        || phase.moment_map.rows() != 2 || phase.moment_map.cols() != actuators)
      throw std::invalid_argument(
        "the stretch's maps do not fit the plant (nv = " + std::to_string(nv)
        + "): build the stretch from this loop's coordinates and selection");
    if (actuation_->takes_plans() && (plan_id < 0 || plan_id >= static_cast<int>(actuation_->plans())))
      throw std::invalid_argument(
        "plan_id is " + std::to_string(plan_id) + ", expected an id add_plan returned");
    const int stance = phase.stance, swing = 1 - stance;
    const int sensed_row = phase.ssp ? swing : stance; // PhaseMachine.at_sample's reading
    const double inf = std::numeric_limits<double>::infinity();
    const Eigen::Index last_reference = reference_theta.rows() - 1;
    const Vector zero5 = Vector::Zero(5);
    RootedModel & model = *models_[stance];
    for (long done = 0; done < max_samples; ++done)
    {
      const long n = state.sample;
      const double t = static_cast<double>(n) * k.control_period_s;
      // ClosedLoop.sense: the run's end, the disturbances, then the sampled guards.
      if (t > t_end_s + 1e-12 || !(t < quiet_until_s) || n >= rows.rows())
        return StretchEnd::python_sample;
      Vector window = state.window_N;
      window.head(window.size() - 1) = state.window_N.tail(window.size() - 1);
      window[window.size() - 1] = state.foot_forces_N(sensed_row, 1);
      if (phase.ssp)
      {
        const double force_margin = state.armed ? k.touchdown_force_N - window.minCoeff() : inf;
        const double overrun = t - phase.phase_start_s - k.ssp_duration_s;
        if (force_margin <= 0.0 || k.late_limit_s - overrun <= 0.0)
          return StretchEnd::python_sample;
      }
      else if (window.maxCoeff() - k.touchdown_force_N <= 0.0)
        return StretchEnd::python_sample;
      // _integrate's timed guard (DSP's end) splits the step: Python's (it depends on t
      // alone, so it is asked before the sample's work).
      if (!phase.ssp && phase.phase_start_s + k.dsp_duration_s - t <= k.plant_dt_s + 1e-12)
        return StretchEnd::python_sample;
      const Vector theta = k.theta_of_q[stance] * state.q + k.theta_offset[stance];
      const Vector dtheta = k.theta_of_q[stance] * state.v;
      Eigen::Index index = n - phase.first_sample;
      if (index < 0)
        return StretchEnd::python_sample;
      const bool past_end = index > last_reference;
      index = std::min(index, last_reference);
      const Vector theta_d = reference_theta.row(index).transpose();
      const Vector dtheta_d = past_end ? zero5 : Vector(reference_dtheta.row(index).transpose());
      const Vector ddtheta_d =
        past_end ? zero5 : Vector(reference_ddtheta.row(index).transpose());
      // ClosedLoop.act: the law, the actuation, τ.
      const RootedModel::Reduced reduced = model.evaluate(theta, dtheta);
      Vector T_theta;
      if (!law.compute(phase.ssp, theta, dtheta, theta_d, dtheta_d, ddtheta_d, reduced,
                       t - state.t_previous_s, T_theta))
        return StretchEnd::python_sample;
      const Actuated actuated = actuation_->actuate(
        phase.ssp, stance, plan_id, reduced.D, reduced.h, reduced.swing_foot_jacobian,
        reduced.swing_foot_drift, theta, dtheta, T_theta, state.q, state.v);
      if (actuated.defer)
        return StretchEnd::python_sample;
      int status = state.status, binding_code = state.binding_code;
      if (plan_id >= 0) // Actuation.track
      {
        if (actuated.status == 2 && state.status != 2) // an infeasible stretch begins: an event
          return StretchEnd::python_sample;
        if (actuated.binding >= static_cast<int>(binding_codes.size()))
          throw std::invalid_argument(
            "binding_codes has " + std::to_string(binding_codes.size())
            + " codes, the plan binds constraint " + std::to_string(actuated.binding)
            + ": give one code per constraint the plan names");
        binding_code = actuated.binding < 0 ? -1 : binding_codes[static_cast<std::size_t>(actuated.binding)];
        if (binding_code == -2) // a constraint that has not bound before: Python names it
          return StretchEnd::python_sample;
        status = actuated.status;
      }
      // From here the sample is run whole.
      law.commit();
      const Vector tau = k.selection * actuated.u;
      auto [q_next, v_next] = plant.step(state.q, state.v, tau, k.plant_dt_s);
      // The log row (ClosedLoop.act's row, then _record's contact data and internals).
      double * row = rows.row(n).data();
      auto put = [&row](const auto & values) {
        for (Eigen::Index r = 0; r < values.rows(); ++r)
          for (Eigen::Index c = 0; c < values.cols(); ++c)
            *row++ = static_cast<double>(values(r, c));
      };
      const double header[6] = {t, phase.header_phase, phase.header_side, phase.header_step,
                                static_cast<double>(status), static_cast<double>(binding_code)};
      for (double value : header)
        *row++ = value;
      put(state.q);
      put(state.v);
      put(theta);
      put(dtheta);
      put(theta_d);
      put(dtheta_d);
      put(ddtheta_d);
      put(T_theta);
      put(actuated.u);
      put(actuated.u_command);
      put(phase.feet_down);
      put(state.landmarks);
      put(reference_hip.row(index));
      put(reference_foot.row(index));
      put(plant.foot_forces);
      const Vector moments = plant.foot_moments + phase.moment_map * actuated.u;
      put(moments);
      put(plant.point_forces);
      put(plant.point_status);
      law.write_internals(row);
      row += law.internals_size();
      state.window_N = window;
      state.status = status;
      state.binding_code = binding_code;
      state.t_previous_s = t;
      state.q = q_next;
      state.v = v_next;
      state.sample = n + 1;
      // machine.track, then after_step: the foot sensors, arming, the step guards.
      state.landmarks = plant.landmarks;
      state.foot_forces_N = plant.foot_forces;
      if (phase.ssp && !state.armed)
      {
        const bool unloaded = state.foot_forces_N(swing, 1) < k.touchdown_force_N;
        const double swing_height = state.landmarks(swing, 1) - phase.stance_anchor_z_m;
        state.armed = swing_height >= k.arm_height_m && unloaded;
      }
      const double hip_height = state.landmarks(2, 1) - phase.stance_anchor_z_m;
      const double pitch = state.q[2];
      double fall_margin = -inf;
      if (std::isfinite(hip_height) && std::isfinite(pitch + state.v[1] + state.v[2]))
        fall_margin =
          std::min(hip_height - k.fall_hip_height_m, k.fall_pitch_rad - std::abs(pitch));
      if (fall_margin <= 0.0)
        return StretchEnd::step_guards;
    }
    return StretchEnd::length;
  }
} // namespace bipedctl
