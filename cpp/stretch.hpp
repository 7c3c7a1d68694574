// Quiet stretches of a frictional run: control samples run whole in C++, the Python loop
// entered only where something may happen (bipedctl.hybrid.stretch is the Python side).
#pragma once

#include <memory>

#include "actuation.hpp"
#include "plants.hpp"
#include "sliding.hpp"

namespace bipedctl
{
  /// A control law whose state and arithmetic live in the compiled core: the twin of a
  /// Python Controller's compute(), evaluated on trial and kept by commit().
  class LawTwin
  {
  public:
    virtual ~LawTwin() = default;

    /// Tθ at one sample into ``torque``; false where the Python law must answer (it
    /// would raise, or return a Tθ that is not finite). Nothing is kept until commit().
    virtual bool compute(
      bool ssp,
      const Vector & theta,
      const Vector & dtheta,
      const Vector & theta_d,
      const Vector & dtheta_d,
      const Vector & ddtheta_d,
      const RootedModel::Reduced & model,
      double dt_s,
      Vector & torque) = 0;

    /// Keep the last compute()'s state.
    virtual void commit() = 0;

    /// Entries of internals() in the log row, in the Python law's order.
    virtual Eigen::Index internals_size() const = 0;

    /// The committed sample's internals into ``out`` (internals_size() entries).
    virtual void write_internals(double * out) const = 0;
  };

  /// h₀ in SSP, h̄₀ = P h₀ + L₁ J̇θ̇ in DSP (46): controllers.ctc.model_bias.
  Vector model_bias(bool ssp, const RootedModel::Reduced & model);

  /// ANFTSM (29)–(31): the twin of bipedctl.controllers.anftsm.ANFTSM.compute.
  class AnftsmTwin : public LawTwin
  {
  public:
    AnftsmTwin(
      const TerminalSurface & ssp_surface,
      const TerminalSurface & dsp_surface,
      const Vector & w_ssp,
      const Vector & w_dsp,
      const Vector & xi_ssp,
      const Vector & xi_dsp,
      const Vector & eps_ssp,
      const Vector & eps_dsp,
      double boundary_layer,
      bool shared_estimates);

    /// The Python law's state: δ̂ of each phase, the pending rate and its phase (-1: none),
    /// and the internals of its last sample (S, K, T_eq, T_au).
    void load(
      const Matrix & delta_hat_ssp,
      const Matrix & delta_hat_dsp,
      int pending_phase,
      const Matrix & pending_rate,
      const Vector & surface,
      const Vector & switching_gain,
      const Vector & equivalent,
      const Vector & auxiliary);

    bool compute(
      bool ssp,
      const Vector & theta,
      const Vector & dtheta,
      const Vector & theta_d,
      const Vector & dtheta_d,
      const Vector & ddtheta_d,
      const RootedModel::Reduced & model,
      double dt_s,
      Vector & torque) override;
    void commit() override;
    Eigen::Index internals_size() const override
    {
      return 65;
    }
    void write_internals(double * out) const override;

    /// The committed state, for the Python law (ANFTSM.compiled_twin's store()).
    struct State
    {
      Matrix delta_hat[2]; // 3 × 5 each (one array when shared)
      int pending_phase = -1;
      Matrix pending_rate; // 3 × 5
      Vector surface, switching_gain, equivalent, auxiliary;
    };
    const State & state() const
    {
      return state_;
    }

  private:
    TerminalSurface surfaces_[2];
    Vector w_[2], xi_[2], eps_[2];
    double boundary_layer_;
    bool shared_;
    State state_, trial_;
  };

  /// Computed torque: the twin of bipedctl.controllers.ctc.CTC.compute (no state).
  class CtcTwin : public LawTwin
  {
  public:
    CtcTwin(const Vector & kp_per_s2, const Vector & kd_per_s);

    /// Tθ = D₀ (θ̈_d − K_d ė − K_p e) + h₀ (h̄₀ in DSP).
    bool compute(
      bool ssp,
      const Vector & theta,
      const Vector & dtheta,
      const Vector & theta_d,
      const Vector & dtheta_d,
      const Vector & ddtheta_d,
      const RootedModel::Reduced & model,
      double dt_s,
      Vector & torque) override;
    void commit() override
    {
    }
    Eigen::Index internals_size() const override
    {
      return 0;
    }
    void write_internals(double *) const override
    {
    }

  private:
    Vector kp_, kd_;
  };

  /// NFTSM: the twin of bipedctl.controllers.nftsm.NFTSM.compute (no state but its internals).
  class NftsmTwin : public LawTwin
  {
  public:
    NftsmTwin(
      const TerminalSurface & ssp_surface,
      const TerminalSurface & dsp_surface,
      const Vector & w_ssp,
      const Vector & w_dsp,
      const Vector & k_ssp,
      const Vector & k_dsp,
      double boundary_layer);

