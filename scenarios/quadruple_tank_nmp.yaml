# Johansson's quadruple-tank process (IEEE TCST 8(3), 2000) at its non-minimum phase (P+) operating point.
# Four levels measured, the two lower ones (h1, h2) controlled, two pumps. SI units (m, m^3/s, s).
# Run: scripts/ddpc.py run --config scenarios/quadruple_tank_nmp.yaml [--controller minls|mpc]
plant:
  model: quadruple_tank
  operating_point: non_minimum_phase
  max_level: 0.2            # m: the tanks are 20 cm high
  max_flow: 1.0e-4          # m^3/s per pump
  sample_time: 5.0          # s
  substeps: 50              # Euler sub-steps per sample
# initial_levels: the operating point's (Johansson's Table II) unless given
duration: 2400.0            # control run after training, s
network:
  output_lags: 5
  input_lags: 5
estimator:
  alpha: 0.01
  beta: 0.001
  initial_covariance: 1.0e+10
  initial_weights: unit
  filter: fast
training:                   # an identification experiment around the operating flows (about 1.0e-5 m^3/s per pump)
  duration: 200.0
  signals: [prbs]           # each pump offset +- amplitude, a new random level every sample, the two uncorrelated:
  hold: 5.0                 # the network sees Q1 - Q2, and the levels stay at the operating point (s)
  seed: 0
  amplitude: 3.0e-6
  offset: 1.0e-5
  period: 100.0             # unused by prbs; [cosine] trains with the paper's (41): docs/control-quality.md
  inside_duration: false
references:                 # steps of h1 and h2 around the operating point, m
  profiles:                 # one per controlled output (selection order): h1, h2
    - {ends: [600.0, 1400.0, 2400.0], values: [0.125, 0.135, 0.125]}
    - {ends: [1000.0, 1800.0, 2400.0], values: [0.130, 0.120, 0.130]}
controller:
  law: mpc
  horizon: 20
  control_horizon: 0        # 0: n_p - 1
  reference_timing: next
  selection: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]   # z = [h1, h2]
  flow_min: [0.0, 0.0]
  flow_max: [3.0e-5, 3.0e-5]
  qp_backend: daqp
  rank_tolerance: 1.0e-9
  soft_bounds: {}
metrics:
  samples: all
  error_alignment: next
