# The paper's three-tank experiment (section 4). Every field is optional: a
# missing one takes the value shown here. Units are SI (m, m^2, m^3/s, s).
plant:                      # eqs. 33-39, Table 1
  tank_area: 0.0154         # S_A, m^2
  pipe_area: 5.0e-5         # S_n, m^2
  max_level: 0.6            # H_max, m (levels are clipped and flagged there)
  max_flow: 1.0e-4          # Q_max, m^3/s
  gamma_1: 0.22             # pipe 1-3 (eq. 36)
  gamma_2: 0.28             # outflow of tank 2 (eq. 38)
  gamma_3: 0.27             # pipe 3-2 (eq. 37)
  gamma_10: 0.28            # outflow of tank 1 (eq. 39 prints gamma_2)
  gravity: 9.81             # m/s^2
  sample_time: 5.0          # Ts, s
  integrator: euler         # euler (the paper) or rk4 (sub-stepped "truth")
  substeps: 50              # RK4 sub-steps per sample
initial_levels: [0.0, 0.0, 0.0]   # h1, h2, h3 at t = 0, m
duration: 1500.0            # control run, s
network:                    # eq. 5
  output_lags: 5            # n_y
  input_lags: 5             # n_u
estimator:                  # eqs. 9-15
  alpha: 0.01               # Q = alpha I (learning rate)
  beta: 0.001               # R = beta I
  initial_covariance: 1.0e+10   # P_0 = p0 I
  initial_weights: unit     # x_0 = I_{nr x 1}: unit (eye(nr,1)), ones or zeros
  filter: fast              # fast (Pi kron I_r) or full (nr x nr)
training:                   # eq. 41
  duration: 100.0           # t* = 0 ... duration, s
  amplitude: 2.0e-5         # u_t = amplitude cos(2 pi t*/period) + offset, m^3/s
  offset: 8.0e-5
  period: 100.0             # s
  inside_duration: false    # false: training runs first, then `duration` of control
  signals: []               # cosine (eq. 41), prbs or multisine: one for all inputs or one per input ([]: cosine)
  phases: []                # cosine: phase of each input, rad ([]: all 0, Q1 = Q2 as in eq. 41)
  seed: 0                   # prbs levels and multisine phases
  hold: 10.0                # prbs: each level holds this long, s
  harmonics: 3              # multisine: sines per input (fundamental 1/period)
references:                 # eqs. 42-43: value i holds for ends[i-1] < t <= ends[i]
  profiles:                 # one per controlled output (selection order): h1, h2
    - {ends: [400.0, 700.0, 1500.0], values: [0.15, 0.3, 0.15]}
    - {ends: [400.0, 700.0, 1000.0, 1500.0], values: [0.2, 0.4, 0.2, 0.05]}
controller:                 # the controller node's parameters of the same names (docs/parameters.md)
  law: mpc                  # minls (eq. 28) or mpc (eq. 32)
  horizon: 20               # n_p
  control_horizon: 0        # n_c, 0: n_p - 1
  qp_backend: daqp          # daqp (exact active set) or osqp
  rank_tolerance: 1.0e-9    # min-LS: relative singular value cut-off
  flow_min: [0.0, 0.0]      # eq. 40, m^3/s
  flow_max: [1.0e-4, 1.0e-4]
  output_weights: []        # diagonal of Q^PC (eq. 32), one per controlled output ([]: all 1)
  input_weights: []         # diagonal of R^PC (eq. 32), one per input ([]: all 1)
  reference_timing: next    # the laws aim at z_ref(t_k+1) (eq. 23) or z_ref(t_k): current
  reference_preview: false  # MPC: true uses the schedule at every predicted sample (false: held, eq. 30)
  dither: {amplitudes: [], hold: 10.0, seed: 0}   # PRBS +- amplitude added during control ([]: none)
  soft_bounds: {}           # named bounds, e.g. {h3: {output: 2, upper: 0.3, relative_degree: 2, margin: 0.003}}
                            # for h3 <= 0.3 m (eq. 44, as --h3-max sets it); also lower, quadratic_weight (1e4 per
                            # m^2), linear_weight (1e2 per m), slack (per_sample or shared), scale (0.1 m per slack unit)
metrics:                    # Table 2
  samples: all              # all samples or only control (after training)
  error_alignment: next     # e_i = z_i+1 - z_ref(t_i+1) (next) or z_i - z_ref(t_i) (same)
events: []                  # what the plant goes through (README, "Scenario events"), e.g.
                            # [{kind: parameter, at: 800, name: gamma_1, factor: 0.7},
                            #  {kind: noise, at: 105, sigma: [0.001, 0.001, 0.001], seed: 0},
                            #  {kind: leak, at: 600, tank: 0, area: 5.0e-6}, {kind: bias, at: 600, offset: [0, 0.005, 0]},
                            #  {kind: stuck, at: 900, until: 1100, input: 0}]