    /// Tθ = T_eq + T_au of (30) with the constant switching gain K.
    bool compute(
      bool ssp,
      const Vector & theta,
      const Vector & dtheta,
      const Vector & theta_d,
      const Vector & dtheta_d,
      const Vector & ddtheta_d,
      const RootedModel::Reduced & model,
      double dt_s,
      Vector & torque) override;
    void commit() override
    {
      internals_ = trial_;
    }
    Eigen::Index internals_size() const override
    {
      return 15;
    }
    /// NFTSM.internals(): S, T_eq, T_au.
    void write_internals(double * out) const override;

  private:
    TerminalSurface surfaces_[2];
    Vector w_[2], k_[2];
    double boundary_layer_;
    Vector trial_ = Vector::Zero(15), internals_ = Vector::Zero(15);
  };

  /// Boundary-layer sliding mode: the twin of bipedctl.controllers.smc.SMC.compute.
  class SmcTwin : public LawTwin
  {
  public:
    SmcTwin(const Vector & lambda_per_s, const Vector & k_rad_per_s2, double boundary_layer);

    /// S = ė + λ e, Tθ = D₀ (θ̈_d − λ ė − k sat(S/φ)) + h₀ (h̄₀ in DSP).
    bool compute(
      bool ssp,
      const Vector & theta,
      const Vector & dtheta,
      const Vector & theta_d,
      const Vector & dtheta_d,
      const Vector & ddtheta_d,
      const RootedModel::Reduced & model,
      double dt_s,
      Vector & torque) override;
    void commit() override
    {
      surface_ = trial_;
    }
    Eigen::Index internals_size() const override
    {
      return 5;
    }
    /// SMC.internals(): S.
    void write_internals(double * out) const override;

  private:
    Vector lambda_, k_;
    double boundary_layer_;
    Vector trial_ = Vector::Zero(5), surface_ = Vector::Zero(5);
  };

  /// The constants of a run's quiet stretches (one per closed loop).
  struct StretchSetup
  {
    Matrix theta_of_q[2];  // θ = A q + c, θ̇ = A v (StanceCoordinates.from_generalized)
    Vector theta_offset[2];
    Matrix selection;      // nv × actuators: τ = S u
    double control_period_s, plant_dt_s, touchdown_force_N, arm_height_m, fall_hip_height_m,
      fall_pitch_rad, late_limit_s, ssp_duration_s, dsp_duration_s;
  };

  /// What the phase machine is doing (constant over a stretch).
  struct StretchPhase
  {
    bool ssp;
    int stance;           // 0 left, 1 right
    double phase_start_s, stance_anchor_z_m;
    double header_phase, header_side, header_step; // the log header's codes
    Vector feet_down;     // (left, right) as 0/1
    Matrix moment_map;    // 2 × actuators: the feet down's virtual ankles
    int first_sample;     // of the phase's reference
  };

  /// What a stretch changes (in and out).
  struct StretchState
  {
    long sample;
    double t_previous_s;
    Vector q, v;
    Matrix landmarks;     // 3 × 2 at q
    bool armed;
    int status, binding_code;
    Vector window_N;      // the sensed normal force over the debounce window
    Matrix foot_forces_N; // 2 × 2, the last plant step's
  };

  /// Why a stretch ended.
  enum class StretchEnd : int
  {
    python_sample = 0, ///< the next sample may change the phase, or needs the Python path
    length = 1,        ///< max_samples run
    step_guards = 2,   ///< the last sample's step guards (falls) fire: Python applies them
  };

  class Stretch
  {
  public:
    Stretch(
      std::shared_ptr<ActuationCore> actuation,
      std::shared_ptr<RootedModel> left,
      std::shared_ptr<RootedModel> right,
      const StretchSetup & setup);

    /// Run quiet samples from ``state`` (at most ``max_samples``), writing their log rows.
    /// Samples are run whole or not at all: one whose sampled or timed guards would fire,
    /// whose law or actuation needs Python, or past t_end / quiet_until is left to Python.
    StretchEnd run(
      CoulombStepper & plant,
      LawTwin & law,
      const StretchPhase & phase,
      const Eigen::Ref<const Matrix> & reference_theta,
      const Eigen::Ref<const Matrix> & reference_dtheta,
      const Eigen::Ref<const Matrix> & reference_ddtheta,
      const Eigen::Ref<const Matrix> & reference_hip,
      const Eigen::Ref<const Matrix> & reference_foot,
      int plan_id,
      const std::vector<int> & binding_codes, // per plan binding: its log code, -2 unknown
      long max_samples,
      double t_end_s,
      double quiet_until_s,
      StretchState & state,
      Eigen::Ref<Matrix> rows) const;

  private:
    std::shared_ptr<ActuationCore> actuation_;
    std::shared_ptr<RootedModel> models_[2];
    StretchSetup setup_;
  };
} // namespace bipedctl
